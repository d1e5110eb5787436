//! The learned part: one LSTM per missing-beam pattern, stored as safetensors
//! with its metadata in the header, validated on load, and the bank of them.
//!
//! A model reads a sequence of `window_len + 1` feature vectors: the window's
//! past samples, oldest first, then the current sample as the adaptive hold
//! ([`crate::adaptive`]) estimated it. It outputs a correction in *target coordinates*:
//! * `open_velocity` (2 or 3 beams missing): the velocity correction to the hold
//!   along an orthonormal basis of the directions the measured beams leave open;
//! * `beam_residual` (1 beam missing): the missing beam minus the value the exact
//!   three-beam solution implies (the DVL's error velocity, zero on synthesized data).
//!
//! Modules by job: [`meta`] (what a file means), [`fused`] (the hot-path
//! forward pass), [`memo`] (a repeated pass answered from the last one), `candle` (candle-nn's pass, feature `candle`: training and
//! the reference), [`bank`] (one model per pattern); this module reads,
//! validates and writes the files. `tests/it/model_files.rs` pins the passes to
//! each other and to golden outputs.

pub mod bank;
#[cfg(feature = "candle")]
pub mod candle;
mod error;
pub mod features;
mod file;
pub mod fused;
mod gap_model;
mod memo;
pub mod meta;

pub use bank::{ModelBank, ModelProblem, ProblemKind};
#[cfg(feature = "candle")]
pub use candle::CandleLstm;
pub use error::ModelError;
pub use file::{file_stem, from_bytes, load, load_as_trained, save, to_bytes, write_atomic, Expectation};
#[cfg(test)]
use fused::{fast_sigmoid, fast_tanh};
pub use fused::{FusedLstm, Isa, LstmWeights, Scratch, TENSOR_NAMES};
#[allow(unused_imports)] // named by the tools' docs
pub(crate) use fused::{ISA_ENV, SKIP_TENSOR};
pub use gap_model::{Backend, GapModel};
pub use memo::PassCounts;
pub(crate) use memo::PassMemo;
#[cfg(test)]
use meta::scale_at;
pub use meta::{HeldOut, HoldBase, ModelMeta, TargetKind, TrainingInfo, FORMAT};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::Pattern;

    #[test]
    fn scale_is_piecewise_linear_and_extrapolates() {
        let k = [[1.0, 1.0], [5.0, 3.0], [10.0, 8.0]];
        assert_eq!(scale_at(&k, 0.0), 1.0);
        assert!((scale_at(&k, 3.0) - 2.0).abs() < 1e-12);
        assert!((scale_at(&k, 20.0) - 18.0).abs() < 1e-12);
        assert_eq!(scale_at(&[], 3.0), 1.0);
    }

    #[test]
    fn fast_tanh_and_sigmoid_match_std_within_5e_7() {
        let mut worst = (0f32, 0f32);
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let e = (fast_tanh(x) - x.tanh()).abs();
            let s = (fast_sigmoid(x) - 1.0 / (1.0 + (-x).exp())).abs();
            worst = (worst.0.max(e), worst.1.max(s));
        }
        assert!(worst.0 < 5e-7 && worst.1 < 5e-7, "max error tanh {} sigmoid {}", worst.0, worst.1);
        assert!((fast_tanh(1e9) - 1.0).abs() < 2e-7 && (fast_tanh(-1e9) + 1.0).abs() < 2e-7);
        assert!(fast_tanh(f32::NAN).is_nan());
    }

    #[test]
    fn target_kind_and_output_size_follow_the_pattern() {
        assert_eq!(TargetKind::output_size(Pattern::from_missing(&[0])), 1);
        assert_eq!(TargetKind::output_size(Pattern::from_missing(&[0, 1])), 1);
        assert_eq!(TargetKind::output_size(Pattern::from_missing(&[0, 1, 2])), 2);
    }
}
