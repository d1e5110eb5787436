//! Input bags built from other sources: a MissBeamNet CSV ([`csv_bag`]) or
//! simulated pings ([`pings_bag`]) as `DvlBeams` on one topic, so that the
//! replay reads them like a recording.

use std::path::Path;

use super::ReplayError;
use dvl_gapfill_core::geometry::BEAMS;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{encode, RosMessage};

use crate::bag::{Bag, BagMessage, TopicInfo};

/// An empty bag with one `DvlBeams` topic (schema embedded), room for `capacity` messages.
fn dvl_beams_bag(topic: &str, capacity: usize) -> Bag {
    Bag {
        topics: vec![TopicInfo {
            name: topic.to_string(),
            type_name: DvlBeams::ROS_TYPE.into(),
            serialization_format: "cdr".into(),
            schema: Some(dvl_gapfill_msgs::schema_text::<DvlBeams>()),
            offered_qos_profiles: String::new(),
        }],
        messages: Vec::with_capacity(capacity),
    }
}

/// A MissBeamNet CSV as a bag: `DvlBeams` on `topic` at 1 Hz, stamps `k·1 s`.
pub fn csv_bag(path: &Path, topic: &str) -> Result<Bag, ReplayError> {
    let rows = crate::data::load_csv(path)?;
    let mut bag = dvl_beams_bag(topic, rows.len());
    for (k, r) in rows.iter().enumerate() {
        let m = DvlBeams {
            header: Header { stamp: Time { sec: k as i32, nanosec: 0 }, frame_id: "dvl_link".into() },
            velocity: r.beams,
            valid: [true; BEAMS],
            range: [f64::NAN; BEAMS],
            velocity_variance: [0.0; BEAMS],
            altitude: r.altitude,
        };
        let data = encode(&m).map_err(|source| ReplayError::Encode { what: "DvlBeams from CSV", source })?;
        bag.messages.push(BagMessage { topic: 0, log_time_ns: k as u64 * 1_000_000_000, data });
    }
    Ok(bag)
}

/// Simulated pings as an input bag: `DvlBeams` on `topic`, receive time = header stamp.
pub fn pings_bag(pings: &[dvl_gapfill_sim::SimPing], topic: &str) -> Result<Bag, ReplayError> {
    let mut bag = dvl_beams_bag(topic, pings.len());
    for p in pings {
        let m = dvl_gapfill_ros::fake::dvl_beams(p, "dvl_link");
        let t = &m.header.stamp;
        let log_time_ns = u64::try_from(t.sec).unwrap_or(0) * 1_000_000_000 + u64::from(t.nanosec);
        let data = encode(&m).map_err(|source| ReplayError::Encode { what: "simulated DvlBeams", source })?;
        bag.messages.push(BagMessage { topic: 0, log_time_ns, data });
    }
    Ok(bag)
}
