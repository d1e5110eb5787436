//! `scripts/akit_to_bag.py` (issue #40's data path) pinned on a synthetic A-KIT trajectory
//! folder: 30 rows of a pitched, descending, turning motion written as `dvl.csv` / `gt.csv`,
//! converted by the script (Python, `rosbags`), then read back here and replayed through the
//! CLI with the Workhorse preset and depth on. The synthesized beams must be `y = A·v` of the
//! preset's geometry (so the replayed four-beam velocity is the `dvl.csv` velocity, in order,
//! at its stamps), every gt message must come before the DVL message of its stamp, and the
//! pressure, Imu (REP-103: ENU/FLU) and Odometry (NED) must carry the gt rows.

use std::path::{Path, PathBuf};
use std::process::Command;

use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::geometry_msgs::{TwistWithCovarianceStamped, Vector3};
use dvl_gapfill_msgs::sensor_msgs::FluidPressure;
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_tools::bag::read_bag;
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3 as V3};
use serde::Deserialize;

const N: usize = 30;
/// The converter's default epoch: 2022-06-08T00:00:00Z.
const EPOCH_NS: u64 = 1_654_646_400_000_000_000;
/// The A-KIT row spacing, s.
const DT: f64 = 1.0025062656641603;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[derive(Deserialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// `sensor_msgs/msg/Imu` (not one of the node's types; decoded by its CDR layout).
#[derive(Deserialize)]
#[allow(dead_code)]
struct Imu {
    header: Header,
    orientation: Quat,
    orientation_covariance: [f64; 9],
    angular_velocity: Vector3,
    angular_velocity_covariance: [f64; 9],
    linear_acceleration: Vector3,
    linear_acceleration_covariance: [f64; 9],
}

#[derive(Deserialize)]
struct Pose {
    position: Vector3,
    orientation: Quat,
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct PoseWithCovariance {
    pose: Pose,
    covariance: [[f64; 6]; 6],
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct TwistWithCovariance {
    linear: Vector3,
    angular: Vector3,
    covariance: [[f64; 6]; 6],
}

/// `nav_msgs/msg/Odometry`.
#[derive(Deserialize)]
#[allow(dead_code)]
struct Odometry {
    header: Header,
    child_frame_id: String,
    pose: PoseWithCovariance,
    twist: TwistWithCovariance,
}

/// One synthetic row: time, DVL body velocity (FRD), roll/pitch/yaw (NED), NED velocity, altitude.
struct Row {
    t: f64,
    v: V3<f64>,
    rpy: [f64; 3],
    v_ned: V3<f64>,
    alt: f64,
    ned: V3<f64>,
}

/// A pitched (nose down ~9°), descending, turning (0.05 rad/s) run with a varying velocity.
fn trajectory() -> Vec<Row> {
    let mut pos = V3::new(0.0, 0.0, 12.0);
    (0..N)
        .map(|k| {
            let kf = k as f64;
            let rpy = [0.03 * (0.4 * kf).sin(), -0.15 + 0.01 * (0.2 * kf).cos(), 0.3 + 0.05 * kf];
            let v = V3::new(1.8 + 0.01 * kf, 0.05 * (0.3 * kf).sin(), 0.02 + 0.01 * (0.7 * kf).cos());
            let v_ned = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]) * v;
            if k > 0 {
                pos += v_ned * DT;
            }
            Row { t: kf * DT, v, rpy, v_ned, alt: -pos.z, ned: V3::new(pos.x, pos.y, pos.z - 12.0) }
        })
        .collect()
}

/// Writes `rows` as an A-KIT folder (dvl.csv, gt.csv) into `dir`; lat/lon from the NED offsets
/// (the inverse of the converter's flat-earth step, so the positions come back to ~1e-6 m).
fn write_folder(dir: &Path, rows: &[Row]) {
    let (lat0, lon0) = (0.5733_f64, 0.6090_f64);
    // WGS-84 radii at lat0, as the converter uses them
    let (a, e2) = (6378137.0_f64, 6.69437999014e-3_f64);
    let s2 = lat0.sin().powi(2);
    let r_n = a / (1.0 - e2 * s2).sqrt();
    let r_m = r_n * (1.0 - e2) / (1.0 - e2 * s2);
    let alt0 = rows[0].alt;
    let mut dvl = String::from("Time [s],DVL X [m/s],DVL Y [m/s],DVL Z [m/s]\n");
    let mut gt = String::from(
        "Time [s],Longitude [rad],Latitude [rad],Altitude [m],V North [m/s],V East [m/s],V Down [m/s],Roll [rad],Pitch [rad],Yaw [rad]\n",
    );
    for r in rows {
        dvl.push_str(&format!("{:?},{:?},{:?},{:?}\n", r.t, r.v.x, r.v.y, r.v.z));
        let lat = lat0 + r.ned.x / (r_m + alt0);
        let lon = lon0 + r.ned.y / ((r_n + alt0) * lat0.cos());
        gt.push_str(&format!(
            "{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
            r.t, lon, lat, r.alt, r.v_ned.x, r.v_ned.y, r.v_ned.z, r.rpy[0], r.rpy[1], r.rpy[2]
        ));
    }
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("dvl.csv"), dvl).unwrap();
    std::fs::write(dir.join("gt.csv"), gt).unwrap();
}

fn convert(folder: &Path, out: &Path) -> std::process::Output {
    Command::new("python3")
        .arg(repo().join("scripts/akit_to_bag.py"))
        .arg(folder)
        .arg(out)
        .output()
        .expect("python3 not found: install Python 3 and `python3 -m pip install rosbags==0.11.9 numpy` (scripts/test.sh does)")
}

fn stamp_ns(h: &Header) -> u64 {
    h.stamp.sec as u64 * 1_000_000_000 + h.stamp.nanosec as u64
}

fn rot(q: &Quat) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)).to_rotation_matrix().into_inner()
}

#[test]
fn an_akit_folder_converts_to_a_bag_whose_replay_is_the_dvl_velocity_with_depth_and_attitude_at_their_stamps() {
    let d = tempfile::tempdir().unwrap();
    let rows = trajectory();
    let folder = d.path().join("trajectoryX");
    write_folder(&folder, &rows);
    let bag_dir = d.path().join("bag");
    let out = convert(&folder, &bag_dir);
    assert!(out.status.success(), "akit_to_bag.py failed (is rosbags installed?): {}", String::from_utf8_lossy(&out.stderr));

    // the bag as written: per topic 30 messages at the rows' stamps, gt before the DVL message
    let bag = read_bag(&bag_dir).unwrap();
    let idx = |t: &str| bag.topic_index(t).unwrap_or_else(|| panic!("{t} missing"));
    let (beams, pressure, imu, odom) = (idx("/dvl/beams"), idx("/pressure"), idx("/imu/data"), idx("/ins/odometry"));
    assert_eq!(bag.topics[beams].type_name, "dvl_gapfill_msgs/msg/DvlBeams");
    assert_eq!(bag.topics[imu].type_name, "sensor_msgs/msg/Imu");
    assert_eq!(bag.topics[odom].type_name, "nav_msgs/msg/Odometry");
    assert_eq!(bag.messages.len(), 4 * N);
    let stamps: Vec<u64> = rows.iter().map(|r| EPOCH_NS + (r.t * 1e9).round() as u64).collect();
    for (k, chunk) in bag.messages.chunks(4).enumerate() {
        let topics: Vec<usize> = chunk.iter().map(|m| m.topic).collect();
        assert_eq!(topics[3], beams, "row {k}: the DVL message comes after the gt messages of its stamp");
        assert!(chunk.iter().all(|m| m.log_time_ns == stamps[k]), "row {k}: log times = the row's stamp");
    }
    // the beams: y = A·v in the Workhorse geometry, all valid, variance and range unknown
    let th = 30f64.to_radians();
    let a: Vec<V3<f64>> = [45.0f64, 135.0, 225.0, 315.0]
        .iter()
        .map(|p| V3::new(p.to_radians().cos() * th.sin(), p.to_radians().sin() * th.sin(), th.cos()))
        .collect();
    let dvl_msgs: Vec<DvlBeams> =
        bag.messages.iter().filter(|m| m.topic == beams).map(|m| dvl_gapfill_msgs::decode(&m.data).unwrap()).collect();
    for (k, (m, r)) in dvl_msgs.iter().zip(&rows).enumerate() {
        assert_eq!(stamp_ns(&m.header), stamps[k]);
        assert_eq!(m.header.frame_id, "dvl");
        for (i, (y, b)) in m.velocity.iter().zip(&a).enumerate() {
            assert!((y - b.dot(&r.v)).abs() < 1e-12, "row {k} beam {}: {y} vs {}", i + 1, b.dot(&r.v));
        }
        assert!(m.valid.iter().all(|v| *v) && m.velocity_variance.iter().all(|v| v.is_nan()) && m.range.iter().all(|v| v.is_nan()));
        assert!(m.altitude.is_nan());
    }
    // depth, attitude and the INS truth of each gt row
    let dec = |t: usize| bag.messages.iter().filter(move |m| m.topic == t).map(|m| &m.data[..]);
    let ned_to_enu = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let flu_to_frd = Matrix3::from_diagonal(&V3::new(1.0, -1.0, -1.0));
    for (k, ((p, i), o)) in dec(pressure).zip(dec(imu)).zip(dec(odom)).enumerate() {
        let (p, i, o): (FluidPressure, Imu, Odometry) =
            (dvl_gapfill_msgs::decode(p).unwrap(), dvl_gapfill_msgs::decode(i).unwrap(), dvl_gapfill_msgs::decode(o).unwrap());
        let r = &rows[k];
        let depth = (p.fluid_pressure - 101325.0) / (1025.0 * 9.80665);
        assert!((depth + r.alt).abs() < 1e-9, "row {k}: depth {depth} vs {}", -r.alt);
        assert_eq!(stamp_ns(&p.header), stamps[k]);
        let r_ned = Rotation3::from_euler_angles(r.rpy[0], r.rpy[1], r.rpy[2]).into_inner();
        let r_enu = ned_to_enu * r_ned * flu_to_frd;
        assert!((rot(&i.orientation) - r_enu).abs().max() < 1e-12, "row {k}: Imu orientation is body FLU -> ENU");
        assert!(i.orientation_covariance.iter().all(|c| *c == 0.0));
        assert_eq!((i.angular_velocity_covariance[0], i.linear_acceleration_covariance[0]), (-1.0, -1.0));
        assert_eq!(stamp_ns(&i.header), stamps[k]);
        assert!((rot(&o.pose.pose.orientation) - r_ned).abs().max() < 1e-12, "row {k}: Odometry orientation is body FRD -> NED");
        assert_eq!((o.header.frame_id.as_str(), o.child_frame_id.as_str()), ("ned", "base_link_frd"));
        let pos = V3::new(o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z);
        assert!((pos - r.ned).norm() < 1e-4, "row {k}: NED position {pos} vs {}", r.ned);
        let tw = &o.twist.linear;
        assert!((V3::new(tw.x, tw.y, tw.z) - r.v_ned).norm() < 1e-12);
        // the synthetic motion is what the data's README says of the real one: R·v_dvl = v_ned
        assert!((r_ned * r.v - r.v_ned).norm() < 1e-12);
    }

    // the replay with the Workhorse preset and depth on: 30 four-beam samples, the dvl.csv velocity
    let replayed = d.path().join("out.mcap");
    let st = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
        .args(["replay", bag_dir.to_str().unwrap(), "-o", replayed.to_str().unwrap(), "--quiet", "--config"])
        .arg(repo().join("config/presets/teledyne_workhorse.yaml"))
        .args(["--ros-args", "-p", "depth.source:=fluid_pressure"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains(&format!("replay: {N} samples (0 undecodable), {N} twists")), "{err}");
    assert!(err.contains(&format!("{N} depth messages")), "{err}");
    assert!(err.contains(&format!("patterns: full {N} (100.0 %)")), "{err}");
    let back = read_bag(&replayed).unwrap();
    let of = |t: &str| {
        let i = back.topic_index(t).unwrap_or_else(|| panic!("{t} missing in the replay"));
        back.messages.iter().filter(move |m| m.topic == i).map(|m| &m.data[..])
    };
    let statuses: Vec<GapFillStatus> = of("/dvl/gapfill_status").map(|b| dvl_gapfill_msgs::decode(b).unwrap()).collect();
    assert_eq!(statuses.len(), N);
    assert!(
        statuses.iter().all(|s| s.pattern == "full" && s.beam_source == [GapFillStatus::SOURCE_MEASURED; 4]),
        "all four beams measured"
    );
    let twists: Vec<TwistWithCovarianceStamped> = of("/dvl/twist").map(|b| dvl_gapfill_msgs::decode(b).unwrap()).collect();
    assert_eq!(twists.len(), N);
    for (k, (t, r)) in twists.iter().zip(&rows).enumerate() {
        assert_eq!(stamp_ns(&t.header), stamps[k], "row {k}: stamp");
        let l = &t.twist.twist.linear;
        let e = (V3::new(l.x, l.y, l.z) - r.v).abs().max();
        assert!(e < 1e-9, "row {k}: replayed velocity [{}, {}, {}] vs dvl.csv {} (error {e})", l.x, l.y, l.z, r.v);
    }
}

#[test]
fn a_bad_akit_folder_is_a_usage_error_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let rows = trajectory();
    let folder = d.path().join("t");
    write_folder(&folder, &rows);
    let dvl = folder.join("dvl.csv");
    let good = std::fs::read_to_string(&dvl).unwrap();
    let cases = [
        (good.replacen("DVL X [m/s]", "DVL U [m/s]", 1), "bad header"),
        (good.replacen("\n1.00", "\n1.00,7", 1), "columns, expected 4"),
        (good.replacen("\n1.00", "\nxyz", 1), "not a number"),
    ];
    for (k, (text, what)) in cases.iter().enumerate() {
        std::fs::write(&dvl, text).unwrap();
        let out = convert(&folder, &d.path().join(format!("bag{k}")));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("dvl.csv") && err.contains(what), "{what}: {err}");
    }
    std::fs::remove_file(&dvl).unwrap();
    let out = convert(&folder, &d.path().join("bagx"));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("dvl.csv: no such file"));
}
