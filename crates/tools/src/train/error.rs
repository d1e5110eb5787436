//! [`TrainError`]: why training could not run or finish, one variant per
//! layer that can fail (options, data, candle, models, recordings, install).

use super::bank;
use dvl_gapfill_core::pattern::Pattern;

/// Why training could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A training option is not usable (the message names the flag and what to use).
    #[error("{0}")]
    Option(String),
    /// Too few rows or windows for a pattern.
    #[error("pattern {pattern}: {what}")]
    NotEnoughData {
        /// The pattern.
        pattern: Pattern,
        /// What is missing, with counts.
        what: String,
    },
    /// The beam geometry is invalid.
    #[error("geometry: {0}")]
    Geometry(#[from] dvl_gapfill_core::geometry::GeometryError),
    /// candle failed on a tensor operation.
    #[error("pattern {pattern}: candle: {source}")]
    Candle {
        /// The pattern being trained.
        pattern: Pattern,
        /// The candle error.
        #[source]
        source: candle_core::Error,
    },
    /// The trained model could not be built, saved or loaded.
    #[error(transparent)]
    Model(#[from] dvl_gapfill_core::model::ModelError),
    /// The engine refused the calibration configuration.
    #[error(transparent)]
    Engine(#[from] dvl_gapfill_core::engine::EngineError),
    /// A data file could not be read.
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
    /// A recording could not be read as training data.
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// The training recordings hold too few full pings.
    #[error(
        "the training recordings hold {found} full (four-beam) pings; need at least {needed}: record longer or add recordings ({detail})"
    )]
    TooFewPings {
        /// Full pings found.
        found: usize,
        /// Full pings needed.
        needed: usize,
        /// Per recording.
        detail: String,
    },
    /// A held-out recording could not be replayed.
    #[error(transparent)]
    Replay(#[from] crate::replay::ReplayError),
    /// The bank could not be staged or installed.
    #[error(transparent)]
    Install(#[from] bank::InstallError),
}
