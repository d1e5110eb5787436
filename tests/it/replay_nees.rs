//! Full-state NEES of `replay --mask` (fill against the ping's own four-beam
//! solution, reference noise included) on a simulated A50-like DVL (22.5°,
//! 10 Hz) with known white beam noise: the scorer measures the beam noise from
//! the four-beam residuals, and the NEES it reports follows the covariance the
//! engine publishes (right beam σ → the value a consistent covariance gives,
//! a wrong σ → far off).

use dvl_gapfill_core::engine::Method;
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};
use dvl_gapfill_tools::replay::{pings_bag, replay, FullNees, MaskSpec, ReplayOptions};
use nalgebra::DMatrix;

fn a50() -> GeometryConfig {
    GeometryConfig { tilt_deg: 22.5, azimuths_deg: [135.0, 225.0, 315.0, 45.0], signs: [1.0; BEAMS] }
}

fn pings(noise: f64, n: usize, seed: u64) -> Vec<SimPing> {
    let cfg = SimConfig {
        seed,
        rate_hz: 10.0,
        beam_noise_mps: noise,
        single_dropout_prob: 0.0,
        outage_rate_per_s: 0.0,
        start_stamp: 1000.0,
        ..SimConfig::default()
    };
    Simulator::new(cfg, BeamGeometry::new(a50()).unwrap()).take_pings(n)
}

fn config(beam_sigma: f64) -> NodeConfig {
    let mut c = NodeConfig::defaults(&RosEnv::default()).unwrap();
    c.engine.geometry = a50();
    c.engine.sample_period_s = 0.1;
    c.engine.beam_sigma_mps = beam_sigma;
    c.engine.method = Method::Hold;
    c.model_dir = None;
    c
}

/// `E[NEES]` with `S = C_out + C_ref` of a consistent fill with `missing`
/// beams against the four-beam solution, white beam noise σ = 1 and the open
/// directions' variance `q` (σ² units), mean over the patterns. Fill and
/// reference share the measured beams: `e = G·ε + N·d` with
/// `G = A_m⁺ (on the measured beams) − (AᵀA)⁻¹Aᵀ` and `d` the fill's own open
/// error (variance `q`, independent of this ping's noise), so
/// `E = tr(S⁻¹(GGᵀ + q·NNᵀ))`, below the dimension 3.
fn consistent_expectation(missing: usize, q: f64) -> f64 {
    let g = BeamGeometry::new(a50()).unwrap();
    let a = DMatrix::from_fn(4, 3, |r, c| g.row(r)[c]);
    let c4 = (a.transpose() * &a).try_inverse().unwrap();
    let pinv4 = &c4 * a.transpose();
    let pats: Vec<Pattern> = Pattern::partial().into_iter().filter(|p| p.missing_count() == missing).collect();
    let mut sum = 0.0;
    for p in &pats {
        let keep: Vec<usize> = p.measured_beams().collect();
        let am = DMatrix::from_fn(keep.len(), 3, |r, c| g.row(keep[r])[c]);
        let pinv = am.transpose() * (&am * am.transpose()).try_inverse().unwrap();
        let mut sel = DMatrix::zeros(3, 4);
        for (j, &k) in keep.iter().enumerate() {
            for r in 0..3 {
                sel[(r, k)] = pinv[(r, j)];
            }
        }
        let gm = sel - &pinv4;
        let open = g.open_basis(*p);
        let open_cov = &open * open.transpose() * q;
        let c_out = &pinv * pinv.transpose() + &open_cov;
        let s = c_out + &c4;
        sum += (s.try_inverse().unwrap() * (&gm * gm.transpose() + open_cov)).trace();
    }
    sum / pats.len() as f64
}

fn run(noise: f64, beam_sigma: f64) -> (Option<f64>, Vec<FullNees>) {
    let bag = pings_bag(&pings(noise, 8000, 7), "/dvl/beams").unwrap();
    let mut o = ReplayOptions::new(config(beam_sigma));
    o.mask = Some(MaskSpec::parse("random:0.3").unwrap());
    o.keep_records = false;
    let out = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &o).unwrap();
    let text = out.summary.text();
    assert!(text.contains("full-state NEES"), "{text}");
    (out.summary.reference_beam_sigma_mps, out.summary.full_nees)
}

fn nees<'a>(f: &'a [FullNees], method: &str, missing: usize) -> &'a FullNees {
    f.iter().find(|x| x.method == method && x.missing == missing).unwrap_or_else(|| panic!("{method} {missing}: {f:?}"))
}

#[test]
fn the_reference_beam_noise_is_measured_from_the_four_beam_residuals() {
    for noise in [0.004, 0.02] {
        let (sigma, _) = run(noise, 0.01);
        let s = sigma.unwrap();
        eprintln!("noise {noise}: measured {s}");
        assert!((s / noise - 1.0).abs() < 0.05, "noise {noise}: measured {s}");
    }
}

#[test]
fn one_missing_full_nees_is_the_consistent_value_with_the_right_beam_sigma_and_not_with_a_wrong_one() {
    let want = consistent_expectation(1, 0.0);
    eprintln!("consistent E[NEES], 1 missing: {want:.3}");
    // shared beams: the fill's error is the four-beam residual only, far below the dimension 3
    assert!(want > 0.3 && want < 1.0, "{want}");
    for noise in [0.004, 0.02] {
        let (_, f) = run(noise, noise);
        let r = nees(&f, "hold", 1);
        eprintln!("noise {noise}, sigma right: {r:?}");
        assert!(r.samples > 500, "{r:?}");
        assert!((r.mean / want - 1.0).abs() < 0.15, "noise {noise}: {} vs {want}", r.mean);
        // the engine claims a 3× too small beam σ: the NEES is far above
        let (_, f) = run(noise, noise / 3.0);
        let r = nees(&f, "hold", 1);
        eprintln!("noise {noise}, sigma / 3: {r:?}");
        assert!(r.mean > 2.5 * want, "noise {noise}: {} vs {want}", r.mean);
    }
}

#[test]
fn full_nees_of_every_method_with_a_covariance_is_reported_per_missing_count() {
    let (_, f) = run(0.01, 0.01);
    for m in ["model", "hold", "adaptive_hold"] {
        for k in 1..=3 {
            let r = nees(&f, m, k);
            assert!(r.samples > 100 && r.mean.is_finite() && (0.0..=1.0).contains(&r.inside95), "{r:?}");
        }
    }
    // the baselines publish no covariance
    assert!(f.iter().all(|x| x.method != "average" && x.method != "virtual_beam"), "{f:?}");
}

/// The default method (self-scored: the beam variance from the four-beam
/// residuals, the open directions from the shadow fills) publishes a
/// covariance whose full-state NEES is the consistent value at 1, 2 and 3
/// missing beams whether the DVL's beam noise is 2.5× below or 3× above the
/// configured `beam_sigma_mps`; the plain hold with the static σ is far off.
#[test]
fn the_default_method_publishes_the_consistent_full_nees_whatever_the_beam_noise() {
    // the open directions' variance is far above the beam noise here (q ≈ 100 σ²)
    let want: Vec<f64> = (1..=3).map(|k| consistent_expectation(k, 100.0)).collect();
    eprintln!("consistent E[NEES], 1/2/3 missing: {want:.3?}");
    assert!((want[0] - 0.60).abs() < 0.01 && (want[1] - 1.34).abs() < 0.02 && (want[2] - 2.15).abs() < 0.02, "{want:?}");
    for (noise, seed) in [(0.004, 11), (0.03, 12)] {
        let bag = pings_bag(&pings(noise, 8000, seed), "/dvl/beams").unwrap();
        let score = |method: Method| {
            let mut c = config(0.01);
            c.engine.method = method;
            let mut o = ReplayOptions::new(c);
            o.mask = Some(MaskSpec::parse("random:0.3").unwrap());
            o.keep_records = false;
            replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &o).unwrap().summary.full_nees
        };
        let (default, hold) = (score(Method::Model), score(Method::Hold));
        for k in 1..=3 {
            let d = nees(&default, "model", k);
            eprintln!("noise {noise}, {k} missing: default {d:?}, static hold {:?}", nees(&hold, "hold", k));
            assert!(d.samples > 500, "{d:?}");
            // at 3x the configured noise the state-space base fills the open patterns (it beats
            // the holds there); its open directions take part of the ping's measured-beam noise, so
            // the expectation above (an open error independent of the ping) is not its value and
            // only the factor-2 band is asserted; its NEES against the truth is pinned by
            // tests/it/noisy_bench.rs (0.5-2)
            let band = if noise > 0.01 && k >= 2 { (0.5, 2.0) } else { (0.8, 1.2) };
            let ratio = d.mean / want[k - 1];
            assert!(ratio > band.0 && ratio < band.1, "noise {noise}, {k} missing: {} vs {}", d.mean, want[k - 1]);
            assert!(d.inside95 >= 0.95, "noise {noise}, {k} missing: {d:?}");
        }
        // without the online beam noise, one missing beam (no open direction) is off by the variance ratio
        let h = nees(&hold, "hold", 1);
        assert!((h.mean / want[0] - 1.0).abs() > 0.5, "noise {noise}: static hold {h:?}");
    }
}
