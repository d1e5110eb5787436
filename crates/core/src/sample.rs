//! What the engine takes: one DVL sample as a driver hands it in
//! ([`DvlSample`]), and the same sample after validation ([`CleanSample`]):
//! invalid beam values rejected (with the reason), weights from the beam σ.

use nalgebra::UnitQuaternion;
use serde::Serialize;

use crate::error::EngineError;
use crate::geometry::BEAMS;
use crate::pattern::Pattern;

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
    /// The DVL's own verdict on the ping where the message has one
    /// (`dvl_msgs/DVL` `velocity_valid`): evidence for the faulty-beam
    /// screening ([`crate::faults::DeviceFlag`]); `None` = no flag.
    pub device_valid: Option<bool>,
    /// The DVL's own velocity solution for the ping, m/s, in the frame of the
    /// configured beam geometry, where the message carries one (`dvl_msgs/DVL`
    /// and `marine_acoustic_msgs/Dvl` `velocity`); `None` = none. Evidence for
    /// naming a faulty beam ([`crate::faults::FaultConfig::device_velocity`]),
    /// used only once it has agreed with the node's four-beam solve.
    pub device_velocity_mps: Option<[f64; 3]>,
    /// The attitude at the ping: the rotation from the DVL's beam frame to
    /// north-east-down (local level, z down), as the driver paired it to the
    /// ping's stamp (an AHRS or INS, with the DVL's mounting); `None` = none.
    /// With [`DvlSample::depth_rate_mps`] it makes the depth rate a
    /// measurement ([`crate::vertical`]).
    pub dvl_to_ned: Option<UnitQuaternion<f64>>,
    /// The rate of change of depth at the ping, m/s, positive descending, as
    /// the driver paired it to the ping's stamp; `None` = none.
    pub depth_rate_mps: Option<f64>,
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
        DvlSample {
            stamp,
            beams,
            beam_sigma: [None; BEAMS],
            altitude: None,
            depth: None,
            device_valid: None,
            device_velocity_mps: None,
            dvl_to_ned: None,
            depth_rate_mps: None,
        }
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

/// True when a beam's own σ (m/s) can weigh it: finite, and between
/// [`MIN_BEAM_SIGMA_MPS`] and `max_beam_mps` (a σ larger than any beam the
/// engine takes says nothing; a tiny one would overflow its weight 1/σ²).
pub(crate) fn usable_sigma(sigma_mps: f64, max_beam_mps: f64) -> bool {
    sigma_mps.is_finite() && (MIN_BEAM_SIGMA_MPS..=max_beam_mps).contains(&sigma_mps)
}

/// The smallest beam σ a message may carry, m/s (a micrometre per second:
/// far below any DVL's noise, far above where 1/σ² overflows).
pub(crate) const MIN_BEAM_SIGMA_MPS: f64 = 1e-6;

/// Why the DVL's own velocity `v` (m/s) is refused as evidence: not finite, or
/// faster than `max_beam_mps` (the limit of a beam); `None` when it is usable.
fn device_velocity_reject(v: &[f64; 3], max_beam_mps: f64) -> Option<BeamReject> {
    if !v.iter().all(|x| x.is_finite()) {
        return Some(BeamReject::NotFinite);
    }
    // the norm by its largest component first: |v|² of a finite 1e300 overflows
    let largest = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    (largest > max_beam_mps || v.iter().map(|x| x * x).sum::<f64>().sqrt() > max_beam_mps).then_some(BeamReject::TooLarge)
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
    /// The DVL's own velocity ([`DvlSample::device_velocity_mps`]), m/s, when
    /// it came finite and no faster than `max_beam_mps` (the limit of a beam);
    /// the evidence the faulty-beam screening uses.
    pub device_velocity_mps: Option<[f64; 3]>,
    /// Why a device velocity that came was refused (`not_finite`, or
    /// `too_large`: |v| above `max_beam_mps`); `None` when none came or it is used.
    pub device_velocity_rejected: Option<BeamReject>,
    /// The attitude ([`DvlSample::dvl_to_ned`]) when all its parts are finite.
    pub dvl_to_ned: Option<UnitQuaternion<f64>>,
    /// The depth rate ([`DvlSample::depth_rate_mps`]), m/s, when finite and no
    /// faster than `max_beam_mps`.
    pub depth_rate_mps: Option<f64>,
}

impl CleanSample {
    /// Validates a raw sample: rejects non-finite and absurd beams (|y| above
    /// `max_beam_mps`) and the −32.768 m/s sentinel (as missing, with the
    /// reason), a non-finite or absurd device velocity (|v| above
    /// `max_beam_mps`, as none, with the reason), and non-finite altitude/depth,
    /// attitude or depth rate (as unknown; a depth rate over `max_beam_mps` too); a beam without a usable σ of its own ([`usable_sigma`])
    /// gets `default_sigma_mps`.
    pub fn from_sample(s: &DvlSample, max_beam_mps: f64, default_sigma_mps: f64) -> Result<CleanSample, EngineError> {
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
                } else if y.abs() > max_beam_mps {
                    rejected[i] = Some(BeamReject::TooLarge);
                } else {
                    beams[i] = y;
                    measured[i] = true;
                    let sigma = s.beam_sigma[i].filter(|&x| usable_sigma(x, max_beam_mps)).unwrap_or(default_sigma_mps);
                    weights[i] = 1.0 / (sigma * sigma);
                }
            }
        }
        let finite = |x: Option<f64>| x.filter(|v| v.is_finite());
        let device_velocity_rejected = s.device_velocity_mps.and_then(|v| device_velocity_reject(&v, max_beam_mps));
        Ok(CleanSample {
            stamp: s.stamp,
            pattern: Pattern::from_measured(&measured),
            beams,
            weights,
            altitude: finite(s.altitude),
            depth: finite(s.depth),
            rejected,
            device_velocity_mps: s.device_velocity_mps.filter(|_| device_velocity_rejected.is_none()),
            device_velocity_rejected,
            dvl_to_ned: s.dvl_to_ned.filter(|q| q.coords.iter().all(|x| x.is_finite())),
            depth_rate_mps: s.depth_rate_mps.filter(|r| r.is_finite() && r.abs() <= max_beam_mps),
        })
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    fn with_device(v: [f64; 3]) -> DvlSample {
        DvlSample { device_velocity_mps: Some(v), ..DvlSample::new(1.0, [Some(0.1); BEAMS]) }
    }

    #[test]
    fn an_absurd_or_non_finite_device_velocity_is_refused_with_the_reason_like_a_beam() {
        let ok = CleanSample::from_sample(&with_device([1.0, -0.2, 0.05]), 20.0, 0.01).unwrap();
        assert_eq!((ok.device_velocity_mps, ok.device_velocity_rejected), (Some([1.0, -0.2, 0.05]), None));
        for (v, why) in [
            ([0.0, 0.0, 1e300], BeamReject::TooLarge),
            ([-1e300, 1e300, 1e300], BeamReject::TooLarge),
            ([15.0, 15.0, 0.0], BeamReject::TooLarge),
            ([f64::NAN, 0.0, 0.0], BeamReject::NotFinite),
            ([0.0, f64::NEG_INFINITY, 0.0], BeamReject::NotFinite),
        ] {
            let c = CleanSample::from_sample(&with_device(v), 20.0, 0.01).unwrap();
            assert_eq!((c.device_velocity_mps, c.device_velocity_rejected), (None, Some(why)), "{v:?}");
            assert_eq!(c.pattern, Pattern::ALL_MEASURED, "the beams are not touched");
        }
        let none = CleanSample::from_sample(&DvlSample::new(1.0, [Some(0.1); BEAMS]), 20.0, 0.01).unwrap();
        assert_eq!((none.device_velocity_mps, none.device_velocity_rejected), (None, None));
    }

    #[test]
    fn a_beam_sigma_outside_1e_6_to_max_beam_mps_is_unknown_so_its_weight_stays_finite() {
        let mut s = DvlSample::new(1.0, [Some(0.1); BEAMS]);
        s.beam_sigma = [Some(1e-160), Some(1e3), Some(0.02), Some(f64::NAN)];
        let c = CleanSample::from_sample(&s, 20.0, 0.01).unwrap();
        let default_weight = 1.0 / (0.01f64 * 0.01);
        assert_eq!(c.weights, [default_weight, default_weight, 1.0 / (0.02f64 * 0.02), default_weight]);
    }
}
