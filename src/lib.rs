//! dvl_gapfill: keeps an AUV's DVL velocity alive when beams drop out.
//!
//! One engine ([`engine::Engine`], plain synchronous Rust, no ROS), three thin
//! drivers: the live ROS 2 node, bag replay and offline evaluation all call
//! [`engine::Engine::step`].
#![warn(missing_docs)]

pub mod adaptive;
pub mod bag;
pub mod data;
pub mod engine;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod model;
pub mod monitor;
pub mod msgs;
pub mod node;
pub mod params;
pub mod pattern;
pub mod replay;
pub mod report;
pub mod rosargs;
pub mod sim;
pub mod train;
pub mod window;
