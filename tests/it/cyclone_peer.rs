//! A real peer nobody here wrote: Eclipse Cyclone DDS (Python binding) publishes
//! each input type to the in-process node and records its twists and statuses
//! (`tests/peers/cyclone_peer.py`). Needs `pip install cyclonedds`; fails with
//! that instruction when it is missing. Loopback only: the node's participant
//! is 127.0.0.1-only and Cyclone gets a CYCLONEDDS_URI bound to 127.0.0.1 with
//! unicast discovery; run inside a private network namespace (see `.ci/run`).

use crate::common;

use std::path::Path;
use std::process::Command;

use dvl_gapfill_core::engine::{DvlSample, Engine};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_msgs::RosMessage;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node;
use dvl_gapfill_ros::params::InputType;
use dvl_gapfill_ros::pipeline::{convert, twist_covariance};
use dvl_gapfill_sim::SimPing;
use serde_json::{json, Value};

fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".into())
}

fn require_cyclonedds() {
    let ok = Command::new(python()).args(["-c", "import cyclonedds"]).status().map(|s| s.success()).unwrap_or(false);
    assert!(ok, "the Cyclone DDS peer test needs the Python package `cyclonedds`: run `pip install cyclonedds` (or set PYTHON to an interpreter that has it)");
}

fn loopback_uri(domain: u16) -> String {
    format!(
        "<CycloneDDS><Domain Id=\"{domain}\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>"
    )
}

fn run(input: InputType, kind: &str, to_sample: impl Fn(&SimPing) -> DvlSample) {
    require_cyclonedds();
    let domain = common::unique_domain();
    let config = common::node_config(input, domain);
    let pings = common::pings(60, 21 + domain as u64);
    let samples: Vec<DvlSample> = pings.iter().map(&to_sample).collect();
    let msgs: Vec<Value> = pings
        .iter()
        .map(|p| {
            let h = fake::dvl_beams(p, "dvl_link").header;
            json!({"sec": h.stamp.sec, "nanosec": h.stamp.nanosec, "frame_id": "dvl_link", "velocity": p.beams.to_vec(), "valid": (0..4).map(|i| !p.pattern.is_missing(i)).collect::<Vec<_>>(), "altitude": p.altitude})
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in.json");
    let out = dir.path().join("out.json");
    let topic = |t: &str| format!("rt{t}");
    std::fs::write(&inputs, json!({"topic": topic(&config.input_topic), "twist_topic": topic(&config.twist_topic), "status_topic": topic(&config.status_topic), "period_s": 0.01, "messages": msgs}).to_string()).unwrap();

    let handle = node::spawn(config.clone()).expect("node starts");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/cyclone_peer.py");
    let res = Command::new(python())
        .arg(&script)
        .args(["--domain", &domain.to_string(), "--type", kind, "--inputs", inputs.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .env("CYCLONEDDS_URI", loopback_uri(domain))
        .output()
        .expect("run python");
    let report = handle.stop().expect("node stops");
    let got: Value = serde_json::from_slice(&std::fs::read(&out).unwrap_or_default()).unwrap_or(Value::Null);
    assert!(
        res.status.success() && got["matched"] == true,
        "Cyclone peer failed (status {:?}, report {report:?}):\n{}",
        res.status,
        String::from_utf8_lossy(&res.stderr)
    );

    let mut engine = Engine::new(config.engine.clone(), ModelBank::empty()).unwrap();
    let expected: Vec<_> = samples.iter().map(|s| engine.step(s).unwrap()).filter(|o| o.velocity.is_some()).collect();
    let statuses = got["statuses"].as_array().unwrap();
    let twists = got["twists"].as_array().unwrap();
    assert_eq!(statuses.len(), samples.len(), "one status per sample; node report {report:?}");
    assert_eq!(twists.len(), expected.len(), "one twist per sample with a velocity");
    assert!(expected.len() < samples.len());
    for (t, e) in twists.iter().zip(&expected) {
        let stamp = t["sec"].as_f64().unwrap() + t["nanosec"].as_f64().unwrap() * 1e-9;
        assert!((stamp - e.stamp).abs() < 1e-6, "stamp {stamp} vs {}", e.stamp);
        assert_eq!(t["frame_id"], "dvl_link");
        let v = e.velocity.unwrap();
        let f = |x: &Value| f64::from_bits(x.as_u64().expect("f64 bits"));
        let lin: Vec<f64> = t["linear"].as_array().unwrap().iter().map(f).collect();
        assert_eq!(lin, vec![v.x, v.y, v.z]);
        let cov: Vec<f64> = t["covariance"].as_array().unwrap().iter().map(f).collect();
        assert_eq!(cov, twist_covariance(e.covariance.as_ref(), config.angular_variance).to_vec());
    }
}

#[test]
fn cyclone_publishes_dvl_beams() {
    run(InputType::DvlBeams, "beams", |p| convert::from_dvl_beams(&fake::dvl_beams(p, "dvl_link")));
}

#[test]
fn cyclone_publishes_marine_acoustic_dvl() {
    run(InputType::MarineAcousticDvl, "marine", |p| convert::from_marine_dvl(&fake::marine_dvl(p, "dvl_link")).unwrap());
}

#[test]
fn cyclone_publishes_water_linked_dvl() {
    run(InputType::WaterLinkedDvl, "wl", |p| convert::from_waterlinked_dvl(&fake::waterlinked_dvl(p, "dvl_link")).unwrap());
}

#[test]
fn type_names_match_the_python_peer() {
    let py = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/cyclone_peer.py")).unwrap();
    for t in [
        dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams::DDS_TYPE,
        dvl_gapfill_msgs::marine_acoustic_msgs::Dvl::DDS_TYPE,
        dvl_gapfill_msgs::dvl_msgs::Dvl::DDS_TYPE,
        dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped::DDS_TYPE,
        dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus::DDS_TYPE,
    ] {
        assert!(py.contains(&format!("typename=\"{t}\"")), "{t} missing from cyclone_peer.py");
    }
}
