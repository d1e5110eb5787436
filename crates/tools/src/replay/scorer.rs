//! Scoring a masked replay: the other methods run on the same pings
//! ([`Scorer`]), every fill scored against the ping's four-beam solution, and
//! the full-state NEES pooled per method and missing count ([`FullNees`]);
//! with an attitude source, every method's velocity dead-reckoned through the
//! masked stretches against an unmasked run ([`super::dead_reckoning`]).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

use super::dead_reckoning::{DeadReckoner, DeadReckoning, PingVelocities};
use super::ReplayError;
use dvl_gapfill_core::engine::{DvlSample, Engine, Method};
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

/// The velocity a method published with `o` (`None` when it published no twist).
fn published_velocity(o: &Outputs) -> Option<Vector3<f64>> {
    o.twist.as_ref().and(o.step.as_ref()?.velocity)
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
    /// With an attitude source: the unmasked run (the same pings, all beams)
    /// and the dead reckoning of every method against it.
    reckoning: Option<(NodeCore, DeadReckoner)>,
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
            reckoning: Self::truth_run(cfg, bank)?,
        })
    }

    /// The unmasked run and the reckoner, where an attitude source is configured.
    fn truth_run(cfg: &NodeConfig, bank: &ModelBank) -> Result<Option<(NodeCore, DeadReckoner)>, ReplayError> {
        if !cfg.attitude.wanted() {
            return Ok(None);
        }
        let engine = Engine::new(cfg.engine.clone(), bank.clone()).map_err(NodeError::from)?;
        Ok(Some((NodeCore::new(engine, cfg.clone()), DeadReckoner::new(cfg.engine.method.name()))))
    }

    /// Every core the scorer steps: the other methods' and the unmasked run's.
    fn cores(&mut self) -> impl Iterator<Item = &mut NodeCore> {
        self.extra.iter_mut().map(|(_, c)| c).chain(self.reckoning.iter_mut().map(|(c, _)| c))
    }

    pub(super) fn on_depth(&mut self, event: DepthEvent) {
        for c in self.cores() {
            // the other methods step each ping when the node answers it (`on_input`): nothing waits here
            let _ = c.on_depth_event(event);
        }
    }

    pub(super) fn on_attitude(&mut self, event: AttitudeEvent) {
        for c in self.cores() {
            let _ = c.on_attitude(event);
        }
    }

    /// Runs the other methods on `sample` and scores every method's fill of
    /// the hidden beams against the ping's four-beam truth; with an attitude
    /// source, steps the unmasked run on `unmasked` (the ping before the
    /// mask) and dead-reckons every method's published velocity.
    pub(super) fn on_sample(
        &mut self,
        primary: &Outputs,
        sample: &Decoded,
        unmasked: &Result<DvlSample, String>,
        truth: Option<(&[f64; BEAMS], Vector3<f64>)>,
        masked: Pattern,
    ) {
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
        let mut published = Vec::with_capacity(self.extra.len() + 1);
        published.push((self.primary.name(), published_velocity(primary)));
        for j in 0..self.extra.len() {
            let (m, c) = &mut self.extra[j];
            let m = *m;
            let out = c.on_input(sample.sample.clone(), &sample.header);
            published.push((m.name(), published_velocity(&out)));
            if let Some((beams, reference)) = scored {
                self.add_score(m, masked, &out, beams, &reference);
            }
        }
        if let Some((core, reckoner)) = self.reckoning.as_mut() {
            let out = core.on_input(unmasked.clone(), &sample.header);
            let dvl_to_ned = unmasked.as_ref().ok().and(core.last_aiding().0);
            let pattern = masked.name();
            reckoner.on_ping(&PingVelocities {
                stamp_s: sample.header.stamp.to_secs_f64(),
                masked: masked.is_partial(),
                pattern: &pattern,
                dvl_to_ned,
                truth_mps: published_velocity(&out),
                methods_mps: &published,
            });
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

    /// The dead reckoning through the masked stretches (`None` without an
    /// attitude source); call once, at the end.
    pub(super) fn dead_reckoning(&mut self) -> Option<DeadReckoning> {
        self.reckoning.take().map(|(_, r)| r.finish())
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
