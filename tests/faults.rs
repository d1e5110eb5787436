//! The fault catalogue (`docs/faults.md`): one test per row, each asserting the
//! documented behaviour. Most go through [`NodeCore`] (the node without DDS) and
//! the message conversions; the transport rows run the real node over
//! loopback-only DDS on a unique domain (run inside a private network
//! namespace, `scripts/test.sh`).

#[path = "it/common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dvl_gapfill_core::engine::{BeamReject, DvlSample, BAD_VELOCITY_SENTINEL_MPS};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{self, Backend, Expectation, ModelError};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::dvl_msgs::{self, DvlBeam};
use dvl_gapfill_msgs::sensor_msgs::{FluidPressure, Imu};
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{fixtures, marine_acoustic_msgs};
use dvl_gapfill_ros::node::{self, make_context, qos_profile, type_name};
use dvl_gapfill_ros::params::{
    AttitudeSource, ConfigError, DepthSource, InputType, NodeConfig, QosConfig, Reliability, RosEnv, WorldFrame,
};
use dvl_gapfill_ros::pipeline::convert::{self, ConvertError};
use dvl_gapfill_ros::pipeline::input::Decoded;
use dvl_gapfill_ros::pipeline::{build_engine, decode_input, level, AttitudeEvent, NodeCore, Outputs};
use dvl_gapfill_rosargs::{RosArgs, RosArgsError};
use futures::{FutureExt, StreamExt};
use nalgebra::{UnitQuaternion, Vector3};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions};

// ---------------------------------------------------------------- helpers

fn config() -> NodeConfig {
    NodeConfig::defaults(&RosEnv::default()).expect("defaults")
}

fn core_with(cfg: NodeConfig) -> NodeCore {
    let engine = build_engine(&cfg).expect("engine");
    NodeCore::new(engine, cfg)
}

fn core() -> NodeCore {
    core_with(config())
}

fn hdr(t: f64) -> Header {
    Header::new(Time::from_secs_f64(t).expect("stamp in range"), "dvl_link")
}

/// Consistent beams of a slow forward motion at time `t`.
fn beams_at(t: f64) -> [f64; 4] {
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).expect("geometry");
    g.beams_from_velocity(&Vector3::new(1.0 + 0.1 * (0.1 * t).sin(), 0.2, 0.05))
}

fn sample(t: f64, missing: &[usize]) -> DvlSample {
    let b = beams_at(t);
    let mut s = DvlSample::new(t, b.map(Some));
    for &i in missing {
        s.beams[i] = None;
    }
    s
}

fn feed(c: &mut NodeCore, s: DvlSample) -> Outputs {
    let h = hdr(s.stamp);
    c.on_input(Ok(s), &h)
}

fn diag_value(c: &NodeCore, key: &str) -> String {
    let d = c.diagnostics(Some(0.0));
    d.status[0].values.iter().find(|kv| kv.key == key).map(|kv| kv.value.clone()).unwrap_or_else(|| panic!("no diagnostic key `{key}`"))
}

fn diag_message(c: &NodeCore) -> (u8, String) {
    let d = c.diagnostics(Some(0.0));
    (d.status[0].level, d.status[0].message.clone())
}

fn wl_msg(t: f64, beams: Vec<DvlBeam>) -> dvl_msgs::Dvl {
    dvl_msgs::Dvl { header: hdr(t), beams, altitude: 10.0, ..Default::default() }
}

fn wl_beam(id: i64, velocity: f64, valid: bool) -> DvlBeam {
    DvlBeam { id, velocity, distance: 10.0, rssi: -40.0, nsd: -90.0, valid }
}

fn wl_input(c: &mut NodeCore, m: &dvl_msgs::Dvl) -> Outputs {
    let s = convert::from_waterlinked_dvl(m).map_err(|e| e.to_string());
    c.on_input(s, &m.header)
}

fn assert_rejected(o: &Outputs, needle: &str) {
    assert!(o.twist.is_none(), "a rejected sample must not give a twist");
    assert_eq!(o.status.state, GapFillStatus::STATE_WITHHELD);
    assert!(o.status.reason.starts_with("rejected: "), "{}", o.status.reason);
    assert!(o.status.reason.contains(needle), "reason `{}` lacks `{needle}`", o.status.reason);
}

// ---------------------------------------------------------------- beams

#[test]
fn beam_nan_is_treated_as_missing() {
    // DvlBeams with valid=true but NaN: the conversion drops it ...
    let mut m = DvlBeams { header: hdr(10.0), velocity: beams_at(10.0), valid: [true; 4], ..Default::default() };
    m.velocity[0] = f64::NAN;
    let s = convert::from_dvl_beams(&m);
    assert_eq!(s.beams[0], None);
    let mut c = core();
    let o = c.on_input(Ok(s), &m.header);
    assert_eq!(o.status.pattern, "m1");
    assert_eq!(o.status.state, GapFillStatus::STATE_MEASURED);
    assert!(o.twist.is_some());
    // ... and the engine rejects one that reaches it anyway
    let mut s = sample(11.0, &[]);
    s.beams[2] = Some(f64::NAN);
    let o = feed(&mut c, s);
    let step = o.step.expect("accepted");
    assert_eq!(step.rejected[2], Some(BeamReject::NotFinite));
    assert_eq!(o.status.pattern, "m3");
    assert!(o.twist.is_some());
}

#[test]
fn beam_plus_minus_infinity_is_rejected_not_finite() {
    let mut c = core();
    let mut s = sample(10.0, &[]);
    s.beams[0] = Some(f64::INFINITY);
    s.beams[1] = Some(f64::NEG_INFINITY);
    let o = feed(&mut c, s);
    let step = o.step.expect("accepted");
    assert_eq!(step.rejected[0], Some(BeamReject::NotFinite));
    assert_eq!(step.rejected[1], Some(BeamReject::NotFinite));
    assert_eq!(o.status.pattern, "m12");
    // no prior yet: two beams cannot be solved
    assert!(o.twist.is_none());
    assert!(o.status.reason.contains("no_prior"), "{}", o.status.reason);
}

#[test]
fn beam_absurd_magnitude_is_rejected_too_large() {
    let mut c = core();
    let mut s = sample(10.0, &[]);
    s.beams[3] = Some(1.0e6);
    let o = feed(&mut c, s);
    let step = o.step.expect("accepted");
    assert_eq!(step.rejected[3], Some(BeamReject::TooLarge));
    assert_eq!(o.status.pattern, "m4");
    let t = o.twist.expect("three beams still solve");
    assert!(t.twist.twist.linear.x.abs() < 5.0, "absurd beam leaked into the velocity");
}

#[test]
fn water_linked_valid_beam_exactly_zero_is_missing() {
    let b = beams_at(10.0);
    let m = wl_msg(10.0, vec![wl_beam(0, b[0], true), wl_beam(1, 0.0, true), wl_beam(2, b[2], true), wl_beam(3, b[3], true)]);
    let s = convert::from_waterlinked_dvl(&m).expect("four beams");
    assert_eq!(s.beams[1], None, "valid + exactly 0.0 is the A50's undecodable form");
    let mut c = core();
    let o = wl_input(&mut c, &m);
    assert_eq!(o.status.pattern, "m2");
    assert!(o.twist.is_some());
}

#[test]
fn teledyne_sentinel_minus_32_768_is_rejected_even_with_a_wide_beam_limit() {
    for max_beam in [20.0, 50.0] {
        let mut cfg = config();
        cfg.engine.max_beam_mps = max_beam;
        let mut c = core_with(cfg);
        let mut s = sample(10.0, &[]);
        s.beams[1] = Some(BAD_VELOCITY_SENTINEL_MPS);
        let o = feed(&mut c, s);
        let step = o.step.expect("accepted");
        assert_eq!(step.rejected[1], Some(BeamReject::Sentinel), "max_beam_mps {max_beam}");
        assert_eq!(o.status.pattern, "m2");
        // a genuine large beam just below a wide limit is still used
        let mut s = sample(11.0, &[]);
        s.beams[1] = Some(-32.7);
        let o = feed(&mut c, s);
        let want = if max_beam > 32.7 { None } else { Some(BeamReject::TooLarge) };
        assert_eq!(o.step.expect("accepted").rejected[1], want);
    }
}

#[test]
fn water_linked_zero_beams_is_rejected() {
    let mut c = core();
    let o = wl_input(&mut c, &wl_msg(10.0, vec![]));
    assert_rejected(&o, "expected 4 beams, got 0");
    assert_eq!(c.counters().rejected, 1);
}

#[test]
fn water_linked_three_beams_is_rejected() {
    let b = beams_at(10.0);
    let mut c = core();
    let o = wl_input(&mut c, &wl_msg(10.0, (0..3).map(|i| wl_beam(i, b[i as usize], true)).collect()));
    assert_rejected(&o, "expected 4 beams, got 3");
}

#[test]
fn water_linked_five_beams_is_rejected() {
    let b = beams_at(10.0);
    let mut c = core();
    let mut beams: Vec<DvlBeam> = (0..4).map(|i| wl_beam(i, b[i as usize], true)).collect();
    beams.push(wl_beam(3, b[3], true));
    let o = wl_input(&mut c, &wl_msg(10.0, beams));
    assert_rejected(&o, "expected 4 beams, got 5");
}

#[test]
fn water_linked_duplicate_beam_ids_are_rejected() {
    let b = beams_at(10.0);
    let mut c = core();
    let m = wl_msg(10.0, vec![wl_beam(0, b[0], true), wl_beam(1, b[1], true), wl_beam(1, b[2], true), wl_beam(3, b[3], true)]);
    assert!(matches!(convert::from_waterlinked_dvl(&m), Err(ConvertError::DuplicateBeamId { id: 1 })));
    let o = wl_input(&mut c, &m);
    assert_rejected(&o, "beam id 1 appears more than once");
    assert_eq!(c.counters().rejected, 1);
    assert!(diag_value(&c, "last problem").contains("beam id 1"));
}

#[test]
fn water_linked_beam_id_out_of_range_is_rejected() {
    let b = beams_at(10.0);
    let mut c = core();
    let m = wl_msg(10.0, vec![wl_beam(1, b[0], true), wl_beam(2, b[1], true), wl_beam(3, b[2], true), wl_beam(4, b[3], true)]);
    let o = wl_input(&mut c, &m);
    assert_rejected(&o, "beam id 4 is outside 0..=3");
}

#[test]
fn all_beams_invalid_gives_status_only_no_beams() {
    let mut c = core();
    feed(&mut c, sample(9.0, &[]));
    let m = DvlBeams { header: hdr(10.0), velocity: beams_at(10.0), valid: [false; 4], ..Default::default() };
    let o = c.on_input(Ok(convert::from_dvl_beams(&m)), &m.header);
    assert!(o.twist.is_none());
    assert_eq!(o.status.pattern, "none");
    assert_eq!(o.status.state, GapFillStatus::STATE_WITHHELD);
    assert_eq!(o.status.reason, "withheld: no_beams");
    assert_eq!(o.status.beam_source, [GapFillStatus::SOURCE_LOST; 4]);
    assert_eq!(c.counters().withheld, 1);
}

#[test]
fn beams_flapping_valid_invalid_every_ping_keep_one_twist_per_ping() {
    let mut c = core();
    let n = 60;
    for k in 0..n {
        let t = 100.0 + k as f64;
        let missing: &[usize] = if k % 2 == 0 { &[] } else { &[0, 1] };
        let o = feed(&mut c, sample(t, missing));
        assert!(o.twist.is_some(), "ping {k}: {}", o.status.reason);
        let want = if k % 2 == 0 { GapFillStatus::STATE_MEASURED } else { GapFillStatus::STATE_FILLED_HOLD };
        assert_eq!(o.status.state, want, "ping {k}");
        // one missing sample after a full one: the outage is one period old, never growing
        assert!(o.status.outage_age <= 1.0 + 1e-9);
    }
    let k = c.counters();
    assert_eq!((k.twists, k.withheld, k.rejected, k.gap_resets, k.backwards_resets), (n, 0, 0, 0, 0));
}

/// A bottom-track `marine_acoustic_msgs/Dvl` ping at `t`: the four beams of
/// [`beams_at`], the DVL's own velocity `device`, beam 3 off by `spike_mps`.
fn marine_ping(t: f64, device: Vector3<f64>, spike_mps: f64) -> marine_acoustic_msgs::Dvl {
    let mut b = beams_at(t);
    b[2] += spike_mps;
    marine_acoustic_msgs::Dvl {
        header: hdr(t),
        velocity: dvl_gapfill_msgs::geometry_msgs::Vector3::new(device.x, device.y, device.z),
        beam_velocity: b.map(|x| x as f32),
        beam_ranges_valid: false,
        ..fixtures::marine_dvl()
    }
}

/// `m` through what replay and the node run: encoded, decoded, [`NodeCore::on_message`].
fn marine_input(c: &mut NodeCore, m: &marine_acoustic_msgs::Dvl) -> Vec<Outputs> {
    let bytes = dvl_gapfill_msgs::encode(m).expect("encodes");
    c.on_message(decode_input(InputType::MarineAcousticDvl, &bytes).expect("decodes"))
}

fn marine_core() -> NodeCore {
    let mut cfg = config();
    cfg.input_type = InputType::MarineAcousticDvl;
    core_with(cfg)
}

#[test]
fn water_track_marine_dvl_ping_is_refused_never_measured_and_counted() {
    let mut c = marine_core();
    let truth = Vector3::new(1.0, 0.2, 0.05);
    for k in 0..5 {
        let o = marine_input(&mut c, &marine_ping(10.0 + k as f64, truth, 0.0));
        assert_eq!(o[0].status.state, GapFillStatus::STATE_MEASURED, "bottom track is measured");
    }
    let mut n = 0;
    for (k, mode) in [marine_acoustic_msgs::Dvl::DVL_MODE_WATER, 0, 3, marine_acoustic_msgs::Dvl::DVL_MODE_WATER].into_iter().enumerate() {
        let m = marine_acoustic_msgs::Dvl { velocity_mode: mode, ..marine_ping(15.0 + k as f64, truth, 0.0) };
        for o in marine_input(&mut c, &m) {
            assert!(o.twist.is_none(), "mode {mode}: a water-track ping gives no twist");
            assert_ne!(o.status.state, GapFillStatus::STATE_MEASURED, "mode {mode}");
            assert_rejected(&o, "not bottom track");
            let beams = o.beams.expect("the completed beams still say so");
            assert!(!beams.beam_velocities_valid && beams.num_good_beams == 0, "{beams:?}");
            n += 1;
        }
    }
    assert_eq!(n, 4);
    assert_eq!((c.counters().not_bottom_track, c.counters().rejected), (4, 4));
    assert_eq!(diag_value(&c, "pings refused: not bottom track"), "4");
    let (lvl, msg) = diag_message(&c);
    assert_eq!(lvl, level::WARN);
    assert!(msg.contains("4 pings refused: velocity_mode not bottom track"), "{msg}");
    // back on the bottom: measured again
    let o = marine_input(&mut c, &marine_ping(20.0, truth, 0.0));
    assert_eq!(o[0].status.state, GapFillStatus::STATE_MEASURED);
}

#[test]
fn device_velocity_1e300_on_every_7th_ping_is_refused_and_no_covariance_is_nan() {
    let mut c = marine_core();
    let (mut twists, mut refused) = (0, 0);
    for k in 0..300 {
        let t = 100.0 + k as f64;
        let v = Vector3::new(1.0 + 0.1 * (0.1 * t).sin(), 0.2, 0.05);
        // every 7th ping: the driver's garbage velocity, and one beam 20 cm/s off (the
        // screening then asks the device velocity which beam it is)
        let (device, spike) = if k % 7 == 0 { (Vector3::new(v.x, v.y, 1e300), 0.2) } else { (v, 0.0) };
        refused += usize::from(k % 7 == 0);
        for o in marine_input(&mut c, &marine_ping(t, device, spike)) {
            let Some(tw) = o.twist else { continue };
            twists += 1;
            assert_eq!(dvl_gapfill_core::output_guard::covariance_problem(6, &tw.twist.covariance), Ok(()), "ping {k}");
            let beams = o.beams.expect("completed beams");
            assert_eq!(dvl_gapfill_core::output_guard::covariance_problem(3, &beams.velocity_covar), Ok(()), "ping {k}");
        }
    }
    assert_eq!(twists, 300, "every ping still publishes: only the device velocity is dropped");
    let k = c.counters();
    assert_eq!((k.device_velocity_refused as usize, k.invalid_covariance), (refused, 0));
    assert!(k.excluded_samples > 0, "the spiked beams are still excluded");
    assert_eq!(diag_value(&c, "DVL velocities refused (not finite or over engine.max_beam_mps)"), refused.to_string());
    let (lvl, msg) = diag_message(&c);
    assert_eq!(lvl, level::WARN);
    assert!(msg.contains("DVL velocities refused as evidence"), "{msg}");
}

#[test]
fn beam_variance_1e_minus_320_or_1e6_is_unknown_and_the_covariance_stays_finite() {
    let mut c = core();
    for k in 0..20 {
        let t = 10.0 + k as f64;
        let mut m = DvlBeams { header: hdr(t), velocity: beams_at(t), valid: [true; 4], ..Default::default() };
        m.velocity_variance = [1e-320, 1e6, 1e-4, f64::MAX];
        let o = c.on_input(Ok(convert::from_dvl_beams(&m)), &m.header);
        let tw = o.twist.expect("a twist");
        assert_eq!(dvl_gapfill_core::output_guard::covariance_problem(6, &tw.twist.covariance), Ok(()), "ping {k}");
        let b = o.step.expect("accepted").beam_covariance.expect("beam covariance");
        // σ² 1e-320 would weigh beam 1 by 1e320 (∞), 1e6 and f64::MAX say nothing: the configured σ
        assert!((b[(0, 0)] - b[(1, 1)]).abs() < 1e-12 && (b[(0, 0)] - b[(3, 3)]).abs() < 1e-12, "{b}");
    }
    assert_eq!(c.counters().invalid_covariance, 0);
}

// ---------------------------------------------------------------- time

#[test]
fn zero_stamp_is_a_valid_time_and_the_jump_to_real_time_is_a_gap_reset() {
    let mut c = core();
    let o = feed(&mut c, sample(0.0, &[]));
    let t = o.twist.expect("stamp 0 accepted");
    assert_eq!(t.header.stamp, Time { sec: 0, nanosec: 0 });
    let o = feed(&mut c, sample(1_700_000_000.0, &[]));
    assert!(o.status.reason.contains("gap longer than window.max_gap_s"), "{}", o.status.reason);
    assert_eq!(c.counters().gap_resets, 1);
}

#[test]
fn duplicate_stamp_is_rejected_and_counted() {
    let mut c = core();
    feed(&mut c, sample(10.0, &[]));
    let o = feed(&mut c, sample(10.0, &[]));
    assert_rejected(&o, "duplicate stamp");
    assert_eq!(c.counters().duplicates, 1);
    assert_eq!(diag_value(&c, "duplicate stamps"), "1");
}

#[test]
fn backwards_stamp_resets_history_and_is_reported() {
    let mut c = core();
    for k in 0..8 {
        feed(&mut c, sample(100.0 + k as f64, &[]));
    }
    assert!(c.engine().window().is_full());
    let o = feed(&mut c, sample(50.0, &[]));
    assert!(o.twist.is_some());
    assert!(o.status.reason.contains("time went backwards"), "{}", o.status.reason);
    assert_eq!(c.engine().window().len(), 1, "history cleared, then this sample");
    assert_eq!(c.counters().backwards_resets, 1);
    assert!(diag_message(&c).1.contains("backwards-time resets"));
}

#[test]
fn far_future_stamp_is_kept_exactly_and_the_return_is_a_backwards_reset() {
    let mut c = core();
    feed(&mut c, sample(100.0, &[]));
    let far = Header::new(Time { sec: i32::MAX, nanosec: 999_999_999 }, "dvl_link");
    let mut s = sample(0.0, &[]);
    s.stamp = far.stamp.to_secs_f64();
    let o = c.on_input(Ok(s), &far);
    let t = o.twist.expect("far-future stamp still gives a twist");
    let secs = t.header.stamp.to_secs_f64();
    assert!((secs - far.stamp.to_secs_f64()).abs() < 1e-6, "{:?}", t.header.stamp);
    assert_eq!(c.counters().gap_resets, 1);
    let o = feed(&mut c, sample(101.0, &[]));
    assert!(o.status.reason.contains("backwards"), "{}", o.status.reason);
    assert_eq!(c.counters().backwards_resets, 1);
}

#[test]
fn gap_of_minutes_resets_and_partial_beams_are_withheld_until_three_return() {
    let mut c = core();
    for k in 0..10 {
        feed(&mut c, sample(100.0 + k as f64, &[]));
    }
    let o = feed(&mut c, sample(109.0 + 300.0, &[0, 1]));
    assert!(o.twist.is_none(), "a 5-minute-old velocity is no prior");
    assert!(o.status.reason.contains("withheld: no_prior"), "{}", o.status.reason);
    assert!(o.status.reason.contains("gap longer"), "{}", o.status.reason);
    assert_eq!(c.counters().gap_resets, 1);
    let o = feed(&mut c, sample(410.0, &[]));
    assert_eq!(o.status.state, GapFillStatus::STATE_MEASURED);
}

#[test]
fn rate_change_1hz_to_20hz_keeps_every_sample_and_reports_the_new_rate() {
    let mut c = core();
    let mut t = 1000.0;
    for _ in 0..30 {
        assert!(feed(&mut c, sample(t, &[])).twist.is_some());
        t += 1.0;
    }
    for k in 0..240 {
        let missing: &[usize] = if k % 3 == 0 { &[2] } else { &[] };
        let o = feed(&mut c, sample(t, missing));
        assert!(o.twist.is_some(), "{}", o.status.reason);
        t += 0.05;
    }
    let k = c.counters();
    assert_eq!((k.twists, k.gap_resets, k.backwards_resets, k.duplicates), (270, 0, 0, 0));
    let rate: f64 = diag_value(&c, "input rate (header stamps) [Hz]").parse().expect("number");
    assert!((19.0..=21.0).contains(&rate), "rate {rate}");
    // native rate: the window holds the last pings as they came, and the period follows the stamps
    let stamps: Vec<f64> = c.engine().window().entries().map(|e| e.stamp).collect();
    assert!(stamps.windows(2).all(|w| (w[1] - w[0] - 0.05).abs() < 1e-6), "{stamps:?}");
    let period: f64 = diag_value(&c, "DVL ping period (stamps) [s]").parse().expect("number");
    assert!((period - 0.05).abs() < 1e-3, "period {period}");
}

// ---------------------------------------------------------------- depth

fn depth_core() -> NodeCore {
    let mut cfg = config();
    cfg.depth.source = DepthSource::FluidPressure;
    core_with(cfg)
}

#[test]
fn depth_missing_is_counted_and_warned() {
    let mut c = depth_core();
    for k in 0..5 {
        assert!(feed(&mut c, sample(10.0 + k as f64, &[])).twist.is_some());
    }
    assert_eq!(c.counters().depth_stale, 5);
    let (lvl, msg) = diag_message(&c);
    assert_eq!(lvl, level::WARN);
    assert!(msg.contains("depth on /pressure missing or stale"), "{msg}");
}

#[test]
fn depth_stale_by_header_stamp_is_not_used() {
    let mut c = depth_core();
    c.on_depth(100.0, Some(12.0));
    feed(&mut c, sample(101.0, &[]));
    assert_eq!(c.counters().depth_stale, 0);
    assert_eq!(c.engine().window().last().and_then(|l| l.depth), Some(12.0));
    feed(&mut c, sample(110.0, &[]));
    assert_eq!(c.counters().depth_stale, 1);
    assert_eq!(diag_message(&c).0, level::WARN);
}

#[test]
fn depth_nan_is_ignored() {
    let mut c = depth_core();
    c.on_depth(10.0, Some(f64::NAN));
    feed(&mut c, sample(10.0, &[]));
    assert_eq!(c.counters().depth_msgs, 1);
    assert_eq!(c.counters().depth_stale, 1, "a NaN depth is no depth");
    assert_eq!(diag_value(&c, "depth age vs DVL stamp [s]"), "");
}

#[test]
fn negative_pressure_gives_no_depth() {
    let m = FluidPressure { header: hdr(10.0), fluid_pressure: -5.0, variance: 0.0 };
    let d = convert::depth_from_fluid_pressure(&m, convert::STANDARD_ATMOSPHERE_PA, convert::SEAWATER_DENSITY, convert::STANDARD_GRAVITY);
    assert_eq!(d, None);
    let mut c = depth_core();
    c.on_depth(10.0, d);
    feed(&mut c, sample(10.0, &[]));
    assert_eq!(c.counters().depth_stale, 1);
}

// ---------------------------------------------------------------- attitude and depth (#40)

/// A core with an NED attitude source (and depth by pressure).
fn aiding_core() -> NodeCore {
    let mut cfg = config();
    cfg.attitude.source = AttitudeSource::Imu;
    cfg.attitude.world_frame = WorldFrame::Ned;
    cfg.depth.source = DepthSource::FluidPressure;
    core_with(cfg)
}

fn yaw_event(t: f64, deg: f64) -> AttitudeEvent {
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, deg.to_radians());
    AttitudeEvent { stamp_s: t, xyzw: [q.i, q.j, q.k, q.w] }
}

fn ping_message(t: f64) -> Decoded {
    Decoded { sample: Ok(sample(t, &[])), header: hdr(t), device_velocity_mps: None, extras: Default::default() }
}

#[test]
fn attitude_missing_or_stale_is_counted_and_warned_and_the_ping_goes_without_it() {
    let mut c = aiding_core();
    for t in [9.5, 10.0] {
        c.on_attitude(yaw_event(t, 0.0));
        c.on_depth(t, Some(5.0));
    }
    let first = c.on_message(ping_message(10.0));
    assert_eq!(first.len(), 1, "an attitude at the ping's own stamp: answered at once");
    assert!(c.last_aiding().0.is_some());
    // the attitude stops: the next pings wait for it, then go without it
    assert!(c.on_message(ping_message(10.8)).is_empty());
    let mut out = c.on_message(ping_message(13.5));
    out.extend(c.flush_all());
    assert_eq!(out.iter().map(|o| o.status.header.stamp.sec).collect::<Vec<_>>(), [10, 13]);
    assert!(out.iter().all(|o| o.twist.is_some()), "four beams: published without the attitude");
    assert!(c.last_aiding().0.is_none());
    assert_eq!(c.counters().attitude_stale, 2);
    let (lvl, msg) = diag_message(&c);
    assert_eq!(lvl, level::WARN);
    assert!(msg.contains("attitude on /imu/data missing or stale"), "{msg}");
    assert_eq!(diag_value(&c, "samples without attitude"), "2");
}

#[test]
fn attitude_nan_quaternion_is_refused_and_counted() {
    let mut c = aiding_core();
    c.on_attitude(yaw_event(10.0, 0.0));
    c.on_attitude(AttitudeEvent { stamp_s: 10.05, xyzw: [f64::NAN, 0.0, 0.0, 1.0] });
    c.on_attitude(AttitudeEvent { stamp_s: 10.06, xyzw: [0.0, f64::INFINITY, 0.0, 1.0] });
    c.on_attitude(yaw_event(10.1, 10.0));
    feed(&mut c, sample(10.05, &[]));
    let q = c.last_aiding().0.expect("slerped between the good messages");
    assert!(q.coords.iter().all(|x| x.is_finite()));
    assert!((q.euler_angles().2.to_degrees() - 5.0).abs() < 1e-9);
    assert_eq!(c.counters().attitude_refused.not_finite, 2);
    assert!(diag_value(&c, "attitude messages refused").starts_with("not finite 2,"));
    let (lvl, msg) = diag_message(&c);
    assert!(lvl == level::WARN && msg.contains("2 attitude messages refused (not finite 2"), "{msg}");
}

#[test]
fn attitude_non_unit_quaternion_is_refused_and_a_nearly_unit_one_normalised() {
    let mut c = aiding_core();
    c.on_attitude(AttitudeEvent { stamp_s: 10.0, xyzw: [0.0, 0.0, 0.0, 1.2] });
    c.on_attitude(AttitudeEvent { stamp_s: 10.0, xyzw: [0.0, 0.0, 0.0, 0.0] });
    c.on_attitude(AttitudeEvent { stamp_s: 10.0, xyzw: [0.0, 0.0, 0.0, 1.005] });
    feed(&mut c, sample(10.0, &[]));
    let q = c.last_aiding().0.expect("within 0.01 of unit: normalised and used");
    assert!((q.into_inner().norm() - 1.0).abs() < 1e-12 && q.angle() < 1e-12);
    assert_eq!((c.counters().attitude_refused.non_unit, c.counters().attitude_refused.total()), (2, 2));
    assert!(diag_message(&c).1.contains("non-unit 2"));
}

#[test]
fn attitude_jumping_or_out_of_order_is_refused() {
    let mut c = aiding_core();
    c.on_attitude(yaw_event(10.0, 0.0));
    c.on_attitude(yaw_event(10.1, 90.0)); // 900 deg/s > attitude.max_rate_dps 180
    c.on_attitude(yaw_event(10.2, 4.0));
    c.on_attitude(yaw_event(10.15, 2.0)); // older than the last accepted
    c.on_attitude(yaw_event(10.2, 4.0)); // the same stamp again
    feed(&mut c, sample(10.1, &[]));
    let yaw = c.last_aiding().0.expect("attitude").euler_angles().2.to_degrees();
    assert!((yaw - 2.0).abs() < 1e-9, "between 0 and 4 deg, the jump ignored: {yaw}");
    let r = c.counters().attitude_refused;
    assert_eq!((r.jumping, r.not_increasing), (1, 2));
    assert!(diag_message(&c).1.contains("jumping 1"));
}

#[test]
fn depth_jumping_is_refused_and_the_depth_rate_stays_sane() {
    let mut c = aiding_core();
    for (t, d) in [(9.0, 5.0), (10.0, 5.1), (11.0, 60.0), (12.0, 5.3)] {
        c.on_depth(t, Some(d));
    }
    c.on_attitude(yaw_event(12.0, 0.0));
    feed(&mut c, sample(12.0, &[]));
    let rate = c.last_aiding().1.expect("a depth rate");
    assert!((rate - 0.1).abs() < 1e-9, "over [11, 12] from 5.2 (interpolated) to 5.3, not 60: {rate}");
    assert_eq!(c.engine().window().last().and_then(|l| l.depth), Some(5.3));
    assert_eq!(c.counters().depth_refused.jumping, 1, "55 m in 1 s is faster than engine.max_beam_mps");
    assert!(diag_message(&c).1.contains("1 depth messages refused"));
}

#[test]
fn depth_nan_or_out_of_order_is_refused_and_counted() {
    let mut c = aiding_core();
    c.on_depth(10.0, Some(5.0));
    c.on_depth(10.5, Some(f64::NAN));
    c.on_depth(9.5, Some(5.0));
    c.on_depth(10.0, Some(5.0));
    let r = c.counters().depth_refused;
    assert_eq!((r.not_finite, r.not_increasing), (1, 2));
    assert_eq!(c.counters().depth_msgs, 4);
    assert!(diag_value(&c, "depth messages refused").starts_with("not finite 1, non-unit 0, stamp not increasing 2"));
    feed(&mut c, sample(10.0, &[]));
    let (lvl, msg) = diag_message(&c);
    assert!(lvl == level::WARN && msg.contains("3 depth messages refused (not finite 1, non-unit 0, stamp not increasing 2"), "{msg}");
}

// ---------------------------------------------------------------- model files

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn expect() -> Expectation {
    Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) }
}

/// A copy of the shipped models in a temp dir, with `edit` applied to it.
fn models_copy(edit: impl FnOnce(&Path)) -> tempfile::TempDir {
    let d = tempfile::tempdir().expect("tempdir");
    for e in std::fs::read_dir(shipped()).expect("models dir").flatten() {
        if e.path().extension().is_some_and(|x| x == "safetensors") {
            std::fs::copy(e.path(), d.path().join(e.file_name())).expect("copy");
        }
    }
    edit(d.path());
    d
}

fn core_with_models(dir: &Path) -> NodeCore {
    let mut cfg = config();
    cfg.model_dir = Some(dir.to_path_buf());
    core_with(cfg)
}

/// Warms the window with full samples, then sends one m12 sample.
fn m12_after_warmup(c: &mut NodeCore) -> Outputs {
    for k in 0..8 {
        feed(c, sample(100.0 + k as f64, &[]));
    }
    feed(c, sample(108.0, &[0, 1]))
}

#[test]
fn model_file_missing_falls_back_to_hold_for_that_pattern() {
    let d = models_copy(|p| std::fs::remove_file(p.join("lstm_m12.safetensors")).expect("rm"));
    let mut c = core_with_models(d.path());
    assert_eq!(c.engine().bank().len(), 13);
    let why = &c.engine().bank().problems[&Pattern::from_missing(&[0, 1])];
    assert!(why.contains("file missing"), "{why}");
    assert_eq!(diag_value(&c, "patterns without model"), "1");
    let o = m12_after_warmup(&mut c);
    assert_eq!(o.status.state, GapFillStatus::STATE_FILLED_HOLD);
    assert!(o.status.reason.contains("fallback: no_model"), "{}", o.status.reason);
    // the other patterns still use their model
    let o = feed(&mut c, sample(109.0, &[0, 2]));
    assert_eq!(o.status.state, GapFillStatus::STATE_FILLED_MODEL, "{}", o.status.reason);
}

#[test]
fn model_file_truncated_is_refused_with_a_format_error() {
    let d = models_copy(|p| {
        let f = p.join("lstm_m12.safetensors");
        let b = std::fs::read(&f).expect("read");
        std::fs::write(&f, &b[..b.len() / 2]).expect("write");
    });
    let f = d.path().join("lstm_m12.safetensors");
    assert!(matches!(model::load(&f, &expect(), Backend::Fused), Err(ModelError::Format { .. })));
    let mut c = core_with_models(d.path());
    let why = &c.engine().bank().problems[&Pattern::from_missing(&[0, 1])];
    assert!(why.contains("not a valid safetensors file"), "{why}");
    assert_eq!(m12_after_warmup(&mut c).status.state, GapFillStatus::STATE_FILLED_HOLD);
}

#[test]
fn model_file_with_wrong_tensor_shapes_is_refused() {
    let d = models_copy(|p| {
        let f = p.join("lstm_m12.safetensors");
        let m = model::load(&f, &expect(), Backend::Fused).expect("shipped model");
        let mut meta = m.meta.clone();
        meta.hidden_size = m.weights.hidden / 2; // metadata no longer matches the tensors
        std::fs::write(&f, model::to_bytes(&meta, &m.weights).expect("bytes")).expect("write");
    });
    match model::load(&d.path().join("lstm_m12.safetensors"), &expect(), Backend::Fused) {
        Err(ModelError::Mismatch { field, expected, .. }) => {
            assert_eq!(field, "lstm.weight_ih_l0");
            assert!(expected.starts_with("shape"), "{expected}");
        }
        other => panic!("expected a shape mismatch, got {:?}", other.map(|m| m.id())),
    }
    let c = core_with_models(d.path());
    assert_eq!(c.engine().bank().len(), 13);
}

#[test]
fn model_file_with_wrong_metadata_is_refused_naming_the_field() {
    let d = models_copy(|p| {
        let f = p.join("lstm_m12.safetensors");
        let m = model::load(&f, &expect(), Backend::Fused).expect("shipped model");
        let mut meta = m.meta.clone();
        meta.window_len = 9;
        std::fs::write(&f, model::to_bytes(&meta, &m.weights).expect("bytes")).expect("write");
        // and one with a geometry of another DVL
        let f = p.join("lstm_m34.safetensors");
        let m = model::load(&f, &expect(), Backend::Fused).expect("shipped model");
        let mut meta = m.meta.clone();
        meta.geometry.tilt_deg = 20.0;
        std::fs::write(&f, model::to_bytes(&meta, &m.weights).expect("bytes")).expect("write");
    });
    let c = core_with_models(d.path());
    let problems = &c.engine().bank().problems;
    assert!(problems[&Pattern::from_missing(&[0, 1])].contains("field `window_len`: expected 6, found 9"), "{problems:?}");
    assert!(problems[&Pattern::from_missing(&[2, 3])].contains("field `geometry`"), "{problems:?}");
    assert_eq!(c.engine().bank().len(), 12);
}

#[test]
fn empty_models_folder_runs_on_the_physics_hold_and_says_so() {
    let d = tempfile::tempdir().expect("tempdir");
    let mut c = core_with_models(d.path());
    assert!(c.engine().bank().is_empty());
    assert_eq!(diag_value(&c, "patterns without model"), "14");
    let o = m12_after_warmup(&mut c);
    assert_eq!(o.status.state, GapFillStatus::STATE_FILLED_HOLD);
    assert!(o.status.reason.contains("fallback: no_model"));
    assert!(diag_message(&c).1.contains("no models loaded: physics hold only"));
}

// ---------------------------------------------------------------- params files

fn params_file(yaml: &str) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().expect("tempdir");
    let f = d.path().join("params.yaml");
    std::fs::write(&f, yaml).expect("write");
    (d, f)
}

fn from_file(f: &Path) -> Result<NodeConfig, ConfigError> {
    let args = RosArgs::parse(["--ros-args", "--params-file", f.to_str().expect("utf-8 path")]).expect("args");
    NodeConfig::from_args(&args, &RosEnv::default())
}

#[test]
fn params_file_unknown_key_stops_with_file_and_line() {
    let (_d, f) = params_file("dvl_gapfill:\n  ros__parameters:\n    engine.max_outage_s: 10.0\n    engine.max_outrage_s: 10.0\n");
    match from_file(&f) {
        Err(ConfigError::Args(RosArgsError::UnknownParam { key, origin, .. })) => {
            assert_eq!(key, "engine.max_outrage_s");
            assert!(origin.to_string().contains("line 4"), "{origin}");
        }
        other => panic!("expected UnknownParam, got {other:?}"),
    }
}

#[test]
fn params_file_wrong_type_stops_naming_the_key() {
    let (_d, f) = params_file("dvl_gapfill:\n  ros__parameters:\n    engine.max_outage_s: \"long\"\n");
    match from_file(&f) {
        Err(ConfigError::Args(RosArgsError::BadValue { key, .. })) => assert_eq!(key, "engine.max_outage_s"),
        other => panic!("expected BadValue, got {other:?}"),
    }
}

#[test]
fn params_file_out_of_range_value_stops_naming_the_range() {
    let (_d, f) = params_file("dvl_gapfill:\n  ros__parameters:\n    engine.max_beam_mps: 1000.0\n");
    match from_file(&f) {
        Err(e @ ConfigError::Args(RosArgsError::BadValue { .. })) => {
            let s = e.to_string();
            assert!(s.contains("engine.max_beam_mps") && s.contains("100"), "{s}");
        }
        other => panic!("expected BadValue, got {other:?}"),
    }
}

// ---------------------------------------------------------------- transport (loopback DDS)

/// A loopback-only peer node on `domain` that spins while `body` runs.
fn with_peer<R>(
    domain: u16,
    body: impl for<'a> FnOnce(&'a mut ros2_client::Node) -> std::pin::Pin<Box<dyn std::future::Future<Output = R> + 'a>>,
) -> R {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    rt.block_on(async {
        let ctx = make_context(domain, true).expect("peer context");
        let mut peer = ctx
            .new_node(
                NodeName::new("/", &format!("fault_peer_{domain}")).expect("name"),
                NodeOptions::new().enable_rosout(false).start_parameter_services(false),
            )
            .expect("peer node");
        let spin = peer.spinner().expect("spinner").spin();
        let spin = tokio::spawn(spin);
        let r = body(&mut peer).await;
        spin.abort();
        r
    })
}

/// DDS tests take this lock so their memory readings (process-wide) are not
/// mixed with another DDS test's participants.
static DDS: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn dds_lock() -> std::sync::MutexGuard<'static, ()> {
    DDS.lock().unwrap_or_else(|e| e.into_inner())
}

fn vm_kib(key: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines().find(|l| l.starts_with(key)).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse().ok()).unwrap_or(0)
}

#[test]
fn publisher_with_incompatible_qos_is_reported_not_silent() {
    let _dds = dds_lock();
    let domain = common::unique_domain();
    let mut cfg = common::node_config(InputType::DvlBeams, domain);
    cfg.qos_in = QosConfig { reliability: Reliability::Reliable, depth: 10 };
    let topic = cfg.input_topic.clone();
    let handle = node::spawn(cfg).expect("node");
    let sent = with_peer(domain, |peer| {
        Box::pin(async move {
            // a sensor-data style best-effort publisher: a reliable reader must refuse it
            let be = qos_profile(&QosConfig { reliability: Reliability::BestEffort, depth: 10 });
            let t = peer.create_topic(&Name::parse(&topic).expect("name"), type_name::<DvlBeams>(), &be).expect("topic");
            let publisher = peer.create_publisher::<DvlBeams>(&t, None).expect("publisher");
            let mut sent = 0;
            for k in 0..40 {
                let m = DvlBeams { header: hdr(10.0 + k as f64), velocity: beams_at(0.0), valid: [true; 4], ..Default::default() };
                if publisher.async_publish(m).await.is_ok() {
                    sent += 1;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            sent
        })
    });
    let r = handle.stop().expect("node stops");
    assert_eq!(sent, 40);
    assert_eq!(r.counters.inputs, 0, "an incompatible publisher is never received");
    assert!(r.counters.incompatible_qos >= 1, "the node must report the incompatible publisher: {r:?}");
}

#[test]
fn burst_of_10000_messages_in_one_second_is_bounded() {
    let _dds = dds_lock();
    let domain = common::unique_domain();
    let cfg = common::node_config(InputType::DvlBeams, domain); // best effort, keep-last 10
    let topic = cfg.input_topic.clone();
    let status_topic = cfg.status_topic.clone();
    let handle = node::spawn(cfg).expect("node");
    let (sent, statuses, last_seen, elapsed, rss0) = with_peer(domain, |peer| {
        Box::pin(async move {
            let rel = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 100 });
            let t = peer.create_topic(&Name::parse(&topic).expect("name"), type_name::<DvlBeams>(), &rel).expect("topic");
            let publisher = peer.create_publisher::<DvlBeams>(&t, None).expect("publisher");
            let st = peer.create_topic(&Name::parse(&status_topic).expect("name"), type_name::<GapFillStatus>(), &rel).expect("topic");
            let sub = peer.create_subscription::<GapFillStatus>(&st, None).expect("sub");
            tokio::time::timeout(Duration::from_secs(30), async {
                publisher.wait_for_subscription(peer).await;
                sub.wait_for_publisher(peer).await;
            })
            .await
            .expect("discovery");
            tokio::time::sleep(Duration::from_millis(300)).await;
            let rss0 = vm_kib("VmRSS:");
            let mut stream = Box::pin(sub.async_stream());
            let mut statuses = 0u64;
            let mut last_seen = false;
            let t0 = Instant::now();
            let mut sent = 0u64;
            // 10,000 messages within (about) one second, then one more after a pause
            for k in 0..10_000u32 {
                let m =
                    DvlBeams { header: hdr(1000.0 + f64::from(k) * 1e-4), velocity: beams_at(0.0), valid: [true; 4], ..Default::default() };
                if publisher.publish(m).is_ok() {
                    sent += 1;
                }
                if k % 100 == 99 {
                    // spread the 10,000 over one second (100 µs apart on average)
                    tokio::time::sleep_until((t0 + Duration::from_micros(100 * u64::from(k + 1))).into()).await;
                }
                while let Some(Some(Ok(_))) = stream.next().now_or_never() {
                    statuses += 1;
                }
            }
            let elapsed = t0.elapsed();
            tokio::time::sleep(Duration::from_millis(1500)).await;
            let marker = DvlBeams { header: hdr(5000.0), velocity: beams_at(0.0), valid: [true; 4], ..Default::default() };
            publisher.async_publish(marker).await.expect("publish marker");
            let deadline = tokio::time::sleep(Duration::from_secs(10));
            tokio::pin!(deadline);
            loop {
                tokio::select! {
                    _ = &mut deadline => break,
                    Some(r) = stream.next() => if let Ok((s, _)) = r {
                        statuses += 1;
                        if s.header.stamp == hdr(5000.0).stamp { last_seen = true; break; }
                    }
                }
            }
            (sent, statuses, last_seen, elapsed, rss0)
        })
    });
    let r = handle.stop().expect("node stops");
    let rss1 = vm_kib("VmRSS:");
    eprintln!(
        "burst: sent {sent} in {elapsed:?}, node inputs {}, statuses received {statuses}, RSS {rss0} -> {rss1} KiB",
        r.counters.inputs
    );
    assert_eq!(sent, 10_000);
    assert!(last_seen, "the node still answers after the burst");
    assert!(r.counters.inputs <= 10_001, "{r:?}");
    assert_eq!(r.statuses_published, r.counters.inputs, "every input taken got its status");
    assert_eq!(r.publish_errors, 0);
    // bounded: keep-last queues, no per-message growth (10,000 queued DvlBeams would be ~2 MiB
    // of payload alone; the bound allows for RTPS buffers and allocator slack)
    assert!(rss1 < rss0 + 64 * 1024, "memory grew by {} KiB", rss1.saturating_sub(rss0));
}

#[test]
fn subscriber_that_disappears_does_not_stop_the_node() {
    let _dds = dds_lock();
    let domain = common::unique_domain();
    let mut cfg = common::node_config(InputType::DvlBeams, domain);
    cfg.qos_in = QosConfig { reliability: Reliability::Reliable, depth: 100 };
    let topic = cfg.input_topic.clone();
    let twist_topic = cfg.twist_topic.clone();
    let handle = node::spawn(cfg).expect("node");
    let (first, sent) = with_peer(domain, |peer| {
        Box::pin(async move {
            let rel = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 100 });
            let t = peer.create_topic(&Name::parse(&topic).expect("name"), type_name::<DvlBeams>(), &rel).expect("topic");
            let publisher = peer.create_publisher::<DvlBeams>(&t, None).expect("publisher");
            let tw = peer
                .create_topic(
                    &Name::parse(&twist_topic).expect("name"),
                    type_name::<dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped>(),
                    &rel,
                )
                .expect("topic");
            let sub = peer.create_subscription::<dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped>(&tw, None).expect("sub");
            tokio::time::timeout(Duration::from_secs(30), async {
                publisher.wait_for_subscription(peer).await;
                sub.wait_for_publisher(peer).await;
            })
            .await
            .expect("discovery");
            tokio::time::sleep(Duration::from_millis(300)).await;
            let mut first = 0;
            let mut sent = 0;
            {
                let mut stream = Box::pin(sub.async_stream());
                for k in 0..20 {
                    let m =
                        DvlBeams { header: hdr(100.0 + k as f64 * 0.2), velocity: beams_at(0.0), valid: [true; 4], ..Default::default() };
                    publisher.async_publish(m).await.expect("publish");
                    sent += 1;
                    if let Ok(Some(Ok(_))) = tokio::time::timeout(Duration::from_secs(2), stream.next()).await {
                        first += 1;
                    }
                }
            }
            drop(sub); // the only twist subscriber goes away
            for k in 20..60 {
                let m = DvlBeams { header: hdr(100.0 + k as f64 * 0.2), velocity: beams_at(0.0), valid: [true; 4], ..Default::default() };
                publisher.async_publish(m).await.expect("publish");
                sent += 1;
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            tokio::time::sleep(Duration::from_millis(1000)).await;
            (first, sent)
        })
    });
    let r = handle.stop().expect("node stops cleanly");
    assert_eq!(first, 20, "twists arrived while subscribed");
    assert_eq!(r.counters.inputs, sent, "every input processed after the subscriber left: {r:?}");
    assert_eq!(r.twists_published, sent);
    assert_eq!(r.publish_errors, 0);
}

// ---------------------------------------------------------------- hostile sizes on the wire (security)

/// `dvl_msgs/DVL` up to and including the `beams` length, which claims 2³¹
/// beams that are not there.
#[derive(serde::Serialize)]
struct HugeBeamArray {
    header: Header,
    time: f64,
    velocity: dvl_gapfill_msgs::geometry_msgs::Vector3,
    fom: f64,
    covariance: Vec<f64>,
    altitude: f64,
    beams_len: u32,
}

/// `dvl_gapfill_msgs/DvlBeams` whose `frame_id` claims 2³²−1 bytes.
#[derive(serde::Serialize)]
struct HugeString {
    stamp: Time,
    frame_id_len: u32,
    tail: [u8; 8],
}

fn hostile<T: serde::Serialize + 'static>(input: InputType, type_name: MessageTypeName, msg: impl Fn() -> T + 'static) {
    let _dds = dds_lock();
    let domain = common::unique_domain();
    let mut cfg = common::node_config(input, domain);
    cfg.qos_in = QosConfig { reliability: Reliability::Reliable, depth: 10 };
    let topic = cfg.input_topic.clone();
    let hwm0 = vm_kib("VmHWM:");
    let handle = node::spawn(cfg).expect("node");
    with_peer(domain, |peer| {
        Box::pin(async move {
            let rel = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 10 });
            let t = peer.create_topic(&Name::parse(&topic).expect("name"), type_name, &rel).expect("topic");
            let publisher = peer.create_publisher::<T>(&t, None).expect("publisher");
            tokio::time::timeout(Duration::from_secs(30), publisher.wait_for_subscription(peer)).await.expect("discovery");
            tokio::time::sleep(Duration::from_millis(300)).await;
            for _ in 0..3 {
                assert!(publisher.async_publish(msg()).await.is_ok(), "publish");
            }
            tokio::time::sleep(Duration::from_millis(1500)).await;
        })
    });
    let r = handle.stop().expect("node survives");
    let hwm1 = vm_kib("VmHWM:");
    assert_eq!(r.counters.inputs, 0, "{r:?}");
    assert_eq!(r.counters.read_errors, 3, "each hostile message is counted as a read error: {r:?}");
    assert!(hwm1 < hwm0 + 64 * 1024, "peak RSS grew by {} KiB", hwm1.saturating_sub(hwm0));
}

#[test]
fn dvl_beam_array_declaring_2_pow_31_elements_is_rejected_without_allocating() {
    hostile(InputType::WaterLinkedDvl, MessageTypeName::new("dvl_msgs", "DVL"), || HugeBeamArray {
        header: hdr(10.0),
        time: 0.0,
        velocity: Default::default(),
        fom: 0.0,
        covariance: vec![],
        altitude: 1.0,
        beams_len: 1 << 31,
    });
}

#[test]
fn string_declaring_2_pow_32_minus_1_bytes_is_rejected_without_allocating() {
    hostile(InputType::DvlBeams, MessageTypeName::new("dvl_gapfill_msgs", "DvlBeams"), || HugeString {
        stamp: Time { sec: 10, nanosec: 0 },
        frame_id_len: u32::MAX,
        tail: [0; 8],
    });
}

#[test]
fn read_errors_and_incompatible_qos_raise_warn_in_diagnostics() {
    let mut c = core();
    feed(&mut c, sample(1.0, &[]));
    let (l0, m0) = diag_message(&c);
    assert_eq!(l0, level::OK, "{m0}");
    c.on_read_error("CDR body does not match");
    let (lvl, msg) = diag_message(&c);
    assert_eq!(lvl, level::WARN);
    assert!(msg.contains("1 input messages could not be decoded"), "{msg}");
    c.on_incompatible_qos("/dvl/beams", "Reliability");
    let (_, msg) = diag_message(&c);
    assert!(msg.contains("incompatible QoS") && msg.contains("Reliability"), "{msg}");
    assert_eq!(diag_value(&c, "incompatible QoS publishers"), "1");
}

#[test]
fn a_suspect_ping_with_no_next_one_is_published_after_the_lookahead_limit() {
    let _dds = dds_lock();
    let domain = common::unique_domain();
    let mut cfg = common::node_config(InputType::DvlBeams, domain);
    // a 10 Hz DVL: a four-beam ping over the residual gate waits for the next one
    cfg.engine.sample_period_s = 0.1;
    let lossless = QosConfig { reliability: Reliability::Reliable, depth: 100 };
    (cfg.qos_in, cfg.qos_out) = (lossless, lossless);
    let handle = node::spawn(cfg.clone()).expect("node");
    let msgs: Vec<DvlBeams> = (0..10)
        .map(|k| {
            let mut velocity = beams_at(0.0);
            if k == 9 {
                velocity[2] += 0.2; // the last ping: one beam 20 cm/s off, and then the DVL stops
            }
            DvlBeams { header: hdr(100.0 + 0.1 * k as f64), velocity, valid: [true; 4], ..Default::default() }
        })
        .collect();
    let got = common::exchange(&cfg, msgs, Duration::from_millis(10), Duration::from_secs(30));
    let report = handle.stop().expect("node stops");
    assert_eq!(got.statuses.len(), 10, "every ping answered, the held one too (report {report:?})");
    let last = got.statuses.last().unwrap();
    assert_eq!(last.header.stamp, hdr(100.9).stamp, "answers in order, the held one with its own stamp");
    assert_eq!(last.beam_source[2], GapFillStatus::SOURCE_EXCLUDED, "{:?}", last.beam_source);
    assert_eq!((report.counters.deferred, report.twists_published), (1, 10));
}

/// An `Imu` at `stamp` with orientation `[x, y, z, w]`.
fn imu(stamp: f64, xyzw: [f64; 4]) -> Imu {
    let [x, y, z, w] = xyzw;
    Imu { header: hdr(stamp), orientation: dvl_gapfill_msgs::geometry_msgs::Quaternion { x, y, z, w }, ..Imu::default() }
}

#[test]
fn a_live_attitude_stamped_late_holds_each_ping_until_it_comes_and_a_nan_one_is_refused() {
    let _dds = dds_lock();
    let domain = common::unique_domain();
    let mut cfg = common::node_config(InputType::DvlBeams, domain);
    let lossless = QosConfig { reliability: Reliability::Reliable, depth: 100 };
    (cfg.qos_in, cfg.qos_out) = (lossless, lossless);
    cfg.attitude.source = AttitudeSource::Imu;
    cfg.attitude.world_frame = WorldFrame::Ned;
    cfg.attitude.time_offset_s = 0.2; // the AHRS stamps 0.2 s late
    let handle = node::spawn(cfg.clone()).expect("node");
    let stamps = with_peer_statuses(&cfg, |_, publisher, attitude| {
        Box::pin(async move {
            // the attitude runs before the first ping (a ping does not wait for an attitude that has not started)
            attitude.async_publish(imu(100.0, [0.0, 0.0, 0.0, 1.0])).await.expect("publish");
            tokio::time::sleep(Duration::from_millis(300)).await;
            for k in 0..10 {
                let t = 100.0 + 0.2 * k as f64;
                let ping = DvlBeams { header: hdr(t), velocity: beams_at(0.0), valid: [true; 4], ..Default::default() };
                publisher.async_publish(ping).await.expect("publish");
                tokio::time::sleep(Duration::from_millis(30)).await;
                if k == 5 {
                    attitude.async_publish(imu(t + 0.1, [f64::NAN, 0.0, 0.0, 1.0])).await.expect("publish");
                }
                attitude.async_publish(imu(t + 0.2, [0.0, 0.0, 0.0, 1.0])).await.expect("publish");
            }
        })
    });
    let report = handle.stop().expect("node stops");
    assert_eq!(stamps.len(), 10, "every ping answered ({report:?})");
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "in stamp order: {stamps:?}");
    let c = &report.counters;
    assert_eq!((c.attitude_refused.not_finite, c.attitude_stale), (1, 0), "{c:?}");
    assert!(c.aiding_waits >= 9, "each ping waited for the attitude stamped after it: {c:?}");
}

type PeerBody<'a> = std::pin::Pin<Box<dyn std::future::Future<Output = ()> + 'a>>;

/// A peer with a DVL publisher, an attitude publisher and a status subscriber on
/// `cfg`'s domain: runs `body`, then collects the node's status stamps (s) until
/// there is one per ping or 10 s pass.
fn with_peer_statuses(
    cfg: &NodeConfig,
    body: impl for<'a> FnOnce(&'a ros2_client::Node, &'a ros2_client::Publisher<DvlBeams>, &'a ros2_client::Publisher<Imu>) -> PeerBody<'a>,
) -> Vec<f64> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    rt.block_on(async {
        let ctx = make_context(cfg.domain_id, true).expect("peer context");
        let common::Peer { mut node, publisher, statuses, reliable } = common::Peer::<DvlBeams>::new(&ctx, cfg, "attitude_peer");
        let at = node.create_topic(&Name::parse(&cfg.attitude.topic).expect("name"), type_name::<Imu>(), &reliable).expect("topic");
        let attitude = node.create_publisher::<Imu>(&at, None).expect("publisher");
        let spin = tokio::spawn(node.spinner().expect("spinner").spin());
        tokio::time::timeout(Duration::from_secs(30), async {
            publisher.wait_for_subscription(&node).await;
            attitude.wait_for_subscription(&node).await;
            statuses.wait_for_publisher(&node).await;
        })
        .await
        .expect("discovery");
        tokio::time::sleep(Duration::from_millis(300)).await;
        let mut stream = Box::pin(statuses.async_stream());
        body(&node, &publisher, &attitude).await;
        let mut stamps = Vec::new();
        while let Ok(Some(Ok((s, _)))) = tokio::time::timeout(Duration::from_secs(10), stream.next()).await {
            stamps.push(s.header.stamp.to_secs_f64());
            if stamps.len() >= 10 {
                break;
            }
        }
        spin.abort();
        stamps
    })
}
