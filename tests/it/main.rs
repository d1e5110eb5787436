//! The integration tests, one binary (one link instead of twenty): each module
//! is one former `tests/*.rs` file and keeps its name, so
//! `cargo test --test it first_hour` runs what `--test first_hour` ran. DDS
//! tests take their domain from [`common::unique_domain`], unique within this
//! process. Three suites keep a process of their own because they measure it:
//! `tests/soak.rs` and `tests/faults.rs` (RSS growth) and `tests/cdr_bounds.rs`
//! (a counting global allocator). `tests/data` holds golden files,
//! `tests/peers` the Python peers.

mod common;

mod akit_bag;

mod completed_beams;
mod cyclone_peer;
mod engine_behaviour;
mod first_hour;
mod geometry_check;
mod learning;
mod model_files;
mod node_dds;
mod node_params;
mod noisy_bench;
mod offline_params;
mod rclpy_interop;
mod replay_aiding;
mod replay_bags;
mod replay_dead_reckoning;
mod replay_live;
mod replay_mask;
mod replay_monitor;
mod replay_nees;
mod security;
mod train_bags;
mod wire_rosbags;
