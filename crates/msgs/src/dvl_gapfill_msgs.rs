//! `dvl_gapfill_msgs` (this repository's `msg/` package): [`DvlBeams`], [`GapFillStatus`].

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Time;
use super::ros_message;
use super::std_msgs::Header;
/// Beams of a Janus DVL (the fixed array length of these messages).
pub const BEAMS: usize = 4;

/// `dvl_gapfill_msgs/msg/DvlBeams`: raw per-beam input of a 4-beam DVL
/// (definition: `msg/msg/DvlBeams.msg`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DvlBeams {
    /// Stamp the ping is valid at; DVL frame.
    pub header: Header,
    /// Along-beam velocity per beam, m/s.
    pub velocity: [f64; BEAMS],
    /// Beam locked on and usable.
    pub valid: [bool; BEAMS],
    /// Slant range per beam, m; NaN if unknown.
    pub range: [f64; BEAMS],
    /// Along-beam velocity variance, m²/s²; ≤ 0 or NaN = unknown.
    pub velocity_variance: [f64; BEAMS],
    /// Altitude above the seafloor, m; NaN if unknown.
    pub altitude: f64,
}

ros_message!(DvlBeams, "dvl_gapfill_msgs", "DvlBeams", include_str!("../../../msg/msg/DvlBeams.msg"), [Header, Time]);

/// `dvl_gapfill_msgs/msg/GapFillStatus`: what the node did with one sample
/// (definition: `msg/msg/GapFillStatus.msg`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GapFillStatus {
    /// The DVL sample's stamp; DVL frame.
    pub header: Header,
    /// Beam-loss pattern: `full`, `none` or `m` + missing beam numbers (`m12`).
    pub pattern: String,
    /// Per-beam source, one of the `SOURCE_*` constants (same codes as `dvl_gapfill_core::window::BeamSource::code`).
    pub beam_source: [u8; BEAMS],
    /// What produced the velocity: `measured`, `model`, `hold`, `average`, `virtual_beam` or `none`.
    pub fill: String,
    /// Model used for the fill; empty if none.
    pub model_id: String,
    /// Time since the last sample with ≥ 3 measured beams, s.
    pub outage_age: f64,
    /// Error velocity of the 4-beam solution, m/s; NaN when not 4 beams.
    pub error_velocity: f64,
    /// Overall state, one of the `STATE_*` constants.
    pub state: u8,
    /// Why withheld / why a fallback was used; empty if none.
    pub reason: String,
    /// Why beams were excluded as faulty: empty, `residual`, `innovation` or `device_flag`.
    pub exclusion: String,
    /// Self-scored method for this pattern and age: `model`, `adaptive_hold`,
    /// `hold`; empty with 0 or 4 beams, no velocity, or self-scoring off.
    pub method: String,
    /// True while the choice is still the prior.
    pub method_is_prior: bool,
    /// True when the outage guard fills with the plain hold.
    pub outage_guard: bool,
    /// Covariance factor in the open directions; NaN when `method` is empty.
    pub covariance_scale: f64,
    /// Effective full pings behind the choice (its paired test, counting only the
    /// pings the method and a challenger were both scored on); 0 when `method` is empty.
    pub score_evidence: f64,
    /// Running RMS error of the chosen method's shadow fills, m/s; NaN until scored.
    pub score_rms: f64,
    /// Running RMS error of the plain hold's shadow fills, m/s; NaN until scored.
    pub hold_rms: f64,
    /// Covariance of the completed beams, m²/s², row-major 4 × 4 (beam 1
    /// first); all NaN when no velocity or no covariance is published.
    pub beam_covariance: [f64; 16],
    /// The depth-rate row's use in this fill: `used`, `not_needed`, `off`,
    /// `no_depth`, `no_attitude`, `not_learnt`, `uninformative` or `gated`.
    pub depth_row: String,
}

impl GapFillStatus {
    /// Beam source: measured by the DVL.
    pub const SOURCE_MEASURED: u8 = 0;
    /// Beam source: filled by the engine.
    pub const SOURCE_FILLED: u8 = 1;
    /// Beam source: neither measured nor filled.
    pub const SOURCE_LOST: u8 = 2;
    /// Beam source: measured, but excluded as faulty and filled instead.
    pub const SOURCE_EXCLUDED: u8 = 3;
    /// State: velocity from ≥ 3 measured beams.
    pub const STATE_MEASURED: u8 = 0;
    /// State: velocity completed by the learned model.
    pub const STATE_FILLED_MODEL: u8 = 1;
    /// State: velocity completed by the physics hold.
    pub const STATE_FILLED_HOLD: u8 = 2;
    /// State: no velocity published.
    pub const STATE_WITHHELD: u8 = 3;
}

ros_message!(GapFillStatus, "dvl_gapfill_msgs", "GapFillStatus", include_str!("../../../msg/msg/GapFillStatus.msg"), [Header, Time]);
