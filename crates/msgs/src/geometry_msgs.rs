//! `geometry_msgs`: [`Vector3`], [`Twist`], [`TwistWithCovariance`], [`TwistWithCovarianceStamped`],
//! and the pose types an attitude input reads: [`Point`], [`Quaternion`], [`Pose`], [`PoseWithCovariance`].

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

use super::builtin_interfaces::Time;
use super::ros_message;
use super::std_msgs::Header;

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}

impl Vector3 {
    /// A vector from its components.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Vector3 { x, y, z }
    }
}

ros_message!(Vector3, "geometry_msgs", "Vector3", "float64 x\nfloat64 y\nfloat64 z\n", []);

/// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

ros_message!(Twist, "geometry_msgs", "Twist", "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n", [Vector3]);

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6×6 covariance of (x, y, z, rot x, rot y, rot z): (m/s)², (m/s)(rad/s), (rad/s)².
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        TwistWithCovariance { twist: Twist::default(), covariance: [0.0; 36] }
    }
}

ros_message!(
    TwistWithCovariance,
    "geometry_msgs",
    "TwistWithCovariance",
    "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    [Twist, Vector3]
);

/// `geometry_msgs/msg/TwistWithCovarianceStamped`: the node's completed velocity output.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovarianceStamped {
    /// Stamp and frame.
    pub header: Header,
    /// Twist and covariance.
    pub twist: TwistWithCovariance,
}

ros_message!(
    TwistWithCovarianceStamped,
    "geometry_msgs",
    "TwistWithCovarianceStamped",
    "std_msgs/Header header\ngeometry_msgs/TwistWithCovariance twist\n",
    [Header, Time, TwistWithCovariance, Twist, Vector3]
);

/// `geometry_msgs/msg/Point`: a position, m.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

ros_message!(Point, "geometry_msgs", "Point", "float64 x\nfloat64 y\nfloat64 z\n", []);

/// `geometry_msgs/msg/Quaternion`: an orientation (x, y, z, w; w the scalar part).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
    /// w (scalar) component.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity, as the `.msg` defaults say.
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

ros_message!(Quaternion, "geometry_msgs", "Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n", []);

/// `geometry_msgs/msg/Pose`: position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

ros_message!(Pose, "geometry_msgs", "Pose", "Point position\nQuaternion orientation\n", [Point, Quaternion]);

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6×6 covariance of (x, y, z, rot x, rot y, rot z).
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        PoseWithCovariance { pose: Pose::default(), covariance: [0.0; 36] }
    }
}

ros_message!(PoseWithCovariance, "geometry_msgs", "PoseWithCovariance", "Pose pose\nfloat64[36] covariance\n", [Pose, Point, Quaternion]);
