//! Engine behaviour pinned end to end: every pattern, time rules through the
//! engine, sustained outages, bad input.

use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, EngineError, Fallback, Fill, Method, Withheld};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::window::{BeamSource, TimeEvent};
use dvl_gapfill_sim::{SimConfig, Simulator};
use nalgebra::Vector3;

fn hold_engine(geometry: GeometryConfig) -> Engine {
    Engine::new(EngineConfig { geometry, method: Method::Hold, ..EngineConfig::default() }, ModelBank::empty()).unwrap()
}

fn beams_for(g: &BeamGeometry, v: Vector3<f64>, p: Pattern) -> [Option<f64>; 4] {
    let y = g.beams_from_velocity(&v);
    let mut b = [None; 4];
    for i in p.measured_beams() {
        b[i] = Some(y[i]);
    }
    b
}

#[test]
fn every_pattern_gives_the_documented_fill_and_keeps_measured_beams_exact() {
    for tilt in [20.0, 22.5, 25.0, 30.0] {
        let cfg = GeometryConfig::janus(tilt);
        let g = BeamGeometry::new(cfg.clone()).unwrap();
        for p in Pattern::all() {
            let mut e = hold_engine(cfg.clone());
            let v0 = Vector3::new(1.5, 0.2, 0.05);
            for k in 0..6 {
                e.step(&DvlSample::new(k as f64, beams_for(&g, v0, Pattern::ALL_MEASURED))).unwrap();
            }
            let v1 = Vector3::new(1.55, 0.25, 0.0);
            let out = e.step(&DvlSample::new(6.0, beams_for(&g, v1, p))).unwrap();
            match p.measured_count() {
                0 => {
                    assert_eq!(out.withheld, Some(Withheld::NoBeams), "{p}");
                    assert!(out.velocity.is_none());
                    assert!(out.source.iter().all(|s| *s == BeamSource::Lost));
                }
                3 | 4 => {
                    assert_eq!(out.fill, Some(Fill::Measured), "{p}");
                    assert!((out.velocity.unwrap() - v1).norm() < 1e-9, "{p} tilt {tilt}");
                }
                _ => {
                    assert_eq!(out.fill, Some(Fill::Hold), "{p}");
                    let v = out.velocity.unwrap();
                    let fit = g.beams_from_velocity(&v);
                    let y = g.beams_from_velocity(&v1);
                    for i in p.measured_beams() {
                        assert!((fit[i] - y[i]).abs() < 1e-9, "{p}: beam {i} not reproduced");
                    }
                    for i in p.missing_beams() {
                        assert_eq!(out.source[i], BeamSource::Filled);
                    }
                    assert!(out.covariance.is_some());
                }
            }
        }
    }
}

#[test]
fn covariance_grows_with_outage_length_and_velocity_is_withheld_after_the_limit() {
    let cfg = EngineConfig { method: Method::Hold, max_outage_s: 10.0, ..EngineConfig::default() };
    let g = BeamGeometry::new(cfg.geometry.clone()).unwrap();
    let mut e = Engine::new(cfg, ModelBank::empty()).unwrap();
    let v = Vector3::new(1.0, 0.0, 0.0);
    for k in 0..6 {
        e.step(&DvlSample::new(k as f64, beams_for(&g, v, Pattern::ALL_MEASURED))).unwrap();
    }
    let p = Pattern::from_missing(&[0, 1, 2]);
    let mut last_trace = 0.0;
    for k in 6..16 {
        let out = e.step(&DvlSample::new(k as f64, beams_for(&g, v, p))).unwrap();
        let tr = out.covariance.unwrap().trace();
        assert!(tr > last_trace, "covariance must grow: {tr} after {last_trace}");
        last_trace = tr;
        assert!((out.outage_age_s - (k as f64 - 5.0)).abs() < 1e-9);
    }
    let out = e.step(&DvlSample::new(16.0, beams_for(&g, v, p))).unwrap();
    assert_eq!(out.withheld, Some(Withheld::OutageTooLong));
    assert!(out.velocity.is_none() && out.covariance.is_none());
    // three beams back: velocity again
    let out = e.step(&DvlSample::new(17.0, beams_for(&g, v, Pattern::from_missing(&[3])))).unwrap();
    assert_eq!(out.fill, Some(Fill::Measured));
}

#[test]
fn startup_with_two_beams_has_no_prior_and_model_method_falls_back_during_warmup() {
    let cfg = EngineConfig::default();
    let g = BeamGeometry::new(cfg.geometry.clone()).unwrap();
    let mut e = Engine::new(cfg, ModelBank::empty()).unwrap();
    let v = Vector3::new(1.0, 0.1, 0.0);
    let out = e.step(&DvlSample::new(0.0, beams_for(&g, v, Pattern::from_missing(&[0, 1])))).unwrap();
    assert_eq!(out.withheld, Some(Withheld::NoHistory));
    e.step(&DvlSample::new(1.0, beams_for(&g, v, Pattern::ALL_MEASURED))).unwrap();
    let out = e.step(&DvlSample::new(2.0, beams_for(&g, v, Pattern::from_missing(&[0, 1])))).unwrap();
    assert_eq!(out.fill, Some(Fill::Hold));
    assert_eq!(out.fallback, Some(Fallback::NoModel));
}

#[test]
fn time_rules_through_the_engine_gap_backwards_duplicate() {
    let cfg = EngineConfig { method: Method::Hold, ..EngineConfig::default() };
    let g = BeamGeometry::new(cfg.geometry.clone()).unwrap();
    let mut e = Engine::new(cfg, ModelBank::empty()).unwrap();
    let v = Vector3::new(1.0, 0.0, 0.0);
    let full = beams_for(&g, v, Pattern::ALL_MEASURED);
    for k in 0..6 {
        e.step(&DvlSample::new(k as f64, full)).unwrap();
    }
    assert!(e.window().is_full());
    assert_eq!(e.step(&DvlSample::new(5.0, full)), Err(EngineError::DuplicateStamp(5.0)));
    assert!(e.window().is_full(), "a duplicate changes nothing");
    let out = e.step(&DvlSample::new(100.0, full)).unwrap();
    assert_eq!(out.time_event, TimeEvent::GapReset);
    assert_eq!(e.window().len(), 1);
    let out = e.step(&DvlSample::new(50.0, full)).unwrap();
    assert_eq!(out.time_event, TimeEvent::BackwardsReset);
    // after the reset two beams have no prior from before the jump... but the sample at 50 is full
    let out = e.step(&DvlSample::new(51.0, beams_for(&g, v, Pattern::from_missing(&[0, 2])))).unwrap();
    assert_eq!(out.fill, Some(Fill::Hold));
}

#[test]
fn bad_input_gives_typed_errors_or_documented_degraded_results_never_a_panic() {
    let mut e = hold_engine(GeometryConfig::missbeamnet());
    assert_eq!(DvlSample::from_slices(0.0, &[1.0, 2.0, 3.0], &[true; 3]), Err(EngineError::WrongBeamCount { found: 3 }));
    assert_eq!(DvlSample::from_slices(0.0, &[1.0; 5], &[true; 5]), Err(EngineError::WrongBeamCount { found: 5 }));
    assert!(matches!(e.step(&DvlSample::new(f64::NAN, [Some(1.0); 4])), Err(EngineError::BadStamp(_))));
    assert!(matches!(e.step(&DvlSample::new(f64::INFINITY, [Some(1.0); 4])), Err(EngineError::BadStamp(_))));
    // NaN, inf and absurd beams are treated as missing, with the reason reported
    let out = e.step(&DvlSample::new(1.0, [Some(f64::NAN), Some(f64::INFINITY), Some(25.0), Some(0.5)])).unwrap();
    assert_eq!(out.pattern, Pattern::from_missing(&[0, 1, 2]));
    assert!(out.rejected[0].is_some() && out.rejected[1].is_some() && out.rejected[2].is_some() && out.rejected[3].is_none());
    assert_eq!(out.withheld, Some(Withheld::NoHistory));
    // beams each under the limit but implying > 20 m/s are withheld as implausible
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    let fast = beams_for(&g, Vector3::new(0.0, 0.0, 19.9), Pattern::ALL_MEASURED);
    let ok = e.step(&DvlSample::new(2.0, fast)).unwrap();
    assert!(ok.velocity.is_some());
    let mut e2 =
        Engine::new(EngineConfig { max_speed_mps: 5.0, method: Method::Hold, ..EngineConfig::default() }, ModelBank::empty()).unwrap();
    let out = e2.step(&DvlSample::new(2.0, fast)).unwrap();
    assert_eq!(out.withheld, Some(Withheld::Implausible));
    // NaN altitude and depth become unknown
    let mut s = DvlSample::new(3.0, [Some(0.1); 4]);
    s.altitude = Some(f64::NAN);
    s.depth = Some(f64::NEG_INFINITY);
    assert!(e.clean(&s).unwrap().altitude.is_none());
}

#[test]
fn invalid_configuration_is_rejected_with_the_parameter_named() {
    let err = Engine::new(EngineConfig { beam_sigma_mps: -1.0, ..EngineConfig::default() }, ModelBank::empty()).unwrap_err();
    assert!(err.to_string().contains("beam_sigma_mps"), "{err}");
    let err =
        Engine::new(EngineConfig { geometry: GeometryConfig::janus(95.0), ..EngineConfig::default() }, ModelBank::empty()).unwrap_err();
    assert!(err.to_string().contains("tilt"), "{err}");
}

#[test]
fn simulated_dive_with_noise_and_dropouts_runs_without_errors_and_tracks_truth() {
    let g = BeamGeometry::new(GeometryConfig::janus(25.0)).unwrap();
    let mut sim = Simulator::new(SimConfig { seed: 5, beam_noise_mps: 0.005, rate_hz: 5.0, ..SimConfig::default() }, g);
    let mut e = Engine::new(
        EngineConfig { geometry: GeometryConfig::janus(25.0), method: Method::Hold, ..EngineConfig::default() },
        ModelBank::empty(),
    )
    .unwrap();
    let mut se = 0.0;
    let mut n = 0;
    for ping in sim.take_pings(5000) {
        let out = e.step(&ping.sample()).unwrap();
        if let Some(v) = out.velocity {
            se += (v - ping.velocity).norm_squared();
            n += 1;
        }
    }
    let rmse = (se / (3.0 * n as f64)).sqrt();
    assert!(n > 4500, "{n}");
    assert!(rmse < 0.05, "{rmse}");
}

#[test]
fn adaptive_hold_starts_from_the_window_mean_on_noise_and_from_the_last_sample_on_motion() {
    let cfg = GeometryConfig::missbeamnet();
    let g = BeamGeometry::new(cfg.clone()).unwrap();
    let engine =
        |method| Engine::new(EngineConfig { geometry: cfg.clone(), method, ..EngineConfig::default() }, ModelBank::empty()).unwrap();
    let p = Pattern::parse("m12").unwrap();
    // jitter: the true velocity is constant, the samples alternate around it
    let truth = Vector3::new(1.5, 0.1, 0.0);
    let jitter = Vector3::new(0.1, -0.08, 0.06);
    let (mut hold, mut adaptive) = (engine(Method::Hold), engine(Method::AdaptiveHold));
    for k in 0..6 {
        let v = truth + jitter * if k % 2 == 0 { 1.0 } else { -1.0 };
        for e in [&mut hold, &mut adaptive] {
            e.step(&DvlSample::new(k as f64, beams_for(&g, v, Pattern::ALL_MEASURED))).unwrap();
        }
    }
    let now = DvlSample::new(6.0, beams_for(&g, truth, p));
    let (h, a) = (hold.step(&now).unwrap(), adaptive.step(&now).unwrap());
    let (vh, va) = (h.velocity.unwrap(), a.velocity.unwrap());
    assert!((va - truth).norm() < 1e-9, "adaptive hold on pure jitter recovers the mean: {va:?}");
    assert!((vh - truth).norm() > 0.05, "the plain hold keeps the last sample's jitter: {vh:?}");
    for i in p.measured_beams() {
        assert!((a.beams[i] - g.row(i).dot(&truth)).abs() < 1e-12, "measured beam {i} stays exact");
    }
    // steady acceleration: both start from the last sample and agree
    let (mut hold, mut adaptive) = (engine(Method::Hold), engine(Method::AdaptiveHold));
    for k in 0..6 {
        let v = Vector3::new(1.0 + 0.05 * k as f64, 0.02 * k as f64, 0.0);
        for e in [&mut hold, &mut adaptive] {
            e.step(&DvlSample::new(k as f64, beams_for(&g, v, Pattern::ALL_MEASURED))).unwrap();
        }
    }
    let now = DvlSample::new(6.0, beams_for(&g, Vector3::new(1.3, 0.12, 0.0), p));
    let (h, a) = (hold.step(&now).unwrap(), adaptive.step(&now).unwrap());
    assert_eq!(h.velocity, a.velocity);
}
