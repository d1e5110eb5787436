//! The `node` subcommand (its clap arguments and its runner).

use dvl_gapfill_ros::params::RosEnv;

use crate::error::CliError;

/// `dvl_gapfill node [--check] --ros-args ...`: the live ROS 2 node.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Validate the parameters, print the resolved configuration and exit.
    #[arg(long)]
    pub check: bool,
    /// ROS arguments: `--ros-args [-r from:=to] [-p name:=value] [--params-file FILE] [--log-level L] [-e ENCLAVE] [--]`.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, value_name = "ROS_ARGS")]
    pub ros_args: Vec<String>,
}

/// Runs the node until Ctrl-C.
pub fn run_node(args: &NodeArgs) -> Result<(), CliError> {
    let config = super::params::config_from_ros_argv(&args.ros_args, &RosEnv::from_process())?;
    if args.check {
        println!("{config:#?}");
        println!("{}", models_line(&config));
        return Ok(());
    }
    crate::logging::init_node(config.log_level.as_deref());
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| CliError::Runtime(e.to_string()))?;
    let report = rt.block_on(dvl_gapfill_ros::node::run(config, async {
        let _ = tokio::signal::ctrl_c().await;
    }))?;
    log::info!("stopped: {report:?}");
    Ok(())
}

/// What `node --check` says of the model bank: the folder `model_dir` names and how
/// many models load from it (the node's own loader, with its checks).
fn models_line(config: &dvl_gapfill_ros::params::NodeConfig) -> String {
    use dvl_gapfill_ros::pipeline::{load_models, resolve_model_dir};
    match resolve_model_dir(config.model_dir.as_deref()) {
        Ok(Some(dir)) => {
            let shown = dir.canonicalize().unwrap_or_else(|_| dir.clone());
            format!("models: {} ({} loaded)", shown.display(), load_models(config).len())
        }
        Ok(None) => "models: none (model_dir is empty: physics hold only)".into(),
        Err(e) => format!("models: none ({e})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct T {
        #[command(flatten)]
        node: NodeArgs,
    }

    #[test]
    fn node_args_take_the_trailing_ros_args() {
        let t = T::try_parse_from([
            "x",
            "--check",
            "--ros-args",
            "-r",
            "__node:=a",
            "--params-file",
            "f.yaml",
            "-p",
            "x:=1",
            "--",
            "--ros-args",
            "--log-level",
            "debug",
        ])
        .unwrap();
        assert!(t.node.check);
        assert_eq!(
            t.node.ros_args,
            ["--ros-args", "-r", "__node:=a", "--params-file", "f.yaml", "-p", "x:=1", "--", "--ros-args", "--log-level", "debug"]
        );
    }

    #[test]
    fn stray_arguments_and_bad_parameters_are_usage_errors() {
        let e = run_node(&NodeArgs { check: true, ros_args: vec!["stray".into()] }).unwrap_err();
        assert!(matches!(e, CliError::UnexpectedArgs(_)) && e.exit_code() == 2);
        let e = run_node(&NodeArgs { check: true, ros_args: ["--ros-args", "-p", "geometry.tilt_deg:=95"].map(String::from).to_vec() })
            .unwrap_err();
        assert!(e.to_string().contains("geometry.tilt_deg") && e.exit_code() == 2, "{e}");
        assert!(run_node(&NodeArgs { check: true, ros_args: ["--ros-args", "-p", "geometry.tilt_deg:=22.5"].map(String::from).to_vec() })
            .is_ok());
    }
}
