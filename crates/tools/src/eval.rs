//! Evaluation: paper-style tables for the baselines and the shipped models, on
//! MissBeamNet-format CSV or on the simulator, through the same engine step the
//! node runs.
//!
//! * **Single samples** (`outage_s = 0`): at every row `k ≥ window`, the window
//!   holds the true previous samples and row `k` loses the pattern's beams.
//!   With self-scoring on (`EngineConfig::self_score`, `eval --self-score`),
//!   the default method is scored as the node runs it: its engine steps
//!   through every (full) row, and before each step [`Engine::preview`] gives
//!   what it would publish had row `k` lost the pattern's beams (the
//!   self-scored method and covariance calibration, learnt from earlier rows only).
//! * **Sustained outages** (`outage_s = L`): the stream is run through
//!   [`Engine::step`]; outages of `L` samples alternate with `window + 2` clean
//!   samples ([`EvalOptions::outage_gap`] sets another count); the window fills
//!   with the engine's own completed samples; every filled sample of every
//!   outage is scored.
//! * **Covariance calibration**: NEES of the velocity error in the directions the
//!   measured beams leave open (dimension 1 or 2), and the share of samples inside
//!   that subspace's 95 % ellipsoid. (The measured directions are exact on
//!   synthesized beams, so a full-state NEES would mislead.)

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::Serialize;

use crate::data::Record;
use dvl_gapfill_core::consistency::{chi2_95, open_nees};
use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::window::Window;
use dvl_gapfill_sim::{SimConfig, Simulator};

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// No method to evaluate.
    #[error("no methods to evaluate: EvalOptions::methods is empty")]
    NoMethods,
    /// The beam geometry is invalid.
    #[error("geometry: {0}")]
    Geometry(#[from] dvl_gapfill_core::geometry::GeometryError),
    /// The engine refused the configuration or a sample.
    #[error(transparent)]
    Engine(#[from] dvl_gapfill_core::engine::EngineError),
}

fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One result row (the `eval --json` schema).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Row {
    /// `average`, `virtual_beam`, `hold`, `adaptive_hold` or `model`.
    pub method: String,
    /// Missing beams, 1-based comma list (`"1,2"`).
    pub pattern: String,
    /// 0 for single samples, else the outage length, s.
    pub outage_s: f64,
    /// RMSE of the completed missing beams, m/s (`null` in `replay --json` when
    /// the row has no sample; read back as NaN).
    #[serde(deserialize_with = "null_as_nan")]
    pub beam_rmse: f64,
    /// Velocity RMSE pooled over x/y/z, m/s (`null` in `replay --json` when the
    /// row has no sample; read back as NaN).
    #[serde(deserialize_with = "null_as_nan")]
    pub velocity_rmse: f64,
    /// Mean NEES in the open directions (methods with a covariance, 2–3 beams missing).
    pub nees: Option<f64>,
    /// Share of samples inside the open subspace's 95 % ellipsoid.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub inside95: Option<f64>,
    /// Dimension of the open subspace (0, 1, 2).
    #[serde(default)]
    pub open_dim: usize,
    /// Scored samples.
    #[serde(default)]
    pub samples: usize,
    /// Mean full-state NEES (dimension 3) of the velocity against the
    /// reference, reference noise included: `eᵀ(C_out + C_ref)⁻¹e` with
    /// `e = v_out − v_ref` (`replay --mask` only: there the reference is the
    /// ping's noisy four-beam solution; see `replay::scorer` for `C_ref`). Not
    /// serialized when absent (`eval`, methods without a covariance).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub full_nees: Option<f64>,
    /// Share of the samples behind [`Row::full_nees`] inside the 95 % χ²₃
    /// ellipsoid (NEES ≤ 7.815).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub full_inside95: Option<f64>,
    /// Samples behind [`Row::full_nees`] (for pooling rows).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub full_nees_samples: Option<usize>,
    /// Largest full-state NEES of one fill behind [`Row::full_nees`].
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub full_nees_max: Option<f64>,
    /// Smallest published σ in any direction (√ of the covariance's smallest
    /// eigenvalue) of the fills behind [`Row::full_nees`], m/s.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub min_sigma_mps: Option<f64>,
}

/// Evaluation options.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Engine configuration (geometry, period, ...).
    pub engine: EngineConfig,
    /// Sustained outage lengths in samples.
    pub outages: Vec<usize>,
    /// Methods to score.
    pub methods: Vec<Method>,
    /// Clean samples between two sustained outages; `None` = window length + 2
    /// (the published tables' protocol).
    pub outage_gap: Option<usize>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            engine: EngineConfig::default(),
            outages: vec![1, 5, 10, 30],
            methods: vec![Method::Average, Method::VirtualBeam, Method::Hold, Method::AdaptiveHold, Method::Model],
            outage_gap: None,
        }
    }
}

/// Squared-error sums of one (method, pattern): missing-beam and velocity
/// errors, the open-subspace NEES with its 95 % coverage, and (replay only)
/// the full-state NEES with its 95 % coverage. Shared by `eval`
/// and `replay` scoring, so both report the same numbers the same way.
#[derive(Default, Clone)]
pub(crate) struct Acc {
    beam_se: f64,
    beam_n: usize,
    vel_se: f64,
    n: usize,
    nees: f64,
    nees_n: usize,
    inside: usize,
    dim: usize,
    full_nees: f64,
    full_n: usize,
    full_inside: usize,
    full_max: f64,
    min_sigma: f64,
}

impl Acc {
    /// Adds one sample: the estimated beams of `p`'s missing beams against the
    /// truth (a beam with no finite estimate is not scored), the velocity if one
    /// was produced, and the NEES `(value, dimension)` if there is one.
    pub(crate) fn add(
        &mut self,
        est_beams: &[f64; BEAMS],
        true_beams: &[f64; BEAMS],
        p: Pattern,
        v: Option<Vector3<f64>>,
        truth: &Vector3<f64>,
        nees: Option<(f64, usize)>,
    ) {
        for i in p.missing_beams().filter(|&i| est_beams[i].is_finite()) {
            let e = est_beams[i] - true_beams[i];
            self.beam_se += e * e;
            self.beam_n += 1;
        }
        if let Some(v) = v {
            self.vel_se += (v - truth).norm_squared();
            self.n += 1;
        }
        if let Some((x, k)) = nees {
            if k > 0 && x.is_finite() {
                self.nees += x;
                self.nees_n += 1;
                self.dim = k;
                if x <= chi2_95(k) {
                    self.inside += 1;
                }
            }
        }
    }

    /// Adds one full-state NEES value (dimension 3; not finite values are
    /// skipped) and the smallest σ of the fill's covariance, m/s.
    pub(crate) fn add_full_nees(&mut self, x: f64, min_sigma_mps: f64) {
        if x.is_finite() {
            if self.full_n == 0 {
                (self.full_max, self.min_sigma) = (x, min_sigma_mps);
            }
            self.full_max = self.full_max.max(x);
            self.min_sigma = self.min_sigma.min(min_sigma_mps);
            self.full_nees += x;
            self.full_n += 1;
            if x <= chi2_95(3) {
                self.full_inside += 1;
            }
        }
    }

    /// The accumulated scores as a JSON/markdown row.
    pub(crate) fn row(&self, method: Method, p: Pattern, outage_s: f64) -> Row {
        let has = self.nees_n > 0;
        Row {
            method: method.name().into(),
            pattern: p.missing_list(),
            outage_s,
            beam_rmse: (self.beam_se / self.beam_n.max(1) as f64).sqrt(),
            velocity_rmse: (self.vel_se / (3.0 * self.n.max(1) as f64)).sqrt(),
            nees: has.then(|| self.nees / self.nees_n as f64),
            inside95: has.then(|| self.inside as f64 / self.nees_n as f64),
            open_dim: 3usize.saturating_sub(p.measured_count()),
            samples: self.n,
            full_nees: (self.full_n > 0).then(|| self.full_nees / self.full_n as f64),
            full_inside95: (self.full_n > 0).then(|| self.full_inside as f64 / self.full_n as f64),
            full_nees_samples: (self.full_n > 0).then_some(self.full_n),
            full_nees_max: (self.full_n > 0).then_some(self.full_max),
            min_sigma_mps: (self.full_n > 0).then_some(self.min_sigma),
        }
    }
}

/// A record as a DVL sample with pattern `p`'s beams removed.
pub fn masked(r: &Record, p: Pattern, stamp: f64) -> DvlSample {
    r.sample(stamp).masked(p)
}

/// Scores single-sample fills on `rows` (1 sample per period, contiguous).
pub fn single_samples(rows: &[Record], bank: &ModelBank, o: &EvalOptions) -> Result<Vec<Row>, EvalError> {
    single_samples_in(&[rows], bank, o)
}

/// [`single_samples`] pooled over separate recordings (each starts with an empty window).
pub fn single_samples_in(segments: &[&[Record]], bank: &ModelBank, o: &EvalOptions) -> Result<Vec<Row>, EvalError> {
    let mut acc: BTreeMap<(Method, Pattern), Acc> = BTreeMap::new();
    for rows in segments {
        score_singles(rows, bank, o, &mut acc)?;
    }
    Ok(acc.into_iter().map(|((m, p), a)| a.row(m, p, 0.0)).collect())
}

/// Adds the single-sample fills of one contiguous recording to `acc`.
fn score_singles(rows: &[Record], bank: &ModelBank, o: &EvalOptions, acc: &mut BTreeMap<(Method, Pattern), Acc>) -> Result<(), EvalError> {
    let period = o.engine.sample_period_s;
    let mut engines: Vec<(Method, Engine)> = Vec::new();
    for &m in &o.methods {
        engines.push((m, Engine::new(EngineConfig { method: m, ..o.engine.clone() }, bank.clone())?));
    }
    let mut window = Window::new(*engines.first().map(|(_, e)| e.window().config()).ok_or(EvalError::NoMethods)?);
    let patterns = Pattern::partial();
    for (k, r) in rows.iter().enumerate() {
        let stamp = k as f64 * period;
        if window.is_full() {
            for &p in &patterns {
                for (m, e) in engines.iter_mut() {
                    let open = e.open_basis(p).clone();
                    let est = if e.self_scoring() {
                        // the node's default: its own window and self-scores, as published
                        e.preview(&masked(r, p, stamp))?
                    } else {
                        e.shadow_estimate(&masked(r, p, stamp), &window, period)?
                    };
                    let v = est.velocity.ok();
                    let nees = match (v, est.covariance) {
                        (Some(v), Some(cov)) if p.measured_count() < 3 => Some(open_nees(&open, &(v - r.velocity), &cov)),
                        _ => None,
                    };
                    acc.entry((*m, p)).or_default().add(&est.beams, &r.beams, p, v, &r.velocity, nees);
                }
            }
        }
        window.push(r.window_sample(stamp));
        for (_, e) in engines.iter_mut().filter(|(_, e)| e.self_scoring()) {
            // the full ping scores every pattern's shadow fills and enters the window
            e.step(&r.sample(stamp))?;
        }
    }
    Ok(())
}

/// Scores sustained outages of `len` samples for every pattern and method.
pub fn sustained(rows: &[Record], bank: &ModelBank, o: &EvalOptions, len: usize) -> Result<Vec<Row>, EvalError> {
    sustained_in(&[rows], bank, o, len)
}

/// [`sustained`] pooled over separate recordings (a fresh engine for each).
pub fn sustained_in(segments: &[&[Record]], bank: &ModelBank, o: &EvalOptions, len: usize) -> Result<Vec<Row>, EvalError> {
    let mut out = Vec::new();
    for p in Pattern::partial() {
        for &m in &o.methods {
            let mut acc = Acc::default();
            for rows in segments {
                score_outages(rows, bank, o, OutageCase { method: m, pattern: p, len_samples: len }, &mut acc)?;
            }
            out.push(acc.row(m, p, len as f64 * o.engine.sample_period_s));
        }
    }
    Ok(out)
}

/// The sustained outages [`score_outages`] runs.
#[derive(Debug, Clone, Copy)]
struct OutageCase {
    /// The method filling them.
    method: Method,
    /// The pattern hidden.
    pattern: Pattern,
    /// Length of each outage, samples.
    len_samples: usize,
}

/// Adds the outages of `case.len_samples` samples of `case.pattern` under
/// `case.method` in one recording to `acc`.
fn score_outages(rows: &[Record], bank: &ModelBank, o: &EvalOptions, case: OutageCase, acc: &mut Acc) -> Result<(), EvalError> {
    let OutageCase { method: m, pattern: p, len_samples: len } = case;
    let period = o.engine.sample_period_s;
    let gap = o.outage_gap.unwrap_or(o.engine.window.length + 2).max(1);
    let mut e = Engine::new(EngineConfig { method: m, ..o.engine.clone() }, bank.clone())?;
    for (k, r) in rows.iter().enumerate() {
        let in_outage = k >= gap && (k - gap) % (len + gap) < len;
        let pat = if in_outage { p } else { Pattern::ALL_MEASURED };
        let s = e.step(&masked(r, pat, k as f64 * period))?;
        if in_outage {
            let nees = match (s.velocity, s.covariance) {
                (Some(v), Some(cov)) if p.measured_count() < 3 => Some(open_nees(e.open_basis(p), &(v - r.velocity), &cov)),
                _ => None,
            };
            acc.add(&s.beams, &r.beams, p, s.velocity, &r.velocity, nees);
        }
    }
    Ok(())
}

/// Runs everything.
pub fn evaluate(rows: &[Record], bank: &ModelBank, o: &EvalOptions) -> Result<Vec<Row>, EvalError> {
    evaluate_in(&[rows], bank, o)
}

/// [`evaluate`] pooled over separate recordings (e.g. missions, [`crate::data::missions`]):
/// each starts with an empty window and a fresh engine, so no window spans two.
pub fn evaluate_in(segments: &[&[Record]], bank: &ModelBank, o: &EvalOptions) -> Result<Vec<Row>, EvalError> {
    let mut all = single_samples_in(segments, bank, o)?;
    for &l in &o.outages {
        all.extend(sustained_in(segments, bank, o, l)?);
    }
    Ok(all)
}

fn mean_of(rows: &[Row], method: &str, missing: usize, outage: f64, f: impl Fn(&Row) -> f64) -> f64 {
    let v: Vec<f64> =
        rows.iter().filter(|r| r.method == method && r.outage_s == outage && r.pattern.split(',').count() == missing).map(f).collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Markdown tables of the rows.
pub fn markdown(rows: &[Row], title: &str) -> String {
    let methods: Vec<&str> = EvalOptions::default().methods.iter().map(|m| m.name()).collect();
    let present: Vec<&str> = methods.iter().copied().filter(|m| rows.iter().any(|r| r.method == *m)).collect();
    let find = |m: &str, p: &str, l: f64| rows.iter().find(|r| r.method == m && r.pattern == p && r.outage_s == l);
    let mut s = format!("### {title}: single samples (m/s)\n\n| missing | ");
    for m in &present {
        s.push_str(&format!("beam RMSE {m} | "));
    }
    for m in &present {
        s.push_str(&format!("velocity RMSE {m} | "));
    }
    s.push_str("model NEES (dim) | model inside 95 % |\n|");
    for _ in 0..(1 + 2 * present.len() + 2) {
        s.push_str("---|");
    }
    s.push('\n');
    for p in Pattern::partial() {
        let pl = p.missing_list();
        s.push_str(&format!("| {pl} | "));
        for m in &present {
            s.push_str(&find(m, &pl, 0.0).map(|r| format!("{:.4} | ", r.beam_rmse)).unwrap_or("– | ".into()));
        }
        for m in &present {
            s.push_str(&find(m, &pl, 0.0).map(|r| format!("{:.4} | ", r.velocity_rmse)).unwrap_or("– | ".into()));
        }
        match find("model", &pl, 0.0) {
            Some(Row { nees: Some(n), inside95: Some(i), open_dim, .. }) => {
                s.push_str(&format!("{n:.2} ({open_dim}) | {:.1} % |\n", 100.0 * i))
            }
            _ => s.push_str("– | – |\n"),
        }
    }
    for k in 1..=3 {
        s.push_str(&format!("| **mean, {k} missing** | "));
        for m in &present {
            s.push_str(&format!("{:.4} | ", mean_of(rows, m, k, 0.0, |r| r.beam_rmse)));
        }
        for m in &present {
            s.push_str(&format!("**{:.4}** | ", mean_of(rows, m, k, 0.0, |r| r.velocity_rmse)));
        }
        s.push_str(" | |\n");
    }
    let mut outs: Vec<f64> = rows.iter().map(|r| r.outage_s).filter(|l| *l > 0.0).collect();
    outs.sort_by(f64::total_cmp);
    outs.dedup();
    if !outs.is_empty() {
        s.push_str(&format!("\n### {title}: sustained outages, velocity RMSE over every filled sample (m/s), mean over patterns\n\n| outage (s) | missing | "));
        for m in &present {
            s.push_str(&format!("{m} | "));
        }
        s.push_str("model NEES / dim | model inside 95 % |\n|---|---|");
        for _ in 0..present.len() + 2 {
            s.push_str("---|");
        }
        s.push('\n');
        for l in &outs {
            for k in 1..=3 {
                s.push_str(&format!("| {l} | {k} | "));
                for m in &present {
                    s.push_str(&format!("{:.4} | ", mean_of(rows, m, k, *l, |r| r.velocity_rmse)));
                }
                if k == 1 {
                    s.push_str("– | – |\n");
                } else {
                    s.push_str(&format!(
                        "{:.2} | {:.1} % |\n",
                        mean_of(rows, "model", k, *l, |r| r.nees.unwrap_or(f64::NAN) / r.open_dim.max(1) as f64),
                        100.0 * mean_of(rows, "model", k, *l, |r| r.inside95.unwrap_or(f64::NAN))
                    ));
                }
            }
        }
    }
    s
}

/// One acceptance check: name, measured value text, pass.
pub type Check = (String, String, bool);

/// The engine issue's acceptance thresholds applied to eval rows on the test split.
pub fn acceptance(rows: &[Row]) -> Vec<Check> {
    let mut c = Vec::new();
    let get = |m: &str, p: &str, l: f64| rows.iter().find(|r| r.method == m && r.pattern == p && r.outage_s == l);
    let one: Vec<f64> = Pattern::partial()
        .iter()
        .filter(|p| p.missing_count() == 1)
        .filter_map(|p| get("model", &p.missing_list(), 0.0))
        .map(|r| r.velocity_rmse)
        .collect();
    let worst = one.iter().cloned().fold(0.0, f64::max);
    c.push(("1 missing: velocity RMSE ≤ 1e-4 for all four".to_string(), format!("worst {worst:.2e}"), one.len() == 4 && worst <= 1e-4));
    for (k, limit) in [(2usize, 0.038), (3, 0.054)] {
        let ps: Vec<Pattern> = Pattern::partial().into_iter().filter(|p| p.missing_count() == k).collect();
        let mut beats = true;
        let mut txt = Vec::new();
        for p in &ps {
            match (get("model", &p.missing_list(), 0.0), get("hold", &p.missing_list(), 0.0)) {
                (Some(m), Some(h)) => {
                    beats &= m.velocity_rmse < h.velocity_rmse;
                    txt.push(format!("{}:{:.4}<{:.4}", p.name(), m.velocity_rmse, h.velocity_rmse));
                }
                _ => beats = false,
            }
        }
        c.push((format!("{k} missing: every pattern beats the hold"), txt.join(" "), beats));
        let mean = mean_of(rows, "model", k, 0.0, |r| r.velocity_rmse);
        c.push((format!("{k} missing: mean ≤ {limit}"), format!("{mean:.4}"), mean <= limit));
    }
    for (k, limit) in [(2usize, 0.050), (3, 0.070)] {
        let have = rows.iter().any(|r| r.outage_s == 10.0 && r.method == "model");
        let mean = mean_of(rows, "model", k, 10.0, |r| r.velocity_rmse);
        c.push((format!("sustained 10 s, {k} missing: mean ≤ {limit}"), format!("{mean:.4}"), have && mean <= limit));
    }
    for k in [2usize, 3] {
        for p in Pattern::partial().into_iter().filter(|p| p.missing_count() == k) {
            if let Some(r) = get("model", &p.missing_list(), 0.0) {
                let d = r.open_dim as f64;
                let (n, i) = (r.nees.unwrap_or(f64::NAN), r.inside95.unwrap_or(f64::NAN));
                let ok = n >= 0.5 * d && n <= 2.0 * d && (0.90..=0.99).contains(&i);
                c.push((
                    format!("covariance {}: NEES in [{:.1}, {:.1}], 90–99 % inside", p.name(), 0.5 * d, 2.0 * d),
                    format!("NEES {n:.2}, inside {:.1} %", 100.0 * i),
                    ok,
                ));
            }
        }
    }
    c
}

/// Simulated noise-free records at 1 Hz (MissBeamNet geometry unless given).
pub fn sim_records(n: usize, seed: u64, geometry: &GeometryConfig) -> Result<Vec<Record>, EvalError> {
    let g = BeamGeometry::new(geometry.clone())?;
    let mut sim = Simulator::new(
        SimConfig { seed, rate_hz: 1.0, beam_noise_mps: 0.0, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() },
        g,
    );
    Ok(sim.take_pings(n).into_iter().map(|p| Record { beams: p.beams, altitude: p.altitude, velocity: p.velocity }).collect())
}
