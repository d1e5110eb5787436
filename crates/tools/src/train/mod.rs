//! Training the per-pattern LSTMs in Rust with candle on CPU.
//!
//! For each pattern the model learns the correction to the adaptive hold (see
//! [`dvl_gapfill_core::model`]): inputs are the window's past samples and the current hold
//! estimate; the target lives only in the directions the measured beams leave
//! open, so measured beams stay exact by construction. With `--augment F` a
//! share F of the training windows (0 by default) have their last 1–30 history
//! samples replaced by a hold roll-out of the same pattern, so the model also
//! sees windows filled during a sustained outage. Model selection (best epoch), error-covariance calibration
//! and outage growth are all done on validation rows that are neither test nor
//! training rows.

mod anchor;
pub mod bank;
pub mod blend;
pub mod blocks;
mod dataset;
mod error;
mod event;
mod example;
mod features;
mod fit;
pub mod from_bags;
pub mod init;
mod network;
mod options;
pub mod outage;
mod pattern;
pub mod prepare;
pub mod report;
pub mod ridge;
mod split;
mod validate;

pub use bank::{stage, train_bank, Rows, Staged};
pub use blocks::{split_blocks, BlockSplit};
pub use dataset::MAX_ROLLOUT;
pub use error::TrainError;
pub use event::TrainEvent;
pub use fit::EXACT_TARGET_RMS_MPS;
pub use options::{TrainContext, TrainOptions};
pub use outage::OUTAGE_KNOTS;
pub use pattern::{train_pattern, Trained};
pub use split::{split, split_missions, Split, CALIB_BLOCK};
pub use validate::{compare_on, Comparison};
