//! The screening's rules and learners, pinned on made-up pings.

use super::rules::{candidate_distances, three_beam_solves};
use super::*;
use crate::geometry::{GeometryConfig, BEAMS};

/// The context of a ping with the DVL's flag `device_valid` and beams as noisy as configured.
fn ctx(device_valid: Option<bool>) -> ResidualContext {
    ResidualContext { device_valid, noise_ratio: 1.0 }
}

#[test]
fn the_residual_median_finds_a_noise_nine_times_the_configured_variance_and_ignores_rare_spikes() {
    let mut r = ResidualScale::default();
    // χ²(1) × 9 draws by inverse CDF on a grid, shuffled by a stride; every 30th a huge spike
    let xs: Vec<f64> = (1..1000).map(|k| k as f64 / 1000.0).collect();
    for round in 0..20 {
        for k in 0..xs.len() {
            let u = xs[(k * 617 + round) % xs.len()];
            let z = statrs_like_probit((1.0 + u) / 2.0);
            r.observe(if k % 30 == 0 { 1e6 } else { 9.0 * z * z });
        }
    }
    assert!((r.ratio() / 9.0 - 1.0).abs() < 0.25, "{}", r.ratio());
}

/// The standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
fn statrs_like_probit(p: f64) -> f64 {
    let a = [
        -39.696_830_286_653_76,
        220.946_098_424_520_5,
        -275.928_510_446_968_7,
        138.357_751_867_269,
        -30.664_798_066_147_16,
        2.506_628_277_459_239,
    ];
    let b = [-54.476_098_798_224_06, 161.585_836_858_040_9, -155.698_979_859_886_6, 66.801_311_887_719_72, -13.280_681_552_885_72];
    let c = [
        -0.007_784_894_002_430_293,
        -0.322_396_458_041_136_5,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    let d = [0.007_784_695_709_041_462, 0.322_467_129_070_039_8, 2.445_134_137_142_996, 3.754_408_661_907_416];
    if p > 0.97575 {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        return -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
    }
    let q = p - 0.5;
    let r = q * q;
    (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
        / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
}
use crate::sample::DvlSample;

fn geometry() -> BeamGeometry {
    BeamGeometry::new(GeometryConfig::janus(22.5)).unwrap()
}

fn clean(beams: [f64; BEAMS]) -> CleanSample {
    CleanSample::from_sample(&DvlSample::new(1.0, beams.map(Some)), 20.0, 0.01).unwrap()
}

fn pred(v: Vector3<f64>) -> Prediction {
    Prediction { velocity: v, beam_var_mps2: 0.06 * 0.06, periods: 1.0, device: None, two_sided: false }
}

#[test]
fn the_ambiguity_of_an_exclusion_is_small_when_the_prediction_decides_and_the_spread_when_it_cannot() {
    let g = geometry();
    let v = Vector3::new(0.8, -0.1, 0.05);
    let mut b = g.beams_from_velocity(&v);
    b[1] += 0.12;
    let c = clean(b);
    let solves = three_beam_solves(&g, &c);
    let sure = Prediction { velocity: v, beam_var_mps2: 0.005 * 0.005, periods: 1.0, device: None, two_sided: false };
    let sure_cov = identification_ambiguity(&solves, 1, &sure, &c);
    assert!(sure_cov.trace() < 1e-8, "a prediction 5 mm/s sure: {sure_cov}");
    // a prediction as unsure as the spike: the other solves weigh in, by about their spread
    let unsure = Prediction { velocity: v, beam_var_mps2: 1.0, periods: 1.0, device: None, two_sided: false };
    let unsure_cov = identification_ambiguity(&solves, 1, &unsure, &c);
    let spread: f64 = (0..BEAMS).filter(|&k| k != 1).map(|k| (solves[k].unwrap() - solves[1].unwrap()).norm_squared()).sum::<f64>() / 4.0;
    assert!((unsure_cov.trace() - spread).abs() < 0.05 * spread, "{} vs {spread}", unsure_cov.trace());
    assert!(unsure_cov.symmetric_eigen().eigenvalues.min() > -1e-15);
    // and screen() carries it
    let s = screen(&FaultConfig::default(), &g, c, ctx(Some(true)), Some(&unsure));
    assert_eq!(s.ambiguity, Some(unsure_cov));
}

#[test]
fn a_spike_on_one_beam_of_a_four_beam_ping_excludes_that_beam() {
    let g = geometry();
    let v = Vector3::new(0.8, -0.1, 0.05);
    for j in 0..BEAMS {
        let mut b = g.beams_from_velocity(&v);
        b[j] += 0.12;
        let s = screen(&FaultConfig::default(), &g, clean(b), ctx(Some(true)), Some(&pred(v + Vector3::new(0.01, 0.0, 0.0))));
        assert_eq!(s.why, Some(Exclusion::Residual), "beam {j}");
        assert_eq!(s.excluded.iter().filter(|e| **e).count(), 1);
        assert!(s.excluded[j], "beam {j}: {:?}", s.excluded);
        assert_eq!(s.sample.pattern, Pattern::from_missing(&[j]));
    }
}

#[test]
fn the_dvls_own_velocity_names_the_faulty_beam_once_it_has_agreed_and_not_when_it_strays() {
    let g = geometry();
    let v = Vector3::new(0.8, -0.1, 0.05);
    let mut b = g.beams_from_velocity(&v);
    b[1] += 0.12;
    let solves = three_beam_solves(&g, &clean(b));
    // a window prediction misled towards the solve that keeps the spike (it excludes beam 0)
    let misled = solves[0].unwrap() * 0.7 + v * 0.3;
    let excluded = |device: Option<DevicePrediction>| {
        let p = Prediction { device, ..pred(misled) };
        let s = screen(&FaultConfig::default(), &g, clean(b), ctx(Some(false)), Some(&p));
        (0..BEAMS).find(|&j| s.excluded[j])
    };
    assert_eq!(excluded(None), Some(0), "the window alone is misled");
    let mut agreeing = DeviceAgreement::default();
    let mut straying = DeviceAgreement::default();
    for n in 0..30 {
        assert_eq!(agreeing.prediction(Some([0.8, -0.1, 0.05])), None, "not before 30 clean pings ({n})");
        agreeing.observe(&(v + Vector3::new(0.002, 0.0, -0.001)), &v);
        straying.observe(&Vector3::zeros(), &v);
    }
    // the DVL's own solution, near the truth, moves the choice to the faulty beam
    assert_eq!(excluded(agreeing.prediction(Some([0.8, -0.1, 0.05]))), Some(1));
    // a device velocity of zeros while moving strayed by the velocity on clean pings: it hardly counts
    let zeros = straying.prediction(Some([0.0; 3]));
    assert!(zeros.is_some_and(|d| d.disagreement_var_mps2 > 0.2), "{zeros:?}");
    assert_eq!(excluded(zeros), Some(0));
    // the ambiguity is no sharper with the device than the window's own would be at the same distance
    let with = Prediction { device: agreeing.prediction(Some([0.8, -0.1, 0.05])), ..pred(misled) };
    let d2 = candidate_distances(&solves, &with, &clean(b));
    let s2 = 0.06f64.powi(2) + 0.01f64.powi(2);
    assert!((d2[1] - (solves[1].unwrap() - (misled + v) / 2.0).norm_squared() / s2).abs() < 0.05 * d2[1].max(1e-3), "{d2:?}");
}

#[test]
fn a_device_velocity_that_is_the_four_beam_solve_itself_changes_no_choice_on_a_janus_head() {
    // a driver reporting the plain least-squares solve: every three-beam solve lies equally far
    // from it on a Janus head, so the choice is the window's own (the weights only get softer)
    let g = geometry();
    let v = Vector3::new(0.6, 0.25, -0.05);
    let mut agree = DeviceAgreement::default();
    for _ in 0..30 {
        agree.observe(&v, &v);
    }
    for (j, spike, offset) in
        [(0, 0.1, [0.03, -0.02, 0.0]), (1, -0.2, [-0.05, 0.04, 0.01]), (2, 0.07, [0.0, 0.06, 0.0]), (3, 0.3, [0.08, 0.0, -0.02])]
    {
        let mut b = g.beams_from_velocity(&v);
        b[j] += spike;
        let c = clean(b);
        let four_beam = g.solve(Pattern::ALL_MEASURED, &c.beams, &c.weights).unwrap();
        let window = pred(v + Vector3::from(offset));
        let with = Prediction { device: agree.prediction(Some(four_beam.into())), ..window };
        let excluded = |p: &Prediction| screen(&FaultConfig::default(), &g, clean(b), ctx(None), Some(p)).excluded;
        assert_eq!(excluded(&with), excluded(&window), "beam {j}");
        let solves = three_beam_solves(&g, &c);
        let k = (0..BEAMS).find(|&k| excluded(&window)[k]).unwrap();
        assert!(
            identification_ambiguity(&solves, k, &with, &c).trace() >= identification_ambiguity(&solves, k, &window, &c).trace() - 1e-15
        );
    }
}

#[test]
fn a_consistent_ping_and_a_ping_without_prediction_are_untouched() {
    let g = geometry();
    let v = Vector3::new(0.8, -0.1, 0.05);
    let b = g.beams_from_velocity(&v);
    let s = screen(&FaultConfig::default(), &g, clean(b), ctx(Some(false)), Some(&pred(v)));
    assert_eq!(s.why, None);
    assert_eq!(s.sample, clean(b));
    let mut spiked = b;
    spiked[1] += 0.2;
    let s = screen(&FaultConfig::default(), &g, clean(spiked), ctx(None), None);
    assert_eq!(s.why, None);
    let off = FaultConfig { enabled: false, ..FaultConfig::default() };
    assert_eq!(screen(&off, &g, clean(spiked), ctx(None), Some(&pred(v))).why, None);
    assert!(!is_inconsistent(&off, &g, &clean(spiked), ctx(None)));
}

#[test]
fn the_device_flag_lowers_the_gate_or_is_trusted_as_configured() {
    let g = geometry();
    let v = Vector3::new(0.5, 0.2, 0.0);
    let mut b = g.beams_from_velocity(&v);
    // residual χ² of a spike d on a Janus ping: (d/2)² / σ² → d = 0.039 gives 1.95σ
    b[2] += 0.039;
    let c = clean(b);
    let chi2 = four_beam_chi2(&g, &c).unwrap();
    assert!((chi2 - 1.95f64.powi(2)).abs() < 1e-6, "{chi2}");
    let cfg = FaultConfig::default();
    assert!(!is_inconsistent(&cfg, &g, &c, ctx(Some(true))));
    assert!(!is_inconsistent(&cfg, &g, &c, ctx(Some(false))), "1.95σ is within the flagged gate 2σ");
    b[2] += 0.002;
    let c = clean(b);
    assert!(!is_inconsistent(&cfg, &g, &c, ctx(Some(true))));
    assert!(is_inconsistent(&cfg, &g, &c, ctx(Some(false))), "above 2σ, flagged");
    let ignore = FaultConfig { device_flag: DeviceFlag::Ignore, ..cfg };
    assert!(!is_inconsistent(&ignore, &g, &c, ctx(Some(false))));
    assert!(flag_distrusts(&cfg, Some(false)) && !flag_distrusts(&cfg, Some(true)) && !flag_distrusts(&cfg, None));
    assert!(!flag_distrusts(&ignore, Some(false)));
    let trust = FaultConfig { device_flag: DeviceFlag::Trust, ..cfg };
    let consistent = clean(g.beams_from_velocity(&v));
    assert!(is_inconsistent(&trust, &g, &consistent, ctx(Some(false))));
    let s = screen(&trust, &g, consistent, ctx(Some(false)), Some(&pred(v)));
    assert_eq!(s.why, Some(Exclusion::DeviceFlag));
}

#[test]
fn a_three_beam_ping_loses_a_beam_far_outside_the_prediction_only() {
    let g = geometry();
    let gated = FaultConfig { innovation_gate_sigma: 5.0, ..FaultConfig::default() };
    assert_eq!(FaultConfig::default().innovation_gate_sigma, 0.0, "off by default");
    let v = Vector3::new(0.5, 0.2, 0.0);
    let mut b = g.beams_from_velocity(&v);
    let mut c = clean(b).masked(Pattern::from_missing(&[3]));
    let s = screen(&gated, &g, c.clone(), ctx(None), Some(&pred(v)));
    assert_eq!(s.why, None, "consistent with the prediction");
    b[0] += 0.5; // 0.5 / √(0.06² + 0.01²) ≈ 8 σ
    c = clean(b).masked(Pattern::from_missing(&[3]));
    let s = screen(&gated, &g, c, ctx(None), Some(&pred(v)));
    assert_eq!(s.why, Some(Exclusion::Innovation));
    assert_eq!(s.excluded, [true, false, false, false]);
    assert_eq!(s.sample.pattern, Pattern::from_missing(&[0, 3]));
    let c = clean(b).masked(Pattern::from_missing(&[3]));
    assert_eq!(screen(&FaultConfig::default(), &g, c, ctx(None), Some(&pred(v))).why, None, "gate off");
}

#[test]
fn bad_numbers_are_refused_by_name() {
    let bad = FaultConfig { flagged_residual_gate_sigma: 4.0, ..FaultConfig::default() };
    assert!(bad.check().unwrap_err().contains("must not exceed"));
    let bad = FaultConfig { residual_gate_sigma: f64::NAN, ..FaultConfig::default() };
    assert!(bad.check().unwrap_err().contains("residual_gate_sigma"));
    assert!(FaultConfig::default().check().is_ok());
    assert_eq!("trust".parse::<DeviceFlag>(), Ok(DeviceFlag::Trust));
    assert!("blind".parse::<DeviceFlag>().is_err());
}

#[test]
fn the_learners_ignore_non_finite_updates() {
    let v = Vector3::new(1.0, 0.2, 0.05);
    let mut agreement = DeviceAgreement::default();
    let mut residual = ResidualScale::default();
    for _ in 0..40 {
        agreement.observe(&(v + Vector3::new(0.002, 0.0, 0.0)), &v);
        residual.observe(0.5);
    }
    let (agreement0, residual0) = (agreement, residual);
    for bad in [f64::NAN, f64::INFINITY, 1e300] {
        agreement.observe(&Vector3::new(0.0, 0.0, bad), &v);
        agreement.observe(&v, &Vector3::new(bad, 0.0, 0.0));
        residual.observe(bad * bad);
    }
    assert_eq!((agreement, residual), (agreement0, residual0), "a NaN, ∞ or overflowing square changes nothing");
    let learnt = agreement.prediction(Some([1.0, 0.2, 0.05])).expect("learnt");
    assert!(learnt.disagreement_var_mps2.is_finite() && residual.ratio().is_finite());
}

#[test]
fn every_candidate_infinitely_far_gives_a_finite_ambiguity() {
    let g = geometry();
    let v = Vector3::new(0.8, -0.1, 0.05);
    let mut b = g.beams_from_velocity(&v);
    b[0] += 0.3;
    let c = clean(b);
    let solves = three_beam_solves(&g, &c);
    // a prediction so tight, and so far from every candidate, that every distance overflows to ∞
    let p = Prediction { beam_var_mps2: 0.0, ..pred(v + Vector3::new(10.0, 0.0, 0.0)) };
    let c_exact = CleanSample { weights: [f64::INFINITY; BEAMS], ..c.clone() };
    let d2 = candidate_distances(&solves, &p, &c_exact);
    assert!(d2.iter().all(|d| d.is_infinite()), "{d2:?}");
    let a = identification_ambiguity(&solves, 0, &p, &c_exact);
    assert!(a.iter().all(|x| x.is_finite()), "{a}");
}
