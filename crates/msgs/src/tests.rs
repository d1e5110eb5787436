//! Unit tests of the message layer.

use super::builtin_interfaces::Time;
use super::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use super::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use super::dvl_msgs::{self, DvlBeam};
use super::geometry_msgs::{Twist, TwistWithCovariance, TwistWithCovarianceStamped, Vector3};
use super::marine_acoustic_msgs;
use super::sensor_msgs::FluidPressure;
use super::std_msgs::{Float64, Header};
use super::*;
use crate::fixtures::*;

use std::fmt::Debug;

fn round_trip<T: RosMessage + PartialEq + Debug>(m: &T) {
    let bytes = encode(m).unwrap();
    assert_eq!(bytes[..4], ENCAPSULATION_CDR_LE, "{}", T::ROS_TYPE);
    let back: T = decode(&bytes).unwrap();
    assert_eq!(&back, m, "{} round trip", T::ROS_TYPE);
}

#[test]
fn round_trip_every_type() {
    round_trip(&Time { sec: -3, nanosec: 999_999_999 });
    round_trip(&hdr(1, 2, "odd_len"));
    round_trip(&Float64 { data: -12.75 });
    round_trip(&Vector3::new(1.0, -2.0, 3.5));
    let twist = Twist { linear: Vector3::new(1.0, 2.0, 3.0), angular: Vector3::new(-1.0, -2.0, -3.0) };
    round_trip(&twist);
    let mut covariance = [0.0; 36];
    for (i, c) in covariance.iter_mut().enumerate() {
        *c = i as f64 * 0.5 - 3.0;
    }
    let twc = TwistWithCovariance { twist, covariance };
    round_trip(&twc);
    round_trip(&TwistWithCovarianceStamped { header: hdr(5, 6, "base_link"), twist: twc });
    round_trip(&FluidPressure { header: hdr(3, 4, "p"), fluid_pressure: 201_325.0, variance: 25.0 });
    let kv = KeyValue::new("pattern", "m12");
    round_trip(&kv);
    let status = DiagnosticStatus {
        level: DiagnosticStatus::WARN,
        name: "dvl_gapfill: fill".into(),
        message: "hold".into(),
        hardware_id: "a50".into(),
        values: vec![kv.clone(), KeyValue::new("outage_age", "2.0")],
    };
    round_trip(&status);
    round_trip(&DiagnosticArray { header: hdr(1, 1, ""), status: vec![status.clone(), DiagnosticStatus::default()] });
    round_trip(&dvl_beams());
    round_trip(&GapFillStatus {
        header: hdr(10, 20, "dvl"),
        pattern: "m12".into(),
        beam_source: [GapFillStatus::SOURCE_FILLED, GapFillStatus::SOURCE_FILLED, 0, 0],
        fill: "model".into(),
        model_id: "m12-v3".into(),
        outage_age: 1.5,
        error_velocity: 0.01,
        state: GapFillStatus::STATE_FILLED_MODEL,
        reason: String::new(),
        exclusion: "residual".into(),
        method: "model".into(),
        method_is_prior: false,
        outage_guard: true,
        covariance_scale: 1.25,
        score_evidence: 120.0,
        score_rms: 0.012,
        hold_rms: 0.015,
        beam_covariance: std::array::from_fn(|k| k as f64 * 1e-6),
        depth_row: "uninformative".into(),
    });
    round_trip(&marine_dvl());
    round_trip(&wl_beam(2, 0.3, true));
    round_trip(&wl_dvl(four_wl_beams()));
}

#[test]
fn nan_survives_round_trip_bit_exact() {
    let mut m = dvl_beams();
    m.range = [f64::NAN; 4];
    m.altitude = f64::NAN;
    let back: DvlBeams = decode(&encode(&m).unwrap()).unwrap();
    assert!(back.altitude.is_nan());
    assert!(back.range.iter().all(|r| r.is_nan()));
    assert_eq!(back.velocity, m.velocity);
}

/// Hand-computed layout: encapsulation, int32 sec, uint32 nanosec, uint32
/// string length incl. NUL, the bytes, NUL; no trailing padding. (Identical
/// to what `rosbags` produces for the same header.)
#[test]
fn golden_header_bytes() {
    let bytes = encode(&hdr(1, 2, "ab")).unwrap();
    #[rustfmt::skip]
    let expected = [
        0x00, 0x01, 0x00, 0x00, // CDR_LE, options 0
        0x01, 0x00, 0x00, 0x00, // sec = 1
        0x02, 0x00, 0x00, 0x00, // nanosec = 2
        0x03, 0x00, 0x00, 0x00, // length 3 ("ab" + NUL)
        b'a', b'b', 0x00,
    ];
    assert_eq!(bytes, expected);
}

/// Alignment is relative to the end of the encapsulation header: after a
/// 2-byte string (body offset 14) the float64 is padded to body offset 16.
#[test]
fn golden_fluid_pressure_alignment() {
    let m = FluidPressure { header: hdr(1, 2, "a"), fluid_pressure: 1.0, variance: -2.0 };
    let bytes = encode(&m).unwrap();
    let mut expected = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0, b'a', 0, 0, 0];
    expected.extend_from_slice(&1.0f64.to_le_bytes());
    expected.extend_from_slice(&(-2.0f64).to_le_bytes());
    assert_eq!(bytes, expected);
}

#[test]
fn decodes_big_endian() {
    let mut be = vec![0x00, 0x00, 0x00, 0x00];
    be.extend_from_slice(&(-7i32).to_be_bytes());
    be.extend_from_slice(&9u32.to_be_bytes());
    be.extend_from_slice(&4u32.to_be_bytes());
    be.extend_from_slice(b"dvl\0");
    let h: Header = decode(&be).unwrap();
    assert_eq!(h, hdr(-7, 9, "dvl"));
}

#[test]
fn tolerates_dds_padding_but_not_more() {
    let mut bytes = encode(&hdr(1, 2, "ab")).unwrap();
    bytes.push(0); // pad 19 → 20 bytes
    assert_eq!(decode::<Header>(&bytes).unwrap(), hdr(1, 2, "ab"));
    bytes.extend_from_slice(&[0; 8]);
    assert!(matches!(decode::<Header>(&bytes), Err(MsgError::TrailingBytes { extra: 9 })));
}

#[test]
fn rejects_bad_envelopes() {
    assert!(matches!(decode::<Float64>(&[0, 1]), Err(MsgError::TooShort { len: 2 })));
    let mut xcdr2 = encode(&Float64 { data: 1.0 }).unwrap();
    xcdr2[1] = 0x07;
    assert!(matches!(decode::<Float64>(&xcdr2), Err(MsgError::UnsupportedEncapsulation([0x00, 0x07]))));
    let huge = vec![0u8; MAX_PAYLOAD_BYTES + 1];
    assert!(matches!(decode::<Float64>(&huge), Err(MsgError::TooLarge { .. })));
    let truncated = &encode(&Float64 { data: 1.0 }).unwrap()[..8];
    assert!(matches!(decode::<Float64>(truncated), Err(MsgError::Cdr(_))));
}

/// A Water Linked DVL message whose `beams` sequence declares 2³¹ elements
/// but carries one: must fail cleanly (no pre-allocation of 2³¹ × 48 bytes,
/// which would abort the test process).
#[test]
fn bounded_huge_beam_sequence() {
    let mut m = wl_dvl(vec![]);
    m.covariance.clear();
    let bytes = encode(&m).unwrap();
    // Body layout: header(4+4+4+"dvl_a50\0"=20) pad→24, time 24, velocity 32..56,
    // fom 56, covariance len 64, altitude pad→72, beams len at 80.
    let beams_len_at = 4 + 80;
    assert_eq!(bytes[beams_len_at..beams_len_at + 4], [0, 0, 0, 0], "layout assumption");
    let mut crafted = bytes[..beams_len_at].to_vec();
    crafted.extend_from_slice(&(1u32 << 31).to_le_bytes());
    // One real element (pad to 8, then 5 × 8 bytes + bool).
    crafted.extend_from_slice(&[0; 4]);
    crafted.extend_from_slice(&encode(&wl_beam(0, 0.1, true)).unwrap()[4..]);
    let start = std::time::Instant::now();
    let r = decode::<dvl_msgs::Dvl>(&crafted);
    assert!(matches!(r, Err(MsgError::Cdr(cdr_encoding::Error::Eof))), "{r:?}");
    assert!(start.elapsed() < std::time::Duration::from_secs(1));
}

#[test]
fn bounded_huge_string_length() {
    let mut bytes = encode(&hdr(1, 2, "ab")).unwrap();
    bytes[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(decode::<Header>(&bytes), Err(MsgError::Cdr(cdr_encoding::Error::Eof))));
}

#[test]
fn type_names() {
    assert_eq!(TwistWithCovarianceStamped::DDS_TYPE, "geometry_msgs::msg::dds_::TwistWithCovarianceStamped_");
    assert_eq!(TwistWithCovarianceStamped::ROS_TYPE, "geometry_msgs/msg/TwistWithCovarianceStamped");
    assert_eq!(dvl_msgs::Dvl::ROS_TYPE, "dvl_msgs/msg/DVL");
    assert_eq!(DvlBeam::DDS_TYPE, "dvl_msgs::msg::dds_::DVLBeam_");
    assert_eq!(DvlBeams::DDS_TYPE, "dvl_gapfill_msgs::msg::dds_::DvlBeams_");
    assert_eq!(marine_acoustic_msgs::Dvl::ROS_TYPE, "marine_acoustic_msgs/msg/Dvl");
    assert_eq!(DiagnosticArray::DDS_TYPE, "diagnostic_msgs::msg::dds_::DiagnosticArray_");
    assert!(GapFillStatus::MSG_TEXT.contains("uint8 STATE_WITHHELD=3"));
}

#[test]
fn schema_text_lists_dependencies() {
    let s = schema_text::<TwistWithCovarianceStamped>();
    assert!(s.starts_with("std_msgs/Header header\ngeometry_msgs/TwistWithCovariance twist\n"));
    for dep in
        ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3"]
    {
        assert_eq!(s.matches(&format!("\nMSG: {dep}\n")).count(), 1, "{dep}");
    }
    assert_eq!(schema_text::<Float64>(), "float64 data\n");
}

/// The `.msg` field lists (comments and constants stripped) match the serde
/// field order, checked through the CDR layout of a message whose fields all
/// differ: decoding the serialization must give the same value back, and the
/// field names in the .msg text must be in struct order.
#[test]
fn msg_text_field_order_matches_structs() {
    fn fields(text: &str) -> Vec<String> {
        text.lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty() && !l.contains('='))
            .map(|l| l.split_whitespace().nth(1).unwrap().to_string())
            .collect()
    }
    assert_eq!(fields(DvlBeams::MSG_TEXT), ["header", "velocity", "valid", "range", "velocity_variance", "altitude"]);
    assert_eq!(
        fields(GapFillStatus::MSG_TEXT),
        [
            "header",
            "pattern",
            "beam_source",
            "fill",
            "model_id",
            "outage_age",
            "error_velocity",
            "state",
            "reason",
            "exclusion",
            "method",
            "method_is_prior",
            "outage_guard",
            "covariance_scale",
            "score_evidence",
            "score_rms",
            "hold_rms",
            "beam_covariance",
            "depth_row"
        ]
    );
    assert_eq!(fields(DvlBeam::MSG_TEXT), ["id", "velocity", "distance", "rssi", "nsd", "valid"]);
    assert_eq!(
        fields(dvl_msgs::Dvl::MSG_TEXT),
        [
            "header",
            "time",
            "velocity",
            "fom",
            "covariance",
            "altitude",
            "beams",
            "velocity_valid",
            "status",
            "time_of_validity",
            "time_of_transmission",
            "form"
        ]
    );
    assert_eq!(
        fields(marine_acoustic_msgs::Dvl::MSG_TEXT),
        [
            "header",
            "velocity_mode",
            "dvl_type",
            "velocity",
            "velocity_covar",
            "altitude",
            "course_gnd",
            "speed_gnd",
            "num_good_beams",
            "sound_speed",
            "beam_ranges_valid",
            "beam_velocities_valid",
            "beam_unit_vec",
            "range",
            "range_covar",
            "beam_quality",
            "beam_velocity",
            "beam_velocity_covar"
        ]
    );
}

#[test]
fn time_seconds_helpers() {
    let t = Time { sec: 12, nanosec: 500_000_000 };
    assert_eq!(t.to_secs_f64(), 12.5);
    assert_eq!(Time::from_secs_f64(12.5), Some(t));
    assert_eq!(Time::from_secs_f64(-0.25), Some(Time { sec: -1, nanosec: 750_000_000 }));
    assert_eq!(Time::from_secs_f64(1.999_999_999_9), Some(Time { sec: 2, nanosec: 0 }));
    assert_eq!(Time::from_secs_f64(f64::NAN), None);
    assert_eq!(Time::from_secs_f64(f64::INFINITY), None);
    assert_eq!(Time::from_secs_f64(3e9), None);
    let s = 1_700_000_000.123_456;
    let back = Time::from_secs_f64(s).unwrap().to_secs_f64();
    assert!((back - s).abs() < 1e-6);
}

#[test]
fn attitude_message_types_round_trip_and_hash_as_rosidl_does() {
    use super::geometry_msgs::{PoseWithCovariance, Quaternion};
    use super::nav_msgs::Odometry;
    use super::sensor_msgs::Imu;
    let imu = Imu {
        header: hdr(7, 8, "imu"),
        orientation: Quaternion { x: 0.1, y: -0.2, z: 0.3, w: 0.9 },
        orientation_covariance: std::array::from_fn(|k| k as f64 * 0.5),
        angular_velocity: Vector3::new(0.01, 0.02, 0.03),
        angular_velocity_covariance: [-1.0; 9],
        linear_acceleration: Vector3::new(0.0, 0.0, 9.81),
        linear_acceleration_covariance: [2.0; 9],
    };
    round_trip(&imu);
    let mut odom = Odometry { header: hdr(1, 2, "odom"), child_frame_id: "base_link".into(), ..Odometry::default() };
    odom.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 };
    odom.pose.covariance[35] = 0.25;
    odom.twist.twist.linear = Vector3::new(1.0, 0.0, 0.0);
    round_trip(&odom);
    // sensor_msgs and geometry_msgs Jazzy (rosidl, share/<pkg>/msg/<Name>.json of the ROS 2 venv)
    assert_eq!(typehash::of::<Imu>().unwrap(), "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b");
    assert_eq!(typehash::of::<Quaternion>().unwrap(), "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684");
    assert_eq!(typehash::of::<PoseWithCovariance>().unwrap(), "RIHS01_9a7c0fd234b7f45c6098745ecccd773ca1085670e64107135397aee31c02e1bb");
    assert!(typehash::of::<Odometry>().unwrap().starts_with("RIHS01_"));
}
