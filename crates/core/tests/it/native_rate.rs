//! The history runs at the DVL's own rate, and models trained at another
//! period are not run on it.

use std::path::PathBuf;

use dvl_gapfill_core::engine::{CalibrationConfig, Engine, EngineConfig, Fallback};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_sim::{SimConfig, Simulator};

fn shipped() -> ModelBank {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let expect = Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) };
    ModelBank::load_dir(&dir, &expect, Backend::Fused)
}

/// Fallbacks of the 2-missing pings of `rate_hz` simulated pings (beams 1, 2 hidden every 4th ping).
fn fallbacks(rate_hz: f64) -> Vec<Option<Fallback>> {
    let bank = shipped();
    assert_eq!(bank.len(), 14, "{:?}", bank.problems);
    // the configured model method without self-scoring: what the rate check alone decides
    // (the self-scoring would leave a refused model for another method)
    let cfg = EngineConfig { self_score: CalibrationConfig { tau_s: 0.0, ..CalibrationConfig::default() }, ..EngineConfig::default() };
    let mut e = Engine::new(cfg, bank).unwrap();
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    let mut sim = Simulator::new(SimConfig { rate_hz, beam_noise_mps: 0.01, ..SimConfig::default() }, g);
    let hide = Pattern::from_missing(&[0, 1]);
    let mut out = Vec::new();
    for (k, p) in sim.take_pings(80).iter().enumerate() {
        let s = if k % 4 == 3 { p.full_sample().masked(hide) } else { p.full_sample() };
        let o = e.step(&s).unwrap();
        if k % 4 == 3 && k > 20 {
            out.push(o.fallback);
        }
    }
    assert!(e.window().is_full());
    let dt = e.window().median_interval().unwrap();
    assert!((dt - 1.0 / rate_hz).abs() < 1e-6, "{dt}");
    out
}

#[test]
fn a_1_s_model_runs_at_1_hz_and_not_at_10_hz() {
    assert!(fallbacks(1.0).iter().all(Option::is_none));
    assert!(fallbacks(10.0).iter().all(|f| *f == Some(Fallback::RateMismatch)));
}
