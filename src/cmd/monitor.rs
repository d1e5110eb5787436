//! `dvl_gapfill monitor`: arguments and the terminal loop.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use ratatui::crossterm::event::{self as ct, KeyCode, KeyModifiers};

use dvl_gapfill_ros::params::RosEnv;
use dvl_gapfill_tools::monitor::{bag_events, draw, spawn_bag, spawn_live, Dashboard};

use crate::error::CliError;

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

/// Runs the dashboard until q / Esc / Ctrl-C (or `--duration`).
pub fn run(a: &MonitorArgs) -> Result<(), CliError> {
    if !std::io::stdout().is_terminal() || !std::io::stdin().is_terminal() {
        return Err(CliError::Usage(
            "monitor draws a live dashboard and needs a terminal on stdin and stdout: run it in a terminal (ssh -t for a remote one), \
             or replay the bag into a file with `dvl_gapfill replay BAG -o OUT.mcap --json SCORES.json` and read that"
                .into(),
        ));
    }
    if !(a.speed.is_finite() && a.speed > 0.0) {
        return Err(CliError::Usage(format!("--speed {} must be a positive number", a.speed)));
    }
    let mut config = super::params::ParamArgs { config: a.config.clone(), ros_args: None }.resolve()?;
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
                None => RosEnv::from_process().domain()?,
            };
            spawn_live(config.clone(), tx)?;
            format!("live, domain {} (loopback only)", config.domain_id)
        }
    };
    let mut dash = Dashboard::new(source, config.twist_topic.clone());
    let mut terminal = ratatui::try_init().map_err(|e| CliError::Usage(format!("monitor needs a terminal ({e}): run it in a terminal, or write the node's output to a file with `dvl_gapfill replay BAG -o OUT.mcap` and read that")))?;
    let started = Instant::now();
    let result = (|| -> Result<(), CliError> {
        for _ in 0..u64::MAX {
            while let Ok(ev) = rx.try_recv() {
                dash.on_event(ev, started.elapsed().as_secs_f64());
            }
            terminal.draw(|f| draw(f, &dash, started.elapsed().as_secs_f64())).map_err(|e| CliError::Runtime(format!("terminal: {e}")))?;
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
