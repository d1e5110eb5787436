//! The dvl_gapfill engine: keeps an AUV's DVL velocity alive when beams drop
//! out. Plain synchronous Rust with no ROS and no command line:
//! `sample in → completed beams, velocity, covariance, status out`
//! ([`engine::Engine::step`]). The live node, bag replay, evaluation and
//! training all drive this same code.
//!
//! # The public surface
//! * [`engine`]: what a driver needs: [`engine::Engine`] and its
//!   [`engine::EngineConfig`], the sample it takes ([`engine::DvlSample`]) and
//!   the answer it gives ([`engine::StepOutput`], [`engine::Fill`],
//!   [`engine::Withheld`], [`engine::Fallback`], [`engine::Method`]).
//! * [`faults`]: the faulty-beam screening's parameters
//!   ([`faults::FaultConfig`]) and verdicts ([`faults::Exclusion`]), and the
//!   four-beam consistency test that training and scoring share;
//!   [`lookahead`]: deciding a suspect four-beam ping with the next one in hand.
//! * [`calibration`]: the online calibration's parameters
//!   ([`calibration::SelfScoreConfig`]) and reports ([`calibration::PatternReport`],
//!   [`calibration::OutageScaleReport`]); the calibrator itself is internal.
//! * [`model`]: model files, the fused forward pass, the per-pattern bank, and
//!   the model input ([`model::features`]) that training shares.
//! * [`fixed`]: fast fixed-point number text, identical to `{:.N}`.
//! * [`beam_covariance`]: the 4 × 4 covariance of the completed beams
//!   ([`engine::StepOutput::beam_covariance`]), for beam-level consumers.
//! * [`geometry`], [`beam_fit`], [`pattern`], [`window`], [`adaptive`],
//!   [`consistency`]: the Janus beam maths, the geometry check, missing-beam
//!   patterns, the history ring buffer, the adaptive hold, NEES and χ².
//! * [`sim`]: a seeded DVL simulator for tests and demos.
//!
//! # Inside (crate-private)
//! `config` (the engine's parameters, re-exported by [`engine`]), `sample` (validation), `outcome` (result types), `error`, `estimator` (the
//! fill maths: one sample + window + plan → estimate) and the calibrator
//! (`calibration::Calibrator`: self-scores, roll-outs, mirrors, the outage
//! guard, κ and ρ). `docs/estimator.md` maps one step through them.
#![warn(missing_docs)]

pub mod adaptive;
pub mod beam_covariance;
pub mod beam_fit;
pub mod calibration;
mod config;
pub mod consistency;
pub mod engine;
mod error;
mod estimator;
pub mod faults;
pub mod fixed;
pub mod geometry;
pub mod lookahead;
pub mod model;
mod outcome;
pub mod pattern;
mod sample;
pub mod sim;
pub mod window;
