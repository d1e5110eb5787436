//! The node configuration from ROS arguments, for the node and the offline
//! commands alike: one code path (`RosArgs::parse`, then `NodeConfig::from_args`),
//! so a params file or `-p` rule means the same, and is refused with the same
//! message, whether the node or `replay`, `train`, `eval` or `calibrate` reads it.

use std::path::PathBuf;

use dvl_gapfill_ros::params::{ConfigError, NodeConfig, RosEnv};
use dvl_gapfill_rosargs::RosArgs;

use crate::error::CliError;

/// The node configuration of `argv` (`--ros-args` blocks; anything outside a
/// block is a usage error) in the environment `env`, exactly as the node builds it.
pub fn config_from_ros_argv(argv: &[String], env: &RosEnv) -> Result<NodeConfig, CliError> {
    let ros = RosArgs::parse(argv).map_err(ConfigError::from)?;
    if !ros.other.is_empty() {
        return Err(CliError::UnexpectedArgs(ros.other.clone()));
    }
    Ok(NodeConfig::from_args(&ros, env)?)
}

/// An offline command's parameters: `--config FILE`, then `--ros-args` as the node takes them.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ParamArgs {
    /// ROS params file, as the node reads it (e.g. config/params.yaml or a preset); short for
    /// `--ros-args --params-file FILE`, applied before the --ros-args.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// ROS arguments, last on the command line, resolved as the node resolves them:
    /// `--ros-args [--params-file FILE]... [-p name:=value]...` (later wins; an unknown key,
    /// wrong type or out-of-range value is refused, exit 2).
    #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true, value_name = "ROS_ARG")]
    pub ros_args: Option<Vec<String>>,
}

impl ParamArgs {
    /// The ROS command line these flags stand for: `--config` as a first `--params-file`,
    /// then the `--ros-args` block.
    pub fn ros_argv(&self) -> Vec<String> {
        let mut argv: Vec<String> = vec!["--ros-args".into()];
        if let Some(c) = &self.config {
            argv.push("--params-file".into());
            argv.push(c.display().to_string());
        }
        argv.extend(self.ros_args.iter().flatten().cloned());
        argv
    }

    /// The node configuration (offline: no `ROS_*` environment).
    pub fn resolve(&self) -> Result<NodeConfig, CliError> {
        config_from_ros_argv(&self.ros_argv(), &RosEnv::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct T {
        #[arg(short = 'o')]
        out: Option<String>,
        #[arg(num_args = 1..)]
        inputs: Vec<String>,
        #[command(flatten)]
        params: ParamArgs,
    }

    fn parse(argv: &[&str]) -> T {
        T::try_parse_from(std::iter::once("x").chain(argv.iter().copied())).expect("parses")
    }

    #[test]
    fn ros_args_take_the_rest_of_the_line_after_positionals_and_options() {
        let t = parse(&["a.mcap", "b.mcap", "-o", "out", "--config", "c.yaml", "--ros-args", "--params-file", "f.yaml", "-p", "x:=1"]);
        assert_eq!(t.inputs, ["a.mcap", "b.mcap"]);
        assert_eq!(t.out.as_deref(), Some("out"));
        assert_eq!(t.params.ros_argv(), ["--ros-args", "--params-file", "c.yaml", "--params-file", "f.yaml", "-p", "x:=1"]);
        assert_eq!(parse(&["a"]).params.ros_argv(), ["--ros-args"]);
    }

    #[test]
    fn bad_parameters_are_the_nodes_errors() {
        let t = parse(&["a", "--ros-args", "-p", "geometry.tilt_deg:=95"]);
        let e = t.params.resolve().unwrap_err();
        let node = config_from_ros_argv(&t.params.ros_argv(), &RosEnv::default()).unwrap_err();
        assert_eq!(e.to_string(), node.to_string());
        assert!(e.to_string().contains("geometry.tilt_deg") && e.exit_code() == 2, "{e}");
        let e = parse(&["a", "--ros-args", "-p", "engine.metod:=hold"]).params.resolve().unwrap_err();
        assert!(e.to_string().contains("engine.method") && e.exit_code() == 2, "{e}");
        let e = parse(&["a", "--ros-args", "-p", "x:=1", "--", "stray"]).params.resolve().unwrap_err();
        assert!(matches!(e, CliError::UnexpectedArgs(_)), "{e}");
    }
}
