//! A published covariance is always finite and positive semi-definite (#41
//! item 6), whatever a driver sends: a seeded, bounded fuzz of all three input
//! types. Every float field of every message is, now and then, NaN, ±inf,
//! ±1e300 or another hostile value; `marine_acoustic_msgs/Dvl` pings come in
//! any `velocity_mode` 0–3; stamps jump back and forth and repeat. The messages
//! are encoded to CDR and go through what replay and the node run
//! ([`decode_input`] → [`NodeCore::on_message`], no DDS), and every twist,
//! completed-beams message and status is checked by an oracle written here
//! (not the guard under test): covariance finite and PSD (smallest eigenvalue
//! at least −1e-9 × the largest magnitude), velocity finite, and a ping that
//! is not bottom track never measured.

use rand::{rngs::StdRng, Rng as _, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::path::PathBuf;

use dvl_gapfill_core::engine::Method;
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::dvl_msgs::{self, DvlBeam};
use dvl_gapfill_msgs::geometry_msgs::Vector3;
use dvl_gapfill_msgs::marine_acoustic_msgs;
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{encode, RosMessage};
use dvl_gapfill_ros::params::{InputType, NodeConfig, RosEnv};
use dvl_gapfill_ros::pipeline::{build_engine, decode_input, Counters, NodeCore, Outputs};
use nalgebra::DMatrix;

/// Messages per case (each test runs two cases): 3 × 2 × 600 = 3,600 in all.
const MESSAGES: usize = 600;

/// Relative tolerance of the PSD oracle: smallest eigenvalue ≥ −this × largest |eigenvalue|.
const PSD_TOLERANCE: f64 = 1e-9;

/// The seeded draws the fuzz makes (rand's `StdRng`, as the simulator's).
struct Rng(StdRng);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(StdRng::seed_from_u64(seed))
    }
    fn unit(&mut self) -> f64 {
        self.0.gen::<f64>()
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn below(&mut self, n: usize) -> usize {
        self.0.gen_range(0..n)
    }
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.0)
    }
}

/// Values a broken driver sends.
const HOSTILE: [f64; 12] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, f64::MAX, -f64::MAX, 1e-310, 1e-160, 0.0, -0.0, 1e6];

/// One message's corruption: each float field is replaced by a hostile value
/// with probability `rate`.
struct Corrupt<'a> {
    rng: &'a mut Rng,
    rate: f64,
}

impl Corrupt<'_> {
    fn f64(&mut self, good: f64) -> f64 {
        if self.rng.chance(self.rate) {
            HOSTILE[self.rng.below(HOSTILE.len())]
        } else {
            good
        }
    }
    fn f32(&mut self, good: f32) -> f32 {
        self.f64(f64::from(good)) as f32
    }
    fn vector(&mut self, v: [f64; 3]) -> Vector3 {
        Vector3::new(self.f64(v[0]), self.f64(v[1]), self.f64(v[2]))
    }
    fn flag(&mut self, good: bool) -> bool {
        if self.rng.chance(self.rate) {
            !good
        } else {
            good
        }
    }
}

/// The true state of one ping: stamp, beams of the configured geometry (3 mm/s
/// noise), the device's own velocity, which beams the DVL lost.
struct Ping {
    header: Header,
    beams: [f64; 4],
    lost: [bool; 4],
    device: [f64; 3],
}

/// Stamps mostly one period apart; now and then back, a repeat, minutes ahead
/// or a malformed `Time`.
fn next_stamp(rng: &mut Rng, t: &mut f64, period_s: f64) -> Time {
    let roll = rng.unit();
    if roll < 0.03 {
        *t -= period_s * (1.0 + rng.below(50) as f64);
    } else if roll < 0.05 {
        // a repeated stamp
    } else if roll < 0.06 {
        *t += 60.0 + 600.0 * rng.unit();
    } else if roll < 0.07 {
        let odd = [Time { sec: i32::MAX, nanosec: 999_999_999 }, Time { sec: -5, nanosec: 0 }, Time { sec: 3, nanosec: 2_000_000_000 }];
        return odd[rng.below(odd.len())];
    } else {
        *t += period_s * (1.0 + 0.05 * rng.normal());
    }
    Time::from_secs_f64(t.max(0.0)).unwrap_or_default()
}

fn ping(rng: &mut Rng, g: &BeamGeometry, t: &mut f64, k: usize, period_s: f64) -> Ping {
    let stamp = next_stamp(rng, t, period_s);
    let s = k as f64 * period_s;
    let v = nalgebra::Vector3::new(1.0 + 0.3 * (0.05 * s).sin(), 0.2 * (0.07 * s).cos(), 0.05 * (0.11 * s).sin());
    let mut beams = g.beams_from_velocity(&v);
    for b in &mut beams {
        *b += 0.003 * rng.normal();
    }
    // a beam now and then off by centimetres (a faulty beam), beams lost in stretches
    if rng.chance(0.05) {
        beams[rng.below(4)] += 0.1 * rng.normal();
    }
    let lost = std::array::from_fn(|_| rng.chance(0.15));
    let device = [v.x + 0.002 * rng.normal(), v.y + 0.002 * rng.normal(), v.z + 0.002 * rng.normal()];
    Ping { header: Header { stamp, frame_id: "dvl".into() }, beams, lost, device }
}

/// A beam variance: known (1e-4 m²/s²) or unknown (−1), maybe corrupted.
fn variance(c: &mut Corrupt) -> f64 {
    let good = if c.rng.chance(0.5) { 1e-4 } else { -1.0 };
    c.f64(good)
}

fn dvl_beams(p: &Ping, c: &mut Corrupt) -> DvlBeams {
    DvlBeams {
        header: p.header.clone(),
        velocity: p.beams.map(|b| c.f64(b)),
        valid: p.lost.map(|l| c.flag(!l)),
        range: [0; 4].map(|_| c.f64(10.0)),
        velocity_variance: [0; 4].map(|_| variance(c)),
        altitude: c.f64(10.0),
    }
}

fn waterlinked(p: &Ping, c: &mut Corrupt) -> dvl_msgs::Dvl {
    let mut beams: Vec<DvlBeam> = (0..4)
        .map(|i| DvlBeam {
            id: i as i64,
            velocity: c.f64(if p.lost[i] { 0.0 } else { p.beams[i] }),
            distance: c.f64(10.0),
            rssi: c.f64(-40.0),
            nsd: c.f64(-90.0),
            valid: c.flag(!p.lost[i]),
        })
        .collect();
    if c.rng.chance(0.02) {
        beams.pop();
    }
    let shuffle = c.rng.below(4).min(beams.len());
    beams.rotate_left(shuffle);
    dvl_msgs::Dvl {
        header: p.header.clone(),
        time: c.f64(12.5),
        velocity: c.vector(p.device),
        fom: c.f64(0.002),
        covariance: [1e-5, 0.0, 0.0, 0.0, 1e-5, 0.0, 0.0, 0.0, 4e-5].map(|x| c.f64(x)).to_vec(),
        altitude: c.f64(10.0),
        beams,
        velocity_valid: c.flag(!p.lost.iter().any(|l| *l)),
        status: 0,
        time_of_validity: 0,
        time_of_transmission: 0,
        form: "json_v3.1".into(),
    }
}

/// `velocity_mode`: bottom track mostly, else water track, undefined 0 or 3.
fn mode(rng: &mut Rng) -> u8 {
    if rng.chance(0.7) {
        marine_acoustic_msgs::Dvl::DVL_MODE_BOTTOM
    } else {
        [0, marine_acoustic_msgs::Dvl::DVL_MODE_WATER, 3][rng.below(3)]
    }
}

fn marine(p: &Ping, c: &mut Corrupt) -> marine_acoustic_msgs::Dvl {
    let velocity_mode = mode(c.rng);
    marine_acoustic_msgs::Dvl {
        header: p.header.clone(),
        velocity_mode,
        dvl_type: marine_acoustic_msgs::Dvl::DVL_TYPE_PISTON,
        velocity: c.vector(p.device),
        velocity_covar: [1e-6, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 1e-6].map(|x| c.f64(x)),
        altitude: c.f64(10.0),
        course_gnd: c.f64(0.1),
        speed_gnd: c.f64(1.0),
        num_good_beams: p.lost.iter().filter(|l| !**l).count() as u8,
        sound_speed: c.f32(1500.0),
        beam_ranges_valid: c.flag(true),
        beam_velocities_valid: c.flag(true),
        beam_unit_vec: [0; 4].map(|_| c.vector([0.5, 0.0, 0.866])),
        range: p.lost.map(|l| c.f64(if l { f64::NAN } else { 10.0 })),
        range_covar: [0; 4].map(|_| c.f32(0.01)),
        beam_quality: [0; 4].map(|_| c.f32(100.0)),
        beam_velocity: std::array::from_fn(|i| c.f32(if p.lost[i] { f32::NAN } else { p.beams[i] as f32 })),
        beam_velocity_covar: [0; 4].map(|_| variance(c) as f32),
    }
}

/// `None` when `m` (n × n, row-major) is finite, symmetric and PSD; else what is wrong.
fn covariance_problem(m: &[f64], n: usize) -> Option<String> {
    if m.iter().any(|x| !x.is_finite()) {
        return Some(format!("not finite: {m:?}"));
    }
    let a = DMatrix::from_row_slice(n, n, m);
    let scale = a.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    if (&a - a.transpose()).iter().any(|d| d.abs() > PSD_TOLERANCE * scale) {
        return Some(format!("not symmetric: {m:?}"));
    }
    let eig = a.symmetric_eigenvalues();
    let largest = eig.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    let smallest = eig.min();
    (smallest < -PSD_TOLERANCE * largest).then(|| format!("indefinite (eigenvalues {eig:?}): {m:?}"))
}

/// What is wrong with one answer, if anything. `bottom_track`: the input was
/// a bottom-track ping (`false` for a marine ping in another mode).
fn problem(o: &Outputs, bottom_track: bool) -> Option<String> {
    if let Some(t) = &o.twist {
        let l = &t.twist.twist.linear;
        if ![l.x, l.y, l.z].iter().all(|x| x.is_finite()) {
            return Some(format!("twist velocity not finite: {l:?}"));
        }
        if let Some(p) = covariance_problem(&t.twist.covariance, 6) {
            return Some(format!("twist covariance {p}"));
        }
    }
    let cov = &o.status.beam_covariance;
    if !cov.iter().all(|x| x.is_nan()) {
        if let Some(p) = covariance_problem(cov, 4) {
            return Some(format!("status beam covariance {p}"));
        }
    }
    if let Some(b) = &o.beams {
        if b.velocity_covar != [-1.0; 9] {
            if let Some(p) = covariance_problem(&b.velocity_covar, 3) {
                return Some(format!("completed beams velocity_covar {p}"));
            }
        }
        if let Some(x) = b.beam_velocity_covar.iter().find(|x| **x != -1.0 && !(x.is_finite() && **x >= 0.0)) {
            return Some(format!("completed beams beam_velocity_covar {x}: {:?}", b.beam_velocity_covar));
        }
        if b.beam_velocities_valid && ![b.velocity.x, b.velocity.y, b.velocity.z].iter().all(|x| x.is_finite()) {
            return Some(format!("completed beams velocity not finite: {:?}", b.velocity));
        }
    }
    if !bottom_track && (o.twist.is_some() || o.status.state == GapFillStatus::STATE_MEASURED) {
        return Some(format!("a ping that is not bottom track gave a velocity: {:?}", o.status));
    }
    None
}

/// One fuzz case: an input type, a configuration, a seed.
struct Case {
    input: InputType,
    method: Method,
    /// A 10 Hz A50 (its preset and bank) instead of the 1 Hz default DVL and bank.
    a50: bool,
    seed: u64,
}

/// The node configuration of `case`: the default 1 Hz DVL and bank, or the A50 preset and its bank.
fn config(case: &Case) -> NodeConfig {
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).expect("defaults");
    let models = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models"));
    cfg.input_type = case.input;
    cfg.engine.method = case.method;
    cfg.model_dir = Some(models.clone());
    if case.a50 {
        cfg.engine.geometry = GeometryConfig { tilt_deg: 22.5, azimuths_deg: [135.0, 225.0, 315.0, 45.0], signs: [1.0; 4] };
        cfg.engine.sample_period_s = 0.1;
        cfg.engine.min_sigma_mps = 0.001;
        cfg.engine.fault.lookahead_gate_sigma = 2.0;
        cfg.model_dir = Some(models.join("water_linked_a50"));
    }
    cfg
}

/// One message of `case.input` for `p`, encoded, and whether it is bottom track.
fn message(case: &Case, p: &Ping, c: &mut Corrupt) -> (Vec<u8>, bool) {
    fn bytes<T: RosMessage>(m: &T) -> Vec<u8> {
        encode(m).expect("encodes")
    }
    match case.input {
        InputType::DvlBeams => (bytes(&dvl_beams(p, c)), true),
        InputType::WaterLinkedDvl => (bytes(&waterlinked(p, c)), true),
        InputType::MarineAcousticDvl => {
            let m = marine(p, c);
            (bytes(&m), m.velocity_mode == marine_acoustic_msgs::Dvl::DVL_MODE_BOTTOM)
        }
    }
}

/// Runs a case: the problems found (message index and what, at most 20) and
/// the node's counters at the end.
fn run(case: &Case) -> (Vec<String>, Counters) {
    let cfg = config(case);
    let period_s = cfg.engine.sample_period_s;
    let g = BeamGeometry::new(cfg.engine.geometry.clone()).expect("geometry");
    let mut core = NodeCore::new(build_engine(&cfg).expect("engine"), cfg);
    let mut rng = Rng::new(case.seed);
    let (mut t, mut problems) = (1000.0, Vec::new());
    // whether the deferred ping, if any, was bottom track
    let mut deferred_bottom = true;
    for k in 0..MESSAGES {
        // stretches of clean input (the learners warm up) between stretches of garbage
        let rate = [0.0, 0.02, 0.1, 0.3][(k / 50) % 4];
        let p = ping(&mut rng, &g, &mut t, k, period_s);
        let (bytes, bottom) = message(case, &p, &mut Corrupt { rng: &mut rng, rate });
        let d = match decode_input(case.input, &bytes) {
            Err(e) => {
                core.on_read_error(&e.to_string());
                continue;
            }
            Ok(d) => d,
        };
        let was_deferring = core.is_deferring();
        let released = core.on_message(d);
        for (j, o) in released.iter().enumerate() {
            let bottom_o = if was_deferring && j == 0 { deferred_bottom } else { bottom };
            if let Some(why) = problem(o, bottom_o).filter(|_| problems.len() < 20) {
                problems.push(format!("message {k}: {why}"));
            }
        }
        if core.is_deferring() {
            deferred_bottom = bottom;
        }
        if k % 100 == 0 {
            let _ = core.diagnostics(Some(0.0));
        }
    }
    if let Some(o) = core.flush_deferred() {
        if let Some(why) = problem(&o, deferred_bottom) {
            problems.push(format!("flushed: {why}"));
        }
    }
    let c = core.counters().clone();
    eprintln!(
        "{} {:?} a50 {} seed {}: {} inputs, {} twists, {} withheld ({} invalid covariance), {} rejected ({} not bottom track), {} device velocities refused",
        case.input, case.method, case.a50, case.seed, c.inputs, c.twists, c.withheld, c.invalid_covariance, c.rejected, c.not_bottom_track, c.device_velocity_refused
    );
    (problems, c)
}

/// Runs `case` and asserts that nothing bad was published, that the fuzz
/// published at all, and that it reached the refusals its input type has.
fn assert_clean(case: &Case) {
    let (problems, c) = run(case);
    let name = format!("{} {:?} a50 {} seed {}", case.input, case.method, case.a50, case.seed);
    assert!(problems.is_empty(), "{name}: {} problems:\n{}", problems.len(), problems.join("\n"));
    assert!(c.twists as usize > MESSAGES / 4, "{name}: only {} twists: the fuzz must publish", c.twists);
    if case.input != InputType::DvlBeams {
        assert!(c.device_velocity_refused > 0, "{name}: no device velocity refused: the fuzz misses that path");
    }
    if case.input == InputType::MarineAcousticDvl {
        assert!(c.not_bottom_track > 0, "{name}: no water-track ping: the fuzz misses that path");
    }
}

/// The two cases of an input type: the default method on the type's usual
/// DVL, the state-space method on the other.
fn cases(input: InputType, seed: u64) -> [Case; 2] {
    let wl = input == InputType::WaterLinkedDvl;
    [Case { input, method: Method::Model, a50: wl, seed }, Case { input, method: Method::StateSpace, a50: !wl, seed: seed ^ 0x5eed }]
}

#[test]
fn garbage_dvl_beams_never_publish_a_non_finite_or_indefinite_covariance() {
    cases(InputType::DvlBeams, 41).iter().for_each(assert_clean);
}

#[test]
fn garbage_water_linked_dvl_never_publishes_a_non_finite_or_indefinite_covariance() {
    cases(InputType::WaterLinkedDvl, 41).iter().for_each(assert_clean);
}

#[test]
fn garbage_marine_dvl_in_any_mode_never_publishes_a_non_finite_or_indefinite_covariance() {
    cases(InputType::MarineAcousticDvl, 41).iter().for_each(assert_clean);
}

/// Many seeds of every input type (about a minute in a debug build):
/// `cargo test -p dvl_gapfill_ros --test published_covariance -- --ignored`.
#[test]
#[ignore]
fn seed_sweep() {
    for seed in 0..20 {
        for input in InputType::ALL {
            cases(input, 1000 + seed).iter().for_each(assert_clean);
        }
    }
}
