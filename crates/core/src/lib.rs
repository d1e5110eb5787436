//! The dvl_gapfill engine: keeps an AUV's DVL velocity alive when beams drop
//! out. Plain synchronous Rust with no ROS and no command line:
//! `sample in → completed beams, velocity, covariance, status out`
//! ([`Engine::step`]). The live node, bag replay, evaluation and training all
//! drive this same code.
//!
//! # The public surface
//! What a driver needs is re-exported here: the [`Engine`], its
//! [`EngineConfig`] (with [`CalibrationConfig`] and [`FaultConfig`]), the
//! [`DvlSample`] it takes and the [`StepOutput`] it gives, and the
//! [`Deferral`] a driver keeps for a suspect ping. The modules behind them:
//! * [`engine`]: the step, and the answer's types ([`Fill`], [`Withheld`],
//!   [`engine::Fallback`], [`Method`]).
//! * [`faults`]: the faulty-beam screening's parameters and verdicts
//!   ([`faults::Exclusion`]), and the running four-beam judge that training and
//!   scoring share ([`faults::ResidualScale`]).
//! * [`defer`]: deciding a suspect four-beam ping with the next one in hand.
//! * [`calibration`]: the online calibration's reports
//!   ([`calibration::PatternReport`], [`calibration::OutageScaleReport`]) and
//!   the constants they are judged by; the calibrator itself is internal.
//! * [`model`]: model files, the fused forward pass, the per-pattern bank, and
//!   the model input ([`model::features`]) that training shares.
//! * [`geometry`], [`beam_fit`], [`pattern`], [`window`], [`adaptive`],
//!   [`consistency`]: the Janus beam maths, the geometry check, missing-beam
//!   patterns, the history ring buffer, the adaptive hold training shares, NEES
//!   and χ².
//! * [`fixed`]: fast fixed-point number text, identical to `{:.N}`.
//! * [`vertical`]: the depth rate as a fifth beam, with the attitude.
//! * [`output_guard`]: the last check on an answer's covariances (finite,
//!   positive semi-definite), which drivers apply to what they publish too.
//!
//! The simulated DVL that tests, the demo and benchmarks use is its own crate
//! (`dvl_gapfill_sim`), so the engine builds without `rand`.
//!
//! # Inside (crate-private)
//! `config` (the engine's parameters, re-exported by [`engine`]), `sample`
//! (validation), `outcome` (result types), `error`, `beam_covariance` (the completed beams' 4 × 4 covariance),
//! `estimator` (the fill maths: one sample + window + plan → estimate) and the
//! calibrator (`calibration::Calibrator`: self-scores, roll-outs, mirrors, the
//! outage guard, κ and ρ). `docs/estimator.md` maps one step through them.
#![warn(missing_docs)]
#![warn(unreachable_pub)]

pub mod adaptive;
mod beam_covariance;
pub mod beam_fit;
pub mod calibration;
mod config;
pub mod consistency;
pub mod defer;
pub mod engine;
mod error;
mod estimator;
pub mod faults;
pub mod fixed;
pub mod geometry;
pub mod model;
mod outcome;
pub mod output_guard;
pub mod pattern;
mod sample;
mod state_space;
pub mod vertical;
pub mod window;

pub use defer::Deferral;
pub use engine::{CalibrationConfig, DvlSample, Engine, EngineConfig, EngineError, Fill, Method, StepOutput, Withheld};
pub use faults::FaultConfig;
