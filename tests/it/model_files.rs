//! Model files: metadata validation, the shipped bank, golden outputs and the
//! parity of the fused forward pass with candle-nn's LSTM.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dvl_gapfill_core::engine::CalibrationConfig;
use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Fallback, Fill, StepOutput};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{
    self, Backend, Expectation, HeldOut, HoldBase, LstmWeights, ModelBank, ModelError, ModelMeta, Scratch, TargetKind, TrainingInfo, FORMAT,
};
use dvl_gapfill_core::pattern::Pattern;
use nalgebra::Vector3;

fn expect() -> Expectation {
    Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) }
}

fn tiny(p: Pattern) -> (ModelMeta, LstmWeights) {
    let (i, h) = (3, 5);
    let o = TargetKind::output_size(p);
    let f = |n: usize, s: f32| (0..n).map(|k| ((k as f32 * 0.731 + s).sin()) * 0.3).collect::<Vec<f32>>();
    let w = LstmWeights {
        input: i,
        hidden: h,
        output: o,
        w_ih: f(4 * h * i, 0.1),
        w_hh: f(4 * h * h, 0.2),
        b_ih: f(4 * h, 0.3),
        b_hh: f(4 * h, 0.4),
        head_w: f(o * h, 0.5),
        head_b: f(o, 0.6),
        skip_w: Vec::new(),
    };
    let meta = ModelMeta {
        format: FORMAT.into(),
        pattern: p.name(),
        target: TargetKind::for_pattern(p),
        window_len: 6,
        sample_period_s: 1.0,
        features: vec!["dvx".into(), "dvy".into(), "dvz".into()],
        feature_mean: vec![0.0; 3],
        feature_std: vec![0.1; 3],
        feature_envelope: vec![[-1.0, 1.0]; 3],
        target_scale: vec![0.05; o],
        hidden_size: h,
        geometry: GeometryConfig::missbeamnet(),
        data_fingerprint: "0123456789abcdef".into(),
        heldout: HeldOut { split: "test".into(), samples: 1, velocity_rmse: 0.01, hold_velocity_rmse: 0.02 },
        error_covariance: (0..o * o).map(|k| if k % (o + 1) == 0 { 1e-4 } else { 0.0 }).collect(),
        outage_scale: vec![[1.0, 1.0], [10.0, 3.0]],
        training: TrainingInfo {
            seed: 1,
            epochs: 1,
            windows: 1,
            final_loss: 0.1,
            tool: "test".into(),
            sources: Vec::new(),
            ridge_weight: 0.0,
        },
        hold_base: HoldBase::AdaptiveHold,
    };
    (meta, w)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let f = dir.join(name);
    std::fs::write(&f, bytes).unwrap();
    f
}

fn field_of(e: &ModelError) -> String {
    match e {
        ModelError::Mismatch { field, .. } => field.clone(),
        other => panic!("expected a field mismatch, got {other}"),
    }
}

#[test]
fn a_valid_file_round_trips_and_both_backends_agree() {
    let d = tempfile::tempdir().unwrap();
    let p = Pattern::from_missing(&[0, 1, 2]);
    let (meta, w) = tiny(p);
    let f = write(d.path(), "lstm_m123.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let fused = model::load(&f, &expect(), Backend::Fused).unwrap();
    let candle = model::load(&f, &expect(), Backend::Candle).unwrap();
    assert_eq!(fused.meta, meta);
    assert_eq!(fused.weights, w);
    let seq: Vec<f32> = (0..21).map(|k| (k as f32 * 0.3).cos()).collect();
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    fused.predict(&seq, &mut Scratch::default(), &mut a).unwrap();
    candle.predict(&seq, &mut Scratch::default(), &mut b).unwrap();
    for k in 0..2 {
        assert!((a[k] - b[k]).abs() < 1e-6, "{a:?} vs {b:?}");
    }
}

#[test]
fn the_hold_base_round_trips_and_a_file_without_it_corrects_the_adaptive_hold() {
    let d = tempfile::tempdir().unwrap();
    let p = Pattern::from_missing(&[0, 1]);
    let (mut meta, w) = tiny(p);
    meta.hold_base = HoldBase::Hold;
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let loaded = model::load(&f, &expect(), Backend::Fused).unwrap();
    assert_eq!(loaded.meta.hold_base, HoldBase::Hold);
    // a header written before the entry existed (the shipped MissBeamNet bank): the adaptive hold
    let mut header = meta.to_header();
    assert_eq!(header["hold_base"], "hold");
    header.remove("hold_base");
    assert_eq!(ModelMeta::from_header(&f, &header).unwrap().hold_base, HoldBase::AdaptiveHold);
    let shipped = model::load(&shipped_dir().join("lstm_m12.safetensors"), &expect(), Backend::Fused).unwrap();
    assert_eq!(shipped.meta.hold_base, HoldBase::AdaptiveHold);
    // an unknown base is refused, naming the entry
    header.insert("hold_base".into(), "sideways".into());
    assert_eq!(field_of(&ModelMeta::from_header(&f, &header).unwrap_err()), "hold_base");
}

#[test]
fn a_ridge_skip_path_round_trips_changes_the_output_and_both_backends_agree() {
    let d = tempfile::tempdir().unwrap();
    let p = Pattern::from_missing(&[0, 1, 2]);
    let (mut meta, w) = tiny(p);
    meta.training.ridge_weight = 0.4;
    let mut skipped = w.clone();
    skipped.skip_w = (0..2 * 21).map(|k| (k as f32 * 0.17).sin() * 0.1).collect();
    let f = write(d.path(), "lstm_m123.safetensors", &model::to_bytes(&meta, &skipped).unwrap());
    let fused = model::load(&f, &expect(), Backend::Fused).unwrap();
    let candle = model::load(&f, &expect(), Backend::Candle).unwrap();
    assert_eq!(fused.weights, skipped);
    assert_eq!(fused.meta.training.ridge_weight, 0.4);
    let plain =
        model::load(&write(d.path(), "plain.safetensors", &model::to_bytes(&meta, &w).unwrap()), &expect(), Backend::Fused).unwrap();
    let seq: Vec<f32> = (0..21).map(|k| (k as f32 * 0.3).cos()).collect();
    let (mut a, mut b, mut c) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    fused.predict(&seq, &mut Scratch::default(), &mut a).unwrap();
    candle.predict(&seq, &mut Scratch::default(), &mut b).unwrap();
    plain.predict(&seq, &mut Scratch::default(), &mut c).unwrap();
    // the skip adds skip_w · seq (times the target scale) to the LSTM's output
    for k in 0..2 {
        let lin: f64 = skipped.skip_w[k * 21..(k + 1) * 21].iter().zip(&seq).map(|(w, x)| (w * x) as f64).sum::<f64>() * 0.05;
        assert!((a[k] - b[k]).abs() < 1e-6, "{a:?} vs {b:?}");
        assert!((a[k] - c[k] - lin).abs() < 1e-6, "{a:?} - {c:?} vs {lin}");
    }
    // a sequence of another length is refused, not silently truncated
    assert_eq!(field_of(&fused.predict(&seq[..18], &mut Scratch::default(), &mut a).unwrap_err()), "skip.weight");
}

#[test]
fn a_model_whose_head_ignores_the_lstm_gives_bias_plus_skip_in_both_backends() {
    let d = tempfile::tempdir().unwrap();
    let p = Pattern::from_missing(&[0, 1, 2]);
    let (meta, mut w) = tiny(p);
    // an all-zero head (an exact one-missing model, or a blend with ridge weight 1): the
    // fused pass skips the recurrence, and must still give what the full pass gives
    w.head_w.iter_mut().for_each(|x| *x = 0.0);
    w.head_b = vec![0.25, -0.5];
    w.skip_w = (0..2 * 21).map(|k| (k as f32 * 0.11).cos() * 0.05).collect();
    let f = write(d.path(), "lstm_m123.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let fused = model::load(&f, &expect(), Backend::Fused).unwrap();
    let candle = model::load(&f, &expect(), Backend::Candle).unwrap();
    let seq: Vec<f32> = (0..21).map(|k| (k as f32 * 0.3).sin()).collect();
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    fused.predict(&seq, &mut Scratch::default(), &mut a).unwrap();
    candle.predict(&seq, &mut Scratch::default(), &mut b).unwrap();
    for k in 0..2 {
        let lin: f32 = w.skip_w[k * 21..(k + 1) * 21].iter().zip(&seq).map(|(w, x)| w * x).sum();
        let want = (w.head_b[k] + lin) as f64 * meta.target_scale[k];
        assert!((a[k] - want).abs() < 1e-6, "fused {a:?} vs {want}");
        assert!((a[k] - b[k]).abs() < 1e-6, "fused {a:?} vs candle {b:?}");
    }
}

#[test]
fn a_skip_tensor_of_the_wrong_shape_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = Pattern::from_missing(&[0, 1]);
    let (meta, mut w) = tiny(p);
    w.skip_w = vec![0.1; w.output * 18]; // 6 steps of 3 features, not window + current step (7)
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let e = model::load(&f, &expect(), Backend::Fused).unwrap_err();
    assert_eq!(field_of(&e), "skip.weight");
    assert!(e.to_string().contains(&format!("[{}, 21]", w.output)), "{e}");
}

#[test]
fn wrong_tensor_shape_names_the_tensor() {
    let d = tempfile::tempdir().unwrap();
    let p = Pattern::from_missing(&[0, 1]);
    let (mut meta, w) = tiny(p);
    meta.hidden_size = 6; // tensors are for hidden 5
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let e = model::load(&f, &expect(), Backend::Fused).unwrap_err();
    assert_eq!(field_of(&e), "lstm.weight_ih_l0");
    assert!(e.to_string().contains("lstm_m12.safetensors") && e.to_string().contains("expected shape [24, 3]"), "{e}");
}

#[test]
fn wrong_pattern_for_the_file_name_is_rejected() {
    let d = tempfile::tempdir().unwrap();
    let (meta, w) = tiny(Pattern::from_missing(&[0, 2]));
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let e = model::load(&f, &expect(), Backend::Fused).unwrap_err();
    assert_eq!(field_of(&e), "pattern");
}

#[test]
fn geometry_window_and_period_mismatches_are_rejected() {
    let d = tempfile::tempdir().unwrap();
    let (meta, w) = tiny(Pattern::from_missing(&[0, 1]));
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let mut ex = expect();
    ex.geometry = GeometryConfig::janus(22.5);
    assert_eq!(field_of(&model::load(&f, &ex, Backend::Fused).unwrap_err()), "geometry");
    let mut ex = expect();
    ex.window_len = 8;
    assert_eq!(field_of(&model::load(&f, &ex, Backend::Fused).unwrap_err()), "window_len");
    let mut ex = expect();
    ex.sample_period_s = Some(0.2);
    assert_eq!(field_of(&model::load(&f, &ex, Backend::Fused).unwrap_err()), "sample_period_s");
}

#[test]
fn missing_or_malformed_metadata_names_the_field() {
    let d = tempfile::tempdir().unwrap();
    let (meta, w) = tiny(Pattern::from_missing(&[0, 1]));
    let mut bad = meta.clone();
    bad.features.push("salinity".into());
    bad.feature_mean.push(0.0);
    bad.feature_std.push(1.0);
    bad.feature_envelope.push([0.0, 1.0]);
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&bad, &w).unwrap());
    assert_eq!(field_of(&model::load(&f, &expect(), Backend::Fused).unwrap_err()), "features");
    let mut bad = meta.clone();
    bad.error_covariance = vec![-1.0];
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&bad, &w).unwrap());
    assert_eq!(field_of(&model::load(&f, &expect(), Backend::Fused).unwrap_err()), "error_covariance");
}

#[test]
fn truncated_file_is_a_format_error_with_advice() {
    let d = tempfile::tempdir().unwrap();
    let (meta, w) = tiny(Pattern::from_missing(&[0, 1]));
    let bytes = model::to_bytes(&meta, &w).unwrap();
    for cut in [0, 7, 100, bytes.len() - 1] {
        let f = write(d.path(), "lstm_m12.safetensors", &bytes[..cut]);
        let e = model::load(&f, &expect(), Backend::Fused).unwrap_err();
        assert!(matches!(e, ModelError::Format { .. }), "cut {cut}: {e}");
        assert!(e.to_string().contains("retrain"), "{e}");
    }
}

#[test]
fn missing_files_and_an_empty_folder_fall_back_to_the_hold_without_failing() {
    let d = tempfile::tempdir().unwrap();
    let bank = ModelBank::load_dir(d.path(), &expect(), Backend::Fused);
    assert!(bank.is_empty());
    assert_eq!(bank.problems.len(), 14);
    assert!(bank.problems.values().all(|w| w.contains("file missing") && w.contains("physics hold")));
    assert!(ModelBank::load_dir_strict(d.path(), &expect(), Backend::Fused).is_err());
    let (meta, w) = tiny(Pattern::from_missing(&[0, 1]));
    write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    write(d.path(), "lstm_m13.safetensors", b"garbage");
    let bank = ModelBank::load_dir(d.path(), &expect(), Backend::Fused);
    assert_eq!(bank.len(), 1);
    assert!(bank.problems[&Pattern::from_missing(&[0, 2])].contains("not a valid safetensors"));
}

fn shipped_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn golden_input(meta: &ModelMeta) -> Vec<f32> {
    let n = (meta.window_len + 1) * meta.features.len();
    (0..n).map(|k| (k as f32 * 0.37 + 0.1).sin() * 0.8).collect()
}

#[test]
fn every_shipped_model_loads_and_reproduces_its_golden_output() {
    let bank = ModelBank::load_dir_strict(&shipped_dir(), &expect(), Backend::Fused).expect("all 14 shipped models load");
    let golden_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden_model_outputs.json");
    let mut got: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (p, m) in bank.iter() {
        let mut out = vec![0.0; m.meta.output_size()];
        m.predict(&golden_input(&m.meta), &mut Scratch::default(), &mut out).unwrap();
        got.insert(p.name(), out);
    }
    assert_eq!(got.len(), 14);
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden_path, serde_json::to_string_pretty(&got).unwrap()).unwrap();
    }
    let want: BTreeMap<String, Vec<f64>> =
        serde_json::from_str(&std::fs::read_to_string(&golden_path).expect("golden file (UPDATE_GOLDEN=1 writes it)")).unwrap();
    assert_eq!(want.keys().collect::<Vec<_>>(), got.keys().collect::<Vec<_>>());
    for (k, w) in &want {
        for (a, b) in w.iter().zip(&got[k]) {
            assert!((a - b).abs() <= 1e-6 * (1.0 + b.abs()), "{k}: golden {a} vs now {b}");
        }
    }
}

#[test]
fn shipped_models_give_the_same_output_through_candle_nn() {
    let fused = ModelBank::load_dir_strict(&shipped_dir(), &expect(), Backend::Fused).unwrap();
    let candle = ModelBank::load_dir_strict(&shipped_dir(), &expect(), Backend::Candle).unwrap();
    for (p, m) in fused.iter() {
        let c = candle.get(*p).unwrap();
        let x = golden_input(&m.meta);
        let (mut a, mut b) = (vec![0.0; 3], vec![0.0; 3]);
        m.predict(&x, &mut Scratch::default(), &mut a).unwrap();
        c.predict(&x, &mut Scratch::default(), &mut b).unwrap();
        for k in 0..m.meta.output_size() {
            assert!((a[k] - b[k]).abs() <= 1e-5 * (m.meta.target_scale[k] + a[k].abs()), "{p}: fused {} vs candle {}", a[k], b[k]);
        }
    }
}

/// What an engine with `bank` (default method, self-scoring off) publishes
/// for an m12 ping of velocity `truth` after full pings of `track`.
fn m12_step_after(bank: ModelBank, track: &[Vector3<f64>], truth: Vector3<f64>) -> StepOutput {
    let cfg = EngineConfig { self_score: CalibrationConfig { tau_s: 0.0, ..CalibrationConfig::default() }, ..EngineConfig::default() };
    let g = BeamGeometry::new(cfg.geometry.clone()).unwrap();
    let mut e = Engine::new(cfg, bank).unwrap();
    let beams = |v: &Vector3<f64>, p: Pattern| {
        let y = g.beams_from_velocity(v);
        std::array::from_fn(|i| p.measured_beams().any(|j| j == i).then_some(y[i]))
    };
    for (k, v) in track.iter().enumerate() {
        e.step(&DvlSample::new(k as f64, beams(v, Pattern::ALL_MEASURED))).unwrap();
    }
    e.step(&DvlSample::new(track.len() as f64, beams(&truth, Pattern::from_missing(&[0, 1])))).unwrap()
}

/// A bank of one m12 model that outputs zero (its fill is its base hold),
/// with base `base` and feature envelope ±`envelope`.
fn zero_m12_bank(base: HoldBase, envelope: f64) -> ModelBank {
    let (mut meta, mut w) = tiny(Pattern::from_missing(&[0, 1]));
    meta.hold_base = base;
    meta.feature_envelope = vec![[-envelope, envelope]; 3];
    w.head_w.iter_mut().chain(w.head_b.iter_mut()).for_each(|x| *x = 0.0);
    let mut bank = ModelBank::empty();
    bank.insert(model::from_bytes(Path::new("m12"), &model::to_bytes(&meta, &w).unwrap(), &expect(), Backend::Fused).unwrap());
    bank
}

#[test]
fn a_model_corrects_its_hold_base_falls_back_to_it_and_runs_clamped_outside_its_envelope() {
    // jitter around a constant velocity: the adaptive hold recovers it, the plain hold keeps the last sample's jitter
    let truth = Vector3::new(1.5, 0.1, 0.0);
    let jitter = Vector3::new(0.1, -0.08, 0.06);
    let track: Vec<Vector3<f64>> = (0..6).map(|k| truth + jitter * if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
    let err = |o: &StepOutput| (o.velocity.unwrap() - truth).norm();
    let trace = |o: &StepOutput| o.covariance.unwrap().trace();
    // no model: the default method's hold is the adaptive one (the truth here)
    assert!(err(&m12_step_after(ModelBank::empty(), &track, truth)) < 1e-9);
    let inside = m12_step_after(zero_m12_bank(HoldBase::Hold, 1.0), &track, truth);
    let outside = m12_step_after(zero_m12_bank(HoldBase::Hold, 1e-6), &track, truth);
    let adaptive_outside = m12_step_after(zero_m12_bank(HoldBase::AdaptiveHold, 1e-6), &track, truth);
    for o in [&inside, &outside, &adaptive_outside] {
        assert_eq!((o.fill, o.fallback), (Some(Fill::Model), None));
    }
    assert!(!inside.envelope_clamped && outside.envelope_clamped && adaptive_outside.envelope_clamped);
    // the plain hold starts from the last (jittered) sample; the adaptive base recovers the truth
    assert!(err(&inside) > 0.05 && err(&outside) > 0.05, "{} {}", err(&inside), err(&outside));
    assert!(err(&adaptive_outside) < 1e-9);
    // clamped: the hold's covariance (hold_sigma 0.06 m/s), not the model's calibration (0.01 m/s)
    assert!(trace(&outside) > 5.0 * trace(&inside), "{} vs {}", trace(&outside), trace(&inside));
    // warm-up (five pings, the window holds six): the fallback is the model's base hold
    let warm = |base| m12_step_after(zero_m12_bank(base, 1.0), &track[..5], truth);
    let (plain, adaptive) = (warm(HoldBase::Hold), warm(HoldBase::AdaptiveHold));
    assert_eq!((plain.fallback, adaptive.fallback), (Some(Fallback::Warmup), Some(Fallback::Warmup)));
    assert!(err(&plain) > err(&adaptive) + 0.03, "{} vs {}", err(&plain), err(&adaptive));
}

#[test]
fn clamping_brings_an_input_into_the_envelope_and_leaves_an_inside_one_alone() {
    let d = tempfile::tempdir().unwrap();
    let (meta, w) = tiny(Pattern::from_missing(&[0, 1]));
    let f = write(d.path(), "lstm_m12.safetensors", &model::to_bytes(&meta, &w).unwrap());
    let m = model::load(&f, &expect(), Backend::Fused).unwrap();
    let inside: Vec<f32> = (0..21).map(|k| (k as f32 * 0.3).sin()).collect();
    let mut same = inside.clone();
    m.clamp_to_envelope(&mut same);
    assert!(m.in_envelope(&inside));
    assert_eq!(same, inside);
    let raw: Vec<f32> = inside.iter().map(|x| x * 1e3).collect();
    let mut far = raw.clone();
    assert!(!m.in_envelope(&far));
    m.clamp_to_envelope(&mut far);
    assert!(m.in_envelope(&far));
    // `tiny`'s envelope ±1 with 10 % margin of its width, normalized by std 0.1: ±12
    for (r, c) in raw.iter().zip(&far) {
        let want = if r.abs() > 12.0 { 12.0f32.copysign(*r) } else { *r };
        assert!((c - want).abs() < 1e-4, "{r} clamped to {c}, want {want}");
    }
    let mut again = far.clone();
    m.clamp_to_envelope(&mut again);
    assert_eq!(again, far);
}
