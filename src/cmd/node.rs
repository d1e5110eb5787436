//! The `node` and `demo` subcommands (clap argument structs and their runners).

use std::collections::HashMap;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{NodeName, NodeOptions};

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::sim::{SimConfig, Simulator};
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node::{advertise, make_context, qos_profile, spawn, subscribe, NodeError};
use dvl_gapfill_ros::params::{ConfigError, InputType, NodeConfig, QosConfig, Reliability, RosEnv};
use dvl_gapfill_rosargs::RosArgs;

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

/// `dvl_gapfill demo`: simulated DVL + node + live console view, loopback only.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Simulated DVL ping rate, Hz (default 1: the shipped models' rate; at another rate they are not run).
    #[arg(long, default_value_t = 1.0)]
    pub rate_hz: f64,
    /// Simulator seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// ROS domain id (default: ROS_DOMAIN_ID, else 0). Participants are loopback-only regardless.
    #[arg(long)]
    pub domain: Option<u16>,
    /// Directory of models (default: the shipped models; an empty value = physics hold only).
    #[arg(long, value_parser = super::replay::path_or_empty)]
    pub model_dir: Option<std::path::PathBuf>,
    /// Print one line per sample (default); with --quiet only the summary.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the node until Ctrl-C.
pub fn run_node(args: &NodeArgs) -> Result<(), CliError> {
    let ros = RosArgs::parse(&args.ros_args).map_err(ConfigError::from)?;
    if !ros.other.is_empty() {
        return Err(CliError::UnexpectedArgs(ros.other.clone()));
    }
    let config = NodeConfig::from_args(&ros, &RosEnv::from_process())?;
    if args.check {
        println!("{config:#?}");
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

/// Runs the demo: simulated DvlBeams on DDS → node → console view.
pub fn run_demo(args: &DemoArgs) -> Result<(), CliError> {
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0 && args.rate_hz <= 100.0) {
        return Err(CliError::Usage(format!("--rate-hz {} must be in (0, 100]", args.rate_hz)));
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(CliError::Usage(format!("--duration {d} must be a positive number of seconds")));
        }
    }
    crate::logging::init_node(None);
    let env = RosEnv::from_process();
    let mut config = NodeConfig::defaults(&env)?;
    config.domain_id = match args.domain {
        Some(d) if d <= 232 => d,
        Some(d) => return Err(CliError::Usage(format!("--domain {d} must be 0..=232"))),
        None => config.domain_id,
    };
    config.localhost_only = true;
    // the demo's simulated peer is a plain participant: the demo never runs secured
    config.security = None;
    config.input_type = InputType::DvlBeams;
    config.model_dir = match &args.model_dir {
        Some(d) if d.as_os_str().is_empty() => None,
        Some(d) => Some(d.clone()),
        None => Some(dvl_gapfill_ros::pipeline::SHIPPED_MODELS.into()),
    };
    let geometry = BeamGeometry::new(config.engine.geometry.clone()).map_err(|e| CliError::Usage(e.to_string()))?;
    let node = spawn(config.clone())?;
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| CliError::Runtime(e.to_string()))?;
    let result = rt.block_on(demo_peer(&config, geometry, args));
    let report = node.stop()?;
    let (sent, shown) = result?;
    println!(
        "demo: {sent} pings sent, {shown} statuses shown; node: {} inputs, {} twists, {} withheld, {} diagnostics",
        report.counters.inputs, report.twists_published, report.counters.withheld, report.diagnostics_published
    );
    Ok(())
}

/// The demo's simulated DVL: 5 mm/s beam noise, single-beam dropouts and
/// 1.5–8 s multi-beam outages.
fn demo_sim_config(args: &DemoArgs) -> SimConfig {
    SimConfig {
        seed: args.seed,
        rate_hz: args.rate_hz,
        beam_noise_mps: 0.005,
        single_dropout_prob: 0.05,
        outage_rate_per_s: 0.08,
        outage_s: [1.5, 8.0],
        ..SimConfig::default()
    }
}

/// The demo's first lines: what runs where, the legend, the column titles.
fn print_demo_header(config: &NodeConfig, args: &DemoArgs) {
    println!(
        "dvl_gapfill demo on domain {} (loopback only): simulated DVL {} Hz -> {} -> {}; Ctrl-C stops",
        config.domain_id, args.rate_hz, config.input_topic, config.twist_topic
    );
    println!("{DEMO_LEGEND}");
    println!("{:>10} {:>6} {:>8} {:^9} {:>26} {:>20} {:>7}", "stamp", "ptn", "fill", "beams", "velocity [m/s]", "sigma [m/s]", "err");
}

async fn demo_peer(config: &NodeConfig, geometry: BeamGeometry, args: &DemoArgs) -> Result<(u64, u64), CliError> {
    let ctx = make_context(config.domain_id, true)?;
    let dds = |what: &str, e: String| CliError::Node(NodeError::Dds { what: what.into(), reason: e });
    let mut node = ctx
        .new_node(
            NodeName::new("/", "dvl_gapfill_demo_sim").map_err(|e| dds("demo node", format!("{e:?}")))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| dds("demo node", format!("{e:?}")))?;
    let sensor = qos_profile(&QosConfig { reliability: Reliability::BestEffort, depth: 10 });
    let reliable = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 10 });
    let publisher = advertise::<DvlBeams>(&mut node, &config.input_topic, &sensor, "input")?;
    let tw_sub = subscribe::<TwistWithCovarianceStamped>(&mut node, &config.twist_topic, &reliable, "twist")?;
    let st_sub = subscribe::<GapFillStatus>(&mut node, &config.status_topic, &reliable, "status")?;
    let spinner = node.spinner().map_err(|e| dds("spinner", e.to_string()))?.spin();

    let mut sim = Simulator::new(demo_sim_config(args), geometry);
    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
    let mut ticker = tokio::time::interval(period);
    let stop_after = args.duration.map(Duration::from_secs_f64);
    let start = tokio::time::Instant::now();
    let mut truth: HashMap<(i32, u32), nalgebra::Vector3<f64>> = HashMap::new();
    let mut twists: HashMap<(i32, u32), TwistWithCovarianceStamped> = HashMap::new();
    let mut pending: HashMap<(i32, u32), GapFillStatus> = HashMap::new();
    let mut tw_stream = Box::pin(tw_sub.async_stream());
    let mut st_stream = Box::pin(st_sub.async_stream());
    let ctrl_c = tokio::signal::ctrl_c();
    futures::pin_mut!(ctrl_c, spinner);
    let (mut sent, mut shown) = (0u64, 0u64);
    if !args.quiet {
        print_demo_header(config, args);
    }
    loop {
        if stop_after.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        tokio::select! {
            _ = &mut ctrl_c => break,
            _ = &mut spinner => break,
            _ = ticker.tick() => {
                let ping = sim.next_ping();
                let msg = fake::dvl_beams(&ping, "dvl_link");
                truth.insert((msg.header.stamp.sec, msg.header.stamp.nanosec), ping.velocity);
                if publisher.async_publish(msg).await.is_ok() { sent += 1; }
            }
            // Twist and status come on two readers in either order: a line is
            // printed once both are in (or at the status alone when it says withheld).
            Some(Ok((t, _))) = tw_stream.next() => {
                let key = (t.header.stamp.sec, t.header.stamp.nanosec);
                match pending.remove(&key) {
                    Some(s) => { shown += 1; if !args.quiet { println!("{}", demo_line(&s, Some(&t), truth.remove(&key))); } }
                    None => { twists.insert(key, t); }
                }
            }
            Some(Ok((s, _))) = st_stream.next() => {
                let key = (s.header.stamp.sec, s.header.stamp.nanosec);
                let twist = twists.remove(&key);
                if twist.is_some() || s.state == GapFillStatus::STATE_WITHHELD {
                    shown += 1;
                    if !args.quiet { println!("{}", demo_line(&s, twist.as_ref(), truth.remove(&key))); }
                } else {
                    pending.insert(key, s);
                }
                if truth.len() > 1000 { truth.clear(); }
                if twists.len() > 1000 { twists.clear(); }
                if pending.len() > 1000 { pending.clear(); }
            }
        }
    }
    Ok((sent, shown))
}

/// The demo's column legend, printed above the table.
pub const DEMO_LEGEND: &str =
    "columns: stamp = ping time [s]; ptn = missing-beam pattern (full, m2 = beam 2 missing, m23 = beams 2+3 ...); \
fill = how the velocity was completed (measured, model, hold, average, virtual_beam); beams = per beam 1..4: M measured, F filled, - lost; \
velocity and sigma = published twist and its 1-sigma per axis; err = |published - simulated truth| [m/s]";

/// One console line: stamp, pattern, fill, per-beam state (`M` measured, `F`
/// filled, `-` lost), velocity, σ and the error against the simulator's truth.
pub fn demo_line(s: &GapFillStatus, twist: Option<&TwistWithCovarianceStamped>, truth: Option<nalgebra::Vector3<f64>>) -> String {
    let beams: String = s
        .beam_source
        .iter()
        .enumerate()
        .map(|(i, b)| {
            format!(
                "{}{}",
                i + 1,
                match *b {
                    GapFillStatus::SOURCE_MEASURED => 'M',
                    GapFillStatus::SOURCE_FILLED => 'F',
                    _ => '-',
                }
            )
        })
        .collect::<Vec<_>>()
        .join("");
    let stamp = s.header.stamp.to_secs_f64() % 100_000.0;
    match twist {
        Some(t) => {
            let l = &t.twist.twist.linear;
            let c = &t.twist.covariance;
            let err = truth
                .map(|v| format!("{:.3}", ((l.x - v.x).powi(2) + (l.y - v.y).powi(2) + (l.z - v.z).powi(2)).sqrt()))
                .unwrap_or_default();
            format!(
                "{stamp:>10.1} {:>6} {:>8} {beams:^9} [{:>7.3},{:>7.3},{:>7.3}] [{:.3},{:.3},{:.3}] {err:>7}",
                s.pattern,
                s.fill,
                l.x,
                l.y,
                l.z,
                c[0].sqrt(),
                c[7].sqrt(),
                c[14].sqrt()
            )
        }
        None => format!("{stamp:>10.1} {:>6} {:>8} {beams:^9} {:>26} {}", s.pattern, s.fill, "(no velocity)", s.reason),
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

    #[test]
    fn demo_rejects_bad_options_before_starting_dds() {
        let a = DemoArgs { duration: Some(-1.0), rate_hz: 5.0, seed: 1, domain: None, model_dir: None, quiet: true };
        assert!(matches!(run_demo(&a), Err(CliError::Usage(_))));
        let a = DemoArgs { duration: Some(1.0), rate_hz: 0.0, ..a };
        assert!(matches!(run_demo(&a), Err(CliError::Usage(_))));
    }
}
