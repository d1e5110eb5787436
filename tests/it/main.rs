//! The integration tests, one binary (one link instead of twenty): each module
//! is one former `tests/*.rs` file and keeps its name, so
//! `cargo test --test it first_hour` runs what `--test first_hour` ran. DDS
//! tests take their domain from [`common::unique_domain`], unique within this
//! process. `tests/data` holds golden files, `tests/peers` the Python peers.

mod common;

mod cdr_bounds;
mod cyclone_peer;
mod engine_behaviour;
mod faults;
mod first_hour;
mod geometry_check;
mod learning;
mod model_files;
mod node_dds;
mod node_params;
mod rclpy_interop;
mod replay_bags;
mod replay_live;
mod replay_mask;
mod replay_monitor;
mod replay_nees;
mod security;
mod soak;
mod train_bags;
mod wire_rosbags;
