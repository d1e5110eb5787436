//! Full-state NEES of `replay --mask` (fill against the ping's own four-beam
//! solution, reference noise included) on a simulated A50-like DVL (22.5°,
//! 10 Hz) with known white beam noise: the scorer measures the beam noise from
//! the four-beam residuals, and the NEES it reports follows the covariance the
//! engine publishes (right beam σ → the value a consistent covariance gives,
//! a wrong σ → far off).

use dvl_gapfill_core::engine::Method;
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::sim::{SimConfig, SimPing, Simulator};
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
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

/// `E[NEES]` of the three-beam solution against the four-beam one with
/// `S = C₃ + C₄` for white beam noise σ (any σ: the ratio is scale-free):
/// `e = v₃ − v₄ = G·ε`, `E = tr(S⁻¹ G Gᵀ σ²)`, mean over the four patterns.
fn one_missing_expectation() -> f64 {
    let g = BeamGeometry::new(a50()).unwrap();
    let a = DMatrix::from_fn(4, 3, |r, c| g.row(r)[c]);
    let pinv4 = (a.transpose() * &a).try_inverse().unwrap() * a.transpose();
    let c4 = (a.transpose() * &a).try_inverse().unwrap();
    let mut sum = 0.0;
    for lost in 0..BEAMS {
        let p = Pattern::from_missing(&[lost]);
        let keep: Vec<usize> = p.measured_beams().collect();
        let am = DMatrix::from_fn(3, 3, |r, c| g.row(keep[r])[c]);
        let inv = am.clone().try_inverse().unwrap();
        let mut sel = DMatrix::zeros(3, 4);
        for (j, &k) in keep.iter().enumerate() {
            for r in 0..3 {
                sel[(r, k)] = inv[(r, j)];
            }
        }
        let gm = sel - &pinv4;
        let c3 = &inv * inv.transpose();
        let s = c3 + &c4;
        sum += (s.try_inverse().unwrap() * &gm * gm.transpose()).trace();
    }
    sum / BEAMS as f64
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
    let want = one_missing_expectation();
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
