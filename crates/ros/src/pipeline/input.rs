//! What the node reads: the input message types and depth sources (each listed
//! once, with its ROS name), the decoding of a raw payload into an engine
//! sample, and the depth events. The live node and `replay` both dispatch on
//! [`InputType::visit`] / [`DepthSource::visit`], so the mapping from a
//! configured name to a message type exists in one place.

use std::fmt;
use std::str::FromStr;

use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::sensor_msgs::FluidPressure;
use dvl_gapfill_msgs::std_msgs::{Float64, Header};
use dvl_gapfill_msgs::{decode, dvl_msgs, marine_acoustic_msgs, MsgError, RosMessage};
use nalgebra::Vector3;

use super::beams_out::BeamExtras;
use super::convert;

/// Input message types the node can subscribe to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputType {
    /// `dvl_gapfill_msgs/msg/DvlBeams` (this project's beam message).
    DvlBeams,
    /// `marine_acoustic_msgs/msg/Dvl`.
    MarineAcousticDvl,
    /// Water Linked `dvl_msgs/msg/DVL`.
    WaterLinkedDvl,
}

impl InputType {
    /// Every input type.
    pub const ALL: [InputType; 3] = [InputType::DvlBeams, InputType::MarineAcousticDvl, InputType::WaterLinkedDvl];

    /// Every input type's ROS name (`input.type`), in [`InputType::ALL`] order.
    pub const NAMES: [&'static str; 3] = [DvlBeams::ROS_TYPE, marine_acoustic_msgs::Dvl::ROS_TYPE, dvl_msgs::Dvl::ROS_TYPE];

    /// The ROS type name (`pkg/msg/Name`), as `input.type` takes it.
    pub fn ros_name(self) -> &'static str {
        struct Name;
        impl InputVisitor for Name {
            type Output = &'static str;
            fn visit<T: InputMessage>(self) -> &'static str {
                T::ROS_TYPE
            }
        }
        self.visit(Name)
    }

    /// Parses a ROS type name (`pkg/msg/Name`); `None` when unknown.
    pub fn parse(s: &str) -> Option<InputType> {
        InputType::ALL.into_iter().find(|t| t.ros_name() == s)
    }

    /// Whether a bag's type name (`pkg/msg/Name`, `pkg/Name`, or empty when
    /// the bag does not say) is this type.
    pub fn matches_type_name(self, found: &str) -> bool {
        found.is_empty() || found.replace("/msg/", "/") == self.ros_name().replace("/msg/", "/")
    }

    /// Calls `v.visit::<T>()` with this type's message struct: the one place
    /// where a configured type becomes a Rust type.
    pub fn visit<V: InputVisitor>(self, v: V) -> V::Output {
        match self {
            InputType::DvlBeams => v.visit::<DvlBeams>(),
            InputType::MarineAcousticDvl => v.visit::<marine_acoustic_msgs::Dvl>(),
            InputType::WaterLinkedDvl => v.visit::<dvl_msgs::Dvl>(),
        }
    }
}

impl fmt::Display for InputType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.ros_name())
    }
}

/// An unknown `input.type` or `depth.source` name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{found}`: expected one of {expected}")]
pub struct UnknownName {
    /// Which setting.
    pub what: &'static str,
    /// The name given.
    pub found: String,
    /// The accepted names, comma-separated.
    pub expected: String,
}

impl FromStr for InputType {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        InputType::parse(s).ok_or_else(|| UnknownName {
            what: "input type",
            found: s.to_string(),
            expected: InputType::ALL.map(InputType::ros_name).join(", "),
        })
    }
}

/// A generic operation over the input message types ([`InputType::visit`]).
pub trait InputVisitor {
    /// What the operation returns.
    type Output;
    /// Runs the operation for message type `T`.
    fn visit<T: InputMessage>(self) -> Self::Output;
}

/// A decoded input message.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// The engine sample, or why the message gives none.
    pub sample: Result<DvlSample, String>,
    /// The message header (outputs carry its stamp and frame).
    pub header: Header,
    /// The DVL's own velocity solution in the same message (DVL frame, m/s),
    /// when the message type carries one and marks it valid: the reference
    /// of the live geometry check.
    pub device_velocity_mps: Option<Vector3<f64>>,
    /// Ranges, altitude and the like, for the completed-beams output.
    pub extras: BeamExtras,
}

/// An input message type: a ROS message that converts into an engine sample.
pub trait InputMessage: RosMessage + Clone + Send + Sync + 'static {
    /// The engine sample (or why the message gives none), the header and the
    /// device's own velocity.
    fn decoded(&self) -> Decoded;
}

impl InputMessage for DvlBeams {
    fn decoded(&self) -> Decoded {
        let ranges_valid = self.range.iter().any(|r| r.is_finite() && *r > 0.0);
        Decoded {
            sample: Ok(convert::from_dvl_beams(self)),
            header: self.header.clone(),
            device_velocity_mps: None,
            extras: BeamExtras { range_m: self.range, ranges_valid, altitude_m: self.altitude, ..BeamExtras::default() },
        }
    }
}

fn finite_vector(v: &dvl_gapfill_msgs::geometry_msgs::Vector3) -> Option<Vector3<f64>> {
    let v = Vector3::new(v.x, v.y, v.z);
    v.iter().all(|c| c.is_finite()).then_some(v)
}

impl InputMessage for marine_acoustic_msgs::Dvl {
    fn decoded(&self) -> Decoded {
        let valid = convert::is_bottom_track(self.velocity_mode) && self.num_good_beams >= 3;
        Decoded {
            sample: convert::from_marine_dvl(self).map_err(|e| e.to_string()),
            header: self.header.clone(),
            device_velocity_mps: finite_vector(&self.velocity).filter(|_| valid),
            extras: BeamExtras {
                range_m: self.range,
                range_var_m2: self.range_covar,
                ranges_valid: self.beam_ranges_valid,
                altitude_m: self.altitude,
                sound_speed_mps: self.sound_speed,
                velocity_mode: self.velocity_mode,
                dvl_type: self.dvl_type,
            },
        }
    }
}

impl InputMessage for dvl_msgs::Dvl {
    fn decoded(&self) -> Decoded {
        Decoded {
            sample: convert::from_waterlinked_dvl(self).map_err(|e| e.to_string()),
            header: self.header.clone(),
            device_velocity_mps: finite_vector(&self.velocity).filter(|_| self.velocity_valid),
            extras: waterlinked_extras(self),
        }
    }
}

/// The Water Linked beams' `distance` by beam id (0-based, as the conversion
/// places them), the altitude; NaN where a beam is absent or invalid.
fn waterlinked_extras(m: &dvl_msgs::Dvl) -> BeamExtras {
    let mut range_m = [f64::NAN; 4];
    for b in m.beams.iter().filter(|b| b.valid && b.distance.is_finite() && b.distance > 0.0) {
        if let Some(r) = usize::try_from(b.id).ok().and_then(|i| range_m.get_mut(i)) {
            *r = b.distance;
        }
    }
    let ranges_valid = range_m.iter().any(|r| r.is_finite());
    BeamExtras { range_m, ranges_valid, altitude_m: m.altitude, ..BeamExtras::default() }
}

/// Decodes a serialized payload (as DDS delivers it or a bag stores it) of
/// input type `ty` into an engine sample and its header.
pub fn decode_input(ty: InputType, data: &[u8]) -> Result<Decoded, MsgError> {
    struct Decode<'a>(&'a [u8]);
    impl InputVisitor for Decode<'_> {
        type Output = Result<Decoded, MsgError>;
        fn visit<T: InputMessage>(self) -> Self::Output {
            decode::<T>(self.0).map(|m| m.decoded())
        }
    }
    ty.visit(Decode(data))
}

/// Where depth comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DepthSource {
    /// `sensor_msgs/msg/FluidPressure`, depth = (p − p_atm)/(ρ g).
    FluidPressure,
    /// `std_msgs/msg/Float64` depth in metres (no header: stamped on arrival
    /// with the latest DVL stamp, see the node docs).
    Depth,
    /// No depth input.
    None,
}

impl DepthSource {
    /// Every source.
    pub const ALL: [DepthSource; 3] = [DepthSource::FluidPressure, DepthSource::Depth, DepthSource::None];

    /// Every source's `depth.source` name, in [`DepthSource::ALL`] order.
    pub const NAMES: [&'static str; 3] = ["fluid_pressure", "depth", "none"];

    /// The `depth.source` parameter value.
    pub fn name(self) -> &'static str {
        match self {
            DepthSource::FluidPressure => DepthSource::NAMES[0],
            DepthSource::Depth => DepthSource::NAMES[1],
            DepthSource::None => DepthSource::NAMES[2],
        }
    }

    /// Calls `v.visit::<T>()` with the source's message struct; `None` for
    /// [`DepthSource::None`].
    pub fn visit<V: DepthVisitor>(self, v: V) -> Option<V::Output> {
        match self {
            DepthSource::FluidPressure => Some(v.visit::<FluidPressure>()),
            DepthSource::Depth => Some(v.visit::<Float64>()),
            DepthSource::None => None,
        }
    }
}

impl fmt::Display for DepthSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for DepthSource {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        DepthSource::ALL.into_iter().find(|d| d.name() == s).ok_or_else(|| UnknownName {
            what: "depth source",
            found: s.to_string(),
            expected: DepthSource::ALL.map(DepthSource::name).join(", "),
        })
    }
}

/// Depth input settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthConfig {
    /// Source.
    pub source: DepthSource,
    /// Topic (resolved).
    pub topic: String,
    /// Water density, kg/m³.
    pub rho_kg_m3: f64,
    /// Atmospheric pressure, Pa.
    pub p_atm_pa: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// A depth older than this (s, by header stamp vs the DVL stamp) is stale and not used.
    pub timeout_s: f64,
    /// The depth's stamps are late by this: a ping stamped `t` takes the
    /// depth rate at `t + time_offset_s`, s.
    pub time_offset_s: f64,
}

/// One depth message, as the pipeline takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthEvent {
    /// A depth (m, `None` when the message holds none) valid at a header stamp (s).
    Stamped(f64, Option<f64>),
    /// A depth without a header (valid at the latest DVL stamp).
    Unstamped(Option<f64>),
}

/// A generic operation over the depth message types ([`DepthSource::visit`]).
pub trait DepthVisitor {
    /// What the operation returns.
    type Output;
    /// Runs the operation for message type `T`.
    fn visit<T: DepthMessage>(self) -> Self::Output;
}

/// A depth message type.
pub trait DepthMessage: RosMessage + Clone + Send + Sync + 'static {
    /// The depth event this message gives under `config`.
    fn event(&self, config: &DepthConfig) -> DepthEvent;
}

impl DepthMessage for FluidPressure {
    fn event(&self, d: &DepthConfig) -> DepthEvent {
        DepthEvent::Stamped(
            self.header.stamp.to_secs_f64(),
            convert::depth_from_fluid_pressure(self, d.p_atm_pa, d.rho_kg_m3, d.gravity_mps2),
        )
    }
}

impl DepthMessage for Float64 {
    fn event(&self, _: &DepthConfig) -> DepthEvent {
        DepthEvent::Unstamped(convert::depth_from_float64(self))
    }
}

/// Decodes a serialized depth payload under `config`; `None` when the source
/// is `none` or the payload does not decode.
pub fn decode_depth(config: &DepthConfig, data: &[u8]) -> Option<DepthEvent> {
    struct Decode<'a>(&'a [u8], &'a DepthConfig);
    impl DepthVisitor for Decode<'_> {
        type Output = Option<DepthEvent>;
        fn visit<T: DepthMessage>(self) -> Self::Output {
            decode::<T>(self.0).ok().map(|m| m.event(self.1))
        }
    }
    config.source.visit(Decode(data, config)).flatten()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_from_str() {
        for t in InputType::ALL {
            assert_eq!(t.ros_name().parse::<InputType>(), Ok(t));
        }
        for d in DepthSource::ALL {
            assert_eq!(d.name().parse::<DepthSource>(), Ok(d));
        }
        let e = "sensor_msgs/msg/Imu".parse::<InputType>().unwrap_err();
        assert!(e.to_string().contains("dvl_msgs/msg/DVL"), "{e}");
        assert!("pressure".parse::<DepthSource>().unwrap_err().to_string().contains("fluid_pressure"));
    }

    #[test]
    fn bag_type_names_with_or_without_msg_match() {
        assert!(InputType::WaterLinkedDvl.matches_type_name("dvl_msgs/DVL"));
        assert!(InputType::WaterLinkedDvl.matches_type_name("dvl_msgs/msg/DVL"));
        assert!(InputType::WaterLinkedDvl.matches_type_name(""));
        assert!(!InputType::DvlBeams.matches_type_name("dvl_msgs/msg/DVL"));
    }

    #[test]
    fn decode_input_gives_the_message_conversion() {
        let m = dvl_gapfill_msgs::fixtures::dvl_beams();
        let bytes = dvl_gapfill_msgs::encode(&m).unwrap();
        let d = decode_input(InputType::DvlBeams, &bytes).unwrap();
        assert_eq!(d.header, m.header);
        assert_eq!(d.sample.unwrap(), convert::from_dvl_beams(&m));
        assert_eq!(d.device_velocity_mps, None);
        assert!(decode_input(InputType::WaterLinkedDvl, &bytes).is_err());
    }
}
