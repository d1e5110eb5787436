//! The errors the engine returns instead of an output.

use crate::geometry::GeometryError;

/// Errors the engine returns instead of an output (the sample is dropped, state unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The configuration is unusable.
    #[error("invalid engine configuration: {0}")]
    Config(String),
    /// Geometry invalid.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The message carried a number of beams other than four.
    #[error("expected 4 beams, got {found}: this engine supports four-beam Janus DVLs only")]
    WrongBeamCount {
        /// Beams found.
        found: usize,
    },
    /// The stamp is NaN or infinite.
    #[error("sample stamp {0} is not finite")]
    BadStamp(f64),
    /// Same stamp as the previous sample.
    #[error("duplicate stamp {0} s: sample dropped")]
    DuplicateStamp(f64),
}
