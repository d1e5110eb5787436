//! Engine step cost: one sample in → completed velocity out, model included,
//! with the physics hold beside it, and model inference alone (fused and candle-nn;
//! `inference/fused_isa/*`: the fused pass's portable, AVX2 and AVX-512 builds).
//! `*/full` with the default method includes the online shadow scoring of all 14
//! patterns (hold, adaptive hold and model each); `model_no_shadow` turns it off;
//! `model_budget<B>/full` is the full ping with `engine.self_score_passes_per_ping: B`;
//! `model_paired/full` and `model_unpaired/full` with the shadow and roll-out passes of a
//! pattern paired in one weight sweep or not (the default is `Isa::pairs_pay_off`).
//! `engine_step_a50_10hz/*` is the Water Linked A50 preset at its own rate (22.5°,
//! 10 Hz, the shipped `models/water_linked_a50` bank): there one model shadow and
//! one roll-out run per full ping (the same budget per second of DVL time as at 1 Hz);
//! `…/model/full_hold_check` adds the node's per-ping check whether to defer a suspect ping.
//! `engine_outage*/…/outage_ping_8_10` times the partial pings of 10-ping m12
//! outages between 8 full pings (they also fill the roll-outs they carry).
//! Run: `cargo bench --bench engine_step` (RAYON_NUM_THREADS=1 is set here).

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::measurement::WallTime;
use criterion::{black_box, criterion_group, criterion_main, BenchmarkGroup, Criterion};
use dvl_gapfill_core::engine::CalibrationConfig;
use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{Backend, Expectation, Isa, ModelBank, Scratch};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};

fn bank(backend: Backend) -> ModelBank {
    let e = Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) };
    ModelBank::load_dir_strict(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models"), &e, backend).expect("shipped models")
}

fn pings() -> Vec<SimPing> {
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    Simulator::new(SimConfig { seed: 3, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() }, g).take_pings(64)
}

/// `ping`'s four-beam sample restamped at `stamp`, with `hide`'s beams missing.
fn sample_at(ping: &SimPing, stamp: f64, hide: Pattern) -> DvlSample {
    let mut s = ping.full_sample();
    s.stamp = stamp;
    for i in hide.missing_beams() {
        s.beams[i] = None;
    }
    s
}

/// Benchmarks `id`: `engine`'s step on `pings` (one every `period_s`) with
/// `hide`'s beams missing on every step, after six full pings fill the window;
/// with `hold_check`, each ping is first asked [`Engine::defers`], as
/// the node drives a 10 Hz DVL (the simulator's pings are clean: none is deferred).
fn masked_steps(
    group: &mut BenchmarkGroup<'_, WallTime>,
    id: &str,
    mut engine: Engine,
    (pings, period_s, hold_check): (&[SimPing], f64, bool),
    hide: Pattern,
) {
    for ping in &pings[..6] {
        engine.step(&ping.full_sample()).unwrap();
    }
    let (mut k, mut stamp) = (6usize, pings[5].stamp);
    group.bench_function(id, |b| {
        b.iter(|| {
            stamp += period_s;
            let s = sample_at(&pings[k % pings.len()], stamp, hide);
            k += 1;
            if hold_check {
                assert!(!engine.defers(black_box(&s)));
            }
            black_box(engine.step(black_box(&s)).unwrap())
        })
    });
}

fn step_bench(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let pings = pings();
    let mut group = c.benchmark_group("engine_step");
    for (name, method, backend) in [
        ("model", Method::Model, Backend::Fused),
        ("model_no_shadow", Method::Model, Backend::Fused),
        ("model_candle", Method::Model, Backend::Candle),
        ("hold", Method::Hold, Backend::Fused),
        ("adaptive_hold", Method::AdaptiveHold, Backend::Fused),
    ] {
        for p in [Pattern::from_missing(&[0]), Pattern::from_missing(&[0, 1]), Pattern::from_missing(&[0, 1, 2]), Pattern::ALL_MEASURED] {
            let mut cfg = EngineConfig { method, max_outage_s: 1e12, ..EngineConfig::default() };
            if name == "model_no_shadow" {
                cfg.self_score.tau_s = 0.0;
            }
            let engine = Engine::new(cfg, bank(backend)).unwrap();
            masked_steps(&mut group, &format!("{name}/{}", p.name()), engine, (&pings, 1.0, false), p);
        }
    }
    // the self-scoring's pass budget (engine.self_score_passes_per_ping) on the full ping
    for budget in [8u32, 4, 2] {
        let mut cfg = EngineConfig { method: Method::Model, max_outage_s: 1e12, ..EngineConfig::default() };
        cfg.self_score.passes_per_ping = budget;
        let engine = Engine::new(cfg, bank(Backend::Fused)).unwrap();
        masked_steps(&mut group, &format!("model_budget{budget}/full"), engine, (&pings, 1.0, false), Pattern::ALL_MEASURED);
    }
    // shadow and roll-out passes paired in one weight sweep, or not, whatever this CPU's default (`Isa::pairs_pay_off`)
    for (name, on) in [("model_paired", true), ("model_unpaired", false)] {
        let cfg = EngineConfig { method: Method::Model, max_outage_s: 1e12, ..EngineConfig::default() };
        let mut engine = Engine::new(cfg, bank(Backend::Fused)).unwrap();
        engine.set_pass_pairing(on);
        masked_steps(&mut group, &format!("{name}/full"), engine, (&pings, 1.0, false), Pattern::ALL_MEASURED);
    }
    group.finish();
    let mut group = c.benchmark_group("inference");
    for backend in [Backend::Fused, Backend::Candle] {
        let b = bank(backend);
        let m = b.get(Pattern::from_missing(&[0, 1, 2])).unwrap();
        let seq: Vec<f32> = (0..(m.meta.window_len + 1) * m.meta.features.len()).map(|k| (k as f32 * 0.1).sin()).collect();
        let mut scratch = Scratch::default();
        let mut out = [0.0; 3];
        group.bench_function(format!("{backend:?}/m123/hidden{}", m.meta.hidden_size), |bch| {
            bch.iter(|| m.predict(black_box(&seq), &mut scratch, &mut out).unwrap())
        });
        if backend == Backend::Fused {
            // the fused pass's builds side by side (`Fused` runs `Isa::best`)
            let fused = m.weights.fused();
            let mut raw = [0.0f32; 3];
            for isa in Isa::ALL.into_iter().filter(|isa| isa.available()) {
                group.bench_function(format!("fused_isa/{}/m123", isa.name()), |bch| {
                    bch.iter(|| fused.forward_on(isa, black_box(&seq), &mut scratch, &mut raw))
                });
            }
            // two passes of one model: one after the other, and paired in one weight sweep (`Isa::best`)
            let other: Vec<f32> = seq.iter().map(|x| x * 0.9 + 0.05).collect();
            let (mut pair_scratch, mut raw2) = (<[Scratch; 2]>::default(), [0.0f32; 3]);
            group.bench_function(format!("fused_two_passes/{}/m123", Isa::best().name()), |bch| {
                bch.iter(|| {
                    fused.forward(black_box(&seq), &mut scratch, &mut raw);
                    fused.forward(black_box(&other), &mut scratch, &mut raw2);
                })
            });
            group.bench_function(format!("fused_pair/{}/m123", Isa::best().name()), |bch| {
                bch.iter(|| fused.forward_pair([black_box(&seq), black_box(&other)], &mut pair_scratch, [&mut raw, &mut raw2]))
            });
        }
    }
    group.finish();
}

/// Outage cycles: 8 four-beam pings, then 10 with m12 hidden, in a loop; each
/// criterion iteration is one *partial* ping, timed alone (the full pings
/// between outages run untimed): the cost of an outage ping when the partial
/// pings of an outage's first 16 s also fill the roll-outs they carry.
/// Ids `<group>/<name>/outage_ping_8_10`.
fn outage_cycles(c: &mut Criterion, group_name: &str, (cfg, bank): (EngineConfig, &ModelBank), pings: &[SimPing]) {
    let (full, hidden) = (8usize, 10usize);
    let hide = Pattern::from_missing(&[0, 1]);
    let period = cfg.sample_period_s;
    let mut group = c.benchmark_group(group_name);
    for (name, tau_s) in [("model", 60.0), ("model_no_shadow", 0.0)] {
        let mut engine = Engine::new(
            EngineConfig { self_score: CalibrationConfig { tau_s, ..CalibrationConfig::default() }, ..cfg.clone() },
            bank.clone(),
        )
        .unwrap();
        let (mut k, mut stamp) = (0usize, pings[0].stamp);
        let mut step = |engine: &mut Engine| -> (bool, DvlSample) {
            let partial = k % (full + hidden) >= full;
            stamp += period;
            let s = sample_at(&pings[k % pings.len()], stamp, if partial { hide } else { Pattern::ALL_MEASURED });
            k += 1;
            if !partial {
                engine.step(&s).unwrap();
            }
            (partial, s)
        };
        group.bench_function(format!("{name}/outage_ping_{full}_{hidden}"), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let s = loop {
                        if let (true, s) = step(&mut engine) {
                            break s;
                        }
                    };
                    let t0 = Instant::now();
                    black_box(engine.step(black_box(&s)).unwrap());
                    total += t0.elapsed();
                }
                total
            })
        });
    }
    group.finish();
}

/// [`outage_cycles`] at 1 Hz with the shipped bank.
fn outage_bench(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let cfg = EngineConfig { method: Method::Model, max_outage_s: 1e12, ..EngineConfig::default() };
    outage_cycles(c, "engine_outage", (cfg, &bank(Backend::Fused)), &pings());
}

/// The A50 preset at 10 Hz: full pings (shadow scoring on and off) and masked ones.
fn a50_bench(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let geometry = GeometryConfig { tilt_deg: 22.5, azimuths_deg: [135.0, 225.0, 315.0, 45.0], signs: [1.0; 4] };
    let e = Expectation { geometry: geometry.clone(), window_len: 6, sample_period_s: Some(0.1) };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/water_linked_a50");
    let bank = ModelBank::load_dir_strict(&dir, &e, Backend::Fused).expect("shipped A50 models");
    let sim = SimConfig { seed: 3, rate_hz: 10.0, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() };
    let pings = Simulator::new(sim, BeamGeometry::new(geometry.clone()).unwrap()).take_pings(640);
    let mut group = c.benchmark_group("engine_step_a50_10hz");
    for (name, tau_s) in [("model", 60.0), ("model_no_shadow", 0.0)] {
        for p in [Pattern::from_missing(&[0, 1]), Pattern::from_missing(&[0, 1, 2]), Pattern::ALL_MEASURED] {
            let cfg = EngineConfig {
                method: Method::Model,
                geometry: geometry.clone(),
                sample_period_s: 0.1,
                max_outage_s: 1e12,
                self_score: CalibrationConfig { tau_s, ..CalibrationConfig::default() },
                ..EngineConfig::default()
            };
            if p == Pattern::ALL_MEASURED && tau_s > 0.0 {
                let engine = Engine::new(cfg.clone(), bank.clone()).unwrap();
                masked_steps(&mut group, &format!("{name}/full_hold_check"), engine, (&pings, 0.1, true), p);
            }
            masked_steps(&mut group, &format!("{name}/{}", p.name()), Engine::new(cfg, bank.clone()).unwrap(), (&pings, 0.1, false), p);
        }
    }
    group.finish();
    let cfg = EngineConfig { method: Method::Model, geometry, sample_period_s: 0.1, max_outage_s: 1e12, ..EngineConfig::default() };
    outage_cycles(c, "engine_outage_a50_10hz", (cfg, &bank), &pings);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500)).without_plots();
    targets = step_bench, outage_bench, a50_bench
}
criterion_main!(benches);
