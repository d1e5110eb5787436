//! The engine's parameters ([`EngineConfig`]; units and defaults also in
//! `config/params.yaml`).

use serde::{Deserialize, Serialize};

use crate::faults::FaultConfig;
use crate::geometry::GeometryConfig;
use crate::outcome::Method;
use crate::vertical::DepthRowConfig;
use crate::window::WindowConfig;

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
    /// from the stamps, [`crate::window::Window::median_interval`]).
    pub sample_period_s: f64,
    /// Measured-beam noise σ, m/s, when the message does not give one (with
    /// the default method's self-scoring, its variance in the published
    /// covariance is scaled by [`crate::engine::Engine::beam_noise_ratio`]).
    pub beam_sigma_mps: f64,
    /// A beam with |value| above this, m/s, is rejected as invalid.
    pub max_beam_mps: f64,
    /// A completed velocity with norm above this, m/s, is withheld as implausible.
    pub max_speed_mps: f64,
    /// After this long (s) without ≥ 3 beams the engine stops claiming a velocity.
    pub max_outage_s: f64,
    /// Physics-hold σ per open direction after one sample period, m/s; the variance grows linearly with outage age.
    pub hold_sigma_mps: f64,
    /// Floor on the published σ in every direction, m/s (0 = none): no
    /// calibration factor can make the node claim to know a velocity better
    /// than the DVL measures it. Per preset (the A50's cites its source).
    pub min_sigma_mps: f64,
    /// Fill method.
    pub method: Method,
    /// The online calibration of the default method: its self-scoring,
    /// roll-outs and outage guard ([`crate::calibration`]). Its parameters
    /// keep their names, `engine.self_score_*`.
    pub self_score: CalibrationConfig,
    /// Faulty-beam screening ([`crate::faults`]).
    pub fault: FaultConfig,
    /// The depth rate as a measurement in fills ([`crate::vertical`]).
    pub depth_row: DepthRowConfig,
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
            min_sigma_mps: 0.0,
            method: Method::Model,
            self_score: CalibrationConfig::default(),
            fault: FaultConfig::default(),
            depth_row: DepthRowConfig::default(),
        }
    }
}

/// Default hold σ (m/s per open direction at age one period), from the hold's
/// residual on the MissBeamNet validation rows (see `models/REPORT.md`).
pub(crate) const DEFAULT_HOLD_SIGMA_MPS: f64 = 0.06;

/// Default forgetting time constant of the online calibration, s.
pub(crate) const DEFAULT_TAU_S: f64 = 60.0;

/// Default [`CalibrationConfig::passes_per_ping`]: no budget.
pub const DEFAULT_PASSES_PER_PING: u32 = 0;

/// The online calibration's parameters ([`crate::calibration`]): one time
/// constant for the self-scores, the roll-outs and the outage guard, and the
/// model-pass budget they share.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Forgetting time constant, s; 0 turns the calibration off (the
    /// configured method and the static covariance always apply).
    pub tau_s: f64,
    /// Model passes per full ping for the shadow fills and the roll-outs
    /// together; 0 = no budget (the per-second rotation alone).
    pub passes_per_ping: u32,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig { tau_s: DEFAULT_TAU_S, passes_per_ping: DEFAULT_PASSES_PER_PING }
    }
}
