//! The live geometry check: a node configured with a rotated, sign-flipped or
//! wrong-tilt preset, fed Water Linked messages (beams and the DVL's own
//! velocity) simulated with the true A50 geometry, raises ERROR in
//! `/diagnostics` within 50 full pings naming the fitted geometry; with the
//! right preset it stays quiet. Simulated data only (beam noise 3 mm/s).

use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_msgs::dvl_msgs::{self, DvlBeam};
use dvl_gapfill_msgs::fixtures;
use dvl_gapfill_ros::params::{InputType, NodeConfig, RosEnv};
use dvl_gapfill_ros::pipeline::{build_engine, decode_input, level, NodeCore};
use nalgebra::Vector3;
use rand::{rngs::StdRng, SeedableRng};
use rand_distr::{Distribution, Normal};

fn a50() -> GeometryConfig {
    GeometryConfig { tilt_deg: 22.5, azimuths_deg: [135.0, 225.0, 315.0, 45.0], signs: [1.0; 4] }
}

/// A manoeuvring vehicle at 10 Hz: surge, sway and heave all vary (the check
/// needs motion along all three axes), beams from `truth` with 3 mm/s noise.
fn pings(truth: &GeometryConfig, n: usize) -> Vec<dvl_msgs::Dvl> {
    let g = BeamGeometry::new(truth.clone()).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let noise = Normal::new(0.0, 0.003).unwrap();
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.1;
            let v = Vector3::new(0.8 + 0.4 * (0.9 * t).sin(), 0.3 * (1.3 * t).cos(), 0.15 * (2.1 * t).sin());
            let beams: Vec<DvlBeam> =
                (0..4).map(|i| fixtures::wl_beam(i as i64, g.row(i).dot(&v) + noise.sample(&mut rng), true)).collect();
            let mut m = fixtures::wl_dvl(beams);
            m.header = fixtures::hdr(100 + k as i32 / 10, (k % 10) as u32 * 100_000_000, "dvl");
            m.velocity = dvl_gapfill_msgs::geometry_msgs::Vector3::new(v.x, v.y, v.z);
            m
        })
        .collect()
}

/// Diagnostics level, message and geometry-check value after `n` full pings
/// of an A50 through a node configured with `configured`.
fn run(configured: GeometryConfig, n: usize) -> (u8, String, String) {
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    cfg.input_type = InputType::WaterLinkedDvl;
    cfg.model_dir = None;
    cfg.engine.geometry = configured;
    let mut core = NodeCore::new(build_engine(&cfg).unwrap(), cfg);
    for m in pings(&a50(), n) {
        let bytes = dvl_gapfill_msgs::encode(&m).unwrap();
        core.on_decoded(decode_input(InputType::WaterLinkedDvl, &bytes).unwrap());
    }
    let d = core.diagnostics(Some(0.0));
    let st = &d.status[0];
    let check = st.values.iter().find(|kv| kv.key == "geometry check").map(|kv| kv.value.clone()).unwrap_or_default();
    (st.level, st.message.clone(), check)
}

#[test]
fn right_preset_stays_quiet() {
    let (lvl, msg, check) = run(a50(), 300);
    assert!(lvl < level::ERROR, "{msg}");
    assert!(!msg.contains("geometry"), "{msg}");
    assert!(check.contains("consistent"), "{check}");
}

#[test]
fn rotated_preset_raises_error_within_50_pings_and_names_the_fit() {
    let rotated = GeometryConfig { azimuths_deg: [45.0, 135.0, 225.0, 315.0], ..a50() };
    let (lvl, msg, _) = run(rotated, 50);
    assert_eq!(lvl, level::ERROR, "{msg}");
    assert!(msg.contains("beam geometry does not match"), "{msg}");
    assert!(msg.contains("135") && msg.contains("225"), "names the fitted azimuths: {msg}");
}

#[test]
fn sign_flipped_beam_raises_error() {
    let flipped = GeometryConfig { signs: [1.0, -1.0, 1.0, 1.0], ..a50() };
    let (lvl, msg, _) = run(flipped, 50);
    assert_eq!(lvl, level::ERROR, "{msg}");
}

#[test]
fn wrong_tilt_raises_error() {
    let tilted = GeometryConfig { tilt_deg: 30.0, ..a50() };
    let (lvl, msg, _) = run(tilted, 50);
    assert_eq!(lvl, level::ERROR, "{msg}");
}
