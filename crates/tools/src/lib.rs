//! Offline tools on the dvl_gapfill engine and node pipeline: rosbag2 I/O
//! ([`bag`]), datasets ([`data`]), a vehicle's recordings as training data ([`recording`]), bag replay through the node's own pipeline
//! ([`replay`]), evaluation ([`eval`]), the noisy-DVL bench ([`noise_bench`]), training ([`train`]), the terminal
//! dashboard ([`monitor`]), replay reports ([`report`]) and outputs that never
//! touch an input ([`outputs`]), and the depth and attitude sensors' time offset ([`aiding_offset`]). The command line
//! that drives them is the `dvl_gapfill` binary.
#![warn(missing_docs)]

pub mod aiding_offset;
pub mod bag;
pub mod data;
pub mod eval;
pub mod monitor;
pub mod noise_bench;
pub mod outputs;
pub mod recording;
pub mod replay;
pub mod report;
pub mod train;
