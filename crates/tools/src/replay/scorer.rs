//! Scoring a masked replay: the other methods run on the same pings
//! ([`Scorer`]), every fill scored against the ping's four-beam solution, and
//! the full-state NEES pooled per method and missing count ([`FullNees`]).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

use super::ReplayError;
use dvl_gapfill_core::engine::{Engine, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::node::NodeError;
use dvl_gapfill_ros::params::NodeConfig;
use dvl_gapfill_ros::pipeline::input::Decoded;
use dvl_gapfill_ros::pipeline::{AttitudeEvent, DepthEvent, NodeCore, Outputs};

use crate::eval::{Acc, Row};

/// The full-state NEES of one method at one missing-beam count, pooled over
/// its patterns' rows ([`Row::full_nees`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FullNees {
    /// Method name.
    pub method: String,
    /// Missing beams (1–3).
    pub missing: usize,
    /// Mean NEES (dimension 3).
    pub mean: f64,
    /// Share inside the 95 % χ²₃ ellipsoid.
    pub inside95: f64,
    /// Samples.
    pub samples: usize,
}

impl FullNees {
    /// Pools `rows` (weighted by their full-NEES sample counts) per method and
    /// missing count, sorted by method and missing count.
    pub fn pool(rows: &[Row]) -> Vec<FullNees> {
        // the pooling of `train --holdout` and `eval --bag`, on this one replay's rows
        let mut pool = super::pooled::Pool::default();
        pool.add("", rows);
        let mut out: Vec<FullNees> = pool
            .scores()
            .into_iter()
            .filter_map(|s| {
                Some(FullNees {
                    mean: s.full_nees?,
                    inside95: s.full_inside95?,
                    samples: s.full_nees_samples,
                    method: s.method,
                    missing: s.missing,
                })
            })
            .collect();
        out.sort_by(|a, b| (a.method.as_str(), a.missing).cmp(&(b.method.as_str(), b.missing)));
        out
    }
}

/// The other methods run on the same (masked) pings, and the score sums.
///
/// # Full-state NEES
/// Besides the errors, every fill with a covariance is scored by its
/// full-state NEES against the ping's four-beam solution, reference noise
/// included: `e = v_out − v_ref`, `S = C_out + C_ref`, `NEES = eᵀS⁻¹e`
/// (dimension 3; inside the 95 % ellipsoid when ≤ χ²₃(0.95) = 7.815).
/// `C_out` is the covariance the node published; `C_ref = σ̂²(AᵀA)⁻¹` is the
/// covariance of the reference, the unweighted four-beam least-squares
/// solution, with `σ̂²` the beam noise variance measured on the same
/// recording: the mean, over every ping that arrived with four beams, of the
/// unit-weight residual `Σᵢ rᵢ²` of that solution (one degree of freedom, so
/// its mean is `σ²` for white beam noise of equal σ). It is measured from the
/// data, not taken from the engine's `beam_sigma_mps`, so a wrong configured
/// σ shows in the score instead of cancelling; it sees only the noise along
/// the redundant direction (beam errors that the geometry cannot see are common
/// to fill and reference). The values are computed at the end, when `σ̂²` is
/// known.
///
/// Fill and reference share the measured beams, so `e` is not independent of
/// the reference's noise and `S` is not its covariance: even for a consistent
/// `C_out` the mean is `tr(S⁻¹ Cov e)`, below 3 (for 1 and 2 missing beams far
/// below: the measured directions of `e` only carry the four-beam residual).
pub(super) struct Scorer {
    primary: Method,
    extra: Vec<(Method, NodeCore)>,
    acc: BTreeMap<(Method, Pattern), Acc>,
    geometry: BeamGeometry,
    /// Fills awaiting `C_ref`: (method, pattern, `v_out − v_ref`, `C_out`).
    pending: Vec<(Method, Pattern, Vector3<f64>, Matrix3<f64>)>,
    /// Σ over four-beam pings of the unit-weight residual Σᵢ rᵢ², and their count.
    residual_ss: f64,
    residual_n: usize,
}

impl Scorer {
    pub(super) fn new(cfg: &NodeConfig, bank: &ModelBank, geometry: BeamGeometry) -> Result<Self, ReplayError> {
        let mut extra = Vec::new();
        for m in Method::ALL.into_iter().filter(|&m| m != cfg.engine.method) {
            let mut c = cfg.clone();
            c.engine.method = m;
            let engine = Engine::new(c.engine.clone(), bank.clone()).map_err(NodeError::from)?;
            extra.push((m, NodeCore::new(engine, c)));
        }
        Ok(Scorer {
            primary: cfg.engine.method,
            extra,
            acc: BTreeMap::new(),
            geometry,
            pending: Vec::new(),
            residual_ss: 0.0,
            residual_n: 0,
        })
    }

    pub(super) fn on_depth(&mut self, event: DepthEvent) {
        for (_, c) in self.extra.iter_mut() {
            // the other methods step each ping when the node answers it (`on_input`): nothing waits here
            let _ = c.on_depth_event(event);
        }
    }

    pub(super) fn on_attitude(&mut self, event: AttitudeEvent) {
        for (_, c) in self.extra.iter_mut() {
            let _ = c.on_attitude(event);
        }
    }

    /// Runs the other methods on `sample` and scores every method's fill of
    /// the hidden beams against the ping's four-beam truth.
    pub(super) fn on_sample(&mut self, primary: &Outputs, sample: &Decoded, truth: Option<(&[f64; BEAMS], Vector3<f64>)>, masked: Pattern) {
        if let Some((beams, reference)) = truth {
            let ss: f64 = (0..BEAMS).map(|i| (beams[i] - self.geometry.row(i).dot(&reference)).powi(2)).sum();
            if ss.is_finite() {
                self.residual_ss += ss;
                self.residual_n += 1;
            }
        }
        let scored = truth.filter(|_| masked.is_partial());
        if let Some((beams, reference)) = scored {
            self.add_score(self.primary, masked, primary, beams, &reference);
        }
        for j in 0..self.extra.len() {
            let (m, c) = &mut self.extra[j];
            let m = *m;
            let out = c.on_input(sample.sample.clone(), &sample.header);
            if let Some((beams, reference)) = scored {
                self.add_score(m, masked, &out, beams, &reference);
            }
        }
    }

    /// Scores one fill; its full-state NEES waits for `C_ref` ([`Scorer::rows`]).
    fn add_score(&mut self, m: Method, p: Pattern, o: &Outputs, truth_beams: &[f64; BEAMS], reference: &Vector3<f64>) {
        let Some(step) = &o.step else { return };
        self.acc.entry((m, p)).or_default().add(&step.beams, truth_beams, p, step.velocity, reference, None);
        if let (Some(v), Some(c)) = (step.velocity, step.covariance) {
            self.pending.push((m, p, v - reference, c));
        }
    }

    /// The beam noise variance measured from the four-beam residuals (`None`
    /// before any four-beam ping).
    pub(super) fn beam_variance(&self) -> Option<f64> {
        (self.residual_n > 0).then(|| self.residual_ss / self.residual_n as f64)
    }

    pub(super) fn rows(mut self, outage_s: f64) -> Vec<Row> {
        let ata = self.geometry.normal_matrix(Pattern::ALL_MEASURED, &[1.0; BEAMS]).try_inverse();
        if let (Some(s2), Some(ata)) = (self.beam_variance(), ata) {
            let c_ref = ata * s2;
            for (m, p, e, c_out) in std::mem::take(&mut self.pending) {
                let x = (c_out + c_ref).try_inverse().map_or(f64::INFINITY, |si| (e.transpose() * si * e)[(0, 0)]);
                let min_sigma = c_out.symmetric_eigenvalues().min().max(0.0).sqrt();
                self.acc.entry((m, p)).or_default().add_full_nees(x, min_sigma);
            }
        }
        self.acc.into_iter().map(|((m, p), a)| a.row(m, p, outage_s)).collect()
    }
}
