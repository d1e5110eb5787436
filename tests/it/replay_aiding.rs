//! Replay with an attitude and a depth topic (#40): the attitude stamped late
//! (`attitude.time_offset_s`), so every ping waits for the attitude logged
//! after it; answers in stamp order, one per ping, each paired; bad aiding
//! messages counted by reason in the summary; the same through a masked
//! replay, whose other methods take the same aiding.

use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::geometry_msgs::Quaternion;
use dvl_gapfill_msgs::sensor_msgs::{FluidPressure, Imu};
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{encode, schema_text, RosMessage};
use dvl_gapfill_ros::params::{AttitudeSource, DepthSource, NodeConfig, RosEnv, WorldFrame};
use dvl_gapfill_tools::bag::{Bag, BagMessage, TopicInfo};
use dvl_gapfill_tools::replay::{replay, MaskSpec, ReplayOptions};
use nalgebra::{UnitQuaternion, Vector3};

const T0: f64 = 1000.0;
const PINGS: usize = 50;

fn hdr(t: f64) -> Header {
    Header::new(Time::from_secs_f64(t).unwrap(), "dvl")
}

fn topic<T: RosMessage>(name: &str) -> TopicInfo {
    TopicInfo {
        name: name.into(),
        type_name: T::ROS_TYPE.into(),
        serialization_format: "cdr".into(),
        schema: Some(schema_text::<T>()),
        offered_qos_profiles: String::new(),
    }
}

fn at(topic: usize, log_s: f64, data: Vec<u8>) -> BagMessage {
    BagMessage { topic, log_time_ns: (log_s * 1e9).round() as u64, data }
}

/// 5 Hz pings, a 50 Hz AHRS stamping 0.2 s late (logged 10 ms after its stamp)
/// with one NaN and one half-turn jump, and 10 Hz depth descending at 0.1 m/s.
fn bag() -> Bag {
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    let mut messages = Vec::new();
    for k in 0..PINGS {
        let t = T0 + 0.2 * k as f64;
        let velocity = g.beams_from_velocity(&Vector3::new(1.0, 0.1, 0.05 * (t - T0).sin()));
        let m = DvlBeams { header: hdr(t), velocity, valid: [true; 4], ..Default::default() };
        messages.push(at(0, t, encode(&m).unwrap()));
    }
    // the AHRS runs before the first ping (a ping does not wait for an attitude that has not started)
    for j in 0..(PINGS * 10 + 40) {
        let t = T0 - 0.5 + 0.02 * j as f64;
        let q = UnitQuaternion::from_euler_angles(0.0, (5.0 * (t - T0).sin()).to_radians(), 0.3);
        let xyzw = match j {
            100 => [f64::NAN, 0.0, 0.0, 1.0],
            // a half turn about x from the attitude of the moment: a jump of 180 deg in 20 ms
            200 => {
                let flipped = q * UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
                [flipped.i, flipped.j, flipped.k, flipped.w]
            }
            _ => [q.i, q.j, q.k, q.w],
        };
        let [x, y, z, w] = xyzw;
        let m = Imu { header: hdr(t + 0.2), orientation: Quaternion { x, y, z, w }, ..Imu::default() };
        messages.push(at(1, t + 0.21, encode(&m).unwrap()));
    }
    for j in 0..(PINGS * 2 + 10) {
        let t = T0 - 0.3 + 0.1 * j as f64;
        let depth = 20.0 + 0.1 * (t - T0);
        let m = FluidPressure { header: hdr(t), fluid_pressure: 101_325.0 + 1025.0 * 9.80665 * depth, variance: 0.0 };
        messages.push(at(2, t + 0.02, encode(&m).unwrap()));
    }
    messages.sort_by_key(|m| m.log_time_ns);
    Bag { topics: vec![topic::<DvlBeams>("/dvl/beams"), topic::<Imu>("/imu/data"), topic::<FluidPressure>("/pressure")], messages }
}

fn options(mask: Option<&str>) -> ReplayOptions {
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    cfg.model_dir = None;
    cfg.engine.sample_period_s = 0.2;
    cfg.attitude.source = AttitudeSource::Imu;
    cfg.attitude.world_frame = WorldFrame::Ned;
    cfg.attitude.time_offset_s = 0.2;
    cfg.depth.source = DepthSource::FluidPressure;
    let mut o = ReplayOptions::new(cfg);
    o.keep_records = true;
    o.mask = mask.map(|m| MaskSpec::parse(m).unwrap());
    o
}

#[test]
fn every_ping_waits_for_its_late_attitude_and_is_answered_in_order_with_it() {
    let bag = bag();
    for mask in [None, Some("random:0.3")] {
        let r = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &options(mask)).unwrap();
        let stamps: Vec<f64> = r.records.iter().map(|x| x.stamp).collect();
        assert_eq!(stamps.len(), PINGS, "{mask:?}");
        assert!(stamps.windows(2).all(|w| w[0] < w[1]), "{mask:?}: {stamps:?}");
        let s = &r.summary;
        assert_eq!(s.attitude_msgs, PINGS * 10 + 40);
        assert_eq!((s.aiding.attitude_refused.not_finite, s.aiding.attitude_refused.jumping), (1, 1), "{:?}", s.aiding);
        assert_eq!(s.aiding.attitude_missing, 0, "every ping paired: {:?}", s.aiding);
        assert!(s.aiding.held_for_aiding >= PINGS as u64 - 1, "{:?}", s.aiding);
        // the window [t - 0.2, t] of the first ping starts before the first depth is bracketed
        assert!(s.aiding.depth_rate_missing <= 1, "{:?}", s.aiding);
        assert!(
            s.text().contains("aiding: 540 attitude messages, refused not finite 1, non-unit 0, not increasing 0, jumping 1"),
            "{}",
            s.text()
        );
    }
}
