//! The completed-beams message (`output.beams_topic`): one
//! `marine_acoustic_msgs/Dvl` per input sample, the four beams as the engine
//! completed them. Field by field (`docs/node.md`, "Completed beams"):
//!
//! * `beam_velocity`: measured beams as measured (rounded to float32), filled
//!   and excluded beams the published velocity's projection `b_i·v`, NaN where
//!   lost; `beam_velocity_covar` the diagonal of the 4 × 4 beam covariance
//!   (`GapFillStatus.beam_covariance`), −1 where unknown;
//! * `beam_quality`: [`QUALITY_MEASURED`], [`QUALITY_FILLED`] (filled or
//!   excluded) or [`QUALITY_LOST`];
//! * `beam_unit_vec`: the configured geometry's beam vectors;
//! * `velocity` / `velocity_covar`: the twist's (NaN / −1 when withheld or unknown);
//! * `num_good_beams`: the measured beams;
//! * ranges, altitude, sound speed, mode and type passed through from the input
//!   where it has them ([`BeamExtras`]).
//!
//! A sample without a velocity still gives a message, `beam_velocities_valid`
//! false, so a consumer sees every sample.

use dvl_gapfill_core::engine::StepOutput;
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::window::BeamSource;
use dvl_gapfill_msgs::geometry_msgs::Vector3;
use dvl_gapfill_msgs::marine_acoustic_msgs::Dvl;
use dvl_gapfill_msgs::std_msgs::Header;

/// `beam_quality` of a measured beam.
pub const QUALITY_MEASURED: f32 = 1.0;
/// `beam_quality` of a filled beam, or one excluded as faulty and filled.
pub const QUALITY_FILLED: f32 = 0.5;
/// `beam_quality` of a lost beam (no value).
pub const QUALITY_LOST: f32 = 0.0;

/// How far from unit length a beam vector may be and still go into `beam_unit_vec`.
pub const UNIT_TOLERANCE: f64 = 1e-9;

/// What the input message says about the ping beyond the beam velocities,
/// passed through into the completed-beams message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamExtras {
    /// Range along each beam, m (NaN where the input has none).
    pub range_m: [f64; BEAMS],
    /// Range variance per beam, m² (−1 where unknown).
    pub range_var_m2: [f32; BEAMS],
    /// True when the input carries ranges.
    pub ranges_valid: bool,
    /// The input's altitude, m (NaN when it has none).
    pub altitude_m: f64,
    /// Speed of sound the DVL used, m/s (NaN when the input does not say).
    pub sound_speed_mps: f32,
    /// `velocity_mode` (bottom track unless the input says otherwise).
    pub velocity_mode: u8,
    /// `dvl_type` (piston, the Janus heads this node fills, unless the input says otherwise).
    pub dvl_type: u8,
}

impl Default for BeamExtras {
    fn default() -> Self {
        BeamExtras {
            range_m: [f64::NAN; BEAMS],
            range_var_m2: [-1.0; BEAMS],
            ranges_valid: false,
            altitude_m: f64::NAN,
            sound_speed_mps: f32::NAN,
            velocity_mode: Dvl::DVL_MODE_BOTTOM,
            dvl_type: Dvl::DVL_TYPE_PISTON,
        }
    }
}

/// The geometry's beams cannot go into `beam_unit_vec`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("beam {beam}'s vector [{x}, {y}, {z}] is not a finite unit vector, so output.beams_topic cannot carry it as beam_unit_vec: check the geometry.* parameters, or set output.beams_topic to \"\" to switch the completed-beams output off")]
pub struct BeamVectorError {
    /// The beam, 1-based.
    pub beam: usize,
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}

/// `rows` as `beam_unit_vec`, each checked to be finite and of unit length
/// (within [`UNIT_TOLERANCE`]).
pub fn unit_vectors(rows: [nalgebra::Vector3<f64>; BEAMS]) -> Result<[Vector3; BEAMS], BeamVectorError> {
    let mut out = [Vector3::default(); BEAMS];
    for (i, r) in rows.iter().enumerate() {
        let ok = r.iter().all(|c| c.is_finite()) && (r.norm() - 1.0).abs() <= UNIT_TOLERANCE;
        if !ok {
            return Err(BeamVectorError { beam: i + 1, x: r.x, y: r.y, z: r.z });
        }
        out[i] = Vector3::new(r.x, r.y, r.z);
    }
    Ok(out)
}

/// The beam vectors of `geometry` as `beam_unit_vec` ([`unit_vectors`]).
pub fn geometry_unit_vectors(geometry: &BeamGeometry) -> Result<[Vector3; BEAMS], BeamVectorError> {
    unit_vectors(std::array::from_fn(|i| geometry.row(i)))
}

/// The completed-beams message of one input sample: `step` the engine's
/// answer (`None` when it rejected the sample: every beam lost), `header`
/// the outputs' header, `unit` the beam vectors.
pub fn completed_beams(step: Option<&StepOutput>, header: Header, unit: &[Vector3; BEAMS], extras: &BeamExtras) -> Dvl {
    let mut m = Dvl {
        header,
        velocity_mode: extras.velocity_mode,
        dvl_type: extras.dvl_type,
        velocity: Vector3::new(f64::NAN, f64::NAN, f64::NAN),
        velocity_covar: [-1.0; 9],
        altitude: extras.altitude_m,
        course_gnd: f64::NAN,
        speed_gnd: f64::NAN,
        num_good_beams: 0,
        sound_speed: extras.sound_speed_mps,
        beam_ranges_valid: extras.ranges_valid,
        beam_velocities_valid: false,
        beam_unit_vec: *unit,
        range: extras.range_m,
        range_covar: extras.range_var_m2,
        beam_quality: [QUALITY_LOST; BEAMS],
        beam_velocity: [f32::NAN; BEAMS],
        beam_velocity_covar: [-1.0; BEAMS],
    };
    if let Some(out) = step {
        fill_beams(&mut m, out, unit);
    }
    m
}

/// The beams, velocity and variances of `out` into `m`. When the engine
/// withheld the velocity, only the measured beams go in (variance unknown)
/// and `beam_velocities_valid` stays false.
fn fill_beams(m: &mut Dvl, out: &StepOutput, unit: &[Vector3; BEAMS]) {
    let velocity = out.velocity.filter(|_| out.pattern.measured_count() >= 1);
    let var = |i: usize| out.beam_covariance.map_or(-1.0, |c| c[(i, i)] as f32);
    for (i, u) in unit.iter().enumerate() {
        let (value, quality) = match (out.source[i], velocity) {
            (BeamSource::Measured, _) => {
                m.num_good_beams += 1;
                (out.beams[i], QUALITY_MEASURED)
            }
            (BeamSource::Filled | BeamSource::Excluded, Some(v)) => (u.x * v.x + u.y * v.y + u.z * v.z, QUALITY_FILLED),
            _ => continue,
        };
        m.beam_velocity[i] = value as f32;
        m.beam_quality[i] = quality;
        m.beam_velocity_covar[i] = var(i);
    }
    let Some(v) = velocity else { return };
    m.beam_velocities_valid = true;
    m.velocity = Vector3::new(v.x, v.y, v.z);
    m.course_gnd = v.y.atan2(v.x);
    m.speed_gnd = v.x.hypot(v.y);
    if let Some(c) = out.covariance {
        for (k, x) in m.velocity_covar.iter_mut().enumerate() {
            *x = c[(k / 3, k % 3)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Method};
    use dvl_gapfill_core::model::ModelBank;

    fn engine() -> Engine {
        Engine::new(EngineConfig { method: Method::Hold, ..EngineConfig::default() }, ModelBank::empty()).unwrap()
    }

    fn step(e: &mut Engine, t: f64, beams: [Option<f64>; BEAMS]) -> StepOutput {
        e.step(&DvlSample::new(t, beams)).unwrap()
    }

    #[test]
    fn measured_beams_pass_through_and_filled_ones_are_the_velocitys_projection() {
        let mut e = engine();
        let unit = geometry_unit_vectors(e.geometry()).unwrap();
        step(&mut e, 0.0, [Some(0.1), Some(-0.1), Some(0.2), Some(-0.2)]);
        let out = step(&mut e, 1.0, [Some(0.1), None, None, Some(-0.2)]);
        let m = completed_beams(Some(&out), Header::default(), &unit, &BeamExtras::default());
        assert!(m.beam_velocities_valid);
        assert_eq!(m.num_good_beams, 2);
        assert_eq!((m.beam_velocity[0], m.beam_velocity[3]), (0.1f32, -0.2f32));
        assert_eq!(m.beam_quality, [QUALITY_MEASURED, QUALITY_FILLED, QUALITY_FILLED, QUALITY_MEASURED]);
        let v = out.velocity.unwrap();
        for (i, u) in unit.iter().enumerate() {
            let projected = u.x * m.velocity.x + u.y * m.velocity.y + u.z * m.velocity.z;
            assert!((projected - f64::from(m.beam_velocity[i])).abs() < 1e-6, "beam {i}");
        }
        assert_eq!((m.velocity.x, m.velocity.y, m.velocity.z), (v.x, v.y, v.z));
        assert!(m.beam_velocity_covar.iter().all(|&x| x > 0.0), "{:?}", m.beam_velocity_covar);
    }

    #[test]
    fn an_excluded_beam_goes_out_as_filled_without_its_measured_value() {
        let mut e = engine();
        let unit = geometry_unit_vectors(e.geometry()).unwrap();
        let v = nalgebra::Vector3::new(0.8, -0.1, 0.05);
        for k in 0..8 {
            let b = e.geometry().beams_from_velocity(&v);
            step(&mut e, k as f64, b.map(Some));
        }
        let mut spiked = e.geometry().beams_from_velocity(&v);
        spiked[2] += 0.2;
        let out = step(&mut e, 8.0, spiked.map(Some));
        assert_eq!(out.source[2], BeamSource::Excluded, "{:?}", out.source);
        let m = completed_beams(Some(&out), Header::default(), &unit, &BeamExtras::default());
        assert_eq!((m.num_good_beams, m.beam_quality[2]), (3, QUALITY_FILLED));
        assert_ne!(m.beam_velocity[2], spiked[2] as f32, "the measured value is left out");
        let u = unit[2];
        let projected = u.x * m.velocity.x + u.y * m.velocity.y + u.z * m.velocity.z;
        assert!((projected - f64::from(m.beam_velocity[2])).abs() < 1e-6);
        assert!((f64::from(m.beam_velocity[2]) - b_dot(&u, &v)).abs() < 1e-6, "the exact three-beam solve: the true beam");
    }

    fn b_dot(u: &Vector3, v: &nalgebra::Vector3<f64>) -> f64 {
        u.x * v.x + u.y * v.y + u.z * v.z
    }

    #[test]
    fn a_withheld_sample_still_gives_a_message_with_the_beams_invalid() {
        let mut e = engine();
        let unit = geometry_unit_vectors(e.geometry()).unwrap();
        let out = step(&mut e, 0.0, [Some(0.1), None, None, None]);
        assert!(out.velocity.is_none());
        let m = completed_beams(Some(&out), Header::default(), &unit, &BeamExtras::default());
        assert!(!m.beam_velocities_valid);
        assert_eq!(m.beam_quality, [QUALITY_MEASURED, QUALITY_LOST, QUALITY_LOST, QUALITY_LOST]);
        assert!(m.beam_velocity[1].is_nan() && m.velocity.x.is_nan());
        assert_eq!(m.velocity_covar, [-1.0; 9]);
        let rejected = completed_beams(None, Header::default(), &unit, &BeamExtras::default());
        assert_eq!((rejected.num_good_beams, rejected.beam_quality), (0, [QUALITY_LOST; BEAMS]));
    }

    #[test]
    fn vectors_that_are_not_finite_unit_vectors_are_refused_with_the_beam_named() {
        let g = BeamGeometry::new(Default::default()).unwrap();
        let mut rows: [nalgebra::Vector3<f64>; BEAMS] = std::array::from_fn(|i| g.row(i));
        assert!(unit_vectors(rows).is_ok());
        rows[2] *= 1.01;
        let e = unit_vectors(rows).unwrap_err();
        assert_eq!(e.beam, 3);
        assert!(e.to_string().contains("output.beams_topic"), "{e}");
        rows[2] = nalgebra::Vector3::new(f64::NAN, 0.0, 1.0);
        assert_eq!(unit_vectors(rows).unwrap_err().beam, 3);
    }
}
