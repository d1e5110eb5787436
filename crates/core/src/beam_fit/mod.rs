//! Beam-geometry fitting and live geometry checking for a four-beam DVL.
//!
//! A DVL beam `i` measures `y_i = b_i·v`, the projection of the DVL velocity `v`
//! (DVL frame, m/s) onto the beam vector
//! `b_i = s_i·[cos ψ_i sin θ_i, sin ψ_i sin θ_i, cos θ_i]` (tilt `θ`, azimuth `ψ`
//! from +x towards +y, sign `s = ±1`), the convention of `geometry.rs`.
//! Many DVLs (e.g. the Water Linked A50) publish their own velocity next to the
//! beams, so the beam vectors can be measured instead of taken from a drawing:
//!
//! * [`fit_beam_directions`] regresses each beam on the device velocity (three
//!   free parameters per beam, plain least squares) and turns the fitted vectors
//!   into tilt, azimuth and sign ([`BeamFit`]), with [`BeamFit::to_config`] and
//!   [`BeamFit::preset_fragment`] for the preset.
//! * [`GeometryCheck`] is fed one full ping at a time, compares the *configured*
//!   geometry with the data over a bounded window and returns a
//!   [`GeometryVerdict`]. A wrong azimuth order rotates the published velocity
//!   and is invisible to the error velocity; this check sees it.
//!
//! The fit lives in `fit`, the live check in `check`; this module holds what
//! both use: the ping type, the thresholds and the fit error.

mod check;
mod fit;
#[cfg(test)]
mod tests;

use nalgebra::Vector3;

use crate::geometry::BEAMS;

pub use check::{GeometryCheck, GeometryVerdict, MismatchKind};
pub use fit::{fit_beam_directions, BeamFit};

/// One full ping: the four beam velocities (m/s, beam `i` = config entry `i`)
/// and the device's own velocity (m/s, DVL frame) for the same ping.
pub type PingPair = ([f64; BEAMS], Vector3<f64>);

/// Fewest usable pings [`fit_beam_directions`] accepts (3 parameters per beam
/// plus enough residual degrees of freedom to estimate the noise).
pub(crate) const MIN_FIT_PINGS: usize = 10;

/// Smallest RMS device velocity along the least-excited direction (m/s) for which
/// a fit is attempted. Below it the device velocity's own noise (errors in the
/// regressor) dominates and the fit is meaningless, so the motion counts as degenerate.
pub(crate) const MIN_EXCITATION_RMS_MPS: f64 = 0.005;

/// Values whose magnitude exceeds this (m/s) are treated as garbage, not as a ping.
pub(crate) const MAX_PLAUSIBLE_SPEED_MPS: f64 = 100.0;

/// Number of most recent full pings [`GeometryCheck`] keeps (its whole memory).
pub(crate) const CHECK_WINDOW_PINGS: usize = 50;

/// Fewest usable pings in the window before [`GeometryCheck`] decides anything.
pub(crate) const CHECK_MIN_PINGS: usize = 20;

/// Floor of the per-beam noise estimate (m/s): keeps a nearly noise-free stream
/// from flagging sub-degree rounding of the preset as a mismatch.
pub(crate) const NOISE_FLOOR_MPS: f64 = 0.001;

/// A beam is mismatched when the configured geometry's extra residual (RMS over
/// the window, m/s) exceeds this many times the beam's measured noise
/// (the free fit's residual), i.e. the geometry error is clearly larger than the noise.
pub(crate) const MISMATCH_NOISE_FACTOR: f64 = 2.0;

/// ...and the extra residual sum of squares in units of the noise variance
/// (χ² with 3 degrees of freedom under a correct geometry) exceeds this
/// (p ≈ 1e-6), so a short unlucky stretch does not fire.
pub(crate) const MISMATCH_CHI2: f64 = 30.0;

/// [`GeometryCheck`] decides only when the window pins every beam direction down
/// to this standard error (degrees, [`BeamFit::direction_se_deg`], at least
/// [`NOISE_FLOOR_MPS`] / √(smallest eigenvalue of Σ v vᵀ)), i.e. when the motion
/// is large against the measured noise on all three axes. This is what keeps a
/// stationary (or one-axis) vehicle `Pending`.
pub(crate) const MAX_DIRECTION_SE_DEG: f64 = 3.0;

/// [`BeamFit::to_config`] snaps an azimuth to the nearest multiple of 45° when
/// it is within this many degrees of it.
pub(crate) const AZIMUTH_SNAP_DEG: f64 = 10.0;

/// Beam tilts of common DVLs (degrees) that [`BeamFit::to_config`] snaps to.
pub(crate) const COMMON_TILTS_DEG: [f64; 5] = [15.0, 20.0, 22.5, 25.0, 30.0];

/// [`BeamFit::to_config`] snaps the mean tilt to the nearest of
/// [`COMMON_TILTS_DEG`] at most this many degrees from it, and only when the
/// fit's uncertainty covers it ([`TILT_SNAP_SIGMAS`]).
pub(crate) const TILT_SNAP_DEG: f64 = 1.5;

/// [`BeamFit::to_config`] snaps the mean tilt to a catalogue value only
/// within this many standard errors of the fit: a 22.0° fit known to ±0.05°
/// is a 22.0° head, not a 22.5° one.
pub(crate) const TILT_SNAP_SIGMAS: f64 = 2.0;

/// Why a fit (or a check) could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Not enough usable pings (finite, plausible beams and device velocity).
    #[error("too few full pings to fit the beam directions: {found} usable (four finite beams and a finite device velocity), need at least {needed}")]
    TooFewPings {
        /// Pings needed.
        needed: usize,
        /// Usable pings found.
        found: usize,
    },
    /// The device velocity does not span 3-D space well enough.
    #[error("degenerate motion: the device velocity varies too little along its weakest direction ({weakest_axis_rms_mps:.4} m/s RMS, need at least {needed_rms_mps:.4} m/s; ~0 means rank-deficient, e.g. stationary or straight-line motion): log while moving along all three axes (surge, sway and heave)")]
    DegenerateMotion {
        /// RMS device velocity along the least-excited direction, m/s.
        weakest_axis_rms_mps: f64,
        /// The minimum required, m/s.
        needed_rms_mps: f64,
    },
    /// A beam's velocity does not follow the device velocity at all.
    #[error("beam {beam} does not follow the device velocity (fitted beam vector length {norm:.3}, a beam gives about 1): dead beam, wrong units or wrong beam mapping?")]
    DeadBeam {
        /// 1-based beam number.
        beam: usize,
        /// Length of the fitted beam vector (1 for a unit vector).
        norm: f64,
    },
    /// The configured geometry handed to [`GeometryCheck::new`] is not valid.
    #[error("invalid configured geometry: {0}")]
    InvalidConfig(String),
}

/// A ping is usable when every value is finite and plausible.
fn usable((y, v): &PingPair) -> bool {
    y.iter().chain(v.iter()).all(|x| x.is_finite() && x.abs() <= MAX_PLAUSIBLE_SPEED_MPS)
}

/// Angle in degrees mapped into [0, 360).
fn wrap360(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w >= 360.0 {
        0.0
    } else {
        w
    }
}
