//! The `demo` subcommand: a simulated DVL, the node and a console view, on
//! loopback only. By default a scripted 20 s cycle of beam losses shows every
//! kind of sample (full pings, a one-beam exact solve, two- and three-missing
//! model fills, an outage whose σ grows, the recovery, and a faulty beam
//! excluded), the same lines on every run; `--scenario random` keeps random dropouts.
//! The script is [`script`], the table's lines [`line`].

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{NodeName, NodeOptions};

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node::{advertise, make_context, qos_profile, spawn, subscribe, NodeError};
use dvl_gapfill_ros::params::{InputType, NodeConfig, QosConfig, Reliability, RosEnv};
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};

use crate::error::CliError;

mod line;
mod script;

use line::{demo_line, demo_titles, Known, DEMO_LEGEND};
pub use script::Scenario;
use script::{next_ping, Legend, PingClock, SCRIPT_CYCLE_S};

/// `dvl_gapfill demo`: simulated DVL + node + live console view, loopback only.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// What the simulated DVL loses: `scripted` (a fixed 20 s cycle showing every kind of
    /// sample, the same on every run) or `random` (random dropouts, see --seed).
    #[arg(long, value_enum, default_value_t = Scenario::Scripted)]
    pub scenario: Scenario,
    /// Simulated DVL ping rate, Hz (default: the configuration's rate, 1 Hz or the
    /// preset's; at another rate than the models' they are not run).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Simulator seed (motion and beam noise; the dropouts with `--scenario random`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A preset of config/presets (name, e.g. `water_linked_a50`, or a YAML path): its
    /// geometry, ping rate and model bank. Names are looked up under ./config/presets, then
    /// in the presets shipped with the binary (an installed share/dvl_gapfill/config/presets).
    #[arg(long, value_name = "NAME|FILE")]
    pub preset: Option<String>,
    /// Wall-clock speed-up (stamps unchanged: the node sees the same DVL), e.g. 10 plays
    /// the 20 s script in 2 s. For tests and impatient people.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// ROS domain id (default: ROS_DOMAIN_ID, else 0). Participants are loopback-only regardless.
    #[arg(long)]
    pub domain: Option<u16>,
    /// Directory of models (default: the shipped models, or the preset's; an empty value = physics hold only).
    #[arg(long, value_parser = super::replay::path_or_empty)]
    pub model_dir: Option<PathBuf>,
    /// Print one line per sample (default); with --quiet only the summary.
    #[arg(long)]
    pub quiet: bool,
}

/// The demo's simulated DVL: 5 mm/s beam noise; random dropouts only in the random scenario.
fn demo_sim_config(args: &DemoArgs, rate_hz: f64) -> SimConfig {
    let random = args.scenario == Scenario::Random;
    SimConfig {
        seed: args.seed,
        rate_hz,
        beam_noise_mps: 0.005,
        single_dropout_prob: if random { 0.05 } else { 0.0 },
        outage_rate_per_s: if random { 0.08 } else { 0.0 },
        outage_s: [1.5, 8.0],
        ..SimConfig::default()
    }
}

/// The node configuration of the demo: defaults or a preset, loopback only, no security.
fn demo_config(args: &DemoArgs) -> Result<NodeConfig, CliError> {
    let env = RosEnv::from_process();
    let mut config = match &args.preset {
        None => NodeConfig::defaults(&env)?,
        Some(p) => {
            let file = preset_file(p)?;
            let argv = ["--ros-args".to_string(), "--params-file".to_string(), file.display().to_string()];
            super::params::config_from_ros_argv(&argv, &env)?
        }
    };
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
        None if args.preset.is_some() => config.model_dir,
        None => Some(dvl_gapfill_ros::pipeline::SHIPPED_MODELS.into()),
    };
    Ok(config)
}

/// The file of preset `p`: a path as given, else `config/presets/<p>.yaml` under the
/// current folder, else the shipped one (an installed package's share/dvl_gapfill/config).
fn preset_file(p: &str) -> Result<PathBuf, CliError> {
    let direct = PathBuf::from(p);
    if direct.is_file() {
        return Ok(direct);
    }
    let named = PathBuf::from("config/presets").join(format!("{p}.yaml"));
    if named.is_file() {
        return Ok(named);
    }
    dvl_gapfill_ros::shipped::file(&named).ok_or_else(|| {
        CliError::Usage(format!(
            "--preset {p}: no file {p}, no {} here and none shipped with this binary (give the preset's path)",
            named.display()
        ))
    })
}

/// Runs the demo: simulated DvlBeams on DDS → node → console view.
pub fn run_demo(args: &DemoArgs) -> Result<(), CliError> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(CliError::Usage(format!("--duration {d} must be a positive number of seconds")));
        }
    }
    if !(args.speed.is_finite() && args.speed > 0.0 && args.speed <= 100.0) {
        return Err(CliError::Usage(format!("--speed {} must be in (0, 100]", args.speed)));
    }
    let config = demo_config(args)?;
    let rate_hz = args.rate_hz.unwrap_or(1.0 / config.engine.sample_period_s);
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100.0) {
        return Err(CliError::Usage(format!("--rate-hz {rate_hz} must be in (0, 100]")));
    }
    crate::logging::init_node(None);
    let geometry = BeamGeometry::new(config.engine.geometry.clone()).map_err(|e| CliError::Usage(e.to_string()))?;
    let node = spawn(config.clone())?;
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| CliError::Runtime(e.to_string()))?;
    let result = rt.block_on(demo_peer(&config, geometry, args, rate_hz));
    let report = node.stop()?;
    let run = result?;
    let first = run.first_twist_s.map(|s| format!("{s:.1} s")).unwrap_or_else(|| "never".into());
    println!(
        "demo: {} pings sent, {} statuses shown, first twist after {first}; node: {} inputs, {} twists, {} withheld, {} diagnostics",
        run.sent, run.shown, report.counters.inputs, report.twists_published, report.counters.withheld, report.diagnostics_published
    );
    Ok(())
}

/// The demo's first lines: what runs where, the legend, the column titles.
fn print_demo_header(config: &NodeConfig, args: &DemoArgs, rate_hz: f64) {
    let what = match args.scenario {
        Scenario::Scripted => format!("scripted {SCRIPT_CYCLE_S:.0} s cycle"),
        Scenario::Random => format!("random dropouts, seed {}", args.seed),
    };
    println!(
        "dvl_gapfill demo on domain {} (loopback only): simulated DVL {rate_hz} Hz ({what}) -> {} -> {}; Ctrl-C stops",
        config.domain_id, config.input_topic, config.twist_topic
    );
    println!("{DEMO_LEGEND}");
    println!("{}", demo_titles());
}

/// What the demo's peer saw.
struct DemoRun {
    sent: u64,
    shown: u64,
    /// Wall time from the start of the peer to the first twist, s.
    first_twist_s: Option<f64>,
}

/// Lines waiting for their twist and status (they come on two readers in either order).
#[derive(Default)]
struct Pending {
    known: HashMap<(i32, u32), Known>,
    legends: HashMap<(i32, u32), Legend>,
    twists: HashMap<(i32, u32), TwistWithCovarianceStamped>,
    statuses: HashMap<(i32, u32), GapFillStatus>,
}

impl Pending {
    /// Remembers what the demo sent as ping `key`: its truth, its four-beam solve's error, its legend.
    fn sent(&mut self, key: (i32, u32), ping: &SimPing, geometry: &BeamGeometry, legend: Option<Legend>) {
        let dvl_err_mps = (ping.pattern == Pattern::ALL_MEASURED).then(|| (geometry.solve_all(&ping.beams) - ping.velocity).norm());
        self.known.insert(key, Known { truth: Some(ping.velocity), dvl_err_mps });
        if let Some(l) = legend {
            self.legends.insert(key, l);
        }
    }

    /// The console lines of the sample `key` (its legend first), forgetting it.
    fn lines(&mut self, key: (i32, u32), status: &GapFillStatus, twist: Option<&TwistWithCovarianceStamped>) -> Vec<String> {
        let mut out: Vec<String> = self.legends.remove(&key).map(|l| format!("{:>10} -- {}", "", l.text(status))).into_iter().collect();
        out.push(demo_line(status, twist, self.known.remove(&key).unwrap_or_default()));
        out
    }

    /// Bounded memory: forgets everything once a map holds 1000 samples nobody answered.
    fn trim(&mut self) {
        if self.known.len() > 1000 || self.twists.len() > 1000 || self.statuses.len() > 1000 {
            *self = Pending::default();
        }
    }
}

async fn demo_peer(config: &NodeConfig, geometry: BeamGeometry, args: &DemoArgs, rate_hz: f64) -> Result<DemoRun, CliError> {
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
    let start = tokio::time::Instant::now();
    let ctrl_c = tokio::signal::ctrl_c();
    let mut terminate =
        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).map_err(|e| CliError::Runtime(e.to_string()))?;
    futures::pin_mut!(ctrl_c, spinner);
    // the node's reader and writers first, so no scripted ping is lost to discovery
    let matched = async {
        publisher.wait_for_subscription(&node).await;
        tw_sub.wait_for_publisher(&node).await;
        st_sub.wait_for_publisher(&node).await;
    };
    let settled = async {
        let _ = tokio::time::timeout(Duration::from_secs(5), matched).await;
        // matched on our side; give the node's side of the match a moment
        tokio::time::sleep(Duration::from_millis(300)).await;
    };
    tokio::select! {
        _ = settled => {}
        _ = &mut spinner => return Err(dds("spinner", "stopped during discovery".into())),
    }
    let mut sim = Simulator::new(demo_sim_config(args, rate_hz), geometry.clone());
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / (rate_hz * args.speed)));
    let stop_after = args.duration.map(Duration::from_secs_f64);
    let mut pending = Pending::default();
    let mut tw_stream = Box::pin(tw_sub.async_stream());
    let mut st_stream = Box::pin(st_sub.async_stream());
    let mut run = DemoRun { sent: 0, shown: 0, first_twist_s: None };
    if !args.quiet {
        print_demo_header(config, args, rate_hz);
    }
    let show = |lines: Vec<String>, run: &mut DemoRun| {
        run.shown += 1;
        if !args.quiet {
            lines.iter().for_each(|l| println!("{l}"));
        }
    };
    loop {
        if stop_after.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        tokio::select! {
            _ = &mut ctrl_c => break,
            _ = terminate.recv() => break,
            _ = &mut spinner => break,
            _ = ticker.tick() => {
                let (ping, legend) = next_ping(&mut sim, args.scenario, PingClock { index: run.sent, rate_hz });
                let msg = fake::dvl_beams(&ping, "dvl_link");
                let key = (msg.header.stamp.sec, msg.header.stamp.nanosec);
                pending.sent(key, &ping, &geometry, legend);
                if publisher.async_publish(msg).await.is_ok() { run.sent += 1; }
            }
            Some(Ok((t, _))) = tw_stream.next() => {
                run.first_twist_s.get_or_insert(start.elapsed().as_secs_f64());
                let key = (t.header.stamp.sec, t.header.stamp.nanosec);
                match pending.statuses.remove(&key) {
                    Some(s) => { let lines = pending.lines(key, &s, Some(&t)); show(lines, &mut run); }
                    None => { pending.twists.insert(key, t); }
                }
            }
            Some(Ok((s, _))) = st_stream.next() => {
                let key = (s.header.stamp.sec, s.header.stamp.nanosec);
                let twist = pending.twists.remove(&key);
                if twist.is_some() || s.state == GapFillStatus::STATE_WITHHELD {
                    let lines = pending.lines(key, &s, twist.as_ref());
                    show(lines, &mut run);
                } else {
                    pending.statuses.insert(key, s);
                }
                pending.trim();
            }
        }
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_rejects_bad_options_before_starting_dds() {
        let a = DemoArgs {
            duration: Some(-1.0),
            scenario: Scenario::Scripted,
            rate_hz: Some(5.0),
            seed: 1,
            preset: None,
            speed: 1.0,
            domain: None,
            model_dir: None,
            quiet: true,
        };
        assert!(matches!(run_demo(&a), Err(CliError::Usage(_))));
        let a = DemoArgs { duration: Some(1.0), rate_hz: Some(0.0), ..a };
        assert!(matches!(run_demo(&a), Err(CliError::Usage(_))));
    }
}
