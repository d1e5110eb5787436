//! The noisy-DVL bench (issue #39, `examples/noisy_bench.rs`): its quick cell
//! at 0.03 m/s beam noise, and that a cell gives the same figures twice.
//!
//! The quick 0.03 m/s cell is the situation (a slow, steady vehicle,
//! about 3 Hz, 3 cm/s of beam noise): there the moving average beats the
//! plain hold in the open directions, because the hold carries one noisy ping
//! into the fill and the average six; the state-space base, which learns the
//! two noises, beats both. No figure is pinned beyond loose bounds.

use std::path::PathBuf;

use dvl_gapfill_core::engine::Method;
use dvl_gapfill_tools::noise_bench::{score_cell, sim_cell, sim_specs, BenchOptions, SimCellSpec, MISSING_COUNTS, SEEDS};

fn options() -> BenchOptions {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    BenchOptions {
        models_dir: root.join("models"),
        a50_preset: root.join("config/presets/water_linked_a50.yaml"),
        ..BenchOptions::default()
    }
}

#[test]
fn on_the_noisy_quick_cell_the_average_beats_the_hold_and_every_figure_is_sane() {
    let o = options();
    let spec = sim_specs(true).into_iter().find(|s| s.beam_noise_mps == 0.03).expect("the quick subset has a 0.03 m/s cell");
    let r = score_cell(&sim_cell(&spec, &o).unwrap(), &SEEDS).unwrap();
    assert_eq!(r.scores.len(), Method::ALL.len() * MISSING_COUNTS.len(), "every method × missing count is scored");
    for missing in MISSING_COUNTS {
        let rmse = |m: Method| r.score(m, missing).and_then(|s| s.open_rmse_mps).unwrap();
        let (hold, average) = (rmse(Method::Hold), rmse(Method::Average));
        assert!(average < 0.95 * hold, "{missing} missing: average {average:.4} should beat hold {hold:.4} on a noisy steady DVL");
        for s in r.scores.iter().filter(|s| s.missing == missing) {
            assert!(s.fills >= 100, "{s:?}: too few masked pings scored");
            let x = s.open_rmse_mps.unwrap();
            // 3 cm/s of beam noise: a fill cannot be far below the noise, nor near the speed
            assert!(x.is_finite() && (0.003..0.3).contains(&x), "{s:?}");
            if let Some(n) = s.nees_per_dim {
                assert!(n.is_finite() && n > 0.0 && n < 100.0, "{s:?}");
            }
        }
        for m in [Method::Model, Method::Hold, Method::AdaptiveHold] {
            assert!(r.score(m, missing).and_then(|s| s.nees_per_dim).is_some(), "{m} publishes a covariance");
        }
        let ratio = r.ratio(missing).and_then(|x| x.ratio).unwrap();
        assert!(ratio.is_finite() && ratio > 0.0, "{ratio}");
        // the state-space base weighs history against the present by their learnt noises: on
        // this cell it beats both limits it lies between, with a covariance near consistent
        let state_space = r.score(Method::StateSpace, missing).unwrap();
        let best_other = [Method::Hold, Method::AdaptiveHold, Method::Average].map(rmse).into_iter().fold(f64::INFINITY, f64::min);
        let x = state_space.open_rmse_mps.unwrap();
        assert!(x < 0.95 * best_other, "{missing} missing: state_space {x:.4} vs the best of the holds and the average {best_other:.4}");
        let nees = state_space.nees_per_dim.unwrap();
        assert!((0.5..2.0).contains(&nees), "{missing} missing: state_space NEES/dim {nees:.2}");
    }
}

#[test]
fn a_cell_with_the_shipped_bank_gives_the_same_figures_twice() {
    let o = options();
    // short and one seed: the model passes of a debug build are slow
    let spec = SimCellSpec { beam_noise_mps: 0.03, speed_mps: 2.0, rate_hz: 1.0, duration_s: 100.0 };
    let cell = sim_cell(&spec, &o).unwrap();
    assert_eq!(cell.bank.len(), 14, "the shipped bank loads at 1 Hz in the MissBeamNet geometry: {}", cell.bank_note);
    let first = score_cell(&cell, &[1]).unwrap();
    assert_eq!(first, score_cell(&sim_cell(&spec, &o).unwrap(), &[1]).unwrap());
    assert!(first.scores.iter().all(|s| s.fills > 0), "{first:?}");
}
