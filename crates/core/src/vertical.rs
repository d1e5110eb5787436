//! The depth rate as a fifth beam: with the attitude, the rate of change of
//! depth measures the world-vertical velocity, `ḋ = d·v` where `d` is the
//! world's down direction in the DVL frame (`d = Rᵀ·e_z`, `R` the rotation from
//! the DVL frame to north-east-down). That is one more linear equation on the
//! velocity, a beam pointing straight down in the world.
//!
//! # Where it enters
//! After a fill ([`crate::estimator`]) of a ping with missing beams, and only
//! in the directions the measured beams leave open: the fill's correction is
//! `G·(ḋ − d·v)` with `G = N·Nᵀ·Σ·d / (dᵀ·Σ·d + r)` (`N` the open directions'
//! orthonormal basis, `Σ` the fill's covariance, `r` the depth rate's noise
//! variance), the gain that minimises the covariance's trace among those that
//! move only the open directions, so measured beams stay as measured; the
//! covariance is the Joseph form for that gain, honest for any `r`. A ping with
//! three or four beams is left as it is: its velocity is the DVL's.
//!
//! # What is learnt ([`DepthRateNoise`])
//! `r` from clean four-beam pings: the running mean of `(ḋ − d·u)² − dᵀ·Σ_u·d`
//! (`u` the four-beam solve, `Σ_u` its covariance), clipped at 9× its scale
//! once warm, with a floor ([`DepthRowConfig::sigma_floor_mps`]). It holds
//! everything that makes a depth rate disagree with the DVL: the pressure
//! sensor's noise, the attitude's error times the speed, a timing offset left
//! between the depth, the attitude and the DVL, a lever arm. Until
//! [`DepthRateNoise::MIN_PINGS`] such pings are in the row is not used.
//!
//! # When it is not used ([`DepthRowUse`])
//! No depth rate or no attitude on the ping; the noise not learnt yet; the row
//! would shrink the open directions' variance by less than
//! [`DepthRowConfig::min_variance_reduction`] (an open direction that is
//! horizontal, like the ones patterns 13 and 24 leave on a level vehicle); or
//! its innovation is beyond [`DepthRowConfig::gate_sigma`] σ.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Parameters of the depth-rate row (`depth.rate_*` in `config/params.yaml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthRowConfig {
    /// Use the depth rate in fills where depth and attitude come (default true;
    /// nothing changes on pings without them).
    pub enabled: bool,
    /// Floor on the learnt depth-rate σ, m/s (default 0.005).
    pub sigma_floor_mps: f64,
    /// The row is used only where it shrinks the trace of the open directions'
    /// covariance by at least this fraction (default 0.02).
    pub min_variance_reduction: f64,
    /// A depth rate whose innovation is beyond this many σ is not used
    /// (default 5).
    pub gate_sigma: f64,
}

impl Default for DepthRowConfig {
    fn default() -> Self {
        DepthRowConfig { enabled: true, sigma_floor_mps: 0.005, min_variance_reduction: 0.02, gate_sigma: 5.0 }
    }
}

/// Whether a ping's fill used the depth-rate row, and why not
/// ([`crate::engine::StepOutput::depth_row`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DepthRowUse {
    /// Used: the fill was conditioned on the depth rate.
    Used,
    /// Not needed: three or four beams measured (or the velocity withheld).
    #[default]
    NotNeeded,
    /// Turned off (`depth.rate_row: false`).
    Off,
    /// No depth rate on the ping (no depth source, or depth stale).
    NoDepth,
    /// No attitude on the ping (no attitude source, or attitude stale).
    NoAttitude,
    /// The depth rate's noise is not learnt yet (fewer than
    /// [`DepthRateNoise::MIN_PINGS`] clean four-beam pings with depth and attitude).
    NotLearnt,
    /// The row would barely inform the open directions.
    Uninformative,
    /// The innovation was beyond `gate_sigma`.
    Gated,
}

impl DepthRowUse {
    /// The name in the status message and the JSON form.
    pub fn name(self) -> &'static str {
        match self {
            DepthRowUse::Used => "used",
            DepthRowUse::NotNeeded => "not_needed",
            DepthRowUse::Off => "off",
            DepthRowUse::NoDepth => "no_depth",
            DepthRowUse::NoAttitude => "no_attitude",
            DepthRowUse::NotLearnt => "not_learnt",
            DepthRowUse::Uninformative => "uninformative",
            DepthRowUse::Gated => "gated",
        }
    }
}

/// The world's down direction in the DVL frame for the attitude `dvl_to_ned`
/// (the rotation from the DVL frame to north-east-down): the depth-rate row.
pub fn down_in_dvl(dvl_to_ned: &UnitQuaternion<f64>) -> Vector3<f64> {
    dvl_to_ned.inverse_transform_vector(&Vector3::z())
}

/// The depth rate's noise, learnt from clean four-beam pings (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct DepthRateNoise {
    /// Running mean of the excess squared disagreement, m²/s².
    mean_excess_mps2: f64,
    /// Running mean of the squared disagreement (the clip scale), m²/s².
    mean_sq_mps2: f64,
    /// Pings seen.
    pings: f64,
}

impl DepthRateNoise {
    /// Pings before the noise counts as learnt.
    pub(crate) const MIN_PINGS: f64 = 30.0;
    /// Memory of the running means, pings.
    pub(crate) const MEMORY_PINGS: f64 = 300.0;
}
