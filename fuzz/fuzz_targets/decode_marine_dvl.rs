//! `marine_acoustic_msgs/Dvl`: CDR decode → conversion → node core.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = dvl_gapfill_msgs::decode::<dvl_gapfill_msgs::marine_acoustic_msgs::Dvl>(data) {
        let s = dvl_gapfill_ros::pipeline::convert::from_marine_dvl(&m).map_err(|e| e.to_string());
        common::through_node(s, &m.header);
    }
});
