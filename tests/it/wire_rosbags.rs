//! Independent wire check against `rosbags` (a Python ROS 2 bag library with
//! its own CDR implementation): for every message type,
//! 1. Python serializes a sample → Rust decodes it with
//!    [`dvl_gapfill_msgs::decode`] and compares every field with the same
//!    sample built here (values duplicated on purpose in
//!    `tests/peers/rosbags_wire.py`);
//! 2. Rust encodes the sample → Python decodes it, compares every field, and
//!    compares the bytes with its own serialization (must be identical);
//! 3. Rust's bag-schema text ([`schema_text`]) of each type is parsed by
//!    rosbags and must equal rosbags' definition of every type in it.
//!
//! Needs `python3` with `rosbags` (`pip install rosbags`); fails, not skips,
//! when it is missing.

use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::Command;

use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::dvl_msgs::{self, DvlBeam};
use dvl_gapfill_msgs::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion};
use dvl_gapfill_msgs::geometry_msgs::{Twist, TwistWithCovariance, TwistWithCovarianceStamped, Vector3};
use dvl_gapfill_msgs::marine_acoustic_msgs;
use dvl_gapfill_msgs::nav_msgs::Odometry;
use dvl_gapfill_msgs::sensor_msgs::{FluidPressure, Imu};
use dvl_gapfill_msgs::std_msgs::{Float64, Header};
use dvl_gapfill_msgs::{decode, encode, schema_text, RosMessage};

const NAN: f64 = f64::NAN;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn python(args: &[&str]) -> String {
    let script = repo().join("tests/peers/rosbags_wire.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg("--repo")
        .arg(repo())
        .args(args)
        .output()
        .expect("could not run python3: the rosbags wire check needs python3 with `pip install rosbags`");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(2) || stderr.contains("not importable") {
        panic!("rosbags is not importable by python3: run `pip install rosbags`\n{stderr}");
    }
    assert!(out.status.success(), "rosbags_wire.py {args:?} failed:\n{stdout}\n{stderr}");
    stdout
}

fn hdr(sec: i32, nanosec: u32, frame: &str) -> Header {
    Header::new(Time { sec, nanosec }, frame)
}

fn twist() -> Twist {
    Twist { linear: Vector3::new(1.0, 2.0, 3.0), angular: Vector3::new(-0.125, 0.25, -0.5) }
}

fn twist_cov() -> TwistWithCovariance {
    let mut covariance = [0.0; 36];
    for (i, c) in covariance.iter_mut().enumerate() {
        *c = i as f64 * 0.5 - 3.0;
    }
    TwistWithCovariance { twist: twist(), covariance }
}

fn status() -> DiagnosticStatus {
    DiagnosticStatus {
        level: DiagnosticStatus::WARN,
        name: "dvl_gapfill: fill".into(),
        message: "hold".into(),
        hardware_id: "a50".into(),
        values: vec![KeyValue::new("pattern", "m12"), KeyValue::new("outage_age", "2.5")],
    }
}

fn wl_beams() -> Vec<DvlBeam> {
    let b = |id, velocity, distance, rssi, nsd, valid| DvlBeam { id, velocity, distance, rssi, nsd, valid };
    vec![
        b(3, -0.4, 3.5, -30.5, -88.25, true),
        b(1, 0.0, -1.0, -90.0, -88.0, true),
        b(0, 0.1, 3.25, -31.0, -89.0, true),
        b(2, 0.3, 3.75, -29.0, -87.5, false),
    ]
}

fn v(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3::new(x, y, z)
}

/// One sample of one type: decode Python's bytes and compare, write ours.
struct Case<'a> {
    dir: &'a Path,
    checked: Vec<String>,
}

impl Case<'_> {
    fn check<T: RosMessage + Debug>(&mut self, name: &str, expected: T) {
        let py = std::fs::read(self.dir.join("py").join(format!("{name}.cdr")))
            .unwrap_or_else(|e| panic!("{name}: rosbags did not write its sample: {e}"));
        let decoded: T = decode(&py).unwrap_or_else(|e| panic!("{name} ({}): decoding rosbags bytes: {e}", T::ROS_TYPE));
        // Debug formatting compares every field and treats NaN == NaN.
        assert_eq!(format!("{decoded:?}"), format!("{expected:?}"), "{name} ({}): rosbags → Rust", T::ROS_TYPE);
        let ours = encode(&expected).unwrap();
        std::fs::write(self.dir.join("rs").join(format!("{name}.cdr")), &ours).unwrap();
        let schema = self.dir.join("schemas").join(format!("{}.msg", T::ROS_TYPE.replace('/', "__")));
        std::fs::write(schema, schema_text::<T>()).unwrap();
        self.checked.push(name.to_string());
    }
}

#[test]
fn rosbags_and_rust_agree_on_every_message() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::create_dir_all(dir.join("rs")).unwrap();
    std::fs::create_dir_all(dir.join("schemas")).unwrap();
    python(&["write", dir.to_str().unwrap()]);

    let mut c = Case { dir, checked: vec![] };
    c.check("time", Time { sec: -3, nanosec: 999_999_999 });
    c.check("header", hdr(1_700_000_000, 123_456_789, "odd_len"));
    c.check("float64", Float64 { data: -12.75 });
    c.check("vector3", v(1.0, -2.0, 3.5));
    c.check("twist", twist());
    c.check("twist_with_covariance", twist_cov());
    c.check("twist_with_covariance_stamped", TwistWithCovarianceStamped { header: hdr(5, 6, "base_link"), twist: twist_cov() });
    c.check("fluid_pressure", FluidPressure { header: hdr(3, 4, "p"), fluid_pressure: 201_325.0, variance: 25.0 });
    c.check(
        "imu",
        Imu {
            header: hdr(7, 8, "imu"),
            orientation: Quaternion { x: 0.125, y: -0.25, z: 0.5, w: 0.8 },
            orientation_covariance: std::array::from_fn(|k| k as f64 * 0.5),
            angular_velocity: v(0.01, 0.02, 0.03),
            angular_velocity_covariance: [-1.0; 9],
            linear_acceleration: v(0.0, 0.0, 9.81),
            linear_acceleration_covariance: [2.0; 9],
        },
    );
    c.check(
        "odometry",
        Odometry {
            header: hdr(1, 2, "odom"),
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: Pose { position: Point { x: 1.5, y: -2.5, z: 30.0 }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 } },
                covariance: std::array::from_fn(|k| k as f64 * 0.25),
            },
            twist: twist_cov(),
        },
    );
    c.check("key_value", KeyValue::new("k", "value"));
    c.check("diagnostic_status", status());
    let stale = DiagnosticStatus { level: DiagnosticStatus::STALE, name: "x".into(), ..DiagnosticStatus::default() };
    c.check("diagnostic_array", DiagnosticArray { header: hdr(1, 1, ""), status: vec![status(), stale] });
    c.check(
        "dvl_beams",
        DvlBeams {
            header: hdr(100, 250_000_000, "dvl"),
            velocity: [0.1, -0.2, 0.3, -0.4],
            valid: [true, false, true, true],
            range: [5.0, NAN, 5.2, 5.3],
            velocity_variance: [1e-4, 0.0, -1.0, 4e-4],
            altitude: 4.5,
        },
    );
    c.check(
        "gap_fill_status",
        GapFillStatus {
            header: hdr(10, 20, "dvl"),
            pattern: "m12".into(),
            beam_source: [
                GapFillStatus::SOURCE_FILLED,
                GapFillStatus::SOURCE_FILLED,
                GapFillStatus::SOURCE_MEASURED,
                GapFillStatus::SOURCE_LOST,
            ],
            fill: "model".into(),
            model_id: "m12-v3".into(),
            outage_age: 1.5,
            error_velocity: NAN,
            state: GapFillStatus::STATE_FILLED_MODEL,
            reason: String::new(),
            exclusion: "residual".into(),
            method: "adaptive_hold".into(),
            method_is_prior: true,
            outage_guard: false,
            covariance_scale: 1.25,
            score_evidence: 42.5,
            score_rms: 0.0125,
            hold_rms: NAN,
            beam_covariance: std::array::from_fn(|k| k as f64 * 1e-6),
            depth_row: "no_attitude".into(),
        },
    );
    c.check(
        "marine_dvl",
        marine_acoustic_msgs::Dvl {
            header: hdr(9, 1, "dvl"),
            velocity_mode: marine_acoustic_msgs::Dvl::DVL_MODE_BOTTOM,
            dvl_type: marine_acoustic_msgs::Dvl::DVL_TYPE_PISTON,
            velocity: v(1.0, 0.0, 0.125),
            velocity_covar: [-1.0; 9],
            altitude: 10.0,
            course_gnd: 0.0,
            speed_gnd: 1.0,
            num_good_beams: 3,
            sound_speed: 1500.5,
            beam_ranges_valid: true,
            beam_velocities_valid: true,
            beam_unit_vec: [v(0.5, 0.0, 0.875), v(-0.5, 0.0, 0.875), v(0.0, 0.5, 0.875), v(0.0, -0.5, 0.875)],
            range: [11.0, 11.5, NAN, 12.5],
            range_covar: [0.015625; 4],
            beam_quality: [100.0, 90.0, 0.0, 80.0],
            beam_velocity: [0.5, -0.5, 0.25, -0.25],
            beam_velocity_covar: [0.0009765625, -1.0, 0.00390625, 0.0],
        },
    );
    c.check("wl_dvl_beam", wl_beams()[0].clone());
    c.check(
        "wl_dvl",
        dvl_msgs::Dvl {
            header: hdr(7, 5, "dvl_a50"),
            time: 12.5,
            velocity: v(0.4, -0.2, 0.1),
            fom: 0.002,
            covariance: vec![1e-5, 0.0, 0.0, 0.0, 1e-5, 0.0, 0.0, 0.0, 4e-5],
            altitude: 3.4,
            beams: wl_beams(),
            velocity_valid: true,
            status: 0,
            time_of_validity: 1_700_000_000_000_000,
            time_of_transmission: 1_700_000_000_050_000,
            form: "json_v3.1".into(),
        },
    );

    // Every sample Python has, Rust checked (no type silently left out).
    let mut names: Vec<String> = python(&["names"]).lines().map(str::to_string).collect();
    names.sort();
    let mut checked = c.checked.clone();
    checked.sort();
    assert_eq!(checked, names, "Rust and Python sample lists differ");

    let report = python(&["check", dir.to_str().unwrap()]);
    println!("{report}");
    assert!(report.contains(&format!("{n}/{n} message types match", n = names.len())), "{report}");

    // The bag-schema texts (`RosMessage::MSG_TEXT` + dependencies) describe
    // the same types as rosbags' own definitions.
    let schemas = python(&["schemas", dir.to_str().unwrap()]);
    println!("{schemas}");
    assert!(schemas.contains(&format!("{n}/{n} schemas match", n = names.len())), "{schemas}");
}
