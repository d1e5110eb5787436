//! Reusing a repeated model pass (`model::memo`) and pairing two passes of one model in one
//! weight sweep (`Estimator::pair_passes`) leave every output as it was.

use std::path::PathBuf;

use dvl_gapfill_core::engine::{Engine, EngineConfig};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_sim::{SimConfig, Simulator};

fn shipped() -> ModelBank {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let expect = Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) };
    ModelBank::load_dir(&dir, &expect, Backend::Fused)
}

#[test]
fn reused_and_paired_passes_give_the_outputs_scores_and_scales_of_running_every_pass() {
    let bank = shipped();
    assert_eq!(bank.len(), 14, "{:?}", bank.problems);
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    // single dropouts, and outages often enough that roll-outs, their mirrors and the guard all run
    let sim = SimConfig { seed: 21, single_dropout_prob: 0.05, outage_rate_per_s: 0.05, outage_s: [2.0, 12.0], ..SimConfig::default() };
    let pings = Simulator::new(sim, g).take_pings(1200);
    let mut reusing = Engine::new(EngineConfig::default(), bank.clone()).unwrap();
    // pairing on whatever this CPU's default (off where the AVX-512 build runs)
    reusing.set_pass_pairing(true);
    let mut every = Engine::new(EngineConfig::default(), bank).unwrap();
    every.set_pass_reuse(false);
    for (k, p) in pings.iter().enumerate() {
        let s = p.sample();
        // Debug prints each float's shortest round-trip form: equal text, equal bits (NaN beams too)
        assert_eq!(format!("{:?}", reusing.step(&s)), format!("{:?}", every.step(&s)), "ping {k}");
    }
    assert_eq!(format!("{:?}", reusing.self_score()), format!("{:?}", every.self_score()));
    assert_eq!(format!("{:?}", reusing.outage_scales()), format!("{:?}", every.outage_scales()));
    let (r, e) = (reusing.pass_counts(), every.pass_counts());
    assert_eq!(e.reused, 0);
    assert!(r.reused > 0, "{r:?}");
    assert_eq!(r.asked(), e.run, "the same passes asked: {r:?} vs {e:?}");
    // shadow fills and roll-out steps of one pattern on one ping ran paired, and every paired pass was used
    assert!(r.paired > 0, "{r:?}");
    assert_eq!(r.paired_used, r.paired, "paired passes nobody asked for: {r:?}");
    eprintln!("passes run with reuse {} (+{} reused, {} of them paired), without {}", r.run, r.reused, r.paired, e.run);
}
