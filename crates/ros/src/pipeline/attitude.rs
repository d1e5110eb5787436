//! The attitude input: where it comes from ([`AttitudeSource`]: a
//! `sensor_msgs/Imu` orientation or a `nav_msgs/Odometry` pose orientation),
//! its world frame ([`WorldFrame`]: REP-103 ENU with an FLU body, or NED with an
//! FRD body), the decoding of a payload into an [`AttitudeEvent`], and the
//! conversion of a body orientation into the rotation the engine takes, from
//! the DVL's beam frame to north-east-down ([`dvl_to_ned`]).

use std::fmt;
use std::str::FromStr;

use dvl_gapfill_msgs::geometry_msgs::Quaternion as QuaternionMsg;
use dvl_gapfill_msgs::nav_msgs::Odometry;
use dvl_gapfill_msgs::sensor_msgs::Imu;
use dvl_gapfill_msgs::{decode, RosMessage};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

use super::input::UnknownName;

/// Where the attitude comes from (`attitude.source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AttitudeSource {
    /// `sensor_msgs/msg/Imu` `orientation` (an AHRS or INS).
    Imu,
    /// `nav_msgs/msg/Odometry` `pose.pose.orientation` (a navigation solution).
    Odometry,
    /// No attitude input.
    None,
}

impl AttitudeSource {
    /// Every source.
    pub const ALL: [AttitudeSource; 3] = [AttitudeSource::Imu, AttitudeSource::Odometry, AttitudeSource::None];

    /// Every source's `attitude.source` name, in [`AttitudeSource::ALL`] order.
    pub const NAMES: [&'static str; 3] = ["imu", "odometry", "none"];

    /// The `attitude.source` parameter value.
    pub fn name(self) -> &'static str {
        match self {
            AttitudeSource::Imu => AttitudeSource::NAMES[0],
            AttitudeSource::Odometry => AttitudeSource::NAMES[1],
            AttitudeSource::None => AttitudeSource::NAMES[2],
        }
    }

    /// Calls `v.visit::<T>()` with the source's message struct; `None` for
    /// [`AttitudeSource::None`].
    pub fn visit<V: AttitudeVisitor>(self, v: V) -> Option<V::Output> {
        match self {
            AttitudeSource::Imu => Some(v.visit::<Imu>()),
            AttitudeSource::Odometry => Some(v.visit::<Odometry>()),
            AttitudeSource::None => None,
        }
    }
}

impl fmt::Display for AttitudeSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for AttitudeSource {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        AttitudeSource::ALL.into_iter().find(|a| a.name() == s).ok_or_else(|| UnknownName {
            what: "attitude source",
            found: s.to_string(),
            expected: AttitudeSource::NAMES.join(", "),
        })
    }
}

/// The frames of the attitude's orientation (`attitude.world_frame`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorldFrame {
    /// REP-103: east-north-up world, forward-left-up body.
    Enu,
    /// North-east-down world, forward-right-down body (many marine INS).
    Ned,
}

impl WorldFrame {
    /// Every frame's `attitude.world_frame` name.
    pub const NAMES: [&'static str; 2] = ["enu", "ned"];

    /// The `attitude.world_frame` parameter value.
    pub fn name(self) -> &'static str {
        match self {
            WorldFrame::Enu => WorldFrame::NAMES[0],
            WorldFrame::Ned => WorldFrame::NAMES[1],
        }
    }
}

impl FromStr for WorldFrame {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        [WorldFrame::Enu, WorldFrame::Ned].into_iter().find(|w| w.name() == s).ok_or_else(|| UnknownName {
            what: "attitude world frame",
            found: s.to_string(),
            expected: WorldFrame::NAMES.join(", "),
        })
    }
}

/// Attitude input settings (`attitude.*`).
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeConfig {
    /// Source.
    pub source: AttitudeSource,
    /// Topic (resolved).
    pub topic: String,
    /// A ping whose target stamp is farther than this from the attitude
    /// messages around it gets no attitude, s.
    pub timeout_s: f64,
    /// The orientation's frames.
    pub world_frame: WorldFrame,
    /// The rotation from the DVL beam frame to the body frame in FRD axes:
    /// roll, pitch, yaw, degrees (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`).
    pub dvl_to_body_rpy_deg: [f64; 3],
    /// The attitude's stamps are late by this: a ping stamped `t` takes the
    /// attitude at `t + time_offset_s`, s.
    pub time_offset_s: f64,
    /// A message whose rotation from the previous one implies a faster turn
    /// is refused as jumping, deg/s.
    pub max_rate_dps: f64,
}

impl AttitudeConfig {
    /// True when an attitude source is configured.
    pub fn wanted(&self) -> bool {
        self.source != AttitudeSource::None
    }

    /// The DVL-to-body rotation (FRD body).
    pub fn dvl_to_body(&self) -> UnitQuaternion<f64> {
        let [r, p, y] = self.dvl_to_body_rpy_deg.map(f64::to_radians);
        UnitQuaternion::from_euler_angles(r, p, y)
    }
}

/// One attitude message as the pipeline takes it: the raw orientation
/// (x, y, z, w as the message carries it, not yet checked) valid at a header
/// stamp, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEvent {
    /// Header stamp, s.
    pub stamp_s: f64,
    /// The orientation, `[x, y, z, w]`, as received.
    pub xyzw: [f64; 4],
}

fn event(stamp_s: f64, q: &QuaternionMsg) -> AttitudeEvent {
    AttitudeEvent { stamp_s, xyzw: [q.x, q.y, q.z, q.w] }
}

/// A generic operation over the attitude message types ([`AttitudeSource::visit`]).
pub trait AttitudeVisitor {
    /// What the operation returns.
    type Output;
    /// Runs the operation for message type `T`.
    fn visit<T: AttitudeMessage>(self) -> Self::Output;
}

/// An attitude message type.
pub trait AttitudeMessage: RosMessage + Clone + Send + Sync + 'static {
    /// The attitude event this message gives.
    fn event(&self) -> AttitudeEvent;
}

impl AttitudeMessage for Imu {
    fn event(&self) -> AttitudeEvent {
        event(self.header.stamp.to_secs_f64(), &self.orientation)
    }
}

impl AttitudeMessage for Odometry {
    fn event(&self) -> AttitudeEvent {
        event(self.header.stamp.to_secs_f64(), &self.pose.pose.orientation)
    }
}

/// Decodes a serialized attitude payload of `source`; `None` when the source
/// is `none` or the payload does not decode.
pub fn decode_attitude(source: AttitudeSource, data: &[u8]) -> Option<AttitudeEvent> {
    struct Decode<'a>(&'a [u8]);
    impl AttitudeVisitor for Decode<'_> {
        type Output = Option<AttitudeEvent>;
        fn visit<T: AttitudeMessage>(self) -> Self::Output {
            decode::<T>(self.0).ok().map(|m| m.event())
        }
    }
    source.visit(Decode(data)).flatten()
}

/// Why an attitude quaternion is refused ([`unit_quaternion`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum QuaternionError {
    /// A component is NaN or infinite.
    #[error("not finite")]
    NotFinite,
    /// `| |q| − 1 |` is above [`UNIT_TOLERANCE`].
    #[error("not a unit quaternion")]
    NonUnit,
}

/// How far a quaternion's norm may be from 1 before it is refused (within it,
/// it is normalised).
pub const UNIT_TOLERANCE: f64 = 0.01;

/// The message's `[x, y, z, w]` as a rotation, normalised, or why it is refused.
pub fn unit_quaternion(xyzw: [f64; 4]) -> Result<UnitQuaternion<f64>, QuaternionError> {
    if !xyzw.iter().all(|c| c.is_finite()) {
        return Err(QuaternionError::NotFinite);
    }
    let [x, y, z, w] = xyzw;
    let q = Quaternion::new(w, x, y, z);
    if (q.norm() - 1.0).abs() > UNIT_TOLERANCE {
        return Err(QuaternionError::NonUnit);
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

fn fixed(m: Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// An ENU-world, FLU-body orientation as the NED-world, FRD-body one:
/// `q_ned_frd = q_enu→ned · q · q_frd→flu`.
pub fn enu_flu_to_ned_frd(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    // (e, n, u) -> (n, e, -u); (f, r, d) -> (f, -r, -d)
    let enu_to_ned = fixed(Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0));
    let frd_to_flu = fixed(Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0));
    enu_to_ned * q * frd_to_flu
}

/// The rotation from the DVL beam frame to NED of a body orientation `q`
/// (body to world, in `frame`'s axes) and the DVL's mounting `dvl_to_body`
/// (FRD): `q_ned_frd · q_dvl_to_body`.
pub fn dvl_to_ned(q: &UnitQuaternion<f64>, frame: WorldFrame, dvl_to_body: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let ned_frd = match frame {
        WorldFrame::Ned => *q,
        WorldFrame::Enu => enu_flu_to_ned_frd(q),
    };
    ned_frd * dvl_to_body
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn rpy(r: f64, p: f64, y: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(r.to_radians(), p.to_radians(), y.to_radians())
    }

    fn close(a: Vector3<f64>, b: Vector3<f64>) {
        assert!((a - b).norm() < 1e-12, "{a:?} vs {b:?}");
    }

    /// `[-sin(pitch), sin(roll)cos(pitch), cos(roll)cos(pitch)]`, the down
    /// vector in an FRD body of `R = Rz(yaw)Ry(pitch)Rx(roll)`.
    fn down_by_hand(roll: f64, pitch: f64) -> Vector3<f64> {
        let (r, p) = (roll.to_radians(), pitch.to_radians());
        Vector3::new(-p.sin(), r.sin() * p.cos(), r.cos() * p.cos())
    }

    #[test]
    fn a_ned_vehicle_pitched_nose_down_10_deg_sees_down_ahead() {
        let q = dvl_to_ned(&rpy(0.0, -10.0, 0.0), WorldFrame::Ned, &UnitQuaternion::identity());
        let down = q.inverse_transform_vector(&Vector3::z());
        close(down, down_by_hand(0.0, -10.0));
        assert!(down.x > 0.17 && down.x < 0.18, "nose down: the bottom is ahead, {down:?}");
        // the nose (body x) points below the horizon (NED z > 0)
        assert!(q.transform_vector(&Vector3::x()).z > 0.0);
    }

    #[test]
    fn rolled_and_yawed_ned_attitudes_match_the_hand_formula_and_yaw_leaves_down_alone() {
        for (r, p, y) in [(5.0, 0.0, 0.0), (-8.0, 3.0, 0.0), (4.0, -6.0, 135.0), (0.0, 0.0, -70.0)] {
            let q = dvl_to_ned(&rpy(r, p, y), WorldFrame::Ned, &UnitQuaternion::identity());
            close(q.inverse_transform_vector(&Vector3::z()), down_by_hand(r, p));
        }
    }

    #[test]
    fn enu_flu_orientations_become_the_same_ned_frd_attitude() {
        // heading 30 deg east of north, nose down 10 deg: in ENU the yaw is 90 - 30 = 60 deg
        // and a positive rotation about FLU's left axis pitches the nose down
        let enu = rpy(0.0, 10.0, 60.0);
        let q = dvl_to_ned(&enu, WorldFrame::Enu, &UnitQuaternion::identity());
        let (roll, pitch, yaw) = q.euler_angles();
        assert!((roll.to_degrees()).abs() < 1e-9 && (pitch.to_degrees() + 10.0).abs() < 1e-9, "{roll} {pitch}");
        assert!((yaw.to_degrees() - 30.0).abs() < 1e-9, "{}", yaw.to_degrees());
        // the identity in ENU/FLU faces east, level: yaw 90 in NED
        let east = enu_flu_to_ned_frd(&UnitQuaternion::identity());
        close(east.transform_vector(&Vector3::x()), Vector3::new(0.0, 1.0, 0.0));
        close(east.inverse_transform_vector(&Vector3::z()), Vector3::z());
        // starboard down 7 deg, facing north: a positive roll in both FLU and FRD (left up is right down)
        let rolled = dvl_to_ned(&rpy(7.0, 0.0, 90.0), WorldFrame::Enu, &UnitQuaternion::identity());
        close(rolled.inverse_transform_vector(&Vector3::z()), down_by_hand(7.0, 0.0));
    }

    #[test]
    fn the_mounting_rotation_applies_on_the_dvl_side() {
        // a DVL yawed 45 deg on a level vehicle: down is still its z
        let mount = rpy(0.0, 0.0, 45.0);
        let q = dvl_to_ned(&rpy(0.0, -10.0, 0.0), WorldFrame::Ned, &mount);
        let down = q.inverse_transform_vector(&Vector3::z());
        // body down ahead (sin 10) seen from a frame yawed 45 deg: split over x and -y
        let s = 10f64.to_radians().sin() / 2f64.sqrt();
        close(down, Vector3::new(s, -s, 10f64.to_radians().cos()));
    }

    #[test]
    fn quaternions_are_refused_when_not_finite_or_not_unit_and_normalised_within_tolerance() {
        assert_eq!(unit_quaternion([f64::NAN, 0.0, 0.0, 1.0]), Err(QuaternionError::NotFinite));
        assert_eq!(unit_quaternion([0.0, 0.0, f64::INFINITY, 1.0]), Err(QuaternionError::NotFinite));
        assert_eq!(unit_quaternion([0.0, 0.0, 0.0, 0.0]), Err(QuaternionError::NonUnit));
        assert_eq!(unit_quaternion([0.0, 0.0, 0.0, 1.02]), Err(QuaternionError::NonUnit));
        let q = unit_quaternion([0.0, 0.0, 0.0, 1.005]).unwrap();
        assert!((q.into_inner().norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn names_parse_and_imu_and_odometry_decode() {
        for a in AttitudeSource::ALL {
            assert_eq!(a.name().parse::<AttitudeSource>(), Ok(a));
        }
        assert!("ahrs".parse::<AttitudeSource>().unwrap_err().to_string().contains("odometry"));
        assert_eq!("ned".parse::<WorldFrame>(), Ok(WorldFrame::Ned));
        let mut imu = Imu::default();
        imu.header.stamp.sec = 12;
        imu.orientation = QuaternionMsg { x: 0.1, y: 0.2, z: 0.3, w: 0.9 };
        let bytes = dvl_gapfill_msgs::encode(&imu).unwrap();
        assert_eq!(decode_attitude(AttitudeSource::Imu, &bytes), Some(AttitudeEvent { stamp_s: 12.0, xyzw: [0.1, 0.2, 0.3, 0.9] }));
        assert_eq!(decode_attitude(AttitudeSource::None, &bytes), None);
        let mut odom = Odometry::default();
        odom.header.stamp.nanosec = 500_000_000;
        odom.pose.pose.orientation = QuaternionMsg { x: 0.0, y: 0.0, z: 1.0, w: 0.0 };
        let bytes = dvl_gapfill_msgs::encode(&odom).unwrap();
        assert_eq!(decode_attitude(AttitudeSource::Odometry, &bytes), Some(AttitudeEvent { stamp_s: 0.5, xyzw: [0.0, 0.0, 1.0, 0.0] }));
    }
}
