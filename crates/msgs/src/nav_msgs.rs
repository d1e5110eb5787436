//! `nav_msgs`: [`Odometry`] (an attitude input: its pose's orientation).

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Time;
use super::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion, Twist, TwistWithCovariance, Vector3};
use super::ros_message;
use super::std_msgs::Header;

/// `nav_msgs/msg/Odometry`: a navigation solution's pose (in `header.frame_id`)
/// and twist (in `child_frame_id`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and the pose's frame.
    pub header: Header,
    /// The twist's frame.
    pub child_frame_id: String,
    /// Pose with covariance.
    pub pose: PoseWithCovariance,
    /// Twist with covariance.
    pub twist: TwistWithCovariance,
}

ros_message!(
    Odometry,
    "nav_msgs",
    "Odometry",
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    [Header, Time, PoseWithCovariance, Pose, Point, Quaternion, TwistWithCovariance, Twist, Vector3]
);
