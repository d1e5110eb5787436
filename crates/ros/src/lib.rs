//! The dvl_gapfill node: everything between DDS and the engine.
//!
//! * [`params`]: the parameter table (name, type, unit, default, range,
//!   description) and the validated [`params::NodeConfig`].
//! * [`pipeline`]: the node's message logic without DDS (decode an input
//!   payload, keep the depth, step the engine, build twist, status and
//!   diagnostics), shared by the live node and `replay`.
//! * [`node`]: the ROS 2 glue over ros2-client / RustDDS: topics, QoS,
//!   parameters, the event loop.
//! * [`fake`]: a simulated DVL publisher for the demo and tests.
//! * [`shipped`]: where the shipped model banks and config files are (installed or source tree).
#![warn(missing_docs)]

pub mod fake;
pub mod node;
pub mod params;
pub mod pipeline;
pub mod shipped;
