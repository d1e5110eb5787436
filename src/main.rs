//! `dvl_gapfill` command line: parses arguments, does I/O, calls the library.
//! Every subcommand returns an exit code (0 ok, 1 runtime failure, 2 usage/config error).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod error;
mod logging;

use cmd::demo::{run_demo, DemoArgs};
use cmd::node::{run_node, NodeArgs};

const NODE_ENV_HELP: &str = "Environment:
  ROS_DOMAIN_ID                  DDS domain (default 0)
  ROS_LOCALHOST_ONLY=1           loopback only (also ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
  ROS_SECURITY_ENABLE=true       DDS Security from an SROS2 keystore (needs a build with --features security)
  ROS_SECURITY_KEYSTORE=DIR      keystore root; the enclave directory is DIR/enclaves/<enclave>
  ROS_SECURITY_ENCLAVE_OVERRIDE  enclave name, wins over `--ros-args -e NAME` (default: the node's /ns/name)
  ROS_SECURITY_STRATEGY          Enforce (default: refuse to start without the enclave files) or Permissive (warn, run unsecured)
See docs/security.md.";

/// Keeps an AUV's DVL velocity alive when beams drop out.
#[derive(Debug, Parser)]
#[command(name = "dvl_gapfill", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the live ROS 2 node: `dvl_gapfill node --ros-args --params-file config/params.yaml ...`
    /// (`dvl_gapfill --ros-args ...` is the same, as `ros2 run dvl_gapfill dvl_gapfill --ros-args ...`).
    #[command(after_help = NODE_ENV_HELP)]
    Node(NodeArgs),
    /// Simulated DVL -> node -> live console view, loopback only, no ROS install needed.
    Demo(DemoArgs),
    /// Train the 14 per-pattern LSTMs from MissBeamNet-format CSV (CPU, candle).
    Train(cmd::train::TrainArgs),
    /// Evaluate baselines and the shipped models; paper-style tables (markdown, JSON).
    Eval(cmd::eval::EvalArgs),
    /// Replay a rosbag2 bag (MCAP, sqlite3, directory) or MissBeamNet CSV through the node logic into an MCAP.
    Replay(cmd::replay::ReplayArgs),
    /// Fit the beam directions from a recording with the DVL's own velocity; print the preset fragment (the tilt snapped to a common value, 15/20/22.5/25/30 deg, only within two standard errors of the fit) and check the configured geometry.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Terminal dashboard of the node's twist, status and /diagnostics (live over DDS, or --bag).
    Monitor(cmd::monitor::MonitorArgs),
}

/// The command line, with `node` put in front of a leading `--ros-args`: how a ROS 2
/// executable is started (`ros2 run dvl_gapfill dvl_gapfill --ros-args ...`, a launch file's
/// `Node` without `arguments`).
fn argv() -> Vec<std::ffi::OsString> {
    let mut argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if argv.get(1).is_some_and(|a| a == "--ros-args") {
        argv.insert(1, "node".into());
    }
    argv
}

fn main() -> ExitCode {
    let cli = Cli::parse_from(argv());
    if !matches!(cli.command, Command::Node(_) | Command::Demo(_)) {
        // offline tools: warnings (a missing model folder, an undecodable message) reach stderr
        logging::init(Some("warn"));
    }
    let result = match &cli.command {
        Command::Node(a) => run_node(a),
        Command::Demo(a) => run_demo(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Replay(a) => cmd::replay::run(a),
        Command::Monitor(a) => cmd::monitor::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dvl_gapfill: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_model_dir_parses_as_no_models_for_replay_and_demo() {
        let cli = Cli::try_parse_from(["dvl_gapfill", "replay", "in.csv", "-o", "out.mcap", "--model-dir", ""]).expect("parses");
        let Command::Replay(a) = cli.command else { panic!("not replay") };
        assert_eq!(a.node.model_dir, Some(std::path::PathBuf::new()));
        let cfg = a.node.resolve().expect("resolves");
        assert_eq!(cfg.model_dir, None, "empty = no models");
        let cli = Cli::try_parse_from(["dvl_gapfill", "demo", "--model-dir", ""]).expect("parses");
        let Command::Demo(d) = cli.command else { panic!("not demo") };
        assert_eq!(d.model_dir, Some(std::path::PathBuf::new()));
    }
}
