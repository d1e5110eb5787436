//! ROS 2 message layer of dvl_gapfill: serde structs for every message the
//! node reads or writes and CDR encode/decode with bounded input. No ROS
//! install and no engine: the conversion into engine samples lives in the
//! node crate's pipeline (`dvl_gapfill_ros::pipeline::convert`).
//!
//! * One submodule per ROS package ([`std_msgs`], [`geometry_msgs`], …); field
//!   order is identical to the `.msg` definitions, which is what makes the CDR
//!   layout right (CDR has no field names on the wire).
//! * Every message implements [`RosMessage`]: its DDS type name in
//!   ros2-client's form (`pkg::msg::dds_::Name_`), its ROS name
//!   (`pkg/msg/Name`) and its `.msg` text (for bag schemas, see
//!   [`schema_text`]).
//! * [`encode`] / [`decode`] produce/accept the full serialized payload with
//!   the 4-byte encapsulation header, exactly as rosbag2 stores it.
//!
//! The wire layout is checked against an independent implementation
//! (`rosbags`) by `tests/it/wire_rosbags.rs`.
#![warn(missing_docs)]

pub mod builtin_interfaces;
mod cdr;
pub mod diagnostic_msgs;
pub mod dvl_gapfill_msgs;
pub mod dvl_msgs;
pub mod fixtures;
pub mod geometry_msgs;
pub mod marine_acoustic_msgs;
pub mod nav_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod typehash;

#[cfg(test)]
mod tests;

pub use cdr::{decode, encode, MsgError, ENCAPSULATION_CDR_BE, ENCAPSULATION_CDR_LE, MAX_PAYLOAD_BYTES};

use serde::{de::DeserializeOwned, Serialize};

/// Name and `.msg` text of one message type (an entry of
/// [`RosMessage::DEPENDENCIES`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MsgDef {
    /// ROS name without the `msg/` part, as bag schemas write it (`std_msgs/Header`).
    pub name: &'static str,
    /// The `.msg` definition text.
    pub text: &'static str,
}

impl MsgDef {
    /// The definition of `T`.
    pub const fn of<T: RosMessage>() -> MsgDef {
        MsgDef { name: T::SCHEMA_NAME, text: T::MSG_TEXT }
    }
}

/// A ROS 2 message type with its names and definition.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// DDS type name as ros2-client / rmw use it, e.g. `geometry_msgs::msg::dds_::TwistWithCovarianceStamped_`.
    const DDS_TYPE: &'static str;
    /// ROS type name, e.g. `geometry_msgs/msg/TwistWithCovarianceStamped`.
    const ROS_TYPE: &'static str;
    /// Name as `.msg` files and bag schemas reference it, e.g. `geometry_msgs/TwistWithCovarianceStamped`.
    const SCHEMA_NAME: &'static str;
    /// The `.msg` definition text of this type alone (fields and constants).
    const MSG_TEXT: &'static str;
    /// Every message type this one uses, directly or transitively, each once.
    const DEPENDENCIES: &'static [MsgDef];
}

/// The full `ros2msg` schema text of `T` as rosbag2 writes it into MCAP
/// files and the sqlite3 `message_definitions` table: the type's own text,
/// then for each dependency a line of 80 `=`, a line `MSG: pkg/Name` and its
/// text.
pub fn schema_text<T: RosMessage>() -> String {
    let mut out = String::from(T::MSG_TEXT.trim_end());
    out.push('\n');
    for dep in T::DEPENDENCIES {
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(dep.name);
        out.push('\n');
        out.push_str(dep.text.trim_end());
        out.push('\n');
    }
    out
}

/// Implements [`RosMessage`] for a struct: `ros_message!(Type, "pkg", "Name", text, [Dep, …])`.
macro_rules! ros_message {
    ($ty:ty, $pkg:literal, $name:literal, $text:expr, [$($dep:ty),* $(,)?]) => {
        impl $crate::RosMessage for $ty {
            const DDS_TYPE: &'static str = concat!($pkg, "::msg::dds_::", $name, "_");
            const ROS_TYPE: &'static str = concat!($pkg, "/msg/", $name);
            const SCHEMA_NAME: &'static str = concat!($pkg, "/", $name);
            const MSG_TEXT: &'static str = $text;
            const DEPENDENCIES: &'static [$crate::MsgDef] =
                &[$($crate::MsgDef::of::<$dep>()),*];
        }
    };
}
pub(crate) use ros_message;
