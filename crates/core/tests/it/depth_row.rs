//! The depth-rate row through the engine's step (`dvl_gapfill_core::vertical`):
//! a diving, pitching vehicle whose depth rate and attitude come with every
//! ping. Once the row's noise is learnt and the self-scoring has tried it, the
//! masked pings' fills use it and are closer to the truth than without it;
//! without depth or attitude nothing changes, bit for bit.

use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, StepOutput};
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::vertical::{down_in_dvl, DepthRowUse};
use nalgebra::{UnitQuaternion, Vector3};

/// The vehicle at `t`: velocity (DVL frame), m/s, and attitude (DVL → NED).
fn vehicle(t: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let v = Vector3::new(1.6 + 0.2 * (0.07 * t).sin(), 0.25 * (0.2 * t).sin(), 0.35 * (0.3 * t).cos());
    let q = UnitQuaternion::from_euler_angles(0.05 * (0.13 * t).sin(), 0.3 * (0.05 * t).sin(), 0.02 * t);
    (v, q)
}

/// A deterministic wobble of about 1 cm/s: the depth rate's noise.
fn wobble(k: usize) -> f64 {
    0.01 * ((k as f64 * 12.9898).sin() * 43_758.545).fract().mul_add(2.0, -1.0)
}

/// Runs 400 pings at 1 Hz, every third with beams 1 and 2 hidden; `aided`
/// gives the pings depth rate and attitude. The outputs of the masked pings.
fn run(aided: bool) -> Vec<(StepOutput, Vector3<f64>)> {
    let config = EngineConfig::default();
    let g = BeamGeometry::new(config.geometry.clone()).unwrap();
    let mut e = Engine::new(config, ModelBank::empty()).unwrap();
    let hidden = Pattern::from_bits(0b0011).unwrap();
    let mut out = Vec::new();
    for k in 0..400 {
        let t = k as f64;
        let (v, q) = vehicle(t);
        let beams: [Option<f64>; BEAMS] = std::array::from_fn(|i| Some(g.row(i).dot(&v)));
        let mut s = DvlSample::new(t, beams);
        if aided {
            s.dvl_to_ned = Some(q);
            s.depth_rate_mps = Some(down_in_dvl(&q).dot(&v) + wobble(k));
        }
        let masked = k % 3 == 2;
        let o = e.step(&if masked { s.masked(hidden) } else { s }).unwrap();
        if masked {
            out.push((o, v));
        }
    }
    out
}

fn rms(outs: &[(StepOutput, Vector3<f64>)]) -> f64 {
    let sq: f64 = outs.iter().map(|(o, v)| (o.velocity.unwrap() - v).norm_squared()).sum();
    (sq / outs.len() as f64).sqrt()
}

#[test]
fn with_depth_and_attitude_the_masked_fills_use_the_row_once_learnt_and_are_closer() {
    let (plain, aided) = (run(false), run(true));
    let late = |o: &[(StepOutput, Vector3<f64>)]| o[60..].to_vec();
    let used = late(&aided).iter().filter(|(o, _)| o.depth_row == DepthRowUse::Used).count();
    assert!(used > late(&aided).len() * 9 / 10, "used on {used} of {} late pings", late(&aided).len());
    assert!(aided[..5].iter().all(|(o, _)| o.depth_row == DepthRowUse::NotLearnt), "not before its noise is learnt");
    assert!(plain.iter().all(|(o, _)| o.depth_row == DepthRowUse::NoDepth));
    let (without, with) = (rms(&late(&plain)), rms(&late(&aided)));
    assert!(with < 0.8 * without, "open error {without:.4} → {with:.4} m/s");
}

#[test]
fn without_depth_or_attitude_the_outputs_are_bit_for_bit_those_without_the_row() {
    let mut config = EngineConfig::default();
    config.depth_row.enabled = false;
    let g = BeamGeometry::new(config.geometry.clone()).unwrap();
    let mut off = Engine::new(config, ModelBank::empty()).unwrap();
    let mut on = Engine::new(EngineConfig::default(), ModelBank::empty()).unwrap();
    for k in 0..200 {
        let (v, q) = vehicle(k as f64);
        let beams: [Option<f64>; BEAMS] = std::array::from_fn(|i| Some(g.row(i).dot(&v)));
        // attitude alone, no depth: the row cannot be used
        let s = DvlSample { dvl_to_ned: Some(q), ..DvlSample::new(k as f64, beams) };
        let s = if k % 3 == 2 { s.masked(Pattern::from_bits(0b0011).unwrap()) } else { s };
        let (a, b) = (off.step(&s).unwrap(), on.step(&s).unwrap());
        assert_eq!(
            (a.velocity, a.covariance, a.beams.map(f64::to_bits)),
            (b.velocity, b.covariance, b.beams.map(f64::to_bits)),
            "ping {k}"
        );
    }
}
