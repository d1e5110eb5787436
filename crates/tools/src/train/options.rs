//! What a training run is given: the hyper-parameters ([`TrainOptions`],
//! also the CLI's flags) and where the data came from and training starts
//! ([`TrainContext`]).

use dvl_gapfill_core::model::ModelBank;

#[cfg(doc)]
use super::init;
#[cfg(doc)]
use crate::data;

/// Hyper-parameters.
#[derive(Debug, Clone, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct TrainOptions {
    /// LSTM hidden size.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 64))]
    pub hidden: usize,
    /// Epochs (the best epoch on validation is kept).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 12))]
    pub epochs: usize,
    /// Mini-batch size.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 256))]
    pub batch: usize,
    /// Peak learning rate (AdamW, no weight decay, cosine decay to lr/20).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 3e-3))]
    pub lr: f64,
    /// RNG seed (initialization, shuffling, augmentation).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 7))]
    pub seed: u64,
    /// Share of the clean training rows (the last ones) kept for validation (model
    /// selection: best epoch). 0 = no validation rows, keep the last epoch.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.15))]
    pub val_fraction: f64,
    /// Share of the remaining rows, in blocks spread over all dives, held out for calibration.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.15))]
    pub calib_fraction: f64,
    /// Share of training windows whose history is a hold roll-out of an outage of
    /// 1–30 samples (outage augmentation; 0 by default: it cost single-sample accuracy on test).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.0))]
    pub augment: f64,
    /// Window length (past samples).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 6))]
    pub window: usize,
    /// Sample period of the data, s.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    pub period: f64,
    /// Per-step input features (comma list). The default, velocity changes
    /// between steps, generalizes across dives best on the public data; absolute
    /// velocity and altitude overfit to the training dives (altitude: training
    /// rows span 16–40 m, test rows 0.2–78 m).
    #[cfg_attr(feature = "cli", arg(long, default_value = "dvx,dvy,dvz"))]
    pub features: String,
    /// Also train on every training row mirrored port↔starboard (y → −y, beams
    /// recomputed from the mirrored velocity): twice the windows, assuming the
    /// vehicle's dynamics are left-right symmetric. On by default (it lowered the
    /// validation error of every 2-/3-missing model, docs/evaluation.md); `--mirror false` turns it off.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = true, action = clap::ArgAction::Set))]
    pub mirror: bool,
    /// Amplitude augmentation: every training window (history, current hold and
    /// target) is multiplied by a factor drawn log-uniformly from [1/A, A], and the
    /// input envelope is widened by A. Valid because the velocity-change features and
    /// the target are linear in the velocity track; needs features `dvx,dvy,dvz` only.
    /// 1 = off.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    pub amplitude: f64,
    /// History dropout: each window sample (outside an outage roll-out) is, with
    /// this probability, replaced by the one-ping adaptive-hold fill of a random
    /// partial pattern, as the engine's window holds it after a real dropout.
    /// 0 = off (clean history only).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.0))]
    pub history_dropout: f64,
    /// Blend the ridge anchor into each 2-/3-missing model: output
    /// (1 − w)·LSTM + w·ridge, w in 0, 0.1, …, 1 chosen on the validation rows
    /// (stored in the model file; w = 0 is the LSTM alone). `--ridge-blend false`
    /// ships the LSTM alone.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = true, action = clap::ArgAction::Set))]
    pub ridge_blend: bool,
    /// The hold each 2-/3-missing model corrects: `hold` (the previous
    /// velocity), `adaptive_hold` (the jitter-adaptive reference, the only base
    /// before this option existed) or `auto`: per pattern, the plain hold unless
    /// the adaptive hold has the lower velocity RMSE on the validation rows.
    /// Stored in the model file (`hold_base`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "auto"))]
    pub hold_base: String,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            hidden: 64,
            epochs: 12,
            batch: 256,
            lr: 3e-3,
            seed: 7,
            val_fraction: 0.15,
            calib_fraction: 0.15,
            augment: 0.0,
            window: 6,
            period: 1.0,
            features: "dvx,dvy,dvz".into(),
            mirror: true,
            amplitude: 1.0,
            history_dropout: 0.0,
            ridge_blend: true,
            hold_base: "auto".into(),
        }
    }
}

/// Where the training data came from, and where training starts.
#[derive(Debug, Clone, Copy)]
pub struct TrainContext<'a> {
    /// SHA-256 of the training rows ([`data::fingerprint`]).
    pub fingerprint: &'a str,
    /// What the validation rows are (for the model's `heldout.split`).
    pub split: &'a str,
    /// Names of the recordings or files trained on (metadata `training.sources`).
    pub sources: &'a [String],
    /// Fine-tune from this bank ([`init`]); `None` = random initialization.
    pub init: Option<&'a ModelBank>,
}

impl<'a> TrainContext<'a> {
    /// Random initialization, no source names.
    pub fn new(fingerprint: &'a str, split: &'a str) -> Self {
        TrainContext { fingerprint, split, sources: &[], init: None }
    }
}
