//! The dvl_gapfill engine: keeps an AUV's DVL velocity alive when beams drop
//! out. Plain synchronous Rust with no ROS and no command line:
//! `sample in → completed beams, velocity, covariance, status out`
//! ([`engine::Engine::step`]). The live node, bag replay, evaluation and
//! training all drive this same code.
//!
//! * [`pattern`]: which beams are missing (15 patterns, 14 partial).
//! * [`geometry`]: the Janus beam matrix, least-squares solves, open directions.
//! * [`beam_fit`]: beam directions fitted from the DVL's own velocity, and the
//!   live check of the configured geometry against them.
//! * [`window`]: the six-sample history ring buffer, time checks.
//! * [`adaptive`]: the jitter-adaptive hold reference.
//! * [`model`]: the safetensors LSTM files, the fused forward pass (and
//!   candle-nn's, with the `candle` feature), the per-pattern bank.
//! * [`consistency`]: NEES in the open directions and χ² quantiles.
//! * [`engine`]: the step: validation, method choice, physics correction,
//!   covariance.
//! * [`self_score`]: online shadow fills on full pings: the per-pattern
//!   method choice and covariance calibration of the default method.
//! * [`rollout`]: shadow roll-outs on full pings: the outage covariance
//!   scale learnt from the engine's own fills fed back into its window.
//! * [`sim`]: a seeded DVL simulator for tests and demos.
#![warn(missing_docs)]

pub mod adaptive;
pub mod beam_fit;
pub mod consistency;
pub mod engine;
pub mod geometry;
pub mod model;
pub mod pattern;
pub mod rollout;
pub mod self_score;
pub mod sim;
pub mod window;
