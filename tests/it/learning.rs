//! Training and evaluation on synthetic data (no shared data needed).

use dvl_gapfill_core::engine::{EngineConfig, Method};
use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{Backend, GapModel, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_tools::eval::{self, EvalOptions};
use dvl_gapfill_tools::train::{train_pattern, TrainContext, TrainOptions};

#[test]
fn training_on_synthetic_data_lowers_the_loss_and_the_engine_then_beats_the_average_baseline() {
    let geom = GeometryConfig::missbeamnet();
    let rows = eval::sim_records(3000, 21, &geom).unwrap();
    let (train, rest) = rows.split_at(2200);
    let (val, calib) = rest.split_at(400);
    let p = Pattern::from_missing(&[0, 1]);
    let o = TrainOptions { hidden: 16, epochs: 6, batch: 64, ..TrainOptions::default() };
    let t =
        train_pattern(p, &geom, &[train], &[val], &[calib], &TrainContext::new("synthetic", "synthetic validation"), &o, |_| {}).unwrap();
    let first = t.loss_history[0];
    let last = *t.loss_history.last().unwrap();
    assert!(last < 0.8 * first, "loss must fall: {:?}", t.loss_history);
    assert!(t.meta.error_covariance[0] > 0.0);

    let mut bank = ModelBank::default();
    bank.insert(GapModel::new(t.meta.clone(), t.weights.clone(), "lstm_m12.safetensors".into(), Backend::Fused).unwrap());
    let test = eval::sim_records(1500, 99, &geom).unwrap();
    let o = EvalOptions {
        engine: EngineConfig::default(),
        outages: vec![5],
        methods: vec![Method::Average, Method::Hold, Method::Model],
        outage_gap: None,
    };
    let rows = eval::evaluate(&test, &bank, &o).unwrap();
    let get = |m: &str, l: f64| rows.iter().find(|r| r.method == m && r.pattern == "1,2" && r.outage_s == l).unwrap().velocity_rmse;
    assert!(get("model", 0.0) < get("average", 0.0), "model {} vs average {}", get("model", 0.0), get("average", 0.0));
    assert!(get("model", 5.0) < get("average", 5.0));
    // one missing beam is exact for every method that solves with physics
    let one = rows.iter().find(|r| r.method == "hold" && r.pattern == "1" && r.outage_s == 0.0).unwrap();
    assert!(one.velocity_rmse < 1e-9);
    // JSON schema of eval --json
    let j = serde_json::to_value(&rows[0]).unwrap();
    for k in ["method", "pattern", "outage_s", "beam_rmse", "velocity_rmse", "nees"] {
        assert!(j.get(k).is_some(), "missing {k}");
    }
}

#[test]
fn amplitude_augmentation_needs_linear_features_and_widens_the_envelope_by_its_factor() {
    let geom = GeometryConfig::missbeamnet();
    let rows = eval::sim_records(1200, 5, &geom).unwrap();
    let (train, rest) = rows.split_at(800);
    let (val, calib) = rest.split_at(200);
    let p = Pattern::from_missing(&[0, 1]);
    let run = |o: &TrainOptions| {
        train_pattern(p, &geom, &[train], &[val], &[calib], &TrainContext::new("synthetic", "synthetic validation"), o, |_| {})
    };
    let bad = TrainOptions { amplitude: 2.0, features: "dvx,dvy,dvz,altitude".into(), epochs: 1, hidden: 8, ..TrainOptions::default() };
    let e = run(&bad).expect_err("altitude is not linear in the velocity track");
    assert!(e.to_string().contains("--amplitude") && e.to_string().contains("altitude"), "{e}");
    let plain = run(&TrainOptions { epochs: 1, hidden: 8, ..TrainOptions::default() }).unwrap();
    let wide = run(&TrainOptions { amplitude: 2.0, epochs: 1, hidden: 8, ..TrainOptions::default() }).unwrap();
    for (a, b) in plain.meta.feature_envelope.iter().zip(&wide.meta.feature_envelope) {
        assert!((b[0] - 2.0 * a[0]).abs() < 1e-12 && (b[1] - 2.0 * a[1]).abs() < 1e-12, "{a:?} → {b:?}");
    }
}
