//! In-process integration: a DDS publisher → the node → a subscriber, for each
//! input type, on loopback-only participants with a unique domain per test.
//! Run inside a private network namespace (see `.ci/run`).

use crate::common;

use std::time::Duration;

use dvl_gapfill_core::engine::{DvlSample, Engine};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::RosMessage;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node;
use dvl_gapfill_ros::params::InputType;
use dvl_gapfill_ros::pipeline::{convert, twist_covariance};
use serde::Serialize;

fn check<T: RosMessage + Clone + Serialize + Send + 'static>(input: InputType, msgs: Vec<T>, to_sample: impl Fn(&T) -> DvlSample) {
    let domain = common::unique_domain();
    let config = common::node_config(input, domain);
    let handle = node::spawn(config.clone()).expect("node starts");
    let samples: Vec<DvlSample> = msgs.iter().map(&to_sample).collect();
    let got = common::exchange(&config, msgs, Duration::from_millis(10), Duration::from_secs(30));
    let report = handle.stop().expect("node stops cleanly");

    // what an engine run on the same samples computes
    let mut engine = Engine::new(config.engine.clone(), ModelBank::empty()).unwrap();
    let expected: Vec<_> = samples.iter().map(|s| engine.step(s).unwrap()).filter(|o| o.velocity.is_some()).collect();
    let with_beams = samples.iter().filter(|s| s.beams.iter().any(|b| b.is_some())).count();
    assert!(expected.len() < samples.len(), "the run must contain a sample without a twist");
    assert!(expected.len() <= with_beams);

    assert_eq!(got.statuses.len(), samples.len(), "one status per input sample (domain {domain}, report {report:?})");
    assert_eq!(got.twists.len(), expected.len(), "one twist per sample with ≥ 1 valid beam and a velocity");
    for (t, e) in got.twists.iter().zip(&expected) {
        assert_eq!(t.header.stamp, Time::from_secs_f64(e.stamp).unwrap(), "stamp preserved");
        assert_eq!(t.header.frame_id, "dvl_link");
        let v = e.velocity.unwrap();
        assert_eq!([t.twist.twist.linear.x, t.twist.twist.linear.y, t.twist.twist.linear.z], [v.x, v.y, v.z]);
        assert_eq!(t.twist.covariance, twist_covariance(e.covariance.as_ref(), config.angular_variance));
    }
    for (s, m) in got.statuses.iter().zip(&samples) {
        assert_eq!(s.header.stamp, Time::from_secs_f64(m.stamp).unwrap());
    }
    assert_eq!(report.twists_published as usize, expected.len());
    assert_eq!(report.counters.inputs as usize, samples.len());
}

#[test]
fn dvl_beams_in_twist_out() {
    let msgs: Vec<_> = common::pings(80, 11).iter().map(|p| fake::dvl_beams(p, "dvl_link")).collect();
    check(InputType::DvlBeams, msgs, convert::from_dvl_beams);
}

#[test]
fn marine_acoustic_dvl_in_twist_out() {
    let msgs: Vec<_> = common::pings(80, 12).iter().map(|p| fake::marine_dvl(p, "dvl_link")).collect();
    check(InputType::MarineAcousticDvl, msgs, |m| convert::from_marine_dvl(m).expect("bottom track"));
}

#[test]
fn water_linked_dvl_in_twist_out() {
    let msgs: Vec<_> = common::pings(80, 13).iter().map(|p| fake::waterlinked_dvl(p, "dvl_link")).collect();
    check(InputType::WaterLinkedDvl, msgs, |m| convert::from_waterlinked_dvl(m).expect("4 beams"));
}

#[test]
fn the_random_demo_runs_for_its_duration_and_stops() {
    let domain = common::unique_domain().to_string();
    let t0 = std::time::Instant::now();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
        .args(["demo", "--scenario", "random", "--duration", "3", "--rate-hz", "10", "--seed", "3", "--domain", &domain, "--quiet"])
        .env("ROS_LOCALHOST_ONLY", "1")
        .output()
        .expect("demo starts");
    let dt = t0.elapsed().as_secs_f64();
    assert!(out.status.success(), "demo failed: {}", String::from_utf8_lossy(&out.stderr));
    assert!((2.5..20.0).contains(&dt), "demo took {dt} s");
    // quiet: only the summary, which counts what the node answered
    let text = String::from_utf8_lossy(&out.stdout);
    let shown: u64 = text.split(" statuses shown").next().and_then(|h| h.rsplit(' ').next()).and_then(|n| n.parse().ok()).unwrap_or(0);
    assert!(shown >= 10, "the node answered the simulated DVL: {text}");
}
