//! What the engine gives: the fill method a user configures ([`Method`]),
//! what produced a velocity ([`Fill`]), why none was claimed ([`Withheld`]),
//! why the model was not used ([`Fallback`]), the estimator's result for one
//! sample ([`Estimate`]) and the engine's answer ([`StepOutput`], with the
//! self-scoring's [`LiveChoice`]). Plain data, no logic beyond names.

use crate::vertical::DepthRowUse;
use nalgebra::{Matrix3, Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use crate::faults::Exclusion;
use crate::geometry::BEAMS;
use crate::pattern::Pattern;
use crate::sample::BeamReject;
use crate::window::{BeamSource, TimeEvent};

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
    /// The state-space base ([`crate::state_space`]): a random-walk Kalman
    /// filter of the velocity updated with every ping's beams, its process and
    /// solve noise learnt online; a fill is its prediction conditioned on the
    /// measured beams. No learning offline.
    StateSpace,
}

impl Method {
    /// Every method, in the order of the `engine.method` parameter's choices.
    pub const ALL: [Method; 6] =
        [Method::Model, Method::Hold, Method::AdaptiveHold, Method::Average, Method::VirtualBeam, Method::StateSpace];

    /// Every method's name, in [`Method::ALL`] order (the parameter's choices).
    pub const NAMES: [&'static str; 6] = ["model", "hold", "adaptive_hold", "average", "virtual_beam", "state_space"];

    /// Name used in tables and JSON (`model`, `hold`, `adaptive_hold`, `average`, `virtual_beam`, `state_space`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Model => Method::NAMES[0],
            Method::Hold => Method::NAMES[1],
            Method::AdaptiveHold => Method::NAMES[2],
            Method::Average => Method::NAMES[3],
            Method::VirtualBeam => Method::NAMES[4],
            Method::StateSpace => Method::NAMES[5],
        }
    }
}

/// An `engine.method` name that is not one of [`Method::NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{0}`: expected one of model, hold, adaptive_hold, average, virtual_beam, state_space")]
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
    /// The state-space base's conditioned prediction.
    StateSpace,
}

/// Why no velocity was claimed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Withheld {
    /// No beam measured.
    NoBeams,
    /// Fewer than 3 beams and no history (previous velocity) to hold from
    /// (start-up or after a reset); `no_prior` on the wire and in JSON.
    #[serde(rename = "no_prior")]
    NoHistory,
    /// Fewer than 3 beams for longer than `max_outage_s`.
    OutageTooLong,
    /// The completed velocity exceeded `max_speed_mps`.
    Implausible,
    /// The covariance to publish was not finite or not positive semi-definite
    /// ([`crate::output_guard`]); `invalid_covariance` on the wire and in JSON.
    InvalidCovariance,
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

/// The engine's answer for one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepOutput {
    /// The sample's stamp, s.
    pub stamp: f64,
    /// Missing-beam pattern after rejecting invalid values and excluding faulty ones.
    #[serde(serialize_with = "ser_pattern")]
    pub pattern: Pattern,
    /// Completed beams, m/s (NaN where lost).
    pub beams: [f64; BEAMS],
    /// Source of each beam.
    pub source: [BeamSource; BEAMS],
    /// Beams marked valid but rejected.
    pub rejected: [Option<BeamReject>; BEAMS],
    /// Why the DVL's own velocity in the sample was refused as evidence (not
    /// finite, or faster than `max_beam_mps`: [`crate::sample::CleanSample`]);
    /// `None` when none came or it was used. Left out of JSON when `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_velocity_rejected: Option<BeamReject>,
    /// Why beams were excluded as faulty ([`crate::faults`]; the beams are
    /// [`BeamSource::Excluded`] in `source`, and `pattern` counts them missing);
    /// `None` when none was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub excluded: Option<Exclusion>,
    /// Velocity, m/s, DVL frame; `None` when withheld.
    #[serde(serialize_with = "ser_vec")]
    pub velocity: Option<Vector3<f64>>,
    /// Velocity covariance, m²/s², when known (baselines have none).
    #[serde(serialize_with = "ser_mat")]
    pub covariance: Option<Matrix3<f64>>,
    /// Covariance of the completed beams (measured as measured, the others
    /// the velocity's projection `b_i·v`), m²/s², beam 1 first; `None` when
    /// the velocity is withheld or has no covariance ([`crate::beam_covariance`]).
    /// Not in the JSON form (the status message carries it).
    #[serde(skip)]
    pub beam_covariance: Option<Matrix4<f64>>,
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
    /// Whether the fill used the depth rate, and why not ([`crate::vertical`]).
    pub depth_row: DepthRowUse,
}

/// How the self-scoring filled one sample ([`StepOutput::live`]): the method
/// it chose for the pattern, the covariance factor it applied and the live
/// scores behind them (see `docs/estimator.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LiveChoice {
    /// The method chosen for this pattern and outage age (before the
    /// estimator's own fallbacks, e.g. the model's warm-up: see [`StepOutput::fallback`]).
    pub method: Method,
    /// True while the choice is still the default one (the model where
    /// loaded, else the plain hold): too few four-beam pings, or no decisive
    /// difference yet (`method_is_prior` in `GapFillStatus`; `prior` in JSON).
    #[serde(rename = "prior")]
    pub default_choice: bool,
    /// True when the outage guard replaced the single-ping choice by the plain
    /// hold at this outage age.
    pub outage_guard: bool,
    /// Factor applied to the fill's covariance in the open directions
    /// (single-ping scale × the roll-outs' outage scale; 1 = the trained calibration).
    pub covariance_scale: f64,
    /// Effective number of full pings behind the choice: its paired test
    /// against the challengers, counting only the pings both were scored on
    /// ([`crate::calibration::PatternReport::evidence`]).
    pub evidence: f64,
    /// Running RMS error of the chosen method's single-ping shadow fills, m/s
    /// (`None` until scored).
    pub rms_mps: Option<f64>,
    /// Running RMS error of the plain hold's shadow fills on the same pings, m/s.
    pub hold_rms_mps: Option<f64>,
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
    /// The hold track to record for this sample (see
    /// [`crate::window::WindowSample::hold_track`]); `None` = the velocity.
    pub hold_track: Option<Vector3<f64>>,
    /// The variance the fill gave each measured beam, m²/s², where it is not
    /// the configured σ² × ρ (the state-space base: the larger of the learnt
    /// one and that): the completed beams' covariance must use the same, or
    /// it is not positive semi-definite.
    pub measured_beam_var_mps2: Option<[f64; BEAMS]>,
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
