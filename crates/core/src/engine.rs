//! The engine: one DVL sample in → completed beams, velocity, covariance and
//! status out. Plain synchronous Rust with no ROS in it; the live node, bag
//! replay and evaluation all call [`Engine::step`].
//!
//! # How a velocity is completed
//! * **4 beams**: weighted least squares, `Σ = (AᵀWA)⁻¹`, `W = diag(1/σ²)`;
//!   with the default method's self-scoring the beam variances `σ²` of every
//!   published covariance (the measured directions) are scaled by the running
//!   beam-noise ratio `ρ` measured from the four-beam residuals of full pings
//!   ([`Engine::beam_noise_ratio`]), so a configured `beam_sigma_mps` that
//!   does not match the DVL is corrected online. The velocities do not
//!   depend on `ρ` (a common factor on all weights).
//! * **3 beams**: the exact three-beam solution (3 equations, 3 unknowns); the
//!   missing beam is completed from it (plus the 1-missing model's error-velocity
//!   residual when one is loaded).
//! * **1–2 beams**: the *physics hold* `v_h = v_ref + A_m⁺(y_m − A_m v_ref)`
//!   reproduces the measured beams exactly. `v_ref` is the previous velocity
//!   (method `hold`) or the jitter-adaptive reference over the window (methods
//!   `adaptive_hold` and `model`, [`crate::adaptive`]). The model (when loaded and the window
//!   is full) adds a correction `N·d` along the orthonormal basis `N` of the
//!   directions the measured beams leave open, so the measured beams stay exact.
//!   The covariance is the weighted least-squares one over the measured beams and
//!   the model's pseudo-measurement of the open directions:
//!   `Σ = (A_mᵀ W_m A_m + N C⁻¹ Nᵀ)⁻¹`, with `C` the model's calibrated error
//!   covariance times its outage growth `s(age)` (or, for the hold,
//!   `hold_sigma² · age/period · I`).
//! * **0 beams**: no velocity, status `no_beams`.
//! * An outage older than `max_outage_s` (since the last ≥ 3-beam sample): no
//!   velocity, status `outage_too_long`, until three or more beams return.

use std::sync::Arc;

use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{BeamGeometry, GeometryConfig, GeometryError, BEAMS};
use crate::model::{GapModel, HoldBase, ModelBank, PassCounts, PassMemo, Scratch};
use crate::pattern::Pattern;
use crate::rollout::{HoldScore, OutageScaleReport, RolloutScore, Rollouts};
use crate::self_score::{PatternReport, SelfScore, SelfScoreConfig, ShadowError};
use crate::window::{BeamSource, TimeEvent, Window, WindowConfig, WindowSample};

/// How the engine fills missing beams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The learned model for the pattern, physics-constrained (default); it corrects its
    /// base hold (the model file's `hold_base`: plain or adaptive) and falls back to it
    /// (warm-up, rate mismatch, a failed pass; outside its envelope it runs on the clamped
    /// input); the adaptive hold without a model.
    #[default]
    Model,
    /// The physics hold: previous velocity minimally corrected to the measured beams.
    Hold,
    /// The adaptive hold: the hold started from the jitter-adaptive reference
    /// ([`crate::adaptive`]: the window mean when the window's changes look like
    /// noise, the previous velocity when they look like motion). No learning.
    /// The model method starts from it too.
    AdaptiveHold,
    /// Baseline: missing beams = mean of the window's beams, then 4-beam least squares.
    Average,
    /// Baseline: missing beams = `b_iᵀ v_prev`, then 4-beam least squares.
    VirtualBeam,
}

impl Method {
    /// Every method, in the order of the `engine.method` parameter's choices.
    pub const ALL: [Method; 5] = [Method::Model, Method::Hold, Method::AdaptiveHold, Method::Average, Method::VirtualBeam];

    /// Every method's name, in [`Method::ALL`] order (the parameter's choices).
    pub const NAMES: [&'static str; 5] = ["model", "hold", "adaptive_hold", "average", "virtual_beam"];

    /// Name used in tables and JSON (`model`, `hold`, `adaptive_hold`, `average`, `virtual_beam`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Model => Method::NAMES[0],
            Method::Hold => Method::NAMES[1],
            Method::AdaptiveHold => Method::NAMES[2],
            Method::Average => Method::NAMES[3],
            Method::VirtualBeam => Method::NAMES[4],
        }
    }
}

/// An `engine.method` name that is not one of [`Method::NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{0}`: expected one of model, hold, adaptive_hold, average, virtual_beam")]
pub struct UnknownMethod(pub String);

impl std::str::FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, UnknownMethod> {
        Method::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| UnknownMethod(s.to_string()))
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The open-direction fill of a 1–2-beam sample while it is being built.
struct OpenFill {
    v: Vector3<f64>,
    c_open: DMatrix<f64>,
    fill: Fill,
    fallback: Option<Fallback>,
    model_id: Option<String>,
    /// The hold track the model read, when it ran.
    track: Option<Vector3<f64>>,
    /// The model ran on its input clamped into the envelope.
    clamped: bool,
}

/// The measured beams of `c` (the others NaN and lost): where every estimate starts.
fn measured_only(c: &CleanSample) -> ([f64; BEAMS], [BeamSource; BEAMS]) {
    let mut beams = [f64::NAN; BEAMS];
    let mut source = [BeamSource::Lost; BEAMS];
    for i in c.pattern.measured_beams() {
        beams[i] = c.beams[i];
        source[i] = BeamSource::Measured;
    }
    (beams, source)
}

/// An estimate without a velocity.
fn withheld(why: Withheld, beams: [f64; BEAMS], source: [BeamSource; BEAMS]) -> Estimate {
    Estimate {
        velocity: Err(why),
        covariance: None,
        beams,
        source,
        fill: None,
        fallback: None,
        model_id: None,
        envelope_clamped: false,
        prior: None,
    }
}

/// Engine parameters (see `config/params.yaml` for units and defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineConfig {
    /// Beam geometry.
    pub geometry: GeometryConfig,
    /// Window time rules.
    pub window: WindowConfig,
    /// The DVL's nominal ping period, s (default 1, MissBeamNet). The window
    /// keeps every ping regardless; this is the time unit of the hold's
    /// covariance growth, and models must declare the same period within ±50 %
    /// (checked when they load, and at run time against the period measured
    /// from the stamps, [`Window::median_interval`]).
    pub sample_period_s: f64,
    /// Measured-beam noise σ, m/s, when the message does not give one (with
    /// the default method's self-scoring, its variance in the published
    /// covariance is scaled by [`Engine::beam_noise_ratio`]).
    pub beam_sigma_mps: f64,
    /// A beam with |value| above this, m/s, is rejected as invalid.
    pub max_beam_mps: f64,
    /// A completed velocity with norm above this, m/s, is withheld as implausible.
    pub max_speed_mps: f64,
    /// After this long (s) without ≥ 3 beams the engine stops claiming a velocity.
    pub max_outage_s: f64,
    /// Physics-hold σ per open direction after one sample period, m/s; the variance grows linearly with outage age.
    pub hold_sigma_mps: f64,
    /// Fill method.
    pub method: Method,
    /// Online self-scoring of the default method ([`crate::self_score`]).
    pub self_score: SelfScoreConfig,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            geometry: GeometryConfig::missbeamnet(),
            window: WindowConfig::default(),
            sample_period_s: 1.0,
            beam_sigma_mps: 0.01,
            max_beam_mps: 20.0,
            max_speed_mps: 20.0,
            max_outage_s: 30.0,
            hold_sigma_mps: DEFAULT_HOLD_SIGMA_MPS,
            method: Method::Model,
            self_score: SelfScoreConfig::default(),
        }
    }
}

/// Default hold σ (m/s per open direction at age one period), from the hold's
/// residual on the MissBeamNet validation rows (see `models/REPORT.md`).
pub const DEFAULT_HOLD_SIGMA_MPS: f64 = 0.06;

/// Errors the engine returns instead of an output (the sample is dropped, state unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The configuration is unusable.
    #[error("invalid engine configuration: {0}")]
    Config(String),
    /// Geometry invalid.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The message carried a number of beams other than four.
    #[error("expected 4 beams, got {found}: this engine supports four-beam Janus DVLs only")]
    WrongBeamCount {
        /// Beams found.
        found: usize,
    },
    /// The stamp is NaN or infinite.
    #[error("sample stamp {0} is not finite")]
    BadStamp(f64),
    /// Same stamp as the previous sample.
    #[error("duplicate stamp {0} s: sample dropped")]
    DuplicateStamp(f64),
}

/// One DVL sample as the engine takes it.
#[derive(Debug, Clone, PartialEq)]
pub struct DvlSample {
    /// Header stamp, s.
    pub stamp: f64,
    /// Beam velocities, m/s; `None` = not valid / not measured.
    pub beams: [Option<f64>; BEAMS],
    /// Per-beam σ, m/s, if the message carries one.
    pub beam_sigma: [Option<f64>; BEAMS],
    /// Altitude above the seafloor, m.
    pub altitude: Option<f64>,
    /// Depth, m (from the depth sensor).
    pub depth: Option<f64>,
}

impl DvlSample {
    /// The four beam velocities when all four are present (a "full ping"), m/s.
    pub fn full_beams(&self) -> Option<[f64; BEAMS]> {
        match self.beams {
            [Some(a), Some(b), Some(c), Some(d)] => Some([a, b, c, d]),
            _ => None,
        }
    }

    /// The same sample with the beams `hidden` marks missing removed (value
    /// and σ): how training, evaluation and replay hide beams, the way a DVL
    /// that lost bottom lock on them would report.
    pub fn masked(mut self, hidden: Pattern) -> Self {
        for i in hidden.missing_beams() {
            self.beams[i] = None;
            self.beam_sigma[i] = None;
        }
        self
    }

    /// A sample from four optional beam values.
    pub fn new(stamp: f64, beams: [Option<f64>; BEAMS]) -> Self {
        DvlSample { stamp, beams, beam_sigma: [None; BEAMS], altitude: None, depth: None }
    }

    /// Builds from slices of values and validity flags (any length; not 4 → error).
    pub fn from_slices(stamp: f64, values: &[f64], valid: &[bool]) -> Result<Self, EngineError> {
        if values.len() != BEAMS || valid.len() != BEAMS {
            return Err(EngineError::WrongBeamCount { found: values.len().max(valid.len()) });
        }
        let mut beams = [None; BEAMS];
        for i in 0..BEAMS {
            if valid[i] {
                beams[i] = Some(values[i]);
            }
        }
        Ok(DvlSample::new(stamp, beams))
    }
}

/// Why a beam marked valid was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BeamReject {
    /// NaN or infinite.
    NotFinite,
    /// |value| above `max_beam_mps`.
    TooLarge,
    /// Exactly the Teledyne/RDI "bad velocity" sentinel −32768 mm/s
    /// ([`BAD_VELOCITY_SENTINEL_MPS`]), rejected even when `max_beam_mps` would allow it.
    Sentinel,
}

/// The Teledyne/RDI PD0 "bad velocity" marker, −32768 mm/s, in m/s. Drivers that
/// forward raw PD0 values unmasked put it in the beam velocity of a lost beam.
pub const BAD_VELOCITY_SENTINEL_MPS: f64 = -32.768;

/// What produced the velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fill {
    /// ≥ 3 beams measured: solved, nothing learned involved in the velocity.
    Measured,
    /// The learned model (physics-constrained).
    Model,
    /// The physics hold.
    Hold,
    /// Baseline: window average.
    Average,
    /// Baseline: virtual beam.
    VirtualBeam,
}

/// Why no velocity was claimed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Withheld {
    /// No beam measured.
    NoBeams,
    /// Fewer than 3 beams and no previous velocity to start from (start-up or after a reset).
    NoPrior,
    /// Fewer than 3 beams for longer than `max_outage_s`.
    OutageTooLong,
    /// The completed velocity exceeded `max_speed_mps`.
    Implausible,
}

/// Why the model was not used where the method asked for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// No model loaded for this pattern.
    NoModel,
    /// The window is not full yet (start-up or after a reset).
    Warmup,
    /// The input lies outside the model's training envelope: with one missing
    /// beam the three-beam solution stands (two or three missing beams run the
    /// model on the input clamped into the envelope instead,
    /// [`StepOutput::envelope_clamped`]).
    OutOfEnvelope,
    /// The model's pass failed or gave a non-finite output.
    ModelFailed,
    /// The DVL's ping period measured from the stamps differs from the model's
    /// `sample_period_s` by more than ±50 % (the model reads a history at its
    /// own rate): train models for this DVL (`dvl_gapfill train`).
    RateMismatch,
}

/// Tolerated relative mismatch between a model's sample period and the DVL's
/// (configured at load, measured at run time): ±50 %.
pub const PERIOD_TOLERANCE: f64 = 0.5;

/// `N C⁻¹ Nᵀ`: the information `c_open` (k × k, in the open directions `open`,
/// 3 × k) puts on the velocity; `None` when `c_open` is singular. Fixed-size
/// for k ≤ 3 (it runs on every fill), the same arithmetic as the dynamic form.
fn open_information(open: &DMatrix<f64>, c_open: &DMatrix<f64>) -> Option<Matrix3<f64>> {
    macro_rules! fixed {
        ($k:literal) => {{
            let o = nalgebra::SMatrix::<f64, 3, $k>::from_fn(|r, cc| open[(r, cc)]);
            let co = nalgebra::SMatrix::<f64, $k, $k>::from_fn(|r, cc| c_open[(r, cc)]);
            co.try_inverse().map(|ci| o * ci * o.transpose())
        }};
    }
    match (open.ncols(), c_open.shape()) {
        (1, (1, 1)) => fixed!(1),
        (2, (2, 2)) => fixed!(2),
        (3, (3, 3)) => fixed!(3),
        _ => c_open.clone().try_inverse().map(|ci| {
            let n = open * ci * open.transpose();
            Matrix3::from_fn(|r, cc| n[(r, cc)])
        }),
    }
}

/// True when the period measured from `w`'s stamps (or, before two pings,
/// nothing yet) is within [`PERIOD_TOLERANCE`] of `model_period_s`.
fn rate_matches(w: &Window, model_period_s: f64) -> bool {
    w.median_interval().is_none_or(|dt| (dt / model_period_s - 1.0).abs() <= PERIOD_TOLERANCE)
}

/// The engine's answer for one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepOutput {
    /// The sample's stamp, s.
    pub stamp: f64,
    /// Missing-beam pattern after rejecting invalid values.
    #[serde(serialize_with = "ser_pattern")]
    pub pattern: Pattern,
    /// Completed beams, m/s (NaN where lost).
    pub beams: [f64; BEAMS],
    /// Source of each beam.
    pub source: [BeamSource; BEAMS],
    /// Beams marked valid but rejected.
    pub rejected: [Option<BeamReject>; BEAMS],
    /// Velocity, m/s, DVL frame; `None` when withheld.
    #[serde(serialize_with = "ser_vec")]
    pub velocity: Option<Vector3<f64>>,
    /// Velocity covariance, m²/s², when known (baselines have none).
    #[serde(serialize_with = "ser_mat")]
    pub covariance: Option<Matrix3<f64>>,
    /// What produced the velocity.
    pub fill: Option<Fill>,
    /// Why no velocity was claimed.
    pub withheld: Option<Withheld>,
    /// Why the model was not used.
    pub fallback: Option<Fallback>,
    /// The model that filled this sample.
    pub model_id: Option<String>,
    /// The model ran on its input clamped into its training envelope (the
    /// input lay outside it): its correction saturates at the envelope's edge
    /// and the fill carries the base hold's covariance, not the model's
    /// calibration ([`crate::model::GapModel::clamp_to_envelope`]).
    pub envelope_clamped: bool,
    /// Time since the last sample with ≥ 3 beams, s (0 when ≥ 3 beams now).
    pub outage_age_s: f64,
    /// Four-beam error velocity, m/s (only with 4 beams).
    pub error_velocity: Option<f64>,
    /// What the time rules did with this stamp.
    pub time_event: TimeEvent,
    /// The default method's live choice for this sample's pattern: partial
    /// patterns (1–3 beams measured) with self-scoring on and the configured
    /// method `model`; `None` otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveChoice>,
}

/// How the self-scoring filled one sample ([`StepOutput::live`]): the method
/// it chose for the pattern, the covariance factor it applied and the live
/// scores behind them (see `docs/estimator.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LiveChoice {
    /// The method chosen for this pattern and outage age (before the
    /// estimator's own fallbacks, e.g. the model's warm-up: see [`StepOutput::fallback`]).
    pub method: Method,
    /// True while the single-ping choice is still the prior (too few full
    /// pings, or no decisive difference yet).
    pub prior: bool,
    /// True when the outage guard replaced the single-ping choice by the plain
    /// hold at this outage age.
    pub outage_guard: bool,
    /// Factor applied to the fill's covariance in the open directions
    /// (single-ping scale × the roll-outs' outage scale; 1 = the trained calibration).
    pub covariance_scale: f64,
    /// Effective number of full pings behind this pattern's scores.
    pub evidence: f64,
    /// Running RMS error of the chosen method's single-ping shadow fills, m/s
    /// (`None` until scored).
    pub rms_mps: Option<f64>,
    /// Running RMS error of the plain hold's shadow fills on the same pings, m/s.
    pub hold_rms_mps: Option<f64>,
}

fn ser_pattern<S: serde::Serializer>(p: &Pattern, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&p.name())
}
fn ser_vec<S: serde::Serializer>(v: &Option<Vector3<f64>>, s: S) -> Result<S::Ok, S::Error> {
    v.map(|v| [v.x, v.y, v.z]).serialize(s)
}
fn ser_mat<S: serde::Serializer>(m: &Option<Matrix3<f64>>, s: S) -> Result<S::Ok, S::Error> {
    m.map(|m| {
        let mut a = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                a[r * 3 + c] = m[(r, c)];
            }
        }
        a
    })
    .serialize(s)
}

/// A sample after validation: what the estimator works on.
#[derive(Debug, Clone, PartialEq)]
pub struct CleanSample {
    /// Stamp, s.
    pub stamp: f64,
    /// Pattern of usable beams.
    pub pattern: Pattern,
    /// Beam values (0 where missing).
    pub beams: [f64; BEAMS],
    /// Per-beam weights 1/σ².
    pub weights: [f64; BEAMS],
    /// Altitude, m.
    pub altitude: Option<f64>,
    /// Depth, m.
    pub depth: Option<f64>,
    /// Rejections.
    pub rejected: [Option<BeamReject>; BEAMS],
}

impl CleanSample {
    /// The same sample with pattern `p`'s beams removed (value and weight 0),
    /// as if the DVL had not measured them: the input of a shadow fill.
    pub fn masked(&self, p: Pattern) -> CleanSample {
        let mut c = self.clone();
        for i in p.missing_beams() {
            c.beams[i] = 0.0;
            c.weights[i] = 0.0;
        }
        c.pattern = Pattern::from_bits(c.pattern.bits() | p.bits()).unwrap_or(p);
        c
    }
}

/// The estimate for one sample before bookkeeping.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Velocity or why none.
    pub velocity: Result<Vector3<f64>, Withheld>,
    /// Covariance if known.
    pub covariance: Option<Matrix3<f64>>,
    /// Completed beams (NaN where lost).
    pub beams: [f64; BEAMS],
    /// Sources.
    pub source: [BeamSource; BEAMS],
    /// What filled.
    pub fill: Option<Fill>,
    /// Fallback reason.
    pub fallback: Option<Fallback>,
    /// Model used.
    pub model_id: Option<String>,
    /// The model's input was clamped into its envelope ([`StepOutput::envelope_clamped`]).
    pub envelope_clamped: bool,
    /// The hold track to record for this sample (see [`WindowSample::prior`]).
    pub prior: Option<Vector3<f64>>,
}

/// Precomputed per-pattern geometry.
#[derive(Debug, Clone)]
struct PatternGeom {
    open: DMatrix<f64>,
}

/// The stateless part of the engine: configuration, geometry, models and
/// scratch buffers. [`Estimator::estimate`] reads a window and never changes it.
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EngineConfig,
    geometry: BeamGeometry,
    bank: ModelBank,
    per_pattern: Vec<PatternGeom>,
    scratch: Scratch,
    seq: Vec<f32>,
    /// The last pass of each pattern's model with its input: a repeated pass
    /// (a roll-out's first step, a mirror of the engine's own fill) is answered
    /// from it with the same bits.
    memo: PassMemo,
    /// Reused buffer for the window track of the adaptive reference.
    track: Vec<Vector3<f64>>,
    /// Factor on the measured beams' variance in the published covariance
    /// (the self-scoring's beam-noise ratio ρ during [`Engine::step`], 1
    /// otherwise: shadow fills and [`Engine::shadow_estimate`] use 1).
    beam_var_scale: f64,
}

/// One roll-out step on ping `c`: hides pattern `p`, fills it with `method`
/// at outage age `age` against the roll-out's window `w` (under that method's
/// κ, without the roll-out scale) and feeds the fill into `w`, as the engine
/// does in a real outage. The fill's velocity and covariance; `None` when it
/// has no velocity (nothing is fed then).
fn roll_step(
    est: &mut Estimator,
    score: &SelfScore,
    c: &CleanSample,
    (p, method, age): (Pattern, Method, f64),
    w: &mut Window,
) -> Option<(Vector3<f64>, Option<Matrix3<f64>>)> {
    let masked = c.masked(p);
    let kappa = score.kappa(p, method, Method::Model);
    let e = est.estimate_with(&masked, age, w, method, kappa);
    let v = e.velocity.ok()?;
    let next = window_sample(&masked, &e, v, age, w);
    w.push(next);
    Some((v, e.covariance))
}

/// What window `w` records next of a sample `c` estimated as `est`
/// (velocity `v`) at outage age `age`; altitude and depth carry over from
/// `w`'s last sample when `c` has none.
fn window_sample(c: &CleanSample, est: &Estimate, v: Vector3<f64>, age: f64, w: &Window) -> WindowSample {
    let last = w.last();
    WindowSample {
        stamp: c.stamp,
        beams: est.beams,
        source: est.source,
        altitude: c.altitude.or_else(|| last.and_then(|l| l.altitude)),
        depth: c.depth.or_else(|| last.and_then(|l| l.depth)),
        velocity: v,
        prior: est.prior.unwrap_or(v),
        outage_age_s: if age.is_finite() { age } else { 0.0 },
    }
}

/// The gap-filling engine: an [`Estimator`] plus the window and outage state.
#[derive(Debug, Clone)]
pub struct Engine {
    est: Estimator,
    window: Window,
    last_full_stamp: Option<f64>,
    score: SelfScore,
    rollouts: Rollouts,
}

impl Engine {
    /// Builds an engine; the window keeps the DVL's pings at its own rate.
    pub fn new(config: EngineConfig, bank: ModelBank) -> Result<Self, EngineError> {
        let geometry = BeamGeometry::new(config.geometry.clone())?;
        let positive = |x: f64| x.is_finite() && x > 0.0;
        for (name, v) in [
            ("sample_period_s", config.sample_period_s),
            ("beam_sigma_mps", config.beam_sigma_mps),
            ("max_beam_mps", config.max_beam_mps),
            ("max_speed_mps", config.max_speed_mps),
            ("max_outage_s", config.max_outage_s),
            ("hold_sigma_mps", config.hold_sigma_mps),
            ("window.max_gap_s", config.window.max_gap_s),
        ] {
            if !positive(v) {
                return Err(EngineError::Config(format!("`{name}` must be a finite positive number, got {v}")));
            }
        }
        if config.window.length == 0 || config.window.length > 64 {
            return Err(EngineError::Config(format!("`window.length` must be 1..=64, got {}", config.window.length)));
        }
        let per_pattern =
            (0u8..16).map(|b| PatternGeom { open: geometry.open_basis(Pattern::from_bits(b).unwrap_or(Pattern::ALL_MEASURED)) }).collect();
        let score = SelfScore::new(config.self_score, config.sample_period_s, |p| bank.get(p).is_some());
        let rollouts = Rollouts::new(config.self_score, config.sample_period_s, config.max_outage_s);
        Ok(Engine {
            score,
            rollouts,
            window: Window::new(config.window),
            est: Estimator {
                config,
                geometry,
                bank,
                per_pattern,
                scratch: Scratch::default(),
                seq: Vec::with_capacity(64),
                memo: PassMemo::default(),
                track: Vec::with_capacity(16),
                beam_var_scale: 1.0,
            },
            last_full_stamp: None,
        })
    }

    /// The configuration in force.
    pub fn config(&self) -> &EngineConfig {
        &self.est.config
    }

    /// The beam geometry.
    pub fn geometry(&self) -> &BeamGeometry {
        &self.est.geometry
    }

    /// The model bank.
    pub fn bank(&self) -> &ModelBank {
        &self.est.bank
    }

    /// The window (read-only).
    pub fn window(&self) -> &Window {
        &self.window
    }

    /// What the engine would estimate for `sample` against `window` (a history
    /// of one's own, e.g. the true one) with `age_s` since the last measured
    /// velocity, without touching the engine's own window: a shadow fill, for
    /// scoring a method on a ping whose truth is known.
    pub fn shadow_estimate(&mut self, sample: &DvlSample, window: &Window, age_s: f64) -> Result<Estimate, EngineError> {
        let clean = self.est.clean(sample)?;
        Ok(self.est.estimate(&clean, age_s, window))
    }

    /// How many model passes the engine ran and how many repeated passes it
    /// answered from the last pass of the same model on the same input
    /// ([`crate::model::memo`]); for benchmarks and tests.
    pub fn pass_counts(&self) -> PassCounts {
        self.est.memo.counts()
    }

    /// Turns the reuse of repeated model passes on (the default) or off. The
    /// outputs are the same bits either way (a reused pass is the same model on
    /// the same input; pinned by `tests/pass_reuse.rs`); off is that test's
    /// reference.
    pub fn set_pass_reuse(&mut self, on: bool) {
        self.est.memo.set_reuse(on);
    }

    /// Forgets all history (as after a backwards jump in time).
    pub fn reset(&mut self) {
        self.window.clear();
        self.last_full_stamp = None;
        self.score.reset();
        self.rollouts.reset();
    }

    /// True when the online self-scoring runs ([`crate::self_score`]): the
    /// default method (`model`) with a positive forgetting time constant.
    pub fn self_scoring(&self) -> bool {
        self.score.enabled() && self.est.config.method == Method::Model
    }

    /// The live self-scores of the 14 partial patterns (meaningful when
    /// [`Engine::self_scoring`]).
    pub fn self_score(&self) -> Vec<PatternReport> {
        self.score.report()
    }

    /// The outage covariance scales learnt by the shadow roll-outs
    /// ([`crate::rollout`]; meaningful when [`Engine::self_scoring`]).
    pub fn outage_scales(&self) -> Vec<OutageScaleReport> {
        self.rollouts.report()
    }

    /// The factor on the measured beams' variance in the published
    /// covariance: with the default method's self-scoring, the running
    /// beam-noise ratio ρ (mean four-beam residual χ² over full pings, i.e.
    /// actual / configured beam variance, [`SelfScore::noise_ratio`]; 1 until
    /// enough full pings); 1 with self-scoring off or an explicit method.
    pub fn beam_noise_ratio(&self) -> f64 {
        if self.self_scoring() {
            self.score.noise_ratio()
        } else {
            1.0
        }
    }

    /// Shadow fills of every partial pattern for the full ping `c` against the
    /// engine's window (before `c` enters it), scored against `c`'s four-beam
    /// solution `truth`; `age` is what the outage age would have been.
    fn shadow_score(&mut self, c: &CleanSample, truth: &Vector3<f64>, truth_cov: &Matrix3<f64>, age: f64) {
        if !self.self_scoring() {
            return;
        }
        // the four-beam residual χ² (1 dof) measures the beam noise against the configured σ
        let chi2: f64 = (0..BEAMS).map(|i| c.weights[i] * (c.beams[i] - self.est.geometry.row(i).dot(truth)).powi(2)).sum();
        let truth_cov = truth_cov * self.score.observe_residual(c.stamp, chi2);
        if self.window.last().is_none() || !age.is_finite() {
            return;
        }
        for p in Pattern::partial() {
            let masked = c.masked(p);
            let mut errs = [None; 3];
            let open_k = 3usize.saturating_sub(p.measured_count());
            let mut cands = [None; 3];
            for (j, m) in self.score.candidates(p) {
                cands[j] = Some(m);
            }
            for (j, m) in cands.iter().enumerate().filter_map(|(j, m)| m.map(|m| (j, m))) {
                let a = if p.measured_count() >= 3 { 0.0 } else { age };
                let est = self.est.estimate_with(&masked, a, &self.window, m, 1.0);
                let Ok(v) = est.velocity else { continue };
                let dv = v - truth;
                let beam_se: f64 = p.missing_beams().map(|i| (est.beams[i] - c.beams[i]).powi(2)).sum();
                let nees = match est.covariance {
                    Some(cov) if open_k > 0 => Some(crate::consistency::open_nees_debiased(self.est.open_basis(p), &dv, &cov, &truth_cov)),
                    _ => None,
                };
                errs[j] = Some(ShadowError { sq_error: dv.norm_squared() + beam_se, nees });
            }
            self.score.update(p, c.stamp, &errs);
        }
    }

    /// Advances every running roll-out by the full ping `c` (before `c`
    /// enters the engine's window): fill the hidden pattern against the
    /// roll-out's window, score it against `c`'s four-beam solution `truth`,
    /// feed the fill into the roll-out's window ([`crate::rollout`]); the same
    /// for the plain hold beside it (the outage guard).
    fn advance_rollouts(&mut self, c: &CleanSample, truth: &Vector3<f64>, truth_cov: &Matrix3<f64>) {
        let mut scores = Vec::new();
        let mut failed = Vec::new();
        for r in self.rollouts.active_mut() {
            let age = c.stamp - r.start_stamp;
            let Some((v, Some(cov))) = roll_step(&mut self.est, &self.score, c, (r.pattern, r.method, age), &mut r.window) else {
                failed.push(r.id);
                continue;
            };
            let nees_per_dim = crate::rollout::score_fill(self.est.open_basis(r.pattern), &v, &cov, truth, truth_cov);
            let hold = r.hold_window.as_mut().and_then(|w| {
                let (v, cov) = roll_step(&mut self.est, &self.score, c, (r.pattern, Method::Hold, age), w)?;
                let nees_per_dim = crate::rollout::score_fill(self.est.open_basis(r.pattern), &v, &cov?, truth, truth_cov);
                Some(HoldScore { nees_per_dim, sq_error_m2ps2: (v - truth).norm_squared() })
            });
            let sq_error_m2ps2 = (v - truth).norm_squared();
            scores.push(RolloutScore { rollout_id: r.id, age_s: age, nees_per_dim, sq_error_m2ps2, hold });
        }
        self.rollouts.record(c.stamp, &scores, &failed);
    }

    /// Carries the roll-outs through the partial ping `c` (before `c` enters
    /// the engine's window, time in order): mirrors the engine's own outage
    /// (when `c`'s pattern is rolled out), ends the roll-outs that need a beam
    /// `c` lacks, and fills the others (and their hold tracks) from `c`'s
    /// beams into their windows, unscored (no truth for their hidden beams).
    fn carry_rollouts(&mut self, c: &CleanSample) {
        if let Some(t0) = self.last_full_stamp {
            let method = self.score.method(c.pattern, self.est.config.method);
            self.rollouts.mirror_outage(c.pattern, (c.stamp, t0), &self.window, method);
        }
        self.rollouts.keep_through(c.stamp, c.pattern);
        let mut failed = Vec::new();
        for r in self.rollouts.active_mut() {
            let age = c.stamp - r.start_stamp;
            let method_ok = roll_step(&mut self.est, &self.score, c, (r.pattern, r.method, age), &mut r.window).is_some();
            let hold_ok = r
                .hold_window
                .as_mut()
                .is_none_or(|w| roll_step(&mut self.est, &self.score, c, (r.pattern, Method::Hold, age), w).is_some());
            if !(method_ok && hold_ok) {
                failed.push(r.id);
            }
        }
        self.rollouts.end_failed(&failed);
    }

    /// Orthonormal basis of the open directions of a pattern.
    pub fn open_basis(&self, p: Pattern) -> &DMatrix<f64> {
        self.est.open_basis(p)
    }

    /// One step: validate, apply the time rules, estimate, record. Errors leave
    /// the state unchanged.
    pub fn step(&mut self, s: &DvlSample) -> Result<StepOutput, EngineError> {
        let clean = self.est.clean(s)?;
        let ev = self.window.check(clean.stamp);
        if ev == TimeEvent::Duplicate {
            return Err(EngineError::DuplicateStamp(clean.stamp));
        }
        self.window.admit(clean.stamp);
        if matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) {
            self.last_full_stamp = None;
        }
        if ev == TimeEvent::BackwardsReset {
            self.score.reset();
            self.rollouts.reset();
        }
        let full = clean.pattern.measured_count() >= 3;
        let age = self.outage_age(&clean, ev);
        let (est, live) = self.published_estimate(&clean, age);
        let four = clean.pattern == Pattern::ALL_MEASURED && est.velocity.is_ok() && ev == TimeEvent::Ok;
        if clean.pattern.is_partial() && est.velocity.is_ok() && ev == TimeEvent::Ok && self.self_scoring() {
            // no truth for every pattern here: the roll-outs that can go on are filled, unscored
            self.carry_rollouts(&clean);
        } else if !four {
            // no velocity, or the history broke: a roll-out cannot go on
            self.rollouts.abort();
        }
        if clean.pattern == Pattern::ALL_MEASURED {
            // the reference's covariance at the configured σ (the residual rescales it)
            let cov = self.est.geometry.normal_matrix(Pattern::ALL_MEASURED, &clean.weights).try_inverse();
            if let (Ok(v), Some(cov)) = (est.velocity, cov) {
                let shadow_age = self.last_full_stamp.map_or(f64::INFINITY, |t| clean.stamp - t);
                self.shadow_score(&clean, &v, &cov, shadow_age);
                if four && self.self_scoring() {
                    self.advance_rollouts(&clean, &v, &(cov * self.score.noise_ratio()));
                }
            }
        }
        if full {
            self.last_full_stamp = Some(clean.stamp);
        }
        if let Ok(v) = est.velocity {
            let next = window_sample(&clean, &est, v, age, &self.window);
            self.window.push(next);
        }
        if four && self.self_scoring() {
            let (score, configured) = (&self.score, self.est.config.method);
            self.rollouts.start(clean.stamp, &self.window, |p| score.method(p, configured));
        }
        let error_velocity = (clean.pattern == Pattern::ALL_MEASURED).then(|| self.est.geometry.error_velocity(&clean.beams));
        Ok(StepOutput {
            stamp: clean.stamp,
            pattern: clean.pattern,
            beams: est.beams,
            source: est.source,
            rejected: clean.rejected,
            velocity: est.velocity.ok(),
            covariance: if est.velocity.is_ok() { est.covariance } else { None },
            fill: if est.velocity.is_ok() { est.fill } else { None },
            withheld: est.velocity.err(),
            fallback: est.fallback,
            model_id: est.model_id,
            envelope_clamped: est.envelope_clamped && est.velocity.is_ok(),
            outage_age_s: if age.is_finite() { age } else { 0.0 },
            error_velocity,
            time_event: ev,
            live: if est.velocity.is_ok() { live } else { None },
        })
    }

    /// What [`Engine::step`] would publish for `s` now, without recording
    /// anything (window, outage age, self-scores stay as they are): the fill
    /// of the default method with its self-scored choice and calibration.
    /// Evaluation asks this of every pattern on a ping whose truth is known
    /// ("had these beams been missing here, the node would have published").
    pub fn preview(&mut self, s: &DvlSample) -> Result<Estimate, EngineError> {
        let clean = self.est.clean(s)?;
        let ev = self.window.check(clean.stamp);
        if ev == TimeEvent::Duplicate {
            return Err(EngineError::DuplicateStamp(clean.stamp));
        }
        let age = self.outage_age(&clean, ev);
        if matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) {
            // the step would start from an empty window (and, going backwards, fresh scores)
            let empty = Window::new(*self.window.config());
            let saved_window = std::mem::replace(&mut self.window, empty);
            let saved_scores = (ev == TimeEvent::BackwardsReset).then(|| {
                let scores = self.score.clone();
                self.score.reset();
                scores
            });
            let (est, _) = self.published_estimate(&clean, age);
            self.window = saved_window;
            if let Some(scores) = saved_scores {
                self.score = scores;
            }
            return Ok(est);
        }
        Ok(self.published_estimate(&clean, age).0)
    }

    /// The outage age of `clean` (0 with ≥ 3 beams; ∞ with no earlier
    /// ≥ 3-beam sample or after a time reset `ev`).
    fn outage_age(&self, clean: &CleanSample, ev: TimeEvent) -> f64 {
        if clean.pattern.measured_count() >= 3 {
            return 0.0;
        }
        match self.last_full_stamp {
            Some(t) if !matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) => clean.stamp - t,
            _ => f64::INFINITY,
        }
    }

    /// The estimate the engine publishes for `clean` at outage age `age`: the
    /// self-scored method and calibration and the measured beam-noise ratio.
    fn published_estimate(&mut self, clean: &CleanSample, age: f64) -> (Estimate, Option<LiveChoice>) {
        let mut method = self.score.method(clean.pattern, self.est.config.method);
        let guard = self.self_scoring() && self.rollouts.hold_is_better(clean.pattern, method, age);
        if guard {
            // the outage guard: at this age the roll-outs show the method worse than the hold
            method = Method::Hold;
        }
        let mut kappa = self.score.kappa(clean.pattern, method, self.est.config.method);
        if self.self_scoring() {
            match self.rollouts.learnt_scale(clean.pattern, method, age) {
                // an outage older than one ping: the roll-outs' scale on top
                Some(gamma) => kappa *= gamma,
                // not learnt yet: a shrink measured on single pings is not carried to older ages
                None if self.rollouts.is_outage_age(age) => kappa = kappa.max(1.0),
                None => {}
            }
        }
        let live = (self.self_scoring() && self.est.config.method == Method::Model && clean.pattern.is_partial()).then(|| {
            let r = self.score.pattern_report(clean.pattern);
            LiveChoice {
                method,
                prior: r.prior,
                outage_guard: guard,
                covariance_scale: kappa,
                evidence: r.evidence,
                rms_mps: r.rms_of(method),
                hold_rms_mps: r.rms_of(Method::Hold),
            }
        });
        self.est.beam_var_scale = self.beam_noise_ratio();
        let mut est = if guard {
            self.est.estimate_guarded(clean, age, &self.window, kappa)
        } else {
            self.est.estimate_with(clean, age, &self.window, method, kappa)
        };
        self.est.beam_var_scale = 1.0;
        // the default method with no model for this pattern: say so, as the model method always did
        let open = (1..=2).contains(&clean.pattern.measured_count());
        if self.est.config.method == Method::Model
            && method != Method::Model
            && open
            && est.velocity.is_ok()
            && self.est.bank.get(clean.pattern).is_none()
        {
            est.fallback = Some(Fallback::NoModel);
        }
        (est, live)
    }

    /// Validates a raw sample (see [`Estimator::clean`]).
    pub fn clean(&self, s: &DvlSample) -> Result<CleanSample, EngineError> {
        self.est.clean(s)
    }
}

impl Estimator {
    /// The configuration in force.
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }

    /// Orthonormal basis of the open directions of a pattern.
    pub fn open_basis(&self, p: Pattern) -> &DMatrix<f64> {
        &self.per_pattern[p.bits() as usize].open
    }

    /// Validates a raw sample: rejects non-finite and absurd beams and the
    /// −32.768 m/s sentinel (as missing),
    /// and non-finite altitude/depth (as unknown).
    pub fn clean(&self, s: &DvlSample) -> Result<CleanSample, EngineError> {
        if !s.stamp.is_finite() {
            return Err(EngineError::BadStamp(s.stamp));
        }
        let mut beams = [0.0; BEAMS];
        let mut measured = [false; BEAMS];
        let mut rejected = [None; BEAMS];
        let mut weights = [0.0; BEAMS];
        for i in 0..BEAMS {
            if let Some(y) = s.beams[i] {
                if !y.is_finite() {
                    rejected[i] = Some(BeamReject::NotFinite);
                } else if (y - BAD_VELOCITY_SENTINEL_MPS).abs() < 1e-6 {
                    rejected[i] = Some(BeamReject::Sentinel);
                } else if y.abs() > self.config.max_beam_mps {
                    rejected[i] = Some(BeamReject::TooLarge);
                } else {
                    beams[i] = y;
                    measured[i] = true;
                    let sigma = s.beam_sigma[i].filter(|x| x.is_finite() && *x > 0.0).unwrap_or(self.config.beam_sigma_mps);
                    weights[i] = 1.0 / (sigma * sigma);
                }
            }
        }
        let finite = |x: Option<f64>| x.filter(|v| v.is_finite());
        Ok(CleanSample {
            stamp: s.stamp,
            pattern: Pattern::from_measured(&measured),
            beams,
            weights,
            altitude: finite(s.altitude),
            depth: finite(s.depth),
            rejected,
        })
    }

    /// Estimates one sample against window `w` (not changed) with the
    /// configured method and the static calibration. `age` is the outage age,
    /// s (0 when ≥ 3 beams are measured).
    pub fn estimate(&mut self, c: &CleanSample, age: f64, w: &Window) -> Estimate {
        self.estimate_with(c, age, w, self.config.method, 1.0)
    }

    /// [`Estimator::estimate`] with method `method` and the open directions'
    /// covariance scaled by `kappa` (the self-scored calibration; 1 = static).
    pub fn estimate_with(&mut self, c: &CleanSample, age: f64, w: &Window, method: Method, kappa: f64) -> Estimate {
        self.estimate_from(c, age, w, (method, kappa), false)
    }

    /// [`Self::estimate_with`] with the plain hold, for the outage guard: held
    /// from the window's hold track (`prior`) instead of its last published
    /// velocity, so a guarded outage does not inherit the drift of the method
    /// it replaces mid-outage (the roll-outs compared that method with a hold
    /// held all along).
    pub fn estimate_guarded(&mut self, c: &CleanSample, age: f64, w: &Window, kappa: f64) -> Estimate {
        self.estimate_from(c, age, w, (Method::Hold, kappa), true)
    }

    /// [`Self::estimate_with`]; with `hold_on_prior` the 1–2-beam hold starts
    /// from the last sample's hold track instead of its velocity.
    fn estimate_from(&mut self, c: &CleanSample, age: f64, w: &Window, (method, kappa): (Method, f64), hold_on_prior: bool) -> Estimate {
        let p = c.pattern;
        let m = p.measured_count();
        let (beams, source) = measured_only(c);
        if m == 0 {
            return withheld(Withheld::NoBeams, beams, source);
        }
        // Baselines fill beams and solve all four with plain least squares.
        if matches!(method, Method::Average | Method::VirtualBeam) && m < 4 {
            return self.estimate_baseline(c, age, w, beams, source, method);
        }
        if m >= 3 {
            return self.estimate_solved(c, w, beams, source, method);
        }
        // 1–2 measured beams: physics hold, optionally corrected by the model.
        let Some(last) = w.last() else {
            return withheld(Withheld::NoPrior, beams, source);
        };
        if age > self.config.max_outage_s {
            return withheld(Withheld::OutageTooLong, beams, source);
        }
        if hold_on_prior {
            let held = WindowSample { velocity: last.prior, ..last.clone() };
            return self.estimate_open(c, age, w, &held, (beams, source), (method, kappa));
        }
        self.estimate_open(c, age, w, last, (beams, source), (method, kappa))
    }

    /// `average` / `virtual_beam`: missing beams from the window (mean, or the
    /// previous velocity's projection), then the plain four-beam solve.
    fn estimate_baseline(
        &self,
        c: &CleanSample,
        age: f64,
        w: &Window,
        beams: [f64; BEAMS],
        mut source: [BeamSource; BEAMS],
        method: Method,
    ) -> Estimate {
        let p = c.pattern;
        let Some(last) = w.last() else {
            if p.measured_count() >= 3 {
                return self.solved(c, beams, source);
            }
            return withheld(Withheld::NoPrior, beams, source);
        };
        if p.measured_count() < 3 && age > self.config.max_outage_s {
            return withheld(Withheld::OutageTooLong, beams, source);
        }
        let mut filled = c.beams;
        for i in p.missing_beams() {
            filled[i] = match method {
                Method::Average => {
                    let (s, n) = w.entries().fold((0.0, 0usize), |(s, n), e| (s + e.beams[i], n + 1));
                    if n > 0 {
                        s / n as f64
                    } else {
                        last.beams[i]
                    }
                }
                _ => self.geometry.row(i).dot(&last.velocity),
            };
            source[i] = BeamSource::Filled;
        }
        let v = self.geometry.solve_all(&filled);
        let fill = if method == Method::Average { Fill::Average } else { Fill::VirtualBeam };
        self.finish(v, None, filled, source, Some(fill), None, None)
    }

    /// Three or four beams: the least-squares solve; with one beam missing the
    /// model (when there is one and the window is full) adds its
    /// error-velocity residual to the completed beam.
    fn estimate_solved(
        &mut self,
        c: &CleanSample,
        w: &Window,
        beams: [f64; BEAMS],
        source: [BeamSource; BEAMS],
        method: Method,
    ) -> Estimate {
        let p = c.pattern;
        let mut est = self.solved(c, beams, source);
        if p.measured_count() == 3 && method == Method::Model && w.is_full() {
            if let (Ok(v), Some(model)) = (est.velocity, self.bank.get(p)) {
                if !rate_matches(w, model.meta.sample_period_s) {
                    est.fallback = Some(Fallback::RateMismatch);
                    return est;
                }
                let mut out = [0.0; 3];
                match self.run_model(&model, w, c, (&v, 0.0, false), &mut out) {
                    Ok(_) => {
                        if let Some(i) = p.missing_beams().next() {
                            est.beams[i] += out[0];
                        }
                        est.model_id = Some(model.id());
                    }
                    // the three-beam solution stands; the completed beam is its projection
                    Err(why) => est.fallback = Some(why),
                }
            }
        }
        est
    }

    /// One or two beams: the (adaptive) hold minimally corrected to the
    /// measured beams, corrected by the model where it runs; covariance from
    /// the measured beams plus the open directions' uncertainty.
    fn estimate_open(
        &mut self,
        c: &CleanSample,
        age: f64,
        w: &Window,
        last: &WindowSample,
        (mut beams, mut source): ([f64; BEAMS], [BeamSource; BEAMS]),
        (method, kappa): (Method, f64),
    ) -> Estimate {
        let p = c.pattern;
        // the hold (and the model's fallback): adaptive for `adaptive_hold`, and for
        // `model` the base its model corrects (the adaptive hold without a model)
        let model = if method == Method::Model { self.bank.get(p) } else { None };
        let base = match method {
            Method::AdaptiveHold => HoldBase::AdaptiveHold,
            Method::Model => model.as_ref().map_or(HoldBase::AdaptiveHold, |m| m.meta.hold_base),
            _ => HoldBase::Hold,
        };
        let v_hold = self.held(c, w, |e| e.velocity, last.velocity, base);
        let k = 3 - p.measured_count();
        let period = self.config.sample_period_s;
        let age_periods = (age / period).max(1.0);
        let hold_open = DMatrix::identity(k, k) * (self.config.hold_sigma_mps.powi(2) * age_periods);
        let mut fill =
            OpenFill { v: v_hold, c_open: hold_open, fill: Fill::Hold, fallback: None, model_id: None, track: None, clamped: false };
        if method == Method::Model {
            self.model_fill(c, age, w, last, model, &mut fill);
        }
        for i in p.missing_beams() {
            beams[i] = self.geometry.row(i).dot(&fill.v);
            source[i] = BeamSource::Filled;
        }
        let cov = self.open_covariance(c, &(fill.c_open * kappa));
        let mut est = self.finish(fill.v, cov, beams, source, Some(fill.fill), fill.fallback, fill.model_id);
        est.prior = Some(fill.track.unwrap_or(fill.v));
        est.envelope_clamped = fill.clamped;
        est
    }

    /// Replaces the hold in `fill` by the model's correction of the hold track
    /// (the hold over the window's priors, never fed by model outputs; plain or
    /// adaptive as the model's `hold_base` says), or records why the hold stays;
    /// `model` is the bank's model for `c`'s pattern.
    fn model_fill(
        &mut self,
        c: &CleanSample,
        age: f64,
        w: &Window,
        last: &WindowSample,
        model: Option<Arc<GapModel>>,
        fill: &mut OpenFill,
    ) {
        let p = c.pattern;
        let model = match model {
            None => return fill.fallback = Some(Fallback::NoModel),
            Some(_) if !w.is_full() => return fill.fallback = Some(Fallback::Warmup),
            Some(model) if !rate_matches(w, model.meta.sample_period_s) => return fill.fallback = Some(Fallback::RateMismatch),
            Some(model) => model,
        };
        let v_track = self.held(c, w, |e| e.prior, last.prior, model.meta.hold_base);
        let mut out = [0.0; 3];
        // outside the envelope the input is clamped into it (the correction saturates)
        let clamped = match self.run_model(&model, w, c, (&v_track, age, true), &mut out) {
            Ok(clamped) => clamped,
            Err(why) => return fill.fallback = Some(why),
        };
        let open = &self.per_pattern[p.bits() as usize].open;
        let mut v = v_track;
        for j in 0..open.ncols() {
            for r in 0..3 {
                v[r] += open[(r, j)] * out[j];
            }
        }
        fill.v = v;
        // the model's calibration holds inside its envelope; on a clamped input the hold's covariance stays
        if !clamped {
            fill.c_open = &model.error_covariance * model.meta.outage_scale_at(age.max(self.config.sample_period_s));
        }
        fill.fill = Fill::Model;
        fill.model_id = Some(model.id());
        fill.track = Some(v_track);
        fill.clamped = clamped;
    }

    /// Σ = (A_mᵀ W_m A_m + N C⁻¹ Nᵀ)⁻¹: the measured beams' information plus
    /// the open directions `N` with covariance `c_open`.
    fn open_covariance(&self, c: &CleanSample, c_open: &DMatrix<f64>) -> Option<Matrix3<f64>> {
        let open = &self.per_pattern[c.pattern.bits() as usize].open;
        let info_m = self.geometry.normal_matrix(c.pattern, &c.weights) / self.beam_var_scale;
        open_information(open, c_open).and_then(|n_ci_nt| {
            let mut info = info_m;
            for r in 0..3 {
                for cc in 0..3 {
                    info[(r, cc)] += n_ci_nt[(r, cc)];
                }
            }
            info.try_inverse()
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn finish(
        &self,
        v: Vector3<f64>,
        cov: Option<Matrix3<f64>>,
        beams: [f64; BEAMS],
        source: [BeamSource; BEAMS],
        fill: Option<Fill>,
        fallback: Option<Fallback>,
        model_id: Option<String>,
    ) -> Estimate {
        let ok = v.iter().all(|x| x.is_finite()) && v.norm() <= self.config.max_speed_mps;
        Estimate {
            velocity: if ok { Ok(v) } else { Err(Withheld::Implausible) },
            covariance: cov,
            beams,
            source,
            fill,
            fallback,
            model_id,
            envelope_clamped: false,
            prior: None,
        }
    }

    fn solved(&self, c: &CleanSample, mut beams: [f64; BEAMS], mut source: [BeamSource; BEAMS]) -> Estimate {
        let p = c.pattern;
        let v = self.geometry.solve(p, &c.beams, &c.weights).unwrap_or_else(Vector3::zeros);
        let cov = self.geometry.normal_matrix(p, &c.weights).try_inverse().map(|m| m * self.beam_var_scale);
        for i in p.missing_beams() {
            beams[i] = self.geometry.row(i).dot(&v);
            source[i] = BeamSource::Filled;
        }
        self.finish(v, cov, beams, source, Some(Fill::Measured), None, None)
    }

    /// The hold `base` for `c` ([`HoldBase::hold`]) from `last_v`, the adaptive
    /// one over the window's `pick` values, minimally corrected to the measured beams.
    fn held(
        &mut self,
        c: &CleanSample,
        w: &Window,
        pick: fn(&WindowSample) -> Vector3<f64>,
        last_v: Vector3<f64>,
        base: HoldBase,
    ) -> Vector3<f64> {
        self.track.clear();
        if base.is_adaptive() {
            // the plain hold reads no track
            self.track.extend(w.entries().map(pick));
        }
        base.hold(&self.geometry, c.pattern, &c.beams, &self.track, &last_v)
    }

    /// Builds the model input and runs it: `Ok(clamped)` when it ran (with
    /// `clamp`, an input outside the training envelope is clamped into it and
    /// `clamped` says so); `Err(OutOfEnvelope)` for such an input without
    /// `clamp`, `Err(ModelFailed)` when the pass failed or gave a non-finite output.
    fn run_model(
        &mut self,
        model: &GapModel,
        w: &Window,
        c: &CleanSample,
        (v_now, age, clamp): (&Vector3<f64>, f64, bool),
        out: &mut [f64; 3],
    ) -> Result<bool, Fallback> {
        let current = CurrentStep {
            velocity: *v_now,
            altitude: c.altitude.or_else(|| w.last().and_then(|l| l.altitude)),
            depth: c.depth.or_else(|| w.last().and_then(|l| l.depth)),
            filled_fraction: c.pattern.missing_count() as f64 / BEAMS as f64,
            outage_age_s: if age.is_finite() { age } else { 0.0 },
        };
        build_features(&model.meta, w.entries(), &current, &mut self.seq);
        let clamped = !model.in_envelope(&self.seq);
        if clamped {
            if !clamp {
                return Err(Fallback::OutOfEnvelope);
            }
            model.clamp_to_envelope(&mut self.seq);
        }
        let ok = match self.memo.get(c.pattern, &self.seq) {
            Some((ok, kept)) => {
                *out = kept;
                ok
            }
            None => {
                let ok = model.predict(&self.seq, &mut self.scratch, out).is_ok() && out.iter().all(|x| x.is_finite());
                self.memo.put(c.pattern, &self.seq, ok, out);
                ok
            }
        };
        if ok {
            Ok(clamped)
        } else {
            Err(Fallback::ModelFailed)
        }
    }
}

/// The last step of a model input: the current sample as the hold sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentStep {
    /// Hold (or exact) velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Altitude, m.
    pub altitude: Option<f64>,
    /// Depth, m.
    pub depth: Option<f64>,
    /// Fraction of beams missing now.
    pub filled_fraction: f64,
    /// Outage age now, s.
    pub outage_age_s: f64,
}

/// Writes the normalized model input (`window entries + current`, each with the
/// model's features; history velocities are the hold track [`WindowSample::prior`])
/// into `seq`. Unknown values (no altitude, no depth) become the
/// feature mean. Shared by training and inference so both see the same input.
pub fn build_features<'a>(
    meta: &crate::model::ModelMeta,
    entries: impl Iterator<Item = &'a WindowSample>,
    current: &CurrentStep,
    seq: &mut Vec<f32>,
) {
    seq.clear();
    let mut prev: Option<Vector3<f64>> = None;
    let mut push = |seq: &mut Vec<f32>, v: &Vector3<f64>, alt: Option<f64>, depth: Option<f64>, filled: f64, age: f64| {
        // change since the previous step (0 on the first step)
        let dv = prev.map(|p| v - p).unwrap_or_else(Vector3::zeros);
        prev = Some(*v);
        for (j, f) in meta.features.iter().enumerate() {
            let raw = match f.as_str() {
                "vx" => Some(v.x),
                "vy" => Some(v.y),
                "vz" => Some(v.z),
                "altitude" => alt,
                "depth" => depth,
                "filled_fraction" => Some(filled),
                "outage_age" => Some(age),
                "dvx" => Some(dv.x),
                "dvy" => Some(dv.y),
                "dvz" => Some(dv.z),
                _ => None,
            };
            let x = raw.map(|r| (r - meta.feature_mean[j]) / meta.feature_std[j]).unwrap_or(0.0);
            seq.push(x as f32);
        }
    };
    for e in entries {
        let filled = e.source.iter().filter(|s| **s != BeamSource::Measured).count() as f64 / BEAMS as f64;
        push(seq, &e.prior, e.altitude, e.depth, filled, e.outage_age_s);
    }
    push(seq, &current.velocity, current.altitude, current.depth, current.filled_fraction, current.outage_age_s);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::StdRng, Rng, SeedableRng};

    #[test]
    fn the_fixed_size_open_information_equals_the_dynamic_product_bit_for_bit() {
        let mut rng = StdRng::seed_from_u64(9);
        for case in 0..3000 {
            let k = 1 + case % 3;
            let open = DMatrix::from_fn(3, k, |_, _| rng.gen_range(-1.0..1.0));
            let a = DMatrix::from_fn(k, k, |_, _| rng.gen_range(-1.0..1.0));
            let c_open = &a * a.transpose() + DMatrix::identity(k, k) * 1e-3;
            let fixed = open_information(&open, &c_open).expect("positive definite");
            let dynamic = &open * c_open.clone().try_inverse().expect("positive definite") * open.transpose();
            let bits = |m: &[f64]| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(fixed.as_slice()), bits(dynamic.as_slice()), "k {k}");
        }
        assert!(open_information(&DMatrix::from_element(3, 1, 1.0), &DMatrix::zeros(1, 1)).is_none());
    }
}
