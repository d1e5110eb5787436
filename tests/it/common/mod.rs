//! Shared harness for the DDS tests: loopback-only participants on a unique
//! random domain per test, the node in-process, a peer that publishes inputs
//! and collects the node's outputs.
#![allow(dead_code)]

use std::sync::atomic::{AtomicU16, Ordering};
use std::time::Duration;

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_msgs::RosMessage;
use dvl_gapfill_ros::node::{make_secure_context, qos_profile, type_name};
use dvl_gapfill_ros::params::{InputType, NodeConfig, QosConfig, Reliability, RosEnv, SecurityConfig};
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};
use futures::StreamExt;
use ros2_client::{Context, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription};

use serde::Serialize;

/// `n` simulated 5 Hz pings (noise, single dropouts and outages of 0.6–2 s) with
/// the middle one made a no-beam sample (status only, no twist).
pub fn pings(n: usize, seed: u64) -> Vec<SimPing> {
    let cfg = SimConfig {
        seed,
        rate_hz: 5.0,
        single_dropout_prob: 0.12,
        outage_rate_per_s: 0.2,
        outage_s: [0.6, 2.0],
        beam_noise_mps: 0.005,
        ..SimConfig::default()
    };
    let mut v = Simulator::new(cfg, BeamGeometry::new(Default::default()).expect("default geometry")).take_pings(n);
    v[n / 2].pattern = dvl_gapfill_core::pattern::Pattern::NONE_MEASURED;
    v
}

static NEXT: AtomicU16 = AtomicU16::new(0);
static BASE: std::sync::OnceLock<u16> = std::sync::OnceLock::new();

/// A domain id in 1..=232 unique among the tests of this process (all
/// integration tests share it: a stride coprime to 232 from a per-process
/// start) and random across processes (so two test runs do not cross-talk).
pub fn unique_domain() -> u16 {
    let base = *BASE.get_or_init(|| {
        let seed = std::process::id() as u64
            ^ std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
        (seed % 232) as u16
    });
    1 + (base + 7 * NEXT.fetch_add(1, Ordering::SeqCst)) % 232
}

/// Node defaults for an input type, loopback-only on `domain` (set in the code
/// path, not through the environment).
pub fn node_config(input: InputType, domain: u16) -> NodeConfig {
    let mut c = NodeConfig::defaults(&RosEnv::default()).expect("defaults");
    c.input_type = input;
    c.domain_id = domain;
    c.localhost_only = true;
    c.node_name = format!("dvl_gapfill_test_{domain}");
    c
}

/// What the peer received.
pub struct Received {
    pub twists: Vec<TwistWithCovarianceStamped>,
    pub statuses: Vec<GapFillStatus>,
}

/// Publishes `msgs` on `config.input_topic` at `period` from a loopback-only
/// peer on the node's domain and collects twists and statuses until one status
/// per message arrived (or `timeout`). The peer waits until both its readers
/// and its writer are matched before publishing.
pub fn exchange<T: RosMessage + Clone + Serialize + Send + 'static>(
    config: &NodeConfig,
    msgs: Vec<T>,
    period: Duration,
    timeout: Duration,
) -> Received {
    exchange_with(config, None, msgs, period, timeout)
}

/// A test peer's node on `ctx` with a reliable publisher on the node's input topic
/// and a reliable subscription to its status topic.
pub struct Peer<T: RosMessage> {
    pub node: Node,
    pub publisher: Publisher<T>,
    pub statuses: Subscription<GapFillStatus>,
    /// The reliable QoS (depth 1000) the endpoints use, for further topics.
    pub reliable: QosProfile,
}

impl<T: RosMessage + Serialize> Peer<T> {
    pub fn new(ctx: &Context, config: &NodeConfig, name: &str) -> Self {
        let mut node = ctx
            .new_node(NodeName::new("/", name).expect("name"), NodeOptions::new().enable_rosout(false).start_parameter_services(false))
            .expect("peer node");
        let reliable = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 1000 });
        let in_topic = node.create_topic(&Name::parse(&config.input_topic).expect("topic"), type_name::<T>(), &reliable).expect("in topic");
        let publisher = node.create_publisher::<T>(&in_topic, None).expect("publisher");
        let st_topic = node
            .create_topic(&Name::parse(&config.status_topic).expect("topic"), type_name::<GapFillStatus>(), &reliable)
            .expect("status topic");
        let statuses = node.create_subscription::<GapFillStatus>(&st_topic, None).expect("status sub");
        Peer { node, publisher, statuses, reliable }
    }
}

/// [`exchange`] from a peer whose participant is secured by `security` (an
/// SROS2 enclave of its own), or plain with `None`.
pub fn exchange_with<T: RosMessage + Clone + Serialize + Send + 'static>(
    config: &NodeConfig,
    security: Option<&SecurityConfig>,
    msgs: Vec<T>,
    period: Duration,
    timeout: Duration,
) -> Received {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    rt.block_on(async {
        let ctx = make_secure_context(config.domain_id, true, security).expect("peer context");
        let mut peer = Peer::<T>::new(&ctx, config, &format!("peer_{}", config.domain_id));
        let tw_topic = peer
            .node
            .create_topic(&Name::parse(&config.twist_topic).expect("topic"), type_name::<TwistWithCovarianceStamped>(), &peer.reliable)
            .expect("twist topic");
        let tw_sub = peer.node.create_subscription::<TwistWithCovarianceStamped>(&tw_topic, None).expect("twist sub");
        let Peer { mut node, publisher, statuses: st_sub, .. } = peer;
        let spinner = node.spinner().expect("spinner").spin();
        let body = async {
            let matched = async {
                publisher.wait_for_subscription(&node).await;
                tw_sub.wait_for_publisher(&node).await;
                st_sub.wait_for_publisher(&node).await;
            };
            tokio::time::timeout(Duration::from_secs(30), matched)
                .await
                .expect("peer and node did not match within 30 s (discovery on loopback failed?)");
            // readers matched; give the reliable writers' heartbeats a moment
            tokio::time::sleep(Duration::from_millis(300)).await;
            let n = msgs.len();
            let mut twists = Vec::new();
            let mut statuses = Vec::new();
            let mut tw_stream = Box::pin(tw_sub.async_stream());
            let mut st_stream = Box::pin(st_sub.async_stream());
            let send = async {
                for m in msgs {
                    assert!(publisher.async_publish(m).await.is_ok(), "peer publish failed");
                    tokio::time::sleep(period).await;
                }
            };
            let recv = async {
                loop {
                    tokio::select! {
                        Some(Ok((t, _))) = tw_stream.next() => twists.push(t),
                        Some(Ok((s, _))) = st_stream.next() => { statuses.push(s); if statuses.len() >= n { break; } }
                    }
                }
                // late twists (sent before the last status) are already in; drain briefly
                let drain = tokio::time::sleep(Duration::from_millis(200));
                tokio::pin!(drain);
                loop {
                    tokio::select! {
                        _ = &mut drain => break,
                        Some(Ok((t, _))) = tw_stream.next() => twists.push(t),
                    }
                }
            };
            let _ = tokio::time::timeout(timeout, futures::future::join(send, recv)).await;
            Received { twists, statuses }
        };
        tokio::select! {
            r = body => r,
            _ = spinner => panic!("peer spinner ended"),
        }
    })
}
