//! The binary's error type: every library layer's error, and the exit code it maps to.

use std::path::PathBuf;

use dvl_gapfill_core::engine::EngineError;
use dvl_gapfill_core::model::ModelError;
use dvl_gapfill_ros::node::NodeError;
use dvl_gapfill_ros::params::ConfigError;
use dvl_gapfill_tools::data::DataError;
use dvl_gapfill_tools::eval::EvalError;
use dvl_gapfill_tools::monitor::MonitorError;
use dvl_gapfill_tools::replay::ReplayError;
use dvl_gapfill_tools::report::ReportError;
use dvl_gapfill_tools::train::TrainError;

/// A subcommand failure (printed as `dvl_gapfill: error: …`; exit code 1 or 2).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad command line or parameters.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The node failed.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// The engine refused the configuration.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// A replay failed.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// An evaluation failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The monitor's source could not start.
    #[error(transparent)]
    Monitor(#[from] MonitorError),
    /// The replay report could not be written.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A data file could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A model file could not be read or written.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A file could not be written or a folder created.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Arguments that are neither options nor inside `--ros-args`.
    #[error("unexpected argument(s) {0:?}: ROS arguments go after `--ros-args` (e.g. `dvl_gapfill node --ros-args -p input.type:=dvl_msgs/msg/DVL`)")]
    UnexpectedArgs(Vec<String>),
    /// A flag value the subcommand cannot use (the message names the flag).
    #[error("{0}")]
    Usage(String),
    /// A failure while running that no library error describes.
    #[error("{0}")]
    Runtime(String),
}

impl CliError {
    /// A write or create failure at `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> CliError {
        let path = path.into();
        move |source| CliError::Io { path, source }
    }

    /// Process exit code: 2 for usage, configuration and input-file errors, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Config(_)
            | CliError::UnexpectedArgs(_)
            | CliError::Usage(_)
            | CliError::Engine(_)
            | CliError::Data(_)
            | CliError::Model(_)
            | CliError::Eval(_) => 2,
            CliError::Train(TrainError::Candle { .. }) => 1,
            CliError::Train(_) => 2,
            CliError::Replay(ReplayError::Input { .. } | ReplayError::Data(_) | ReplayError::Node(_)) => 2,
            CliError::Monitor(MonitorError::Bag(_)) => 2,
            _ => 1,
        }
    }
}
