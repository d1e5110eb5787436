//! Live replay equivalence: a bag's DVL messages published over DDS (loopback
//! only, unique domain) into the live node give bit-identical twists to
//! offline `replay` on the same bag. Run inside a private network namespace
//! (scripts/test.sh).

use crate::common;

use std::path::PathBuf;
use std::time::Duration;

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::window::BeamSource;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::{decode, encode};
use dvl_gapfill_ros::node;
use dvl_gapfill_ros::params::{InputType, NodeConfig, QosConfig, Reliability};
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator, SpikeConfig};
use dvl_gapfill_tools::bag::{read_bag, write_mcap};
use dvl_gapfill_tools::replay::{pings_bag, replay, ReplayOptions, ReplayOutput};

#[test]
fn live_node_and_offline_replay_give_bit_identical_twists() {
    let sim = SimConfig {
        seed: 21,
        // the shipped models' rate: at another ping rate they are (rightly) not run
        rate_hz: 1.0,
        single_dropout_prob: 0.1,
        outage_rate_per_s: 0.15,
        outage_s: [0.8, 3.0],
        beam_noise_mps: 0.005,
        ..SimConfig::default()
    };
    let pings = Simulator::new(sim, BeamGeometry::new(Default::default()).unwrap()).take_pings(150);
    let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models");
    let offline = assert_live_matches_replay(&pings, |c| c.model_dir = Some(models.clone()));
    assert!(
        offline.records.iter().any(|r| r.outputs.status.fill == "model"),
        "the run must exercise the models: {}",
        offline.summary.text()
    );
}

#[test]
fn a_suspect_ping_held_for_the_next_one_reaches_the_live_node_as_in_replay() {
    // a 10 Hz DVL with spikes (deferred pings, released by the next message) and a spiked last
    // ping (released by the node's deferral timer, by replay's end)
    let spike = SpikeConfig { rate_per_beam: 0.02, ..SpikeConfig::default() };
    let sim = SimConfig { seed: 22, rate_hz: 10.0, single_dropout_prob: 0.05, beam_noise_mps: 0.005, spike, ..SimConfig::default() };
    let mut pings = Simulator::new(sim, BeamGeometry::new(Default::default()).unwrap()).take_pings(150);
    let last = pings.last_mut().unwrap();
    last.pattern = Pattern::ALL_MEASURED;
    last.beams[1] += 0.2;
    let offline = assert_live_matches_replay(&pings, |c| c.engine.sample_period_s = 0.1);
    let held = offline.summary.deferred;
    assert!(held >= 3 && offline.summary.excluded_samples >= 3, "the run must hold and exclude: {}", offline.summary.text());
    let last = offline.records.last().unwrap().outputs.step.clone().unwrap();
    assert_eq!(last.source[1], BeamSource::Excluded, "the held last ping is answered, its spike excluded: {:?}", last.source);
}

/// Replays `pings` (as a DvlBeams bag) offline and through the live node over
/// DDS, with the node defaults changed by `configure` and lossless QoS, and
/// asserts the twists are bit-identical and the statuses byte-identical;
/// returns the offline replay.
fn assert_live_matches_replay(pings: &[SimPing], configure: impl FnOnce(&mut NodeConfig)) -> ReplayOutput {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("input.mcap");
    write_mcap(&pings_bag(pings, "/dvl/beams").unwrap(), &path).unwrap();
    let bag = read_bag(&path).unwrap();
    let msgs: Vec<DvlBeams> = bag.messages.iter().map(|m| decode(&m.data).unwrap()).collect();

    let domain = common::unique_domain();
    let mut config = common::node_config(InputType::DvlBeams, domain);
    configure(&mut config);
    // This test pins bit-identity, so the transport must not lose a sample: a
    // best-effort keep-last-10 reader (the default) drops inputs whenever the
    // node falls 10 messages behind the 10 ms publisher (a loaded CI machine,
    // a debug build running 1 Hz roll-outs). The default QoS path is node_dds's.
    let lossless = QosConfig { reliability: Reliability::Reliable, depth: 1000 };
    config.qos_in = lossless;
    config.qos_out = lossless;
    let offline = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &ReplayOptions::new(config.clone())).unwrap();
    let want: Vec<_> = offline.records.iter().filter_map(|r| r.outputs.twist.clone()).collect();
    assert!(want.len() > 100, "{}", offline.summary.text());

    let handle = node::spawn(config.clone()).expect("node starts");
    let got = common::exchange(&config, msgs, Duration::from_millis(10), Duration::from_secs(60));
    let report = handle.stop().expect("node stops");
    assert_eq!(got.statuses.len(), offline.records.len(), "one status per message (report {report:?})");
    assert_eq!(got.twists.len(), want.len(), "same number of twists");
    for (g, w) in got.twists.iter().zip(&want) {
        assert_eq!(g.header, w.header);
        let l = |t: &dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped| {
            [t.twist.twist.linear.x, t.twist.twist.linear.y, t.twist.twist.linear.z].map(f64::to_bits)
        };
        assert_eq!(l(g), l(w), "velocity bits at {:?}", g.header.stamp);
        assert_eq!(g.twist.covariance.map(f64::to_bits), w.twist.covariance.map(f64::to_bits), "covariance bits at {:?}", g.header.stamp);
    }
    for (g, r) in got.statuses.iter().zip(&offline.records) {
        // byte-compare (error_velocity is NaN on non-4-beam samples, and NaN != NaN)
        assert_eq!(encode(g).unwrap(), encode(&r.outputs.status).unwrap(), "status at {:?}", g.header.stamp);
    }
    offline
}
