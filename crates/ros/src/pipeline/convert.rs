//! Input messages → engine samples ([`DvlSample`]).
//!
//! Common rules: the sample stamp is `header.stamp` in seconds; `depth` is
//! always `None` (it comes from the depth topic, see [`depth_from_pressure`]
//! and [`depth_from_float64`]); `altitude` is `Some` only when finite and
//! `> 0` (drivers report 0, −1 or NaN without bottom lock).

use dvl_gapfill_core::engine::{DvlSample, EngineError};
use dvl_gapfill_core::geometry::BEAMS;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::dvl_msgs;
use dvl_gapfill_msgs::geometry_msgs::Vector3;
use dvl_gapfill_msgs::marine_acoustic_msgs;
use dvl_gapfill_msgs::sensor_msgs::FluidPressure;
use dvl_gapfill_msgs::std_msgs::{Float64, Header};

/// Why an input message does not give an engine sample.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// The engine refused the sample shape (e.g. not four beams).
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Two beams of one message carry the same id.
    #[error("beam id {id} appears more than once in one DVL message: refusing to guess which is right")]
    DuplicateBeamId {
        /// The repeated id.
        id: i64,
    },
    /// A beam id outside 0..=3.
    #[error("beam id {id} is outside 0..=3 (Water Linked transducer ids are 0-based)")]
    BeamIdOutOfRange {
        /// The id found.
        id: i64,
    },
    /// A `marine_acoustic_msgs/Dvl` ping whose `velocity_mode` is not bottom track.
    #[error("velocity_mode {mode} is not bottom track (1): water-track (2) beams measure the velocity relative to the water, not over ground, so the ping's beams are refused")]
    NotBottomTrack {
        /// The `velocity_mode` found.
        mode: u8,
    },
}

/// Standard atmosphere, Pa.
pub const STANDARD_ATMOSPHERE_PA: f64 = 101_325.0;
/// Standard gravity, m/s².
pub const STANDARD_GRAVITY: f64 = 9.806_65;
/// Typical seawater density, kg/m³.
pub const SEAWATER_DENSITY: f64 = 1025.0;

fn altitude(a: f64) -> Option<f64> {
    (a.is_finite() && a > 0.0).then_some(a)
}

/// The sample of one DVL message by the common rules (module doc): stamped
/// `header.stamp`, `altitude` from `altitude_m`, `depth` `None`; no device
/// evidence (`device_valid` and `device_velocity_mps` `None`), which a converter
/// whose message has some sets on the result.
fn sample(header: &Header, altitude_m: f64, beams: [Option<f64>; BEAMS], beam_sigma: [Option<f64>; BEAMS]) -> DvlSample {
    DvlSample {
        stamp: header.stamp.to_secs_f64(),
        beams,
        beam_sigma,
        altitude: altitude(altitude_m),
        depth: None,
        device_valid: None,
        device_velocity_mps: None,
        dvl_to_ned: None,
        depth_rate_mps: None,
    }
}

/// σ from a variance: `Some(sqrt(v))` if `v` is finite and `> 0`, else `None` (unknown).
fn sigma(variance: f64) -> Option<f64> {
    (variance.is_finite() && variance > 0.0).then(|| variance.sqrt())
}

/// `dvl_gapfill_msgs/DvlBeams` → sample.
///
/// Beam `i` is `Some(velocity[i])` iff `valid[i]` and `velocity[i]` is finite;
/// its σ is `sqrt(velocity_variance[i])` iff that variance is finite and `> 0`
/// (otherwise `None`: the engine's configured σ applies). `range` is not used.
pub fn from_dvl_beams(m: &DvlBeams) -> DvlSample {
    let mut beams = [None; BEAMS];
    let mut beam_sigma = [None; BEAMS];
    for i in 0..BEAMS {
        if m.valid[i] && m.velocity[i].is_finite() {
            beams[i] = Some(m.velocity[i]);
            beam_sigma[i] = sigma(m.velocity_variance[i]);
        }
    }
    sample(&m.header, m.altitude, beams, beam_sigma)
}

/// `marine_acoustic_msgs/Dvl` → sample.
///
/// Only a bottom-track ping (`velocity_mode` [`DVL_MODE_BOTTOM`](marine_acoustic_msgs::Dvl::DVL_MODE_BOTTOM))
/// gives one: any other mode → [`ConvertError::NotBottomTrack`] (a DVL that
/// falls back to water track when it loses the bottom measures its velocity
/// relative to the water, which must not be fused as velocity over ground; an
/// undefined mode, 0 or 3, says nothing either).
///
/// The real definition has no per-beam valid flag, only the message-wide
/// `beam_velocities_valid` and `beam_ranges_valid`. Beam `i` (array index
/// `i` = DVL beam `i+1`) is `Some(beam_velocity[i])` iff
/// * `beam_velocities_valid` is set, and
/// * `beam_velocity[i]` is finite, and
/// * when `beam_ranges_valid` is set: `range[i]` is finite and `> 0` (a beam
///   without bottom lock has no range).
///
/// `beam_velocity_covar[i] == -1` means **unknown covariance** in this
/// message ("Covariance, as always, should be -1 if unknown"), not an invalid
/// beam — e.g. ros_gz_bridge writes −1 for every good beam — so it only makes
/// σ `None`. σ is `sqrt(beam_velocity_covar[i])` when finite and `> 0`.
/// `beam_quality` is DVL-specific and ignored; `num_good_beams` is not used to
/// decide which beams are good. The message has no flag for the ping as a
/// whole (`num_good_beams` is left 0 by some bridges), so
/// [`DvlSample::device_valid`] is `None`: the faulty-beam screening relies on
/// the beams alone. `velocity` (the DVL's own solution, when finite) becomes
/// [`DvlSample::device_velocity_mps`]: evidence for naming a faulty beam, used
/// only after it has agreed with the four-beam solve (a driver that fills it
/// with zeros or in another frame does not agree, so it is not used).
pub fn from_marine_dvl(m: &marine_acoustic_msgs::Dvl) -> Result<DvlSample, ConvertError> {
    if !is_bottom_track(m.velocity_mode) {
        return Err(ConvertError::NotBottomTrack { mode: m.velocity_mode });
    }
    let mut beams = [None; BEAMS];
    let mut beam_sigma = [None; BEAMS];
    if m.beam_velocities_valid {
        for i in 0..BEAMS {
            let v = f64::from(m.beam_velocity[i]);
            let range_ok = !m.beam_ranges_valid || (m.range[i].is_finite() && m.range[i] > 0.0);
            if v.is_finite() && range_ok {
                beams[i] = Some(v);
                beam_sigma[i] = sigma(f64::from(m.beam_velocity_covar[i]));
            }
        }
    }
    Ok(DvlSample { device_velocity_mps: device_velocity(&m.velocity), ..sample(&m.header, m.altitude, beams, beam_sigma) })
}

/// True for `marine_acoustic_msgs/Dvl`'s bottom-track `velocity_mode`, the
/// only mode whose beams [`from_marine_dvl`] takes.
pub fn is_bottom_track(velocity_mode: u8) -> bool {
    velocity_mode == marine_acoustic_msgs::Dvl::DVL_MODE_BOTTOM
}

/// The DVL's own velocity solution as the engine takes it: `None` unless all
/// three components are finite.
fn device_velocity(v: &Vector3) -> Option<[f64; 3]> {
    let v = [v.x, v.y, v.z];
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// Water Linked `dvl_msgs/DVL` → sample.
///
/// * Exactly four beams, else [`EngineError::WrongBeamCount`] (wrapped in [`ConvertError::Engine`]).
/// * Beams are placed by `id`, not by position: Water Linked transducer ids
///   are 0-based (0..=3, as in the DVL's JSON `transducers[].id`), so `id`
///   is the array index. An id outside 0..=3 → [`ConvertError::BeamIdOutOfRange`];
///   a repeated id → [`ConvertError::DuplicateBeamId`].
/// * Beam is `Some(velocity)` iff `valid`, `velocity` is finite and
///   `velocity != 0.0` exactly: the A50 reports a beam it could not decode as
///   valid with velocity exactly 0, so an exact zero is treated as invalid
///   (a real along-beam velocity of exactly 0.0 m/s is dropped — one sample
///   of one beam, which the engine tolerates).
/// * σ is `None` (`nsd` is a noise density in dBm, not a velocity σ; the
///   message-wide `covariance` is not per beam and is not used).
/// * `velocity_valid` becomes [`DvlSample::device_valid`]: the A50 marks most
///   pings with one faulty beam invalid (evidence for the faulty-beam
///   screening, `fault.device_flag`); `velocity` (the A50's own solution, when
///   finite) becomes [`DvlSample::device_velocity_mps`] (`fault.device_velocity`).
pub fn from_waterlinked_dvl(m: &dvl_msgs::Dvl) -> Result<DvlSample, ConvertError> {
    if m.beams.len() != BEAMS {
        return Err(EngineError::WrongBeamCount { found: m.beams.len() }.into());
    }
    let mut seen = [false; BEAMS];
    let mut beams = [None; BEAMS];
    for b in &m.beams {
        let idx = usize::try_from(b.id).ok().filter(|&i| i < BEAMS).ok_or(ConvertError::BeamIdOutOfRange { id: b.id })?;
        if seen[idx] {
            return Err(ConvertError::DuplicateBeamId { id: b.id });
        }
        seen[idx] = true;
        if b.valid && b.velocity.is_finite() && b.velocity != 0.0 {
            beams[idx] = Some(b.velocity);
        }
    }
    Ok(DvlSample {
        device_valid: Some(m.velocity_valid),
        device_velocity_mps: device_velocity(&m.velocity),
        ..sample(&m.header, m.altitude, beams, [None; BEAMS])
    })
}

/// Depth below the surface, m, from absolute pressure: `(pa − p_atm) / (rho·g)`.
///
/// `None` if `pa` is NaN, infinite or negative, or `p_atm` is not finite, or
/// `rho`/`g` are not finite and `> 0`. Not clamped: slightly negative values
/// near the surface are returned as they are.
pub fn depth_from_pressure(pa: f64, p_atm: f64, rho: f64, g: f64) -> Option<f64> {
    let ok = pa.is_finite() && pa >= 0.0 && p_atm.is_finite() && rho.is_finite() && rho > 0.0 && g.is_finite() && g > 0.0;
    ok.then(|| (pa - p_atm) / (rho * g))
}

/// Depth, m, from a `sensor_msgs/FluidPressure` (Pa) via [`depth_from_pressure`].
pub fn depth_from_fluid_pressure(m: &FluidPressure, p_atm: f64, rho: f64, g: f64) -> Option<f64> {
    depth_from_pressure(m.fluid_pressure, p_atm, rho, g)
}

/// Depth, m, from a plain `std_msgs/Float64` depth topic: `Some` iff finite.
pub fn depth_from_float64(m: &Float64) -> Option<f64> {
    m.data.is_finite().then_some(m.data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_msgs::fixtures::*;
    use dvl_gapfill_msgs::sensor_msgs::FluidPressure;
    use dvl_gapfill_msgs::std_msgs::Float64;

    #[test]
    fn dvl_beams_rules() {
        let mut m = dvl_beams();
        m.velocity[3] = f64::NAN;
        let s = from_dvl_beams(&m);
        assert_eq!(s.stamp, 100.25);
        // beam 1 valid=false, beam 3 NaN.
        assert_eq!(s.beams, [Some(0.1), None, Some(0.3), None]);
        // variance 1e-4 → 0.01; -1 → unknown; beams without value have no σ.
        assert_eq!(s.beam_sigma[0], Some(0.01));
        assert_eq!(s.beam_sigma[1], None);
        assert_eq!(s.beam_sigma[2], None);
        assert_eq!(s.beam_sigma[3], None);
        assert_eq!(s.altitude, Some(4.4));
        assert_eq!(s.depth, None);
        m.altitude = f64::NAN;
        m.velocity_variance[0] = f64::NAN;
        let s = from_dvl_beams(&m);
        assert_eq!(s.altitude, None);
        assert_eq!(s.beam_sigma[0], None);
    }

    #[test]
    fn marine_dvl_rules() {
        let m = marine_dvl();
        let s = from_marine_dvl(&m).unwrap();
        assert_eq!(s.beams, [Some(0.5), Some(-0.5), Some(0.25), Some(-0.25)]);
        // covar -1 = unknown covariance, beam still used; 0 = unknown too.
        assert_eq!(s.beam_sigma[0], Some(f64::from(4e-4f32).sqrt()));
        assert_eq!(s.beam_sigma[1], None);
        assert_eq!(s.beam_sigma[3], None);
        assert_eq!(s.altitude, Some(10.0));

        let mut m2 = m.clone();
        m2.beam_velocity[1] = f32::NAN;
        m2.range[2] = f64::NAN;
        m2.range[3] = -1.0;
        assert_eq!(from_marine_dvl(&m2).unwrap().beams, [Some(0.5), None, None, None]);
        // Ranges not valid → ranges not consulted.
        m2.beam_ranges_valid = false;
        assert_eq!(from_marine_dvl(&m2).unwrap().beams, [Some(0.5), None, Some(0.25), Some(-0.25)]);
        // Velocities not valid → no beams at all.
        let mut m3 = m.clone();
        m3.beam_velocities_valid = false;
        assert_eq!(from_marine_dvl(&m3).unwrap().beams, [None; 4]);
    }

    #[test]
    fn a_marine_ping_that_is_not_bottom_track_is_refused_whatever_its_beams() {
        for mode in [0, marine_acoustic_msgs::Dvl::DVL_MODE_WATER, 3, u8::MAX] {
            let m = marine_acoustic_msgs::Dvl { velocity_mode: mode, ..marine_dvl() };
            let e = from_marine_dvl(&m).unwrap_err();
            assert!(matches!(e, ConvertError::NotBottomTrack { mode: found } if found == mode), "{e}");
            assert!(e.to_string().contains("not bottom track") && e.to_string().contains("water"), "{e}");
        }
        assert!(is_bottom_track(marine_acoustic_msgs::Dvl::DVL_MODE_BOTTOM) && !is_bottom_track(0));
    }

    #[test]
    fn waterlinked_rules() {
        // Out of order ids are placed by id.
        let beams = vec![wl_beam(3, -0.4, true), wl_beam(1, -0.2, false), wl_beam(0, 0.1, true), wl_beam(2, 0.0, true)];
        let s = from_waterlinked_dvl(&wl_dvl(beams)).unwrap();
        // id 1 invalid; id 2 is "valid" with exactly 0 velocity → treated as invalid.
        assert_eq!(s.beams, [Some(0.1), None, None, Some(-0.4)]);
        assert_eq!(s.beam_sigma, [None; 4]);
        assert_eq!(s.stamp, 7.000_000_005);
        assert_eq!(s.altitude, Some(3.4));

        let mut nan = four_wl_beams();
        nan[0].velocity = f64::NAN;
        let mut m = wl_dvl(nan);
        m.altitude = -1.0;
        let s = from_waterlinked_dvl(&m).unwrap();
        assert_eq!(s.beams[0], None);
        assert_eq!(s.altitude, None);
    }

    #[test]
    fn the_dvls_own_velocity_is_carried_when_finite_and_dvl_beams_has_none() {
        let mut wl = wl_dvl(four_wl_beams());
        wl.velocity = Vector3 { x: 0.4, y: -0.1, z: 0.02 };
        assert_eq!(from_waterlinked_dvl(&wl).unwrap().device_velocity_mps, Some([0.4, -0.1, 0.02]));
        wl.velocity.y = f64::NAN;
        assert_eq!(from_waterlinked_dvl(&wl).unwrap().device_velocity_mps, None);
        let mut marine = marine_dvl();
        marine.velocity = Vector3 { x: 1.0, y: 0.5, z: 0.0 };
        assert_eq!(from_marine_dvl(&marine).unwrap().device_velocity_mps, Some([1.0, 0.5, 0.0]));
        marine.velocity.z = f64::INFINITY;
        assert_eq!(from_marine_dvl(&marine).unwrap().device_velocity_mps, None);
        assert_eq!(from_dvl_beams(&dvl_beams()).device_velocity_mps, None);
    }

    #[test]
    fn waterlinked_errors() {
        let mut dup = four_wl_beams();
        dup[3].id = 1;
        assert!(matches!(from_waterlinked_dvl(&wl_dvl(dup)), Err(ConvertError::DuplicateBeamId { id: 1 })));
        let mut one_based = four_wl_beams();
        one_based[0].id = 4;
        assert!(matches!(from_waterlinked_dvl(&wl_dvl(one_based)), Err(ConvertError::BeamIdOutOfRange { id: 4 })));
        let mut neg = four_wl_beams();
        neg[0].id = -1;
        assert!(matches!(from_waterlinked_dvl(&wl_dvl(neg)), Err(ConvertError::BeamIdOutOfRange { id: -1 })));
        let mut three = four_wl_beams();
        three.pop();
        assert!(matches!(from_waterlinked_dvl(&wl_dvl(three)), Err(ConvertError::Engine(EngineError::WrongBeamCount { found: 3 }))));
        let mut five = four_wl_beams();
        five.push(wl_beam(3, 0.5, true));
        assert!(matches!(from_waterlinked_dvl(&wl_dvl(five)), Err(ConvertError::Engine(EngineError::WrongBeamCount { found: 5 }))));
    }

    #[test]
    fn depth_rules() {
        let d = depth_from_pressure(201_325.0, STANDARD_ATMOSPHERE_PA, 1000.0, 10.0).unwrap();
        assert!((d - 10.0).abs() < 1e-12);
        assert_eq!(depth_from_pressure(f64::NAN, STANDARD_ATMOSPHERE_PA, 1025.0, 9.8), None);
        assert_eq!(depth_from_pressure(-1.0, STANDARD_ATMOSPHERE_PA, 1025.0, 9.8), None);
        assert_eq!(depth_from_pressure(f64::INFINITY, STANDARD_ATMOSPHERE_PA, 1025.0, 9.8), None);
        assert_eq!(depth_from_pressure(2e5, STANDARD_ATMOSPHERE_PA, 0.0, 9.8), None);
        assert_eq!(depth_from_pressure(2e5, STANDARD_ATMOSPHERE_PA, 1025.0, -9.8), None);
        // Slightly below atmospheric: small negative depth, not clamped.
        assert!(depth_from_pressure(101_000.0, STANDARD_ATMOSPHERE_PA, 1000.0, 10.0).unwrap() < 0.0);
        let fp = FluidPressure { header: hdr(0, 0, ""), fluid_pressure: 201_325.0, variance: 0.0 };
        assert_eq!(depth_from_fluid_pressure(&fp, STANDARD_ATMOSPHERE_PA, 1000.0, 10.0), Some(10.0));
        assert_eq!(depth_from_float64(&Float64 { data: 3.0 }), Some(3.0));
        assert_eq!(depth_from_float64(&Float64 { data: f64::NAN }), None);
    }
}
