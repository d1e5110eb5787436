//! Tests of the beam fit and the live geometry check on simulated pings.

use super::check::config_vectors;
use super::fit::snap_config;
use super::*;
use crate::geometry::GeometryConfig;
use nalgebra::Matrix3;

/// SplitMix64 + Box–Muller: deterministic noise without extra dependencies.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn normal(&mut self) -> f64 {
        let u1 = self.uniform(f64::MIN_POSITIVE, 1.0);
        let u2 = self.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

const NOISE_MPS: f64 = 0.003;

fn a50() -> GeometryConfig {
    GeometryConfig { tilt_deg: 22.5, azimuths_deg: [135.0, 225.0, 315.0, 45.0], signs: [1.0; 4] }
}

/// A ping as a DVL produces it: beams = A v + noise, device velocity = the
/// DVL's own 4-beam least-squares solution of those beams.
fn ping(truth: &[Vector3<f64>; BEAMS], v: Vector3<f64>, rng: &mut Rng) -> PingPair {
    let y: [f64; BEAMS] = std::array::from_fn(|i| truth[i].dot(&v) + NOISE_MPS * rng.normal());
    let mut ata = Matrix3::zeros();
    let mut aty = Vector3::zeros();
    for i in 0..BEAMS {
        ata += truth[i] * truth[i].transpose();
        aty += y[i] * truth[i];
    }
    (y, ata.try_inverse().unwrap() * aty)
}

fn varied_velocity(rng: &mut Rng) -> Vector3<f64> {
    Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-0.3, 0.3))
}

fn sim(truth: &GeometryConfig, n: usize, seed: u64) -> Vec<PingPair> {
    let t = config_vectors(truth).unwrap();
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let v = varied_velocity(&mut rng);
            ping(&t, v, &mut rng)
        })
        .collect()
}

fn ang_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Pushes pings until a non-Pending verdict, returning it and how many pings it took.
fn first_decision(check: &mut GeometryCheck, pings: &[PingPair]) -> Option<(usize, GeometryVerdict)> {
    for (k, (y, v)) in pings.iter().enumerate() {
        let verdict = check.push(*y, *v);
        if !matches!(verdict, GeometryVerdict::Pending { .. }) {
            return Some((k + 1, verdict));
        }
    }
    None
}

#[test]
fn fit_recovers_the_true_geometry() {
    let geometries = [
        a50(),
        GeometryConfig { tilt_deg: 30.0, azimuths_deg: [45.0, 135.0, 225.0, 315.0], signs: [1.0; 4] },
        GeometryConfig { tilt_deg: 25.0, azimuths_deg: [0.0, 270.0, 180.0, 90.0], signs: [-1.0, 1.0, -1.0, 1.0] },
        GeometryConfig { tilt_deg: 20.0, azimuths_deg: [12.0, 101.5, 190.0, 280.0], signs: [1.0; 4] },
    ];
    for (k, truth) in geometries.iter().enumerate() {
        let fit = fit_beam_directions(&sim(truth, 300, 11 + k as u64)).unwrap();
        assert_eq!(fit.count, 300);
        for i in 0..BEAMS {
            assert!((fit.tilt_deg[i] - truth.tilt_deg).abs() < 0.3, "{k} beam {i}: {fit:?}");
            assert!(ang_diff(fit.azimuth_deg[i], truth.azimuths_deg[i]) < 0.3, "{k} beam {i}: {fit:?}");
            assert!((0.0..360.0).contains(&fit.azimuth_deg[i]));
            assert_eq!(fit.signs[i], truth.signs[i]);
            assert!((fit.vector_norms[i] - 1.0).abs() < 0.01);
            assert!(fit.residual_rms_mps[i] < NOISE_MPS);
        }
        if k < 3 {
            assert_eq!(fit.to_config(), *truth, "round geometry snaps back exactly");
        }
    }
}

#[test]
fn preset_fragment_is_pasteable_yaml() {
    let fit = fit_beam_directions(&sim(&a50(), 200, 5)).unwrap();
    let frag = fit.preset_fragment();
    assert!(frag.starts_with("    geometry:\n      # fitted from 200 full pings"), "{frag}");
    assert!(frag.contains("\n      tilt_deg: 22.5\n"), "{frag}");
    assert!(frag.contains("\n      azimuths_deg: [135.0, 225.0, 315.0, 45.0]\n"), "{frag}");
    assert!(frag.contains("\n      signs: [1.0, 1.0, 1.0, 1.0]\n"), "{frag}");
    let flipped = GeometryConfig { signs: [1.0, -1.0, 1.0, 1.0], ..a50() };
    let frag = fit_beam_directions(&sim(&flipped, 200, 6)).unwrap().preset_fragment();
    assert!(frag.contains("signs: [1.0, -1.0, 1.0, 1.0]"), "{frag}");
}

#[test]
fn to_config_keeps_odd_values_rounded() {
    let truth = GeometryConfig { tilt_deg: 27.3, azimuths_deg: [12.0, 101.5, 190.0, 280.0], signs: [1.0; 4] };
    let c = fit_beam_directions(&sim(&truth, 400, 3)).unwrap().to_config();
    assert!((c.tilt_deg - 27.3).abs() < 0.25, "{c:?}");
    assert!((c.azimuths_deg[0] - 12.0).abs() < 0.25, "{c:?}");
    assert_eq!(c.azimuths_deg[2], 180.0, "within 10 deg of a multiple of 45: snapped");
}

#[test]
fn check_is_consistent_on_the_right_geometry_and_never_false_alarms() {
    for seed in 0..5 {
        let pings = sim(&a50(), 3000, 100 + seed);
        let mut check = GeometryCheck::new(a50()).unwrap();
        let (k, v) = first_decision(&mut check, &pings).expect("decides");
        assert!(k <= 50, "decided after {k} pings");
        assert!(matches!(v, GeometryVerdict::Consistent { rms_mps } if rms_mps < NOISE_MPS), "{v}");
        for (y, vel) in &pings[k..] {
            let v = check.push(*y, *vel);
            assert!(matches!(v, GeometryVerdict::Consistent { .. }), "seed {seed}: {v}");
        }
        assert_eq!(check.window_len(), CHECK_WINDOW_PINGS, "bounded memory");
        assert_eq!(check.seen(), 3000);
    }
}

fn assert_mismatch(configured: GeometryConfig, truth: &GeometryConfig, want: MismatchKind) -> String {
    let mut check = GeometryCheck::new(configured).unwrap();
    let (k, v) = first_decision(&mut check, &sim(truth, 200, 42)).expect("decides");
    assert!(k <= 50, "decided after {k} pings: {v}");
    match &v {
        GeometryVerdict::Mismatch { kind, fitted, suggested, rms_mps } => {
            assert_eq!(*kind, want, "{v}");
            assert_eq!(fitted.to_config(), *truth, "{v}");
            assert_eq!(suggested, truth, "{v}");
            assert!(*rms_mps > 3.0 * NOISE_MPS, "{v}");
        }
        other => panic!("expected a mismatch, got {other}"),
    }
    v.to_string()
}

#[test]
fn fires_on_a_rotated_preset() {
    let rotated = GeometryConfig { azimuths_deg: [45.0, 135.0, 225.0, 315.0], ..a50() };
    let text = assert_mismatch(rotated, &a50(), MismatchKind::Rotation);
    assert!(text.contains("azimuths wrong"), "{text}");
    assert!(text.contains("tilt 22."), "{text}");
    assert!(text.contains("azimuths_deg: [135.0, 225.0, 315.0, 45.0]"), "{text}");
    // any common rotation, and a swapped pair
    for shift in [45.0, 90.0, 180.0, 270.0] {
        let cfg = GeometryConfig { azimuths_deg: a50().azimuths_deg.map(|a| wrap360(a + shift)), ..a50() };
        assert_mismatch(cfg, &a50(), MismatchKind::Rotation);
    }
    let swapped = GeometryConfig { azimuths_deg: [225.0, 135.0, 315.0, 45.0], ..a50() };
    assert_mismatch(swapped, &a50(), MismatchKind::Rotation);
}

#[test]
fn fires_on_a_sign_flipped_beam() {
    for beam in 0..BEAMS {
        let mut cfg = a50();
        cfg.signs[beam] = -1.0;
        let text = assert_mismatch(cfg, &a50(), MismatchKind::SignFlip);
        assert!(text.contains("sign"), "{text}");
    }
}

#[test]
fn fires_on_a_wrong_tilt() {
    let text = assert_mismatch(GeometryConfig { tilt_deg: 30.0, ..a50() }, &a50(), MismatchKind::Tilt);
    assert!(text.contains("tilt wrong") && text.contains("tilt_deg: 22.5"), "{text}");
    let workhorse = GeometryConfig { tilt_deg: 30.0, azimuths_deg: [45.0, 135.0, 225.0, 315.0], signs: [1.0; 4] };
    assert_mismatch(GeometryConfig { tilt_deg: 22.5, ..workhorse.clone() }, &workhorse, MismatchKind::Tilt);
}

#[test]
fn two_things_wrong_is_other() {
    let cfg = GeometryConfig { tilt_deg: 30.0, azimuths_deg: [45.0, 135.0, 225.0, 315.0], signs: [1.0; 4] };
    assert_mismatch(cfg, &a50(), MismatchKind::Other);
}

#[test]
fn stationary_vehicle_stays_pending_then_decides_within_50_pings_of_motion() {
    let truth = config_vectors(&a50()).unwrap();
    let rotated = GeometryConfig { azimuths_deg: [45.0, 135.0, 225.0, 315.0], ..a50() };
    for cfg in [a50(), rotated.clone()] {
        let mut rng = Rng(7);
        let mut check = GeometryCheck::new(cfg.clone()).unwrap();
        for _ in 0..2000 {
            let (y, v) = ping(&truth, Vector3::zeros(), &mut rng);
            let verdict = check.push(y, v);
            assert!(matches!(verdict, GeometryVerdict::Pending { needed: CHECK_MIN_PINGS, .. }), "{verdict}");
        }
        let text = check.verdict().to_string();
        assert!(text.contains("pending") && text.contains("all three axes"), "{text}");
        // one-axis motion (straight line) is not enough either
        for k in 0..200 {
            let (y, v) = ping(&truth, Vector3::new(0.5 + 0.3 * (k as f64 * 0.1).sin(), 0.0, 0.0), &mut rng);
            assert!(matches!(check.push(y, v), GeometryVerdict::Pending { .. }));
        }
        let moving: Vec<PingPair> = (0..50)
            .map(|_| {
                let v = varied_velocity(&mut rng);
                ping(&truth, v, &mut rng)
            })
            .collect();
        let (k, verdict) = first_decision(&mut check, &moving).expect("decides within 50 pings of motion");
        assert!(k <= 50);
        if cfg == rotated {
            assert!(matches!(verdict, GeometryVerdict::Mismatch { kind: MismatchKind::Rotation, .. }), "{verdict}");
        } else {
            assert!(matches!(verdict, GeometryVerdict::Consistent { .. }), "{verdict}");
        }
        // stopping again keeps the decision
        for _ in 0..100 {
            let (y, v) = ping(&truth, Vector3::zeros(), &mut rng);
            assert_eq!(std::mem::discriminant(&check.push(y, v)), std::mem::discriminant(&verdict));
        }
    }
}

#[test]
fn smooth_manoeuvre_decides_too() {
    // a slow lawnmower-like trajectory instead of random velocities
    let truth = config_vectors(&a50()).unwrap();
    let mut rng = Rng(9);
    let pings: Vec<PingPair> = (0..300)
        .map(|k| {
            let t = k as f64 * 0.1;
            let v = Vector3::new(0.6 * (0.3 * t).cos(), 0.4 * (0.21 * t).sin(), 0.1 * (0.5 * t).sin());
            ping(&truth, v, &mut rng)
        })
        .collect();
    let mut check = GeometryCheck::new(GeometryConfig { azimuths_deg: [45.0, 135.0, 225.0, 315.0], ..a50() }).unwrap();
    let (k, v) = first_decision(&mut check, &pings).expect("decides");
    assert!(k <= 50, "{k}");
    assert!(matches!(v, GeometryVerdict::Mismatch { kind: MismatchKind::Rotation, .. }), "{v}");
    let mut check = GeometryCheck::new(a50()).unwrap();
    for (y, v) in &pings {
        assert!(!matches!(check.push(*y, *v), GeometryVerdict::Mismatch { .. }));
    }
    assert!(matches!(check.verdict(), GeometryVerdict::Consistent { .. }));
}

#[test]
fn device_velocity_with_independent_noise_is_fine() {
    let truth = config_vectors(&a50()).unwrap();
    let mut rng = Rng(21);
    let pings: Vec<PingPair> = (0..400)
        .map(|_| {
            let v = varied_velocity(&mut rng);
            let y = std::array::from_fn(|i| truth[i].dot(&v) + NOISE_MPS * rng.normal());
            let noisy_v = v + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * NOISE_MPS;
            (y, noisy_v)
        })
        .collect();
    let fit = fit_beam_directions(&pings).unwrap();
    assert_eq!(fit.to_config(), a50());
    let mut check = GeometryCheck::new(a50()).unwrap();
    for (y, v) in &pings {
        assert!(!matches!(check.push(*y, *v), GeometryVerdict::Mismatch { .. }));
    }
    assert!(matches!(check.verdict(), GeometryVerdict::Consistent { .. }));
}

#[test]
fn fit_errors_instead_of_panics() {
    assert_eq!(fit_beam_directions(&[]), Err(FitError::TooFewPings { needed: MIN_FIT_PINGS, found: 0 }));
    let nan: Vec<PingPair> = (0..100).map(|_| ([f64::NAN; 4], Vector3::new(f64::NAN, 0.0, f64::INFINITY))).collect();
    assert_eq!(fit_beam_directions(&nan), Err(FitError::TooFewPings { needed: MIN_FIT_PINGS, found: 0 }));
    // NaN pings mixed into good ones are skipped
    let mut mixed = sim(&a50(), 100, 1);
    for k in (0..100).step_by(3) {
        mixed[k].0[k % 4] = f64::NAN;
    }
    mixed.push(([1e300; 4], Vector3::new(1e300, 1e300, 1e300)));
    let fit = fit_beam_directions(&mixed).unwrap();
    assert_eq!(fit.count, 100 - 34);
    assert_eq!(fit.to_config(), a50());
    // stationary: rank deficient
    let still: Vec<PingPair> = (0..100).map(|_| ([0.0; 4], Vector3::zeros())).collect();
    let e = fit_beam_directions(&still).unwrap_err();
    assert!(matches!(e, FitError::DegenerateMotion { weakest_axis_rms_mps, .. } if weakest_axis_rms_mps == 0.0), "{e}");
    assert!(e.to_string().contains("degenerate motion"), "{e}");
    // straight line: rank 1
    let t = config_vectors(&a50()).unwrap();
    let mut rng = Rng(2);
    let line: Vec<PingPair> = (0..100).map(|k| ping(&t, Vector3::new(0.1 * k as f64, 0.0, 0.0), &mut rng)).collect();
    assert!(matches!(fit_beam_directions(&line), Err(FitError::DegenerateMotion { .. })));
    // a dead beam
    let mut dead = sim(&a50(), 100, 3);
    for p in &mut dead {
        p.0[2] = 0.0;
    }
    assert!(matches!(fit_beam_directions(&dead), Err(FitError::DeadBeam { beam: 3, .. })));
    assert!(FitError::TooFewPings { needed: 10, found: 3 }.to_string().contains("3 usable"));
}

#[test]
fn check_ignores_garbage_and_rejects_bad_configs() {
    let mut check = GeometryCheck::new(a50()).unwrap();
    for _ in 0..500 {
        let v = check.push([f64::NAN, 0.0, 0.0, 0.0], Vector3::new(0.0, f64::NEG_INFINITY, 0.0));
        assert_eq!(v, GeometryVerdict::Pending { seen: 0, needed: CHECK_MIN_PINGS });
    }
    assert_eq!((check.seen(), check.rejected(), check.window_len()), (0, 500, 0));
    for (y, v) in sim(&a50(), 60, 8) {
        check.push(y, v);
    }
    assert!(matches!(check.verdict(), GeometryVerdict::Consistent { .. }));
    for bad in [
        GeometryConfig { tilt_deg: 0.0, ..a50() },
        GeometryConfig { tilt_deg: f64::NAN, ..a50() },
        GeometryConfig { azimuths_deg: [f64::NAN, 0.0, 0.0, 0.0], ..a50() },
        GeometryConfig { signs: [1.0, 0.5, 1.0, 1.0], ..a50() },
    ] {
        assert!(matches!(GeometryCheck::new(bad), Err(FitError::InvalidConfig(_))));
    }
}

/// Many seeds of every case; slow in debug builds: `cargo test --release -- --ignored`.
#[test]
#[ignore]
fn seed_sweep() {
    let rotated = GeometryConfig { azimuths_deg: [45.0, 135.0, 225.0, 315.0], ..a50() };
    let flipped = GeometryConfig { signs: [1.0, 1.0, -1.0, 1.0], ..a50() };
    let tilted = GeometryConfig { tilt_deg: 30.0, ..a50() };
    let cases: [(GeometryConfig, Option<MismatchKind>); 4] = [
        (a50(), None),
        (rotated, Some(MismatchKind::Rotation)),
        (flipped, Some(MismatchKind::SignFlip)),
        (tilted, Some(MismatchKind::Tilt)),
    ];
    let mut worst = 0;
    for seed in 0..200u64 {
        for (cfg, want) in &cases {
            let pings = sim(&a50(), 300, 1000 + seed);
            let mut check = GeometryCheck::new(cfg.clone()).unwrap();
            let (k, _) = first_decision(&mut check, &pings).expect("decides");
            worst = worst.max(k);
            assert!(k <= 50, "seed {seed}: {k}");
            for (y, v) in &pings[k..] {
                let verdict = check.push(*y, *v);
                match (want, &verdict) {
                    (None, GeometryVerdict::Consistent { .. }) => {}
                    (Some(w), GeometryVerdict::Mismatch { kind, suggested, .. }) if kind == w && *suggested == a50() => {}
                    _ => panic!("seed {seed} {cfg:?}: {verdict}"),
                }
            }
        }
    }
    eprintln!("slowest decision: {worst} pings");
}

#[test]
fn wrap360_stays_in_range() {
    assert_eq!(wrap360(-1e-20), 0.0);
    assert_eq!(wrap360(360.0), 0.0);
    assert_eq!(wrap360(-90.0), 270.0);
    assert_eq!(wrap360(405.0), 45.0);
}

/// `sim` with beam noise `noise_mps` instead of [`NOISE_MPS`].
fn sim_noisy(truth: &GeometryConfig, n: usize, seed: u64, noise_mps: f64) -> Vec<PingPair> {
    let t = config_vectors(truth).unwrap();
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let v = varied_velocity(&mut rng);
            let y = std::array::from_fn(|i| t[i].dot(&v) + noise_mps * rng.normal());
            (y, v)
        })
        .collect()
}

#[test]
fn a_22_0_fit_with_a_tight_uncertainty_is_not_snapped_to_22_5() {
    let truth = GeometryConfig { tilt_deg: 22.0, ..a50() };
    let fit = fit_beam_directions(&sim(&truth, 400, 17)).unwrap();
    assert!((fit.mean_tilt_deg - 22.0).abs() < 0.05 && fit.mean_tilt_se_deg < 0.1, "{fit:?}");
    assert_eq!(fit.to_config().tilt_deg, 22.0, "0.5 deg from 22.5 is many standard errors: the fitted value");
    let frag = fit.preset_fragment();
    assert!(frag.contains("\n      tilt_deg: 22.0\n"), "{frag}");
    assert!(frag.contains(&format!("tilt {:.2} +/- {:.2} deg (1 s.e.", fit.mean_tilt_deg, fit.mean_tilt_se_deg)), "{frag}");
}

#[test]
fn a_22_45_fit_with_a_wide_enough_uncertainty_is_snapped_to_22_5() {
    let truth = GeometryConfig { tilt_deg: 22.45, ..a50() };
    let fit = fit_beam_directions(&sim_noisy(&truth, 60, 23, 0.02)).unwrap();
    let off = (fit.mean_tilt_deg - 22.5).abs();
    assert!(off <= 2.0 * fit.mean_tilt_se_deg, "the fit's uncertainty covers 22.5: {off} vs s.e. {}", fit.mean_tilt_se_deg);
    assert_eq!(fit.to_config().tilt_deg, 22.5);
}

#[test]
fn the_snap_needs_the_catalogue_tilt_within_two_standard_errors_and_1_5_deg() {
    let at = |tilt_deg: f64, se: f64| snap_config(&GeometryConfig { tilt_deg, ..a50() }, se).tilt_deg;
    assert_eq!(at(22.0, 0.05), 22.0, "tight: the fitted value");
    assert_eq!(at(22.0, 0.3), 22.5, "0.5 <= 2 x 0.3");
    assert_eq!(at(22.45, 0.03), 22.5, "0.05 <= 2 x 0.03");
    assert_eq!(at(22.43, 0.03), 22.4, "0.07 > 2 x 0.03: rounded to 0.1");
    assert_eq!(at(21.2, 5.0), 20.0, "wide: the nearest within 1.5 deg");
    assert_eq!(at(27.6, 5.0), 27.6, "no catalogue tilt within 1.5 deg however wide");
    assert_eq!(at(22.5, 0.0), 22.5, "a catalogue value known exactly stays");
    assert_eq!(at(22.0, 0.0), 22.0, "a configured tilt is not snapped");
    assert_eq!(at(22.0, f64::INFINITY), 22.5, "unknown uncertainty: the 1.5 deg rule");
}

#[test]
fn the_tilt_standard_error_covers_the_truth_at_its_nominal_rate() {
    let truth = GeometryConfig { tilt_deg: 22.45, ..a50() };
    let covered = (0..100u64)
        .filter(|&seed| {
            let fit = fit_beam_directions(&sim_noisy(&truth, 60, 500 + seed, 0.01)).unwrap();
            (fit.mean_tilt_deg - 22.45).abs() <= 2.0 * fit.mean_tilt_se_deg
        })
        .count();
    // conservative (the mean of the beams' errors bounds the error of their mean): at least ~95 %
    assert!(covered >= 93, "2 s.e. covered the true tilt in {covered} of 100 fits");
}

#[test]
fn a_mismatch_keeps_a_configured_tilt_that_is_not_a_catalogue_value() {
    // a 22.0 deg head configured with rotated azimuths: the suggestion fixes the azimuths
    // and keeps 22.0 (it used to snap it to 22.5)
    let truth = GeometryConfig { tilt_deg: 22.0, ..a50() };
    let rotated = GeometryConfig { azimuths_deg: [45.0, 135.0, 225.0, 315.0], ..truth.clone() };
    assert_mismatch(rotated, &truth, MismatchKind::Rotation);
}
