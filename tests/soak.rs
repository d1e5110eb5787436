//! Soak: the node (`node::spawn`, loopback-only, unique domain, shipped models)
//! fed by the simulator with dropouts at a 50 Hz stamp rate, sent as fast as
//! the node keeps up (at most `WINDOW` samples in flight, every wait bounded).
//! Checks, matching outputs to inputs by header stamp:
//! * every input produced exactly one status, and exactly one twist iff the
//!   same engine run offline on the same samples claims a velocity (so no
//!   sample with ≥ 1 valid beam is lost silently);
//! * resident memory (VmRSS) start/peak/end stays flat;
//! * prints the publish → twist latency p50/p99/max.
//!
//! Short (3,000 samples) by default; `DVL_GAPFILL_SOAK_FULL=1` runs 180,000
//! (one hour of a 50 Hz DVL). Run inside a private network namespace
//! (`scripts/test.sh`).

#[path = "it/common/mod.rs"]
mod common;

use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node::{self, make_context, qos_profile, type_name};
use dvl_gapfill_ros::params::{InputType, QosConfig, Reliability};
use dvl_gapfill_ros::pipeline::convert;
use dvl_gapfill_sim::{SimConfig, Simulator};
use futures::StreamExt;
use ros2_client::{Name, NodeName, NodeOptions};

/// Samples in flight at most (sent, status not yet received).
const WINDOW: usize = 64;

fn key(t: Time) -> (i32, u32) {
    (t.sec, t.nanosec)
}

fn vm_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

#[test]
fn soak_every_sample_answered_memory_flat() {
    let full = std::env::var("DVL_GAPFILL_SOAK_FULL").is_ok_and(|v| v == "1");
    let n: usize = if full { 180_000 } else { 3_000 };
    let domain = common::unique_domain();
    let mut config = common::node_config(InputType::DvlBeams, domain);
    config.model_dir = Some(Path::new(env!("CARGO_MANIFEST_DIR")).join("models"));
    let deep = QosConfig { reliability: Reliability::Reliable, depth: 1000 };
    config.qos_in = deep;
    config.qos_out = deep;
    let sim_cfg = SimConfig {
        seed: 42,
        rate_hz: 50.0,
        single_dropout_prob: 0.08,
        outage_rate_per_s: 0.05,
        outage_s: [0.5, 4.0],
        beam_noise_mps: 0.005,
        ..SimConfig::default()
    };
    let geom = BeamGeometry::new(config.engine.geometry.clone()).expect("geometry");

    // what the node must answer: the same engine offline on the same samples
    let mut engine = dvl_gapfill_ros::pipeline::build_engine(&config).expect("engine");
    assert_eq!(engine.bank().len(), 14, "shipped models load");
    let mut sim = Simulator::new(sim_cfg.clone(), geom.clone());
    let mut want_twist = vec![false; n];
    let mut with_beams = 0usize;
    let mut index: HashMap<(i32, u32), u32> = HashMap::with_capacity(n);
    for (i, want) in want_twist.iter_mut().enumerate() {
        let m = fake::dvl_beams(&sim.next_ping(), "dvl_link");
        let s = convert::from_dvl_beams(&m);
        with_beams += usize::from(s.beams.iter().any(Option::is_some));
        *want = engine.step(&s).map(|o| o.velocity.is_some()).unwrap_or(false);
        assert!(index.insert(key(m.header.stamp), i as u32).is_none(), "stamps unique");
    }
    let expected_twists = want_twist.iter().filter(|w| **w).count();

    let handle = node::spawn(config.clone()).expect("node starts");
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    let mut twist_count = vec![0u8; n];
    let mut status_count = vec![0u8; n];
    let mut latency_us: Vec<u32> = Vec::with_capacity(n);
    let mut sent_at: Vec<Option<Instant>> = vec![None; n];
    let (rss_start, rss_peak, elapsed, stalled) = rt.block_on(async {
        let ctx = make_context(domain, true).expect("peer context");
        let mut peer = ctx
            .new_node(
                NodeName::new("/", &format!("soak_peer_{domain}")).expect("name"),
                NodeOptions::new().enable_rosout(false).start_parameter_services(false),
            )
            .expect("peer");
        let q = qos_profile(&deep);
        let in_t = peer.create_topic(&Name::parse(&config.input_topic).expect("topic"), type_name::<DvlBeams>(), &q).expect("topic");
        let publisher = peer.create_publisher::<DvlBeams>(&in_t, None).expect("publisher");
        let tw_t = peer
            .create_topic(&Name::parse(&config.twist_topic).expect("topic"), type_name::<TwistWithCovarianceStamped>(), &q)
            .expect("topic");
        let tw_sub = peer.create_subscription::<TwistWithCovarianceStamped>(&tw_t, None).expect("sub");
        let st_t = peer.create_topic(&Name::parse(&config.status_topic).expect("topic"), type_name::<GapFillStatus>(), &q).expect("topic");
        let st_sub = peer.create_subscription::<GapFillStatus>(&st_t, None).expect("sub");
        let spin = peer.spinner().expect("spinner").spin();
        let body = async {
            tokio::time::timeout(Duration::from_secs(30), async {
                publisher.wait_for_subscription(&peer).await;
                tw_sub.wait_for_publisher(&peer).await;
                st_sub.wait_for_publisher(&peer).await;
            })
            .await
            .expect("discovery on loopback within 30 s");
            tokio::time::sleep(Duration::from_millis(300)).await;
            let mut tw = Box::pin(tw_sub.async_stream());
            let mut st = Box::pin(st_sub.async_stream());
            let mut sim = Simulator::new(sim_cfg, geom);
            let mut statuses = 0usize;
            let mut rss_start = 0u64;
            let mut rss_peak = 0u64;
            let mut stalled = false;
            let t0 = Instant::now();
            let mut sent = 0usize;
            while statuses < n {
                if sent < n && sent - statuses.min(sent) < WINDOW {
                    let m = fake::dvl_beams(&sim.next_ping(), "dvl_link");
                    sent_at[sent] = Some(Instant::now());
                    publisher.async_publish(m).await.expect("publish");
                    sent += 1;
                    if sent == 500.min(n) {
                        rss_start = vm_rss_kib();
                    }
                    if sent.is_multiple_of(1000) {
                        rss_peak = rss_peak.max(vm_rss_kib());
                    }
                    continue;
                }
                // wait for an answer, at most 10 s (a stall fails the test below)
                let ev = tokio::time::timeout(Duration::from_secs(10), async {
                    tokio::select! {
                        Some(r) = tw.next() => r.ok().map(|(t, _)| (true, t.header.stamp)),
                        Some(r) = st.next() => r.ok().map(|(s, _)| (false, s.header.stamp)),
                    }
                })
                .await;
                match ev {
                    Err(_) => {
                        stalled = true;
                        break;
                    }
                    Ok(None) => {}
                    Ok(Some((is_twist, stamp))) => {
                        let Some(&i) = index.get(&key(stamp)) else { continue };
                        let i = i as usize;
                        if is_twist {
                            twist_count[i] = twist_count[i].saturating_add(1);
                            if let Some(t) = sent_at[i] {
                                latency_us.push(t.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
                            }
                        } else {
                            status_count[i] = status_count[i].saturating_add(1);
                            statuses += 1;
                        }
                    }
                }
            }
            // late twists (a status can overtake its twist across topics)
            let drain = tokio::time::sleep(Duration::from_millis(500));
            tokio::pin!(drain);
            loop {
                tokio::select! {
                    _ = &mut drain => break,
                    Some(Ok((t, _))) = tw.next() => if let Some(&i) = index.get(&key(t.header.stamp)) {
                        twist_count[i as usize] = twist_count[i as usize].saturating_add(1);
                    },
                }
            }
            (rss_start, rss_peak.max(vm_rss_kib()), t0.elapsed(), stalled)
        };
        tokio::select! {
            r = body => r,
            _ = spin => panic!("peer spinner ended"),
        }
    });
    let rss_end = vm_rss_kib();
    let report = handle.stop().expect("node stops cleanly");
    latency_us.sort_unstable();
    let q = |p: f64| latency_us.get(((latency_us.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(0);
    let lost_status = status_count.iter().filter(|c| **c == 0).count();
    let dup_status = status_count.iter().filter(|c| **c > 1).count();
    let twist_mismatch = (0..n).filter(|&i| twist_count[i] != u8::from(want_twist[i])).count();
    let withheld_with_beams = with_beams - expected_twists;
    println!(
        "soak: {n} samples ({with_beams} with >= 1 valid beam, {expected_twists} twists expected, {withheld_with_beams} withheld by the engine's rules) in {:.1} s ({:.0} samples/s); \
         statuses lost {lost_status}, duplicated {dup_status}; twist mismatches {twist_mismatch}; \
         latency publish->twist p50 {} us, p99 {} us, max {} us; VmRSS start {rss_start} KiB, peak {rss_peak} KiB, end {rss_end} KiB; node {:?}",
        elapsed.as_secs_f64(),
        n as f64 / elapsed.as_secs_f64(),
        q(0.5),
        q(0.99),
        latency_us.last().copied().unwrap_or(0),
        report.counters
    );
    assert!(!stalled, "the node stopped answering for 10 s");
    assert_eq!((lost_status, dup_status), (0, 0), "one status per input");
    assert_eq!(twist_mismatch, 0, "exactly one twist per sample the engine claims a velocity for, none otherwise");
    assert_eq!(report.counters.inputs as usize, n);
    assert_eq!(report.twists_published as usize, expected_twists);
    assert_eq!(report.publish_errors, 0);
    // flat: no growth beyond 32 MiB after the first 500 samples (allocator noise, DDS caches)
    assert!(rss_peak <= rss_start + 32 * 1024, "RSS start {rss_start} KiB, peak {rss_peak} KiB");
    assert!(rss_end <= rss_start + 32 * 1024, "RSS start {rss_start} KiB, end {rss_end} KiB");
}
