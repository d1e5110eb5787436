//! Masked replay with an attitude dead-reckons every method through the
//! masked stretches (`replay --json`'s `dead_reckoning`, the report's table
//! and `dead_reckoning.png`): on a generated bag of 1 Hz noise-free pings and
//! a `sensor_msgs/Imu` attitude turning slowly at a fixed pitch, the unmasked
//! run's track is the simulator's true velocity rotated and integrated, one
//! missing beam (exactly solvable) leaves no error, two missing beams leave
//! some, and without an attitude source nothing is added.

use std::path::PathBuf;

use nalgebra::{UnitQuaternion, Vector2};

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::geometry_msgs::{Quaternion, Vector3};
use dvl_gapfill_msgs::sensor_msgs::Imu;
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{encode, schema_text, RosMessage};
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_ros::pipeline::attitude::WorldFrame;
use dvl_gapfill_ros::pipeline::AttitudeSource;
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};
use dvl_gapfill_tools::bag::{Bag, BagMessage, TopicInfo};
use dvl_gapfill_tools::replay::{pings_bag, replay, MaskSpec, ReplayOptions, ReplayOutput};
use dvl_gapfill_tools::report::{self, write_report};

const PITCH_DEG: f64 = 5.0;
const YAW_RATE_DPS: f64 = 0.5;

fn pings(n: usize) -> Vec<SimPing> {
    let cfg = SimConfig {
        seed: 11,
        rate_hz: 1.0,
        beam_noise_mps: 0.0,
        single_dropout_prob: 0.0,
        outage_rate_per_s: 0.0,
        start_stamp: 1000.0,
        ..SimConfig::default()
    };
    Simulator::new(cfg, BeamGeometry::new(Default::default()).unwrap()).take_pings(n)
}

/// The attitude (FRD body = DVL frame to NED) at `t_s` since the start.
fn attitude(t_s: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(0.0, PITCH_DEG.to_radians(), (20.0 + YAW_RATE_DPS * t_s).to_radians())
}

/// `pings` as DvlBeams plus an Imu (NED/FRD) at every ping's stamp, written before the ping.
fn bag_with_attitude(pings: &[SimPing]) -> Bag {
    let mut bag = pings_bag(pings, "/dvl/beams").unwrap();
    bag.topics.push(TopicInfo {
        name: "/imu/data".into(),
        type_name: Imu::ROS_TYPE.into(),
        serialization_format: "cdr".into(),
        schema: Some(schema_text::<Imu>()),
        offered_qos_profiles: String::new(),
    });
    let t0 = pings[0].stamp;
    let mut messages = Vec::new();
    for (p, dvl) in pings.iter().zip(std::mem::take(&mut bag.messages)) {
        let q = attitude(p.stamp - t0);
        let c = q.coords;
        let imu = Imu {
            header: Header { stamp: Time::from_secs_f64(p.stamp).unwrap(), frame_id: "base_link".into() },
            orientation: Quaternion { x: c.x, y: c.y, z: c.z, w: c.w },
            orientation_covariance: [0.0; 9],
            angular_velocity: Vector3::default(),
            angular_velocity_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            linear_acceleration: Vector3::default(),
            linear_acceleration_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        };
        messages.push(BagMessage { topic: 1, log_time_ns: dvl.log_time_ns, data: encode(&imu).unwrap() });
        messages.push(dvl);
    }
    bag.messages = messages;
    bag
}

fn config(with_attitude: bool) -> NodeConfig {
    let mut c = NodeConfig::defaults(&RosEnv::default()).unwrap();
    c.model_dir = Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models"));
    if with_attitude {
        c.attitude.source = AttitudeSource::Imu;
        c.attitude.world_frame = WorldFrame::Ned;
    }
    c
}

fn run(bag: &Bag, with_attitude: bool, mask: &str) -> (ReplayOutput, ReplayOptions) {
    let mut o = ReplayOptions::new(config(with_attitude));
    o.mask = Some(MaskSpec::parse(mask).unwrap());
    o.bag_name = "dead_reckoning".into();
    (replay::<std::io::Cursor<Vec<u8>>>(bag, None, &o).unwrap(), o)
}

#[test]
fn masked_stretches_are_dead_reckoned_against_the_unmasked_run() {
    let pings = pings(400);
    let bag = bag_with_attitude(&pings);
    let t0 = pings[0].stamp;
    // one missing beam is solved exactly: no method that reproduces the three beams drifts
    let (exact, _) = run(&bag, true, "outage:10s:every=60s:pattern=m1");
    let dr = exact.dead_reckoning.as_ref().expect("dead reckoning with an attitude");
    assert_eq!(dr.stretches.len(), 6, "{:?}", dr.stretches);
    for s in &dr.stretches {
        assert!(s.complete && s.without_attitude == 0 && s.pings == 10, "{s:?}");
        assert!((s.end_s - s.start_s - 10.0).abs() < 1e-6);
        // the truth's track: the simulator's velocity rotated by the attitude, each held one second
        let mut want = Vector2::zeros();
        for p in pings.iter().filter(|p| p.stamp >= s.start_s - 1e-6 && p.stamp < s.end_s - 1e-6) {
            let ned = attitude(p.stamp - t0).transform_vector(&p.velocity);
            want += Vector2::new(ned.x, ned.y);
        }
        assert!((s.displacement_m - want.norm()).abs() < 1e-6, "{} vs {}", s.displacement_m, want.norm());
        assert!(s.distance_m >= s.displacement_m - 1e-9 && s.distance_m > 2.0, "{s:?}");
        for m in ["hold", "adaptive_hold", "model", "state_space"] {
            let e = s.methods.iter().find(|e| e.method == m).unwrap();
            assert!(e.end_error_m < 1e-6, "{m}: {e:?}");
        }
    }
    // two missing beams: every method drifts somewhat, and the figures agree with each other
    let (two, o) = run(&bag, true, "outage:10s:every=60s:pattern=m12");
    let dr = two.dead_reckoning.as_ref().unwrap();
    let hold = dr.summary_of("hold").unwrap();
    assert_eq!(hold.stretches, 6);
    assert!(hold.rms_m > 1e-4 && hold.rms_m.is_finite() && hold.max_m >= hold.rms_m && hold.rms_m >= hold.mean_m);
    for s in dr.scored() {
        for e in &s.methods {
            let pct = e.end_error_pct.unwrap();
            assert!((pct - 100.0 * e.end_error_m / s.distance_m).abs() < 1e-9);
        }
    }
    assert_eq!(dr.primary, "model");
    let dir = tempfile::tempdir().unwrap();
    let files = write_report(dir.path(), &two, &o).unwrap();
    assert!(files.iter().any(|f| f.ends_with("dead_reckoning.png")), "{files:?}");
    let png = std::fs::read(dir.path().join("dead_reckoning.png")).unwrap();
    let (w, h) = (u32::from_be_bytes([png[16], png[17], png[18], png[19]]), u32::from_be_bytes([png[20], png[21], png[22], png[23]]));
    assert_eq!((w, h), report::DEAD_RECKONING_PNG);
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for s in ["## Dead reckoning through the masked stretches", "| **model** (published) | 6 |", "dead_reckoning.png"] {
        assert!(md.contains(s), "report.md lacks {s}:\n{md}");
    }
}

#[test]
fn without_an_attitude_source_nothing_is_added() {
    let pings = pings(200);
    let bag = bag_with_attitude(&pings);
    let (out, o) = run(&bag, false, "outage:10s:every=60s:pattern=m12");
    assert!(out.dead_reckoning.is_none());
    assert!(!out.rows.is_empty());
    let dir = tempfile::tempdir().unwrap();
    let files = write_report(dir.path(), &out, &o).unwrap();
    assert!(!files.iter().any(|f| f.ends_with("dead_reckoning.png")));
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(md.contains("no attitude: no dead reckoning"), "{md}");
}
