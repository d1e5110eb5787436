//! `sensor_msgs`: [`FluidPressure`] (a depth input), [`Imu`] (an attitude input).

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Time;
use super::geometry_msgs::{Quaternion, Vector3};
use super::ros_message;
use super::std_msgs::Header;

/// `sensor_msgs/msg/FluidPressure`: absolute pressure from the depth sensor.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FluidPressure {
    /// Stamp and frame.
    pub header: Header,
    /// Absolute pressure, Pa.
    pub fluid_pressure: f64,
    /// Pressure variance, Pa²; 0 = unknown.
    pub variance: f64,
}

ros_message!(
    FluidPressure,
    "sensor_msgs",
    "FluidPressure",
    "std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n",
    [Header, Time]
);

/// `sensor_msgs/msg/Imu`: an AHRS's or INS's orientation (the node reads only
/// `orientation`), angular velocity and linear acceleration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Imu {
    /// Stamp and frame.
    pub header: Header,
    /// Orientation of the body frame in the world frame.
    pub orientation: Quaternion,
    /// Row-major 3×3 orientation covariance, rad²; `[0] = -1` = no orientation.
    pub orientation_covariance: [f64; 9],
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3,
    /// Row-major 3×3 angular velocity covariance, rad²/s².
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration, m/s².
    pub linear_acceleration: Vector3,
    /// Row-major 3×3 linear acceleration covariance, m²/s⁴.
    pub linear_acceleration_covariance: [f64; 9],
}

ros_message!(
    Imu,
    "sensor_msgs",
    "Imu",
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    [Header, Time, Quaternion, Vector3]
);
