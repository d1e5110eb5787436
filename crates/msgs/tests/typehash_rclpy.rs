//! Each message type's RIHS01 hash (from its `MSG_TEXT` and `DEPENDENCIES`)
//! against what rosidl generated and what rclpy + rmw_fastrtps (Jazzy)
//! reported at run time (tests/data/typehash_expected.json, from the
//! standalone typehash crate's fixtures).

use dvl_gapfill_msgs::{
    diagnostic_msgs, dvl_gapfill_msgs as g, geometry_msgs, marine_acoustic_msgs, sensor_msgs, std_msgs, typehash, RosMessage,
};

fn expected(name: &str) -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/typehash_expected.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v[name]["rclpy_runtime"].as_str().unwrap_or_else(|| panic!("{name}: no rclpy hash")).to_string()
}

fn check<T: RosMessage>() {
    assert_eq!(typehash::of::<T>().unwrap(), expected(T::ROS_TYPE), "{}", T::ROS_TYPE);
}

#[test]
fn message_hashes_are_rclpys() {
    check::<geometry_msgs::TwistWithCovarianceStamped>();
    check::<diagnostic_msgs::DiagnosticArray>();
    check::<sensor_msgs::FluidPressure>();
    check::<std_msgs::Float64>();
    check::<g::DvlBeams>();
    check::<g::GapFillStatus>();
    // the completed-beams output's type (rosidl-built from the verbatim Dvl.msg by scripts/ros2_setup.sh)
    check::<marine_acoustic_msgs::Dvl>();
}

#[test]
fn rcl_interfaces_hashes_are_rclpys() {
    for (name, text, deps) in [typehash::RCL_LOG, typehash::RCL_PARAMETER_EVENT] {
        assert_eq!(typehash::type_hash(name, text, deps.iter().copied()).unwrap(), expected(name), "{name}");
    }
}
