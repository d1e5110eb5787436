//! The node against real ROS 2: rclpy (Jazzy, Fast DDS, from PyPI) runs
//! `tests/peers/rclpy/rclpy_peer.py` against the built binary, one Rust test per
//! named check. `scripts/test.sh` builds the venv (`scripts/ros2_setup.sh`, with
//! the rosidl build of `msg/`) before entering the private network namespace;
//! the peer itself refuses to run when an interface other than `lo` is visible.
//! Without the venv these tests fail and say how to make it
//! (`DVL_GAPFILL_SKIP_ROS2=1` skips them on a machine without Python 3.11+).
//! Checks still open in issue #12 are the peer's KNOWN list: they pass here as
//! expected failures and fail once they start passing, so the list stays true.

use crate::common;

use std::path::Path;
use std::process::Command;

fn run_check(name: &str) {
    if std::env::var_os("DVL_GAPFILL_SKIP_ROS2").is_some() {
        eprintln!("{name}: skipped (DVL_GAPFILL_SKIP_ROS2 set)");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let env_sh = root.join("target/ros2-venv/env.sh");
    assert!(env_sh.exists(), "{} is missing: run `bash scripts/ros2_setup.sh` (outside the network namespace) first", env_sh.display());
    let peer = root.join("tests/peers/rclpy/rclpy_peer.py");
    let domain = common::unique_domain();
    let script = format!(
        ". '{}' && exec python '{}' --node '{}' --only {name} --domain {domain} --timeout 120",
        env_sh.display(),
        peer.display(),
        env!("CARGO_BIN_EXE_dvl_gapfill")
    );
    let out = Command::new("bash").args(["-c", &script]).env("ROS_LOCALHOST_ONLY", "1").output().expect("bash runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rclpy check {name} failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains(name), "the peer did not run {name}:\n{stdout}");
}

macro_rules! rclpy_checks {
    ($($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                run_check(stringify!($name));
            }
        )*
    };
}

rclpy_checks!(
    discovery_remapped,
    twist_sensor_data_qos,
    twist_reliable_qos,
    diagnostics,
    parameters_list,
    parameters_get,
    parameters_describe,
    fluid_pressure_depth,
    imu_attitude,
    dvl_beams_filled_twist,
    completed_beams,
    type_hashes,
    rosout_startup_line,
    no_stray_endpoints,
);
