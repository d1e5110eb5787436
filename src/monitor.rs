//! `dvl_gapfill monitor`: a terminal dashboard (ratatui + crossterm) of the
//! node's twist, status and `/diagnostics`.
//!
//! * Live: subscribes over DDS like any ROS tool, on a loopback-only
//!   participant (domain `--domain`, else `ROS_DOMAIN_ID`, else 0).
//! * `--bag FILE`: plays a recorded output bag (one with the twist and status
//!   topics) at real time or `--speed X`; an input bag (DVL topic only) is
//!   first replayed through the engine ([`crate::replay::replay`]).
//!
//! Shows velocity and speed with σ, per-beam state, pattern, fill and model,
//! outage age, input rate (header stamps), the last minute of speed as a
//! sparkline, and the diagnostics level, message and warnings. `q`, `Esc` or
//! Ctrl-C quits and restores the terminal.

mod state;
mod view;

pub use state::{speed_sigma as state_speed_sigma, Dashboard, Event};

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use ratatui::crossterm::event::{self as ct, KeyCode, KeyModifiers};

use crate::error::CliError;
use crate::msgs::decode;
use crate::msgs::diagnostic_msgs::DiagnosticArray;
use crate::msgs::dvl_gapfill_msgs::GapFillStatus;
use crate::msgs::geometry_msgs::TwistWithCovarianceStamped;
use crate::params::NodeConfig;
use crate::replay::resolve_topic;

/// `dvl_gapfill monitor` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// Play this bag instead of subscribing over DDS (output bag, or an input bag that is replayed first).
    #[arg(long)]
    pub bag: Option<PathBuf>,
    /// Playback speed factor for --bag (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// ROS domain id for live mode (default ROS_DOMAIN_ID, else 0). The participant is loopback-only.
    #[arg(long)]
    pub domain: Option<u16>,
    /// ROS params file for topic names (and, for input bags, the replay).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Quit by itself after this many seconds (for scripts).
    #[arg(long)]
    pub duration: Option<f64>,
}

fn config_of(a: &MonitorArgs) -> Result<NodeConfig, CliError> {
    let r = crate::replay::ReplayArgs {
        bag: a.bag.clone().unwrap_or_default(),
        output: PathBuf::new(),
        config: a.config.clone(),
        input_topic: None,
        input_type: None,
        depth_topic: None,
        model_dir: None,
        mask: None,
        seed: 1,
        json: None,
        report: None,
        quiet: true,
    };
    crate::replay::replay_config(&r)
}

/// Timed events from a bag: (receive time, s, event), sorted. An input bag
/// (no status topic) is first replayed through the node logic in memory.
pub fn bag_events(path: &std::path::Path, config: &NodeConfig) -> Result<Vec<(f64, Event)>, CliError> {
    let ns = &config.namespace;
    let st = resolve_topic(&config.status_topic, ns);
    let mut bag = crate::bag::read_bag(path).map_err(|e| CliError::Usage(e.to_string()))?;
    if bag.topic_index(&st).is_none() {
        let mut o = crate::replay::ReplayOptions::new(config.clone());
        o.bag_name = path.display().to_string();
        o.keep_records = false;
        let mut w = crate::bag::McapBagWriter::new(path, std::io::Cursor::new(Vec::new())).map_err(|e| CliError::Runtime(e.to_string()))?;
        crate::replay::replay(&bag, Some(&mut w), &o).map_err(CliError::from)?;
        let bytes = w.finish_into_inner().map_err(|e| CliError::Runtime(e.to_string()))?.into_inner();
        bag = crate::bag::read_mcap_bytes(path, &bytes).map_err(|e| CliError::Runtime(e.to_string()))?;
    }
    let (ti, si, di) = (
        bag.topic_index(&resolve_topic(&config.twist_topic, ns)),
        bag.topic_index(&st),
        bag.topic_index(&resolve_topic(&config.diagnostics_topic, ns)),
    );
    let mut out = Vec::new();
    for m in &bag.messages {
        let t = m.log_time_ns as f64 * 1e-9;
        let ev = if Some(m.topic) == ti {
            decode::<TwistWithCovarianceStamped>(&m.data).ok().map(|t| Event::Twist(Box::new(t)))
        } else if Some(m.topic) == si {
            decode::<GapFillStatus>(&m.data).ok().map(Event::Status)
        } else if Some(m.topic) == di {
            decode::<DiagnosticArray>(&m.data).ok().map(Event::Diagnostics)
        } else {
            None
        };
        out.extend(ev.map(|e| (t, e)));
    }
    Ok(out)
}

fn spawn_bag(events: Vec<(f64, Event)>, speed: f64, tx: mpsc::Sender<Event>) {
    std::thread::spawn(move || {
        let start = Instant::now();
        let t0 = events.first().map(|e| e.0).unwrap_or(0.0);
        for (t, ev) in events {
            let due = Duration::from_secs_f64(((t - t0) / speed).clamp(0.0, 1e7));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            if tx.send(ev).is_err() {
                return;
            }
        }
        let _ = tx.send(Event::EndOfBag);
    });
}

fn spawn_live(config: NodeConfig, tx: mpsc::Sender<Event>) -> Result<(), CliError> {
    use futures::StreamExt;
    use ros2_client::{NodeName, NodeOptions};

    use crate::node::{make_context, qos_profile, subscribe};
    use crate::params::{QosConfig, Reliability};
    let ctx = make_context(config.domain_id, true)?;
    let dds = |what: &str, e: String| CliError::Node(crate::node::NodeError::Dds { what: what.into(), reason: e });
    let mut node = ctx
        .new_node(
            NodeName::new("/", "dvl_gapfill_monitor").map_err(|e| dds("monitor node", format!("{e:?}")))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| dds("monitor node", format!("{e:?}")))?;
    let reliable = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 10 });
    let tw = subscribe::<TwistWithCovarianceStamped>(&mut node, &config.twist_topic, &reliable, "twist")?;
    let st = subscribe::<GapFillStatus>(&mut node, &config.status_topic, &reliable, "status")?;
    let dg = subscribe::<DiagnosticArray>(&mut node, &config.diagnostics_topic, &reliable, "diagnostics")?;
    let spinner = node.spinner().map_err(|e| dds("spinner", e.to_string()))?;
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_all().build() else { return };
        rt.block_on(async move {
            let _node = node;
            let spin = spinner.spin();
            let mut a = Box::pin(tw.async_stream());
            let mut b = Box::pin(st.async_stream());
            let mut c = Box::pin(dg.async_stream());
            futures::pin_mut!(spin);
            loop {
                let ev = tokio::select! {
                    _ = &mut spin => return,
                    Some(Ok((m, _))) = a.next() => Event::Twist(Box::new(m)),
                    Some(Ok((m, _))) = b.next() => Event::Status(m),
                    Some(Ok((m, _))) = c.next() => Event::Diagnostics(m),
                };
                if tx.send(ev).is_err() {
                    return;
                }
            }
        });
    });
    Ok(())
}

/// Runs the dashboard until q / Esc / Ctrl-C (or `--duration`).
pub fn run(a: &MonitorArgs) -> Result<(), CliError> {
    if !(a.speed.is_finite() && a.speed > 0.0) {
        return Err(CliError::Usage(format!("--speed {} must be a positive number", a.speed)));
    }
    let mut config = config_of(a)?;
    let (tx, rx) = mpsc::channel();
    let source = match &a.bag {
        Some(b) => {
            let events = bag_events(b, &config)?;
            spawn_bag(events, a.speed, tx);
            format!("bag {} at {}x", b.display(), a.speed)
        }
        None => {
            config.domain_id = match a.domain {
                Some(d) if d <= 232 => d,
                Some(d) => return Err(CliError::Usage(format!("--domain {d} must be 0..=232"))),
                None => crate::params::RosEnv::from_process().domain()?,
            };
            spawn_live(config.clone(), tx)?;
            format!("live, domain {} (loopback only)", config.domain_id)
        }
    };
    let mut dash = Dashboard::new(source, config.twist_topic.clone());
    let mut terminal = ratatui::init();
    let started = Instant::now();
    let result = (|| -> Result<(), CliError> {
        for _ in 0..u64::MAX {
            while let Ok(ev) = rx.try_recv() {
                dash.on_event(ev, started.elapsed().as_secs_f64());
            }
            terminal
                .draw(|f| view::draw(f, &dash, started.elapsed().as_secs_f64()))
                .map_err(|e| CliError::Runtime(format!("terminal: {e}")))?;
            if a.duration.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
                return Ok(());
            }
            if ct::poll(Duration::from_millis(50)).map_err(|e| CliError::Runtime(format!("terminal: {e}")))? {
                if let ct::Event::Key(k) = ct::read().map_err(|e| CliError::Runtime(format!("terminal: {e}")))? {
                    let ctrl_c = k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    })();
    ratatui::restore();
    result
}
