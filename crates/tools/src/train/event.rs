//! [`TrainEvent`]: what training reports while it runs (epochs, exact
//! targets, remarks), and how it prints.

use super::EXACT_TARGET_RMS_MPS;
use dvl_gapfill_core::pattern::Pattern;

/// What training reports while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// One epoch of one network finished.
    Epoch {
        /// The pattern.
        pattern: Pattern,
        /// The calibration twin (trained without the calibration rows) rather than the shipped network.
        twin: bool,
        /// Epoch number, 1-based.
        epoch: usize,
        /// Epochs per network.
        epochs: usize,
        /// Mean training loss (normalized MSE).
        loss: f64,
        /// Validation score: velocity RMSE, m/s (beam residual RMSE for one missing beam).
        val: f64,
        /// The adaptive hold's score on the same rows.
        hold: f64,
        /// The score is a beam residual RMSE (one missing beam).
        beam_residual: bool,
    },
    /// One network was not fitted: its target is zero on every training window.
    Exact {
        /// The pattern.
        pattern: Pattern,
        /// The calibration twin rather than the shipped network.
        twin: bool,
        /// Epochs per network (skipped).
        epochs: usize,
    },
    /// A remark (fine-tuning start, ...).
    Note(String),
}

impl std::fmt::Display for TrainEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainEvent::Epoch { pattern, twin, epoch, epochs, loss, val, hold, beam_residual } => write!(
                f,
                "{pattern}{}: epoch {epoch:>3}/{epochs} loss {loss:.4} val {} {val:.5} (hold {hold:.5})",
                if *twin { " (calibration twin)" } else { "" },
                if *beam_residual { "beam residual rmse" } else { "velocity rmse" }
            ),
            TrainEvent::Exact { pattern, twin, .. } => write!(
                f,
                "{pattern}{}: target below {EXACT_TARGET_RMS_MPS:e} m/s RMS on every training window (the missing beam is a linear \
                 function of the other three, as in synthesized beams): no gradient steps, output head set to zero",
                if *twin { " (calibration twin)" } else { "" }
            ),
            TrainEvent::Note(s) => f.write_str(s),
        }
    }
}
