//! Topic lookup: where the configured input, depth, attitude and the node's own output
//! topics are in a bag, resolved in the node's namespace, and the schema text
//! of the message types this workspace defines.

use super::options::ReplayOptions;
use super::{InputTopicError, ReplayError};
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::nav_msgs::Odometry;
use dvl_gapfill_msgs::sensor_msgs::{FluidPressure, Imu};
use dvl_gapfill_msgs::std_msgs::Float64;
use dvl_gapfill_msgs::{dvl_msgs, marine_acoustic_msgs, RosMessage};
use dvl_gapfill_ros::params::{AttitudeSource, DepthSource, NodeConfig};

use crate::bag::Bag;

/// A topic name as the bag stores it: absolute, relative names resolved in `namespace`.
pub fn resolve_topic(topic: &str, namespace: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        let ns = namespace.trim_end_matches('/');
        format!("{ns}/{topic}")
    }
}

/// Where the replayed topics are in the bag.
pub(super) struct Topics {
    pub(super) input: usize,
    pub(super) depth: Option<usize>,
    pub(super) attitude: Option<usize>,
    pub(super) input_name: String,
    /// Topics of the bag that are the node's own outputs (twist, status, completed beams, diagnostics).
    pub(super) outputs: Vec<usize>,
}

/// The configured input topic of `cfg` in `bag`: its index and resolved name,
/// checked to have the configured input type (replay and training read
/// recordings through this one lookup).
pub fn input_topic(bag: &Bag, cfg: &NodeConfig) -> Result<(usize, String), InputTopicError> {
    let name = resolve_topic(&cfg.input_topic, &cfg.namespace);
    let index = bag.require_topic(&name)?;
    let found = &bag.topics[index].type_name;
    if !cfg.input_type.matches_type_name(found) {
        return Err(InputTopicError::WrongType { topic: name, found: found.clone(), expected: cfg.input_type.ros_name().into() });
    }
    Ok((index, name))
}

pub(super) fn find_topics(bag: &Bag, o: &ReplayOptions) -> Result<Topics, ReplayError> {
    let cfg = &o.config;
    let ns = &cfg.namespace;
    let (input, input_name) = input_topic(bag, cfg).map_err(|source| ReplayError::Input { bag: o.bag_name.clone(), source })?;
    let depth = match cfg.depth.source {
        DepthSource::None => None,
        _ => bag.topic_index(&resolve_topic(&cfg.depth.topic, ns)),
    };
    let attitude = match cfg.attitude.source {
        AttitudeSource::None => None,
        _ => bag.topic_index(&resolve_topic(&cfg.attitude.topic, ns)),
    };
    let outputs = output_topics(cfg).all().iter().filter_map(|t| bag.topic_index(t)).collect();
    Ok(Topics { input, depth, attitude, input_name, outputs })
}

/// The node's output topics, resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputTopics {
    /// The twist.
    pub twist: String,
    /// The status.
    pub status: String,
    /// The completed beams, when on.
    pub beams: Option<String>,
    /// `/diagnostics`.
    pub diagnostics: String,
}

impl OutputTopics {
    /// Every output topic.
    pub fn all(&self) -> Vec<&str> {
        let mut all = vec![self.twist.as_str(), self.status.as_str()];
        all.extend(self.beams.as_deref());
        all.push(self.diagnostics.as_str());
        all
    }
}

/// The node's output topics of `cfg`, resolved.
pub fn output_topics(cfg: &NodeConfig) -> OutputTopics {
    let ns = &cfg.namespace;
    OutputTopics {
        twist: resolve_topic(&cfg.twist_topic, ns),
        status: resolve_topic(&cfg.status_topic, ns),
        beams: cfg.beams_topic.as_ref().map(|b| resolve_topic(b, ns)),
        diagnostics: resolve_topic(&cfg.diagnostics_topic, ns),
    }
}

/// The node's output topics found in the input bag and not copied (unless kept).
pub(super) fn dropped_topics(bag: &Bag, topics: &Topics, o: &ReplayOptions) -> Vec<String> {
    if o.keep_output_topics {
        return Vec::new();
    }
    topics.outputs.iter().map(|&i| bag.topics[i].name.clone()).collect()
}

/// Schema text for the types this crate defines, by ROS name (`pkg/msg/Name` or `pkg/Name`).
pub(super) fn known_schema(type_name: &str) -> Option<String> {
    use dvl_gapfill_msgs::schema_text;
    let n = type_name.replace("/msg/", "/");
    let m = |t: &str| t.replace("/msg/", "/") == n;
    if m(DvlBeams::ROS_TYPE) {
        Some(schema_text::<DvlBeams>())
    } else if m(marine_acoustic_msgs::Dvl::ROS_TYPE) {
        Some(schema_text::<marine_acoustic_msgs::Dvl>())
    } else if m(dvl_msgs::Dvl::ROS_TYPE) {
        Some(schema_text::<dvl_msgs::Dvl>())
    } else if m(FluidPressure::ROS_TYPE) {
        Some(schema_text::<FluidPressure>())
    } else if m(Float64::ROS_TYPE) {
        Some(schema_text::<Float64>())
    } else if m(Imu::ROS_TYPE) {
        Some(schema_text::<Imu>())
    } else if m(Odometry::ROS_TYPE) {
        Some(schema_text::<Odometry>())
    } else {
        None
    }
}
