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

use std::sync::mpsc;
use std::time::{Duration, Instant};

pub use view::{beam_sigma_text, draw};

use crate::replay::resolve_topic;
use dvl_gapfill_msgs::decode;
use dvl_gapfill_msgs::diagnostic_msgs::DiagnosticArray;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_ros::params::NodeConfig;

/// Why the monitor's event source could not start.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// The bag could not be read, or the in-memory replay output not written back.
    #[error(transparent)]
    Bag(#[from] crate::bag::BagError),
    /// Replaying an input bag through the node logic failed.
    #[error(transparent)]
    Replay(#[from] crate::replay::ReplayError),
    /// The DDS participant or a subscription could not be created.
    #[error(transparent)]
    Node(#[from] dvl_gapfill_ros::node::NodeError),
}

/// Timed events from a bag: (receive time, s, event), sorted. An input bag
/// (no status topic) is first replayed through the node logic in memory.
pub fn bag_events(path: &std::path::Path, config: &NodeConfig) -> Result<Vec<(f64, Event)>, MonitorError> {
    let ns = &config.namespace;
    let st = resolve_topic(&config.status_topic, ns);
    let mut bag = crate::bag::read_bag(path)?;
    if bag.topic_index(&st).is_none() {
        let mut o = crate::replay::ReplayOptions::new(config.clone());
        o.bag_name = path.display().to_string();
        o.keep_records = false;
        let mut w = crate::bag::McapBagWriter::new(path, std::io::Cursor::new(Vec::new()))?;
        crate::replay::replay(&bag, Some(&mut w), &o)?;
        let bytes = w.finish_into_inner()?.into_inner();
        bag = crate::bag::read_mcap_bytes(path, &bytes)?;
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
            decode::<GapFillStatus>(&m.data).ok().map(|s| Event::Status(Box::new(s)))
        } else if Some(m.topic) == di {
            decode::<DiagnosticArray>(&m.data).ok().map(Event::Diagnostics)
        } else {
            None
        };
        out.extend(ev.map(|e| (t, e)));
    }
    Ok(out)
}

/// Plays `events` on a thread at `speed` × real time into `tx`, then [`Event::EndOfBag`].
pub fn spawn_bag(events: Vec<(f64, Event)>, speed: f64, tx: mpsc::Sender<Event>) {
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

/// Subscribes (loopback-only participant on `config.domain_id`) to the
/// node's twist, status and diagnostics and forwards them into `tx` from a thread.
pub fn spawn_live(config: NodeConfig, tx: mpsc::Sender<Event>) -> Result<(), MonitorError> {
    use futures::StreamExt;
    use ros2_client::{NodeName, NodeOptions};

    use dvl_gapfill_ros::node::{make_context, qos_profile, subscribe};
    use dvl_gapfill_ros::params::{QosConfig, Reliability};
    let ctx = make_context(config.domain_id, true)?;
    let dds = |what: &str, e: String| dvl_gapfill_ros::node::NodeError::Dds { what: what.into(), reason: e };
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
                    Some(Ok((m, _))) = b.next() => Event::Status(Box::new(m)),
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
