//! The online self-scoring guard and covariance calibration on simulated data.

use std::path::PathBuf;

use dvl_gapfill_core::calibration::MIN_EVIDENCE;
use dvl_gapfill_core::consistency::open_nees;
use dvl_gapfill_core::engine::CalibrationConfig;
use dvl_gapfill_core::engine::{Engine, EngineConfig, Fill, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{Backend, Expectation, GapModel, LstmWeights, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};

fn shipped() -> ModelBank {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let expect = Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) };
    ModelBank::load_dir(&dir, &expect, Backend::Fused)
}

fn pings(noise: f64, n: usize, seed: u64) -> Vec<SimPing> {
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    let cfg = SimConfig { seed, beam_noise_mps: noise, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() };
    Simulator::new(cfg, g).take_pings(n)
}

/// `n` simulated 10 Hz pings with beam noise `noise` (m/s), no dropouts.
fn pings_10hz(seed: u64, noise: f64, n: usize) -> Vec<SimPing> {
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    let cfg =
        SimConfig { seed, rate_hz: 10.0, beam_noise_mps: noise, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() };
    Simulator::new(cfg, g).take_pings(n)
}

/// Runs `engine` over `pings`, hiding `hide` on every 5th ping; returns, for
/// the hidden pings after `skip`, (velocity squared error, NEES, dim, fill).
fn run(engine: &mut Engine, pings: &[SimPing], hide: Pattern, skip: usize) -> Vec<(f64, f64, usize, Option<Fill>)> {
    let open = engine.open_basis(hide).clone();
    let mut out = Vec::new();
    for (k, p) in pings.iter().enumerate() {
        let masked = k % 5 == 4;
        let s = if masked { p.full_sample().masked(hide) } else { p.full_sample() };
        let o = engine.step(&s).unwrap();
        if masked && k >= skip {
            if let (Some(v), Some(c)) = (o.velocity, o.covariance) {
                let (nees, dim) = open_nees(&open, &(v - p.velocity), &c);
                out.push(((v - p.velocity).norm_squared(), nees, dim, o.fill));
            }
        }
    }
    out
}

fn engine(method: Method, bank: ModelBank, tau_s: f64) -> Engine {
    Engine::new(
        EngineConfig { method, self_score: CalibrationConfig { tau_s, ..CalibrationConfig::default() }, ..EngineConfig::default() },
        bank,
    )
    .unwrap()
}

fn mse(r: &[(f64, f64, usize, Option<Fill>)]) -> f64 {
    r.iter().map(|x| x.0).sum::<f64>() / r.len().max(1) as f64
}

#[test]
fn the_guard_falls_back_to_the_hold_where_the_model_is_wrong() {
    let hide = Pattern::from_missing(&[0, 1]);
    let good = shipped();
    assert_eq!(good.len(), 14, "{:?}", good.problems);
    // a model that is wrong for this vehicle: the shipped one with its output offset by 3 target scales
    let mut bad = good.clone();
    let m = good.get(hide).unwrap();
    let mut w = m.weights.clone();
    w.head_b.iter_mut().for_each(|b| *b += 3.0);
    bad.insert(GapModel::new(m.meta.clone(), w, PathBuf::from("wrong"), Backend::Fused).unwrap());
    // 1 Hz: a pattern's model is shadow-scored every 14th full ping, so reaching the
    // evidence threshold needs a time constant of several hundred seconds here
    let data = pings(0.01, 1600, 5);
    let guarded = run(&mut engine(Method::Model, bad.clone(), 600.0), &data, hide, 1000);
    let unguarded = run(&mut engine(Method::Model, bad, 0.0), &data, hide, 1000);
    let hold = run(&mut engine(Method::Hold, ModelBank::empty(), 600.0), &data, hide, 1000);
    assert!(guarded.iter().all(|r| r.3 != Some(Fill::Model)), "the wrong model still fills");
    assert!(mse(&unguarded) > 2.0 * mse(&hold), "the perturbed model should be clearly wrong");
    assert!(mse(&guarded) <= 1.02 * mse(&hold), "guarded {} hold {}", mse(&guarded), mse(&hold));
}

#[test]
fn calibration_brings_nees_to_its_dimension_at_three_times_the_noise() {
    let data = pings(0.03, 1500, 9);
    // with the models (trained calibration) and without (the hold's static σ)
    for (models, bank) in [("models", shipped()), ("no models", ModelBank::empty())] {
        for hide in [Pattern::from_missing(&[0, 1]), Pattern::from_missing(&[1, 2, 3])] {
            let stat = run(&mut engine(Method::Model, bank.clone(), 0.0), &data, hide, 500);
            let cal = run(&mut engine(Method::Model, bank.clone(), 60.0), &data, hide, 500);
            let nees_dim = |r: &[(f64, f64, usize, Option<Fill>)]| r.iter().map(|x| x.1 / x.2 as f64).sum::<f64>() / r.len() as f64;
            let (s, c) = (nees_dim(&stat), nees_dim(&cal));
            eprintln!("{models} {hide}: NEES/dim static {s:.2}, self-calibrated {c:.2} ({} pings)", cal.len());
            // a shrink stops at its upper confidence limit (mean + 1 se, issue #26) while a widening
            // takes the mean, so a covariance ends on the wide side: the lower bound is 0.6, not 0.7,
            // and "not worse" allows 0.3 (m234 without models: 0.74 against 0.79 static, 2026-12-22)
            assert!((0.6..=1.4).contains(&c), "{models} {hide}: calibrated NEES/dim {c} (static {s})");
            assert!((c - 1.0).abs() <= (s - 1.0).abs().max(0.3), "{models} {hide}: calibration made it worse: {c} vs {s}");
        }
    }
}

#[test]
fn no_panic_on_odd_input_with_self_scoring() {
    let mut e = engine(Method::Model, shipped(), 60.0);
    let data = pings(0.05, 200, 3);
    for (k, p) in data.iter().enumerate() {
        let mut s = p.full_sample();
        match k % 7 {
            0 => s.beams[1] = Some(f64::NAN),
            1 => s.stamp -= 0.5 * (k % 3) as f64,
            2 => s.beams = [None; 4],
            3 => s.beams[0] = Some(1e6),
            _ => {}
        }
        let _ = e.step(&s);
    }
    assert_eq!(e.self_score().len(), 14);
}

#[test]
fn preview_gives_what_step_would_publish_and_changes_nothing() {
    let hide = Pattern::from_missing(&[1, 2]);
    let ps = pings(0.01, 400, 11);
    let mut e = engine(Method::Model, shipped(), 60.0);
    for p in &ps[..399] {
        e.step(&p.full_sample()).unwrap();
    }
    let last = ps[399].full_sample().masked(hide);
    let before = e.self_score();
    let a = e.preview(&last).unwrap();
    let b = e.preview(&last).unwrap();
    assert_eq!(e.self_score(), before, "preview changed the self-scores");
    let o = e.step(&last).unwrap();
    assert_eq!(a.velocity.ok(), o.velocity);
    assert_eq!(a.velocity.ok(), b.velocity.ok());
    assert_eq!(a.covariance, o.covariance);
    assert_eq!(a.fill, o.fill);
}

#[test]
fn each_step_reports_the_live_choice_it_filled_with() {
    let hide = Pattern::from_missing(&[1, 2]);
    let ps = pings(0.01, 300, 12);
    let mut e = engine(Method::Model, shipped(), 60.0);
    let mut hidden = 0;
    for (k, p) in ps.iter().enumerate() {
        let masked = k % 5 == 4;
        let o = e.step(&if masked { p.full_sample().masked(hide) } else { p.full_sample() }).unwrap();
        if !masked {
            assert_eq!(o.live, None, "full ping {k}");
            continue;
        }
        hidden += 1;
        let live = o.live.unwrap_or_else(|| panic!("ping {k}: no live choice"));
        let report = e.self_score().into_iter().find(|r| r.pattern == hide).unwrap();
        assert_eq!(live.method, report.chosen, "ping {k}");
        assert_eq!(live.default_choice, report.default_choice);
        assert!(!live.outage_guard);
        // one ping into the outage: the single-ping scale alone
        assert_eq!(live.covariance_scale, report.kappa);
        assert_eq!(live.evidence, report.evidence);
        assert_eq!(live.rms_mps, report.rms_of(live.method));
        assert_eq!(live.hold_rms_mps, report.rms_of(Method::Hold));
        // the choice is made before the estimator's own fallbacks (warm-up on the first pings)
        let used_model = o.fill == Some(Fill::Model);
        assert_eq!(used_model, live.method == Method::Model && o.fallback.is_none(), "ping {k}: {:?} {live:?}", o.fill);
    }
    assert_eq!(hidden, 60);
    // self-scoring off, or a method configured explicitly: no live choice
    for mut off in [engine(Method::Model, shipped(), 0.0), engine(Method::Hold, shipped(), 60.0)] {
        for (k, p) in ps[..50].iter().enumerate() {
            let o = off.step(&if k % 5 == 4 { p.full_sample().masked(hide) } else { p.full_sample() }).unwrap();
            assert_eq!(o.live, None);
        }
    }
}

/// Runs `engine` over `pings` with sustained outages of `hide` (`len` pings
/// every `every`); returns NEES/dim (against the simulated truth) of the
/// filled pings at outage age ≥ `min_age_s` after `skip`.
fn outage_nees_from(
    engine: &mut Engine,
    pings: &[SimPing],
    (hide, len, every): (Pattern, usize, usize),
    skip: usize,
    min_age_s: f64,
) -> Vec<f64> {
    let open = engine.open_basis(hide).clone();
    let mut out = Vec::new();
    for (k, p) in pings.iter().enumerate() {
        let phase = k % every;
        let hidden = phase >= every - len;
        let s = if hidden { p.full_sample().masked(hide) } else { p.full_sample() };
        let o = engine.step(&s).unwrap();
        if hidden && k >= skip && o.outage_age_s >= min_age_s {
            if let (Some(v), Some(c)) = (o.velocity, o.covariance) {
                let (nees, dim) = open_nees(&open, &(v - p.velocity), &c);
                out.push(nees / dim as f64);
            }
        }
    }
    out
}

/// [`outage_nees_from`] at outage ages from 2 s.
fn outage_nees(engine: &mut Engine, pings: &[SimPing], hide: Pattern, len: usize, every: usize, skip: usize) -> Vec<f64> {
    outage_nees_from(engine, pings, (hide, len, every), skip, 2.0)
}

/// For the hold's configured σ 4× too large (too cautious) and 4× too small
/// (overconfident), and patterns m12 and m234: (factor, pattern, a static
/// engine, a self-scored one), both with no models.
fn mis_sized_hold_engines() -> Vec<(f64, Pattern, Engine, Engine)> {
    let mut out = Vec::new();
    for factor in [4.0, 0.25] {
        for hide in [Pattern::from_missing(&[0, 1]), Pattern::from_missing(&[1, 2, 3])] {
            let cfg = |tau_s: f64| EngineConfig {
                method: Method::Model,
                hold_sigma_mps: EngineConfig::default().hold_sigma_mps * factor,
                self_score: CalibrationConfig { tau_s, ..CalibrationConfig::default() },
                ..EngineConfig::default()
            };
            out.push((
                factor,
                hide,
                Engine::new(cfg(0.0), ModelBank::empty()).unwrap(),
                Engine::new(cfg(60.0), ModelBank::empty()).unwrap(),
            ));
        }
    }
    out
}

#[test]
fn outages_longer_than_the_full_stretches_between_them_learn_their_old_ages_from_the_outages_themselves() {
    // 12 s outages with 8 full pings between them: a roll-out started on a
    // full ping never sees an age above 8 s with its truth; the engine's own
    // outages, scored on the full ping that ends them, do
    let data = pings(0.01, 2400, 23);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let mut failures = Vec::new();
    for (factor, hide, mut stat, mut cal) in mis_sized_hold_engines() {
        let s = mean(&outage_nees_from(&mut stat, &data, (hide, 12, 20), 800, 9.0));
        let c = mean(&outage_nees_from(&mut cal, &data, (hide, 12, 20), 800, 9.0));
        let old = cal.outage_scales().into_iter().filter(|r| r.age_from_s >= 8.0 && r.missing == hide.missing_count());
        let evidence = old.map(|r| r.evidence).fold(0.0, f64::max);
        eprintln!("hold σ ×{factor} {hide}: NEES/dim at ages 9-12 s static {s:.2}, self-scored {c:.2}; evidence over 8 s {evidence:.0}");
        // scored at those ages, and closer to consistent than without self-scoring
        if evidence < MIN_EVIDENCE || c.ln().abs() >= s.ln().abs() {
            failures.push(format!("hold σ ×{factor} {hide}: self-scored {c:.3}, static {s:.3}, evidence over 8 s {evidence:.1}"));
        }
    }
    assert!(failures.is_empty(), "old outage ages not calibrated by the outages themselves: {failures:?}");
}

#[test]
fn shadow_rollouts_bring_the_outage_covariance_to_its_dimension_when_the_hold_growth_is_wrong() {
    let data = pings(0.01, 2400, 21);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    // the hold's configured σ 4× too large (too cautious) and 4× too small (overconfident)
    let mut failures = Vec::new();
    for (factor, hide, mut stat, mut cal) in mis_sized_hold_engines() {
        let s = mean(&outage_nees(&mut stat, &data, hide, 8, 24, 800));
        let c = mean(&outage_nees(&mut cal, &data, hide, 8, 24, 800));
        let scales = cal.outage_scales();
        eprintln!("hold σ ×{factor} {hide}: outage NEES/dim static {s:.2}, self-scored {c:.2}; {} roll-out buckets", scales.len());
        assert!(!scales.is_empty() && scales.iter().all(|r| r.evidence > 0.0), "no roll-out scores");
        // in the band, and closer to 1 than static wherever static is outside it
        if !(0.5..=2.0).contains(&c) || (!(0.5..=2.0).contains(&s) && c.ln().abs() >= s.ln().abs()) {
            failures.push(format!("hold σ ×{factor} {hide}: self-scored outage NEES/dim {c:.3}, static {s:.3}"));
        }
    }
    assert!(failures.is_empty(), "outage NEES/dim not in [0.5, 2], or no closer to 1 than a static one outside it: {failures:?}");
}

/// A model right on single pings and wrong in sustained outages: no LSTM
/// (zero weights), only a linear skip path on the current step's outage age,
/// `bias` target scales per second beyond one period. One ping after a full
/// ping (where the single-ping self-scoring looks) it predicts the adaptive
/// hold's own fill; older outages drift.
fn wrong_in_outages(like: &GapModel, bias: f32) -> GapModel {
    let mut meta = like.meta.clone();
    meta.features = vec!["dvx".into(), "dvy".into(), "dvz".into(), "outage_age".into()];
    meta.feature_mean = vec![0.0, 0.0, 0.0, meta.sample_period_s];
    meta.feature_std = vec![1.0; 4];
    meta.feature_envelope = vec![[-50.0, 50.0], [-50.0, 50.0], [-50.0, 50.0], [0.0, 100.0]];
    let (input, hidden, output, steps) = (4, meta.hidden_size, meta.output_size(), meta.window_len + 1);
    let [w_ih, w_hh, b_ih, b_hh, head_w, head_b] = LstmWeights::shapes(input, hidden, output).map(|s| vec![0.0; s.iter().product()]);
    let mut skip_w = vec![0.0; output * steps * input];
    for o in 0..output {
        skip_w[o * steps * input + (steps - 1) * input + 3] = bias;
    }
    let w = LstmWeights { input, hidden, output, w_ih, w_hh, b_ih, b_hh, head_w, head_b, skip_w };
    GapModel::new(meta, w, PathBuf::from("wrong_in_outages"), Backend::Fused).unwrap()
}

/// Runs `engine` over `pings` with outages of `hide` (`len` pings every
/// `every`); returns the squared errors and fills at outage age ≥ 2 s after `skip`.
fn outage_errors(engine: &mut Engine, pings: &[SimPing], hide: Pattern, len: usize, every: usize, skip: usize) -> Vec<(f64, Option<Fill>)> {
    outage_errors_from(engine, pings, (hide, len, every), skip, 2.0)
}

/// [`outage_errors`] at outage ages ≥ `min_age_s`.
fn outage_errors_from(
    engine: &mut Engine,
    pings: &[SimPing],
    (hide, len, every): (Pattern, usize, usize),
    skip: usize,
    min_age_s: f64,
) -> Vec<(f64, Option<Fill>)> {
    let mut out = Vec::new();
    for (k, p) in pings.iter().enumerate() {
        let hidden = k % every >= every - len;
        let s = if hidden { p.full_sample().masked(hide) } else { p.full_sample() };
        let o = engine.step(&s).unwrap();
        if hidden && k >= skip && o.outage_age_s >= min_age_s {
            if let Some(v) = o.velocity {
                out.push(((v - p.velocity).norm_squared(), o.fill));
            }
        }
    }
    out
}

#[test]
fn the_outage_guard_fills_with_the_hold_where_roll_outs_show_the_model_worse_in_outages() {
    let hide = Pattern::from_missing(&[0, 1]);
    let good = shipped();
    let mut bad = good.clone();
    bad.insert(wrong_in_outages(&good.get(hide).unwrap(), 0.3));
    // rare outages: the single-ping self-scores see a measured history nearly always
    let data = pings(0.01, 3000, 8);
    let mse = |r: &[(f64, Option<Fill>)]| r.iter().map(|x| x.0).sum::<f64>() / r.len().max(1) as f64;
    let mut guarded = engine(Method::Model, bad.clone(), 600.0);
    let g = outage_errors(&mut guarded, &data, hide, 10, 100, 1500);
    let mut forced = engine(Method::Model, bad, 0.0);
    let f = outage_errors(&mut forced, &data, hide, 10, 100, 1500);
    let hold = outage_errors(&mut engine(Method::Hold, ModelBank::empty(), 600.0), &data, hide, 10, 100, 1500);
    let chosen = guarded.self_score().into_iter().find(|r| r.pattern == hide).map(|r| r.chosen);
    let lines: Vec<String> = guarded.outage_scales().iter().map(|r| r.text()).collect();
    eprintln!(
        "single-ping choice {chosen:?}; outage MSE guarded {:.4e}, model {:.4e}, hold {:.4e}; {lines:#?}",
        mse(&g),
        mse(&f),
        mse(&hold)
    );
    assert!(mse(&f) > 2.0 * mse(&hold), "the model must be clearly wrong in outages");
    assert_ne!(chosen, Some(Method::Hold), "the single-ping self-scoring must not have caught it (else this test pins nothing)");
    assert!(lines.iter().any(|l| l.contains("hold fills")), "the guard did not fire");
    assert!(g.iter().all(|x| x.1 != Some(Fill::Model)), "the model still fills outages");
    assert!(mse(&g) <= 1.02 * mse(&hold), "guarded {:.3e} vs hold {:.3e}", mse(&g), mse(&hold));
}

#[test]
fn at_10_hz_the_outage_guard_acts_with_the_default_memory_when_outages_are_frequent() {
    // one regular roll-out at a time gives a pattern a value every 160 s, too few for the
    // default memory; the mirrors of the vehicle's own 3 s outages (one every 10 s) are
    // enough. Each mirror is scored at the outage's length plus a period (3.1 s): the
    // guard learns the 2-4 s bucket, where these outages' pings from 2.2 s on are scored
    let hide = Pattern::from_missing(&[0, 1]);
    let shipped_m12 = shipped().get(hide).unwrap();
    let mut like = (*shipped_m12).clone();
    like.meta.sample_period_s = 0.1;
    let mut bad = ModelBank::empty();
    bad.insert(wrong_in_outages(&like, 0.3));
    let data = pings_10hz(9, 0.01, 24_000);
    let cfg = |method: Method| EngineConfig { method, sample_period_s: 0.1, ..EngineConfig::default() };
    let mse = |r: &[(f64, Option<Fill>)]| r.iter().map(|x| x.0).sum::<f64>() / r.len().max(1) as f64;
    let mut guarded = Engine::new(cfg(Method::Model), bad.clone()).unwrap();
    let gu = outage_errors_from(&mut guarded, &data, (hide, 30, 100), 12_000, 2.2);
    let mut forced = Engine::new(
        EngineConfig { self_score: CalibrationConfig { tau_s: 0.0, ..CalibrationConfig::default() }, ..cfg(Method::Model) },
        bad,
    )
    .unwrap();
    let fo = outage_errors_from(&mut forced, &data, (hide, 30, 100), 12_000, 2.2);
    let hold = outage_errors_from(&mut Engine::new(cfg(Method::Hold), ModelBank::empty()).unwrap(), &data, (hide, 30, 100), 12_000, 2.2);
    let lines: Vec<String> = guarded.outage_scales().iter().map(|r| r.text()).collect();
    let chosen = guarded.self_score().into_iter().find(|r| r.pattern == hide).map(|r| r.chosen);
    eprintln!(
        "single-ping choice {chosen:?}; outage MSE guarded {:.4e}, model {:.4e}, hold {:.4e}; {lines:#?}",
        mse(&gu),
        mse(&fo),
        mse(&hold)
    );
    assert!(mse(&fo) > 2.0 * mse(&hold), "the model must be clearly wrong in outages");
    // at 10 Hz with precise beams the state-space base beats this model on single pings, so the
    // self-scoring may leave it before the guard has to (the 1 Hz test above pins the guard itself)
    assert!(chosen != Some(Method::Model) || lines.iter().any(|l| l.contains("hold fills")), "the guard did not fire");
    assert!(gu.iter().all(|x| x.1 != Some(Fill::Model)), "the model still fills outages");
    assert!(mse(&gu) <= 1.02 * mse(&hold), "guarded {:.3e} vs hold {:.3e}", mse(&gu), mse(&hold));
}

#[test]
fn a_covariance_shrink_learnt_on_single_pings_is_not_carried_into_outage_ages_the_roll_outs_have_not_learnt() {
    // 10 Hz, quiet: a one-ping hold is far better than `hold_sigma_mps` says, so κ < 1; one
    // roll-out at a time needs minutes before the roll-outs have evidence for older ages
    let ps = pings_10hz(5, 0.002, 400);
    let cfg = EngineConfig {
        sample_period_s: 0.1,
        self_score: CalibrationConfig { tau_s: 60.0, ..CalibrationConfig::default() },
        ..EngineConfig::default()
    };
    let mut e = Engine::new(cfg, ModelBank::empty()).unwrap();
    for p in &ps[..390] {
        e.step(&p.full_sample()).unwrap();
    }
    let hide = Pattern::from_missing(&[0, 1]);
    let mut scales = Vec::new();
    for p in &ps[390..395] {
        let o = e.step(&p.full_sample().masked(hide)).unwrap();
        let live = o.live.expect("a live choice in the outage");
        scales.push((o.outage_age_s, live.covariance_scale));
    }
    let kappa = e.self_score().into_iter().find(|r| r.pattern == hide).unwrap().kappa;
    assert!(kappa < 1.0, "the sim should make the one-ping hold better than configured: κ {kappa}");
    assert!(e.outage_scales().iter().all(|r| r.evidence < MIN_EVIDENCE), "no roll-out evidence yet: {:?}", e.outage_scales());
    // one period into the outage: the one-ping calibration κ; older: not below 1
    assert_eq!(scales[0].1, kappa, "{scales:?}");
    for &(age, scale) in &scales[1..] {
        assert!(age > 0.15 && scale == 1.0, "{scales:?}");
    }
}

#[test]
fn under_a_pass_budget_the_covariance_still_calibrates_at_eight_times_the_noise() {
    // 1 Hz, four passes per full ping: each model is shadow-scored every 5 s (issue #29).
    // At eight times the training noise the static covariance is overconfident.
    let data = pings(0.08, 1500, 9);
    let budget = |passes: u32| {
        let self_score = CalibrationConfig { tau_s: 60.0, passes_per_ping: passes };
        Engine::new(EngineConfig { method: Method::Model, self_score, ..EngineConfig::default() }, shipped()).unwrap()
    };
    for hide in [Pattern::from_missing(&[0, 1]), Pattern::from_missing(&[1, 2, 3])] {
        let stat = run(&mut engine(Method::Model, shipped(), 0.0), &data, hide, 500);
        let cal = run(&mut budget(4), &data, hide, 500);
        let nees_dim = |r: &[(f64, f64, usize, Option<Fill>)]| r.iter().map(|x| x.1 / x.2 as f64).sum::<f64>() / r.len() as f64;
        let (s, c) = (nees_dim(&stat), nees_dim(&cal));
        eprintln!("{hide} budget 4: NEES/dim static {s:.2}, self-calibrated {c:.2} ({} pings)", cal.len());
        assert!(s > 1.5, "{hide}: the static covariance should be overconfident here: {s}");
        assert!((0.6..=1.4).contains(&c), "{hide}: calibrated NEES/dim {c} under a budget (static {s})");
    }
}
