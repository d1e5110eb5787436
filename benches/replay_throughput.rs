//! Replay throughput: a 60,000-sample synthetic bag (1 Hz pings with dropouts
//! and outages, so the models run) written to MCAP, read back and replayed
//! through the node logic with the shipped models into an output MCAP.
//! Bounded: three runs. Prints samples/s (goal ≥ 20,000/s in release).
//! Run: `cargo bench --bench replay_throughput`.

use std::path::Path;
use std::time::Instant;

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_sim::{SimConfig, Simulator};
use dvl_gapfill_tools::bag::{read_bag, write_mcap, McapBagWriter};
use dvl_gapfill_tools::replay::{pings_bag, replay, ReplayOptions};

const SAMPLES: usize = 60_000;
const RUNS: usize = 3;
const GOAL: f64 = 20_000.0;

fn main() {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let sim = SimConfig {
        seed: 9,
        rate_hz: 1.0,
        beam_noise_mps: 0.003,
        single_dropout_prob: 0.03,
        outage_rate_per_s: 0.02,
        outage_s: [2.0, 20.0],
        ..SimConfig::default()
    };
    let pings = Simulator::new(sim, BeamGeometry::new(Default::default()).expect("geometry")).take_pings(SAMPLES);
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("input.mcap");
    write_mcap(&pings_bag(&pings, "/dvl/beams").expect("bag"), &input).expect("write input");
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).expect("defaults");
    cfg.model_dir = Some(Path::new(env!("CARGO_MANIFEST_DIR")).join("models"));
    let mut best = 0.0f64;
    for run in 0..RUNS {
        let t0 = Instant::now();
        let bag = read_bag(&input).expect("read input");
        let mut o = ReplayOptions::new(cfg.clone());
        o.keep_records = false;
        let out = dir.path().join("out.mcap");
        let mut w = McapBagWriter::create(&out).expect("create output");
        let r = replay(&bag, Some(&mut w), &o).expect("replay");
        w.finish().expect("finish");
        let wall = t0.elapsed().as_secs_f64();
        let rate = r.summary.samples as f64 / wall;
        best = best.max(rate);
        let filled: usize = r.summary.patterns.iter().filter(|(p, _)| p.as_str() != "full").map(|(_, c)| *c).sum();
        println!(
            "run {run}: {} samples ({filled} with beams missing, {} twists) in {wall:.2} s end to end (read + replay + write): {rate:.0} samples/s; replay loop alone {:.0} samples/s",
            r.summary.samples,
            r.summary.twists,
            r.summary.throughput()
        );
    }
    println!(
        "replay_throughput: best {best:.0} samples/s (goal >= {GOAL:.0}/s in release) {}",
        if best >= GOAL { "OK" } else { "BELOW GOAL" }
    );
}
