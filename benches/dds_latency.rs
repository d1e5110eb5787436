//! DDS latency on loopback: a `DvlBeams` message published → the node's twist
//! received, one message in flight at a time, 2,000 messages (bounded: each
//! waits at most 1 s). Prints p50/p99/max. Loopback-only participants on a
//! random domain; run inside a private network namespace:
//!
//! `unshare -n sh -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo; cargo bench --bench dds_latency'`

use std::time::{Duration, Instant};

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node::{make_context, qos_profile, spawn, type_name};
use dvl_gapfill_ros::params::{NodeConfig, QosConfig, Reliability, RosEnv};
use dvl_gapfill_sim::{SimConfig, Simulator};
use futures::StreamExt;
use ros2_client::{Name, NodeName, NodeOptions};

const N: usize = 2000;

fn main() {
    let n: usize = std::env::var("DDS_LATENCY_N").ok().and_then(|s| s.parse().ok()).unwrap_or(N).clamp(10, 100_000);
    let domain = 100 + (std::process::id() % 100) as u16;
    let mut config = NodeConfig::defaults(&RosEnv::default()).expect("defaults");
    config.domain_id = domain;
    config.localhost_only = true;
    let node = spawn(config.clone()).expect("node");
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    let mut lat: Vec<Duration> = Vec::with_capacity(n);
    let mut lost = 0usize;
    rt.block_on(async {
        let ctx = make_context(domain, true).expect("context");
        let mut peer = ctx
            .new_node(NodeName::new("/", "latency_peer").unwrap(), NodeOptions::new().enable_rosout(false).start_parameter_services(false))
            .expect("peer");
        let reliable = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 10 });
        let in_topic = peer.create_topic(&Name::parse(&config.input_topic).unwrap(), type_name::<DvlBeams>(), &reliable).unwrap();
        let publisher = peer.create_publisher::<DvlBeams>(&in_topic, None).unwrap();
        let tw_topic =
            peer.create_topic(&Name::parse(&config.twist_topic).unwrap(), type_name::<TwistWithCovarianceStamped>(), &reliable).unwrap();
        let tw_sub = peer.create_subscription::<TwistWithCovarianceStamped>(&tw_topic, None).unwrap();
        let spin = peer.spinner().unwrap().spin();
        let body = async {
            tokio::time::timeout(Duration::from_secs(30), async {
                publisher.wait_for_subscription(&peer).await;
                tw_sub.wait_for_publisher(&peer).await;
            })
            .await
            .expect("discovery on loopback within 30 s");
            tokio::time::sleep(Duration::from_millis(300)).await;
            let cfg = SimConfig { seed: 5, rate_hz: 5.0, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() };
            let mut sim = Simulator::new(cfg, BeamGeometry::new(config.engine.geometry.clone()).unwrap());
            let mut twists = Box::pin(tw_sub.async_stream());
            for _ in 0..n {
                let msg = fake::dvl_beams(&sim.next_ping(), "dvl_link");
                let stamp = msg.header.stamp;
                let t0 = Instant::now();
                if publisher.async_publish(msg).await.is_err() {
                    lost += 1;
                    continue;
                }
                let got = tokio::time::timeout(Duration::from_secs(1), async {
                    while let Some(r) = twists.next().await {
                        if let Ok((t, _)) = r {
                            if t.header.stamp == stamp {
                                return true;
                            }
                        }
                    }
                    false
                })
                .await;
                match got {
                    Ok(true) => lat.push(t0.elapsed()),
                    _ => lost += 1,
                }
            }
        };
        tokio::select! { _ = body => {}, _ = spin => {} }
    });
    let report = node.stop().expect("node stop");
    lat.sort();
    let q = |p: f64| lat.get(((lat.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or_default();
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    println!(
        "dds_latency: {} messages, {} received, {} lost; publish->twist p50 {:.0} us, p99 {:.0} us, max {:.0} us (node: {} inputs, {} twists)",
        n,
        lat.len(),
        lost,
        us(q(0.5)),
        us(q(0.99)),
        lat.last().map(|d| us(*d)).unwrap_or(0.0),
        report.counters.inputs,
        report.twists_published
    );
}
