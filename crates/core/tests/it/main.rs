//! The core crate's integration tests, one binary: each module is one former
//! `crates/core/tests/*.rs` file (`cargo test -p dvl_gapfill_core --test it pass_reuse`).

mod depth_row;
mod faults;
mod model_bits;
mod native_rate;
mod pass_reuse;
mod self_score;
