//! [`RosArgsError`], every way the ROS arguments or the parameters can be
//! wrong, and [`Origin`], where a parameter value came from, so that each
//! message can name the file and line or the `-p` argument.

use std::fmt;
use std::path::PathBuf;

/// Errors from parsing ROS arguments or checking parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosArgsError {
    /// A flag inside `--ros-args` that rcl does not know.
    #[error("unknown ROS argument `{0}` (known: -r/--remap, -p/--param, --params-file, --log-level, -e/--enclave, --log-config-file, --log-file-name, --enable/--disable-*-logs)")]
    UnknownFlag(String),
    /// A flag that needs a value came last.
    #[error("ROS argument `{0}` needs a value")]
    MissingValue(String),
    /// A `-r` rule that is not `from:=to`.
    #[error("bad remap rule `{0}`: expected `from:=to`, `__node:=name` or `__ns:=/namespace`")]
    BadRemap(String),
    /// A `-p` rule that is not `name:=value`.
    #[error("bad parameter rule `{0}`: expected `name:=value` (YAML value)")]
    BadParamRule(String),
    /// An unknown log level.
    #[error("bad log level `{0}`: use debug, info, warn, error or fatal (optionally `logger:=level`)")]
    BadLogLevel(String),
    /// A node name or namespace that ROS would not accept.
    #[error("bad {what} `{value}`: {why}")]
    BadName {
        /// `node name` or `namespace`.
        what: &'static str,
        /// The value given.
        value: String,
        /// What is wrong.
        why: String,
    },
    /// The params file cannot be read.
    #[error("cannot read parameters file {file}: {reason}")]
    FileRead {
        /// The file.
        file: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// The params file is not YAML of the expected shape.
    #[error("parameters file {file}: {reason}")]
    FileFormat {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A parameter that the node does not declare.
    #[error("unknown parameter `{key}` ({origin}){hint}")]
    UnknownParam {
        /// The parameter name.
        key: String,
        /// Where it was set.
        origin: Origin,
        /// A "did you mean" hint, or empty.
        hint: String,
    },
    /// A value of the wrong type, or out of range, or not one of the choices.
    #[error("parameter `{key}` ({origin}): {reason}")]
    BadValue {
        /// The parameter name.
        key: String,
        /// Where it was set.
        origin: Origin,
        /// What is wrong.
        reason: String,
    },
}

/// Where a parameter value came from.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// The declared default.
    Default,
    /// A `--params-file`, with the line of the key when it could be found.
    File {
        /// The file.
        file: PathBuf,
        /// 1-based line of the key, if found.
        line: Option<usize>,
    },
    /// A `-p` argument (the rule as given).
    Arg(String),
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::Default => write!(f, "default"),
            Origin::File { file, line: Some(l) } => write!(f, "file {} line {l}", file.display()),
            Origin::File { file, line: None } => write!(f, "file {}", file.display()),
            Origin::Arg(a) => write!(f, "command line `-p {a}`"),
        }
    }
}
