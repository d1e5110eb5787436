//! The node's message logic without DDS: input message → engine step →
//! twist + status, the depth cache and the diagnostics counters. The ROS glue
//! (`crate::node`) and `replay` only move messages between DDS or a bag and this.

use std::collections::VecDeque;

use nalgebra::UnitQuaternion;

use dvl_gapfill_core::beam_fit::{GeometryCheck, GeometryVerdict};
use dvl_gapfill_core::defer::Deferral;
use dvl_gapfill_core::engine::{DvlSample, Engine, EngineError, StepOutput};
use dvl_gapfill_core::fixed::Fixed;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::geometry_msgs::{Twist, TwistWithCovariance, TwistWithCovarianceStamped, Vector3};
use dvl_gapfill_msgs::marine_acoustic_msgs;
use dvl_gapfill_msgs::std_msgs::Header;

use super::aiding::{AttitudeHistory, DepthHistory, HISTORY_S};
use super::beams_out::{completed_beams, geometry_unit_vectors, BeamExtras};
use super::convert;
pub use super::counters::Counters;
use super::guard;
use super::input::Decoded;
use super::status::{live_fields, status_of, twist_covariance};
use crate::params::{DepthSource, NodeConfig};
use dvl_gapfill_core::model::{ModelProblem, ProblemKind};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::window::{BeamSource, TimeEvent};

/// Diagnostic levels (`diagnostic_msgs/DiagnosticStatus`).
pub mod level {
    /// OK.
    pub const OK: u8 = 0;
    /// WARN.
    pub const WARN: u8 = 1;
    /// ERROR.
    pub const ERROR: u8 = 2;
    /// STALE.
    pub const STALE: u8 = 3;
}

/// What one input message produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// The twist, when the engine claimed a velocity.
    pub twist: Option<TwistWithCovarianceStamped>,
    /// The status (always).
    pub status: GapFillStatus,
    /// The engine's output (`None` when the engine rejected the sample).
    pub step: Option<StepOutput>,
    /// The completed beams (`output.beams_topic`; always, when that topic is
    /// on: [`super::beams_out`]).
    pub beams: Option<marine_acoustic_msgs::Dvl>,
}

/// The latest depth, with the stamp it is valid at.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DepthFix {
    stamp: f64,
    depth: f64,
}

/// The node's state: the engine plus bookkeeping.
#[derive(Debug)]
pub struct NodeCore {
    engine: Engine,
    config: NodeConfig,
    depth: Option<DepthFix>,
    last_stamp: Option<f64>,
    pub(super) last_dvl_stamp_for_depth: Option<f64>,
    /// The accepted depth messages ([`super::aiding`]).
    pub(super) depth_history: DepthHistory,
    /// The accepted attitude messages.
    pub(super) attitude: AttitudeHistory,
    /// `attitude.dvl_to_body_rpy_deg` as a rotation.
    pub(super) dvl_to_body: UnitQuaternion<f64>,
    /// Pings waiting for their aiding, oldest first ([`super::wait`]).
    pub(super) waiting: VecDeque<Decoded>,
    /// The newest DVL stamp offered, s.
    pub(super) newest_dvl_stamp_s: Option<f64>,
    /// The attitude and depth rate paired with the last ping stepped.
    pub(super) last_aiding: (Option<UnitQuaternion<f64>>, Option<f64>),
    counters: Counters,
    /// (stamp, |error velocity|) of recent 4-beam samples, for the median.
    recent_ev: VecDeque<(f64, f64)>,
    /// Stamps of recent inputs, for the rate.
    recent_stamps: VecDeque<f64>,
    last_pattern: Option<Pattern>,
    last_problem: Option<String>,
    model_problems: usize,
    models_loaded: usize,
    last_reset_stamp: Option<f64>,
    last_incompatible_qos: Option<String>,
    /// The configured geometry checked against the DVL's own velocity (`None`
    /// when the geometry does not build a check).
    geometry_check: Option<GeometryCheck>,
    /// Full pings that came with a device velocity.
    device_velocity_pings: u64,
    /// The beam vectors of the completed-beams output; `None` when it is off.
    beam_unit_vec: Option<[Vector3; 4]>,
    /// A suspect ping deferred to the next one ([`NodeCore::on_message`]).
    pub(super) deferral: Deferral<Decoded>,
}

fn header(stamp: f64, frame: &str) -> Header {
    Header { stamp: Time::from_secs_f64(stamp).unwrap_or_default(), frame_id: frame.to_string() }
}

impl NodeCore {
    /// A core around an engine.
    pub fn new(engine: Engine, config: NodeConfig) -> Self {
        let models_loaded = engine.bank().len();
        let model_problems = engine.bank().problems.len();
        let config_geometry = config.engine.geometry.clone();
        // NodeConfig refuses a geometry whose vectors cannot go into the message
        let beam_unit_vec = config.beams_topic.as_ref().and_then(|_| geometry_unit_vectors(engine.geometry()).ok());
        let deferral = Deferral::new(engine.config());
        let period_s = config.engine.sample_period_s;
        let horizon = |offset_s: f64, timeout_s: f64| (2.0 * (offset_s.abs() + timeout_s) + period_s).max(HISTORY_S);
        let depth_history = DepthHistory::new(config.engine.max_beam_mps, horizon(config.depth.time_offset_s, config.depth.timeout_s));
        let a = &config.attitude;
        let attitude = AttitudeHistory::new(a.max_rate_dps, horizon(a.time_offset_s, a.timeout_s));
        let dvl_to_body = a.dvl_to_body();
        NodeCore {
            engine,
            config,
            depth: None,
            last_stamp: None,
            last_dvl_stamp_for_depth: None,
            depth_history,
            attitude,
            dvl_to_body,
            waiting: VecDeque::new(),
            newest_dvl_stamp_s: None,
            last_aiding: (None, None),
            counters: Counters::default(),
            recent_ev: VecDeque::new(),
            recent_stamps: VecDeque::new(),
            last_pattern: None,
            last_problem: None,
            model_problems,
            models_loaded,
            last_reset_stamp: None,
            last_incompatible_qos: None,
            geometry_check: GeometryCheck::new(config_geometry).ok(),
            device_velocity_pings: 0,
            beam_unit_vec,
            deferral,
        }
    }

    /// An input message that DDS delivered but that did not decode: counted
    /// (`read_errors`, WARN in `/diagnostics`), no output.
    pub fn on_read_error(&mut self, why: &str) {
        self.counters.read_errors += 1;
        self.last_problem = Some(format!("input could not be decoded: {why}"));
    }

    /// A publisher on `topic` offers QoS incompatible with what the node
    /// requests (`policy` names the first mismatching policy): counted
    /// (`incompatible_qos`, WARN in `/diagnostics`), since DDS never delivers
    /// its samples.
    pub fn on_incompatible_qos(&mut self, topic: &str, policy: &str) {
        self.counters.incompatible_qos += 1;
        let what = format!("publisher on {topic} offers incompatible QoS ({policy})");
        self.last_problem = Some(what.clone());
        self.last_incompatible_qos = Some(what);
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    pub(super) fn counters_mut(&mut self) -> &mut Counters {
        &mut self.counters
    }

    /// The engine (read-only).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// The latest DVL stamp stepped, s.
    pub(super) fn last_stamp(&self) -> Option<f64> {
        self.last_stamp
    }

    /// The latest accepted depth, valid at `stamp`.
    pub(super) fn set_latest_depth(&mut self, stamp: f64, depth: f64) {
        self.depth = Some(DepthFix { stamp, depth });
    }

    fn fresh_depth(&self, stamp: f64) -> Option<f64> {
        let d = self.depth?;
        ((stamp - d.stamp).abs() <= self.config.depth.timeout_s).then_some(d.depth)
    }

    /// One decoded input message, answered at once (no ping is held: the
    /// node and replay call [`NodeCore::on_message`]): the live geometry check
    /// on a full ping that carries the DVL's own velocity, the engine step,
    /// and the completed beams with the message's extras.
    pub fn on_decoded(&mut self, decoded: Decoded) -> Outputs {
        self.step_decoded(decoded, None)
    }

    /// [`NodeCore::on_decoded`] with the sample after it (`next`, for a held ping).
    pub(super) fn step_decoded(&mut self, decoded: Decoded, next: Option<&DvlSample>) -> Outputs {
        self.counters.not_bottom_track += u64::from(!convert::is_bottom_track(decoded.extras.velocity_mode));
        if let (Ok(sample), Some(v), Some(check)) = (&decoded.sample, decoded.device_velocity_mps, self.geometry_check.as_mut()) {
            if let Some(beams) = sample.full_beams() {
                self.device_velocity_pings += 1;
                check.push(beams, v);
            }
        }
        let mut outputs = self.engine_input(decoded.sample, &decoded.header, next);
        if let Some(unit) = &self.beam_unit_vec {
            outputs.beams = Some(completed_beams(outputs.step.as_ref(), outputs.status.header.clone(), unit, &decoded.extras));
        }
        outputs
    }

    /// The live geometry check's verdict (`None` when the input carries no
    /// device velocity or the check could not be built).
    pub fn geometry_verdict(&self) -> Option<GeometryVerdict> {
        self.geometry_check.as_ref().filter(|_| self.device_velocity_pings > 0).map(GeometryCheck::verdict)
    }

    /// ERROR in `/diagnostics` when the configured geometry does not explain the
    /// DVL's own velocity (a rotated, sign-flipped or wrong-tilt preset).
    fn geometry_problem(&self) -> Option<(u8, String)> {
        match self.geometry_verdict()? {
            v @ GeometryVerdict::Mismatch { .. } => {
                Some((level::ERROR, format!("beam geometry does not match the DVL's own velocity: {v}")))
            }
            _ => None,
        }
    }

    /// The one diagnostic about models that are not used: refused at load
    /// (a field such as the geometry, sample period or window does not match:
    /// WARN, with what to do), not
    /// run because the DVL's measured ping period differs from the model's
    /// (WARN), or simply absent (OK, physics hold only).
    fn model_problem(&self) -> Option<(u8, String)> {
        const TRAIN: &str = "train models for this DVL (`dvl_gapfill train` on its own recordings) or set model_dir empty; the self-scored hold runs meanwhile";
        let refused: Vec<(&Pattern, &ModelProblem)> =
            self.engine.bank().problems.iter().filter(|(_, why)| why.kind == ProblemKind::Refused).collect();
        if let Some((p, why)) = refused.first() {
            let n = refused.len();
            return Some((level::WARN, format!("{n} model(s) refused (first, {p}: {why}): {TRAIN}")));
        }
        if self.counters.fallback_rate_mismatch > 0 {
            let dvl = self.engine.window().median_interval().map(|p| format!("{p:.3} s")).unwrap_or_else(|| "?".into());
            let model = self.engine.bank().sample_period_s().map(|p| format!("{p} s")).unwrap_or_else(|| "?".into());
            return Some((
                level::WARN,
                format!("models not run: the DVL pings every {dvl} but the models were trained at {model} (set engine.sample_period_s to the DVL's period; {TRAIN})"),
            ));
        }
        (self.models_loaded == 0).then(|| (level::OK, "no models loaded: physics hold only".into()))
    }

    fn geometry_check_text(&self) -> String {
        match self.geometry_verdict() {
            None => "no device velocity in the input (not checked)".into(),
            Some(v) => v.to_string(),
        }
    }

    /// One converted input sample (or the conversion error) with its header:
    /// [`NodeCore::on_decoded`] without a device velocity or extras (nothing
    /// passed through into the completed beams).
    pub fn on_input(&mut self, sample: Result<DvlSample, String>, in_header: &Header) -> Outputs {
        let decoded = Decoded { sample, header: in_header.clone(), device_velocity_mps: None, extras: BeamExtras::default() };
        self.step_decoded(decoded, None)
    }

    /// The engine step of one input sample (with the sample after it, `next`,
    /// for a held ping: [`Engine::step_with_next`]) and the twist and status it gives.
    fn engine_input(&mut self, sample: Result<DvlSample, String>, in_header: &Header, next: Option<&DvlSample>) -> Outputs {
        self.counters.inputs += 1;
        let frame = if self.config.frame_id.is_empty() { in_header.frame_id.clone() } else { self.config.frame_id.clone() };
        let hstamp = in_header.stamp.to_secs_f64();
        let mut sample = match sample {
            Ok(s) => s,
            Err(why) => return self.rejected(hstamp, in_header.stamp, &frame, None, why),
        };
        self.last_dvl_stamp_for_depth = Some(sample.stamp);
        if self.config.depth.source != DepthSource::None {
            sample.depth = self.fresh_depth(sample.stamp + self.config.depth.time_offset_s);
            if sample.depth.is_none() {
                self.counters.depth_stale += 1;
            }
        }
        self.pair_aiding(&mut sample);
        let raw_pattern = Pattern::from_measured(&sample.beams.map(|b| b.is_some()));
        match self.engine.step_with_next(&sample, next) {
            Err(e) => {
                if matches!(e, EngineError::DuplicateStamp(_)) {
                    self.counters.duplicates += 1;
                }
                self.rejected(sample.stamp, in_header.stamp, &frame, Some(raw_pattern), e.to_string())
            }
            Ok(out) => self.accepted(out, in_header.stamp, &frame),
        }
    }

    /// Outputs carry the input header's stamp as it came (`stamp_time`), not a
    /// round trip through f64 seconds, which cannot represent every `Time`
    /// (e.g. `sec = i32::MAX, nanosec = 999_999_999` rounds out of range).
    fn rejected(&mut self, _stamp: f64, stamp_time: Time, frame: &str, pattern: Option<Pattern>, why: String) -> Outputs {
        self.counters.rejected += 1;
        self.last_problem = Some(why.clone());
        let status = GapFillStatus {
            header: Header { stamp: stamp_time, frame_id: frame.to_string() },
            pattern: pattern.map(|p| p.name()).unwrap_or_else(|| "none".into()),
            beam_source: [GapFillStatus::SOURCE_LOST; 4],
            fill: "none".into(),
            model_id: String::new(),
            outage_age: 0.0,
            error_velocity: f64::NAN,
            state: GapFillStatus::STATE_WITHHELD,
            reason: format!("rejected: {why}"),
            ..live_fields(None)
        };
        Outputs { twist: None, status, step: None, beams: None }
    }

    fn accepted(&mut self, out: StepOutput, stamp_time: Time, frame: &str) -> Outputs {
        let out = guard::publishable(out, self.config.angular_variance);
        self.record_step(&out);
        let status = status_of(&out, stamp_time, frame);
        let twist = out.velocity.filter(|_| out.pattern.measured_count() >= 1).map(|v| {
            self.counters.twists += 1;
            TwistWithCovarianceStamped {
                header: Header { stamp: stamp_time, frame_id: frame.to_string() },
                twist: TwistWithCovariance {
                    twist: Twist { linear: Vector3 { x: v.x, y: v.y, z: v.z }, angular: Vector3::default() },
                    covariance: twist_covariance(out.covariance.as_ref(), self.config.angular_variance),
                },
            }
        });
        if twist.is_none() {
            self.counters.withheld += 1;
        }
        Outputs { twist, status, step: Some(out), beams: None }
    }

    /// The bookkeeping behind `/diagnostics` for one engine step: resets,
    /// rate and error-velocity history, fallback counters.
    fn record_step(&mut self, out: &StepOutput) {
        match out.time_event {
            TimeEvent::BackwardsReset => {
                self.counters.backwards_resets += 1;
                self.last_reset_stamp = Some(out.stamp);
                self.recent_stamps.clear();
                self.recent_ev.clear();
            }
            TimeEvent::GapReset => {
                self.counters.gap_resets += 1;
                self.last_reset_stamp = Some(out.stamp);
            }
            _ => {}
        }
        self.last_stamp = Some(out.stamp);
        self.last_pattern = Some(out.pattern);
        if out.excluded.is_some() {
            self.counters.excluded_samples += 1;
        }
        for (n, s) in self.counters.excluded_beams.iter_mut().zip(out.source) {
            *n += u64::from(s == BeamSource::Excluded);
        }
        self.recent_stamps.push_back(out.stamp);
        let horizon = 10.0 * self.config.diagnostics_period_s;
        while self.recent_stamps.front().is_some_and(|t| out.stamp - *t > horizon) {
            self.recent_stamps.pop_front();
        }
        if let Some(ev) = out.error_velocity {
            self.recent_ev.push_back((out.stamp, ev.abs()));
        }
        while self.recent_ev.front().is_some_and(|(t, _)| out.stamp - *t > horizon) || self.recent_ev.len() > 1000 {
            self.recent_ev.pop_front();
        }
        match out.fallback {
            Some(dvl_gapfill_core::engine::Fallback::NoModel) => self.counters.fallback_no_model += 1,
            Some(dvl_gapfill_core::engine::Fallback::Warmup) => self.counters.fallback_warmup += 1,
            Some(dvl_gapfill_core::engine::Fallback::OutOfEnvelope) => self.counters.fallback_out_of_envelope += 1,
            Some(dvl_gapfill_core::engine::Fallback::RateMismatch) => self.counters.fallback_rate_mismatch += 1,
            Some(dvl_gapfill_core::engine::Fallback::ModelFailed) => self.counters.fallback_model_failed += 1,
            None => {}
        }
        self.counters.model_envelope_clamped += u64::from(out.envelope_clamped);
        self.counters.count_refusals(out);
    }

    /// The diagnostics array for now (stamped with the latest DVL stamp).
    pub fn diagnostics(&self, wall_s_since_input: Option<f64>) -> DiagnosticArray {
        let stamp = self.last_stamp.unwrap_or(0.0);
        let median_ev = median(self.recent_ev.iter().map(|(_, e)| *e).collect());
        let depth_age = self.depth.zip(self.last_stamp).map(|(d, t)| t - d.stamp);
        let (level_, mut msgs) = self.diagnostic_problems(wall_s_since_input, median_ev, depth_age);
        if msgs.is_empty() {
            msgs.push("ok".into());
        }
        DiagnosticArray {
            header: header(stamp, ""),
            status: vec![DiagnosticStatus {
                level: level_,
                name: format!("{}: DVL gap fill", self.config.node_name),
                message: msgs.join("; "),
                hardware_id: self.config.input_topic.clone(),
                values: self.diagnostic_values(median_ev, depth_age),
            }],
        }
    }

    /// The diagnostics level and the messages that raised it.
    fn diagnostic_problems(&self, wall_s_since_input: Option<f64>, median_ev: Option<f64>, depth_age: Option<f64>) -> (u8, Vec<String>) {
        let c = &self.counters;
        let mut level_ = level::OK;
        let mut msgs: Vec<String> = Vec::new();
        let mut raise = |l: u8, m: String, level_: &mut u8| {
            *level_ = (*level_).max(l);
            msgs.push(m);
        };
        let stale_input = wall_s_since_input.is_none_or(|s| s > 5.0 * self.config.diagnostics_period_s.max(1.0));
        if self.last_stamp.is_none() {
            raise(level::STALE, format!("no input on {} yet", self.config.input_topic), &mut level_);
        } else if stale_input {
            raise(
                level::STALE,
                format!("no input on {} for {:.1} s", self.config.input_topic, wall_s_since_input.unwrap_or(f64::INFINITY)),
                &mut level_,
            );
        }
        if let Some(m) = median_ev {
            if m > self.config.max_error_velocity_mps {
                raise(
                    level::WARN,
                    format!(
                        "median error velocity {m:.3} m/s > {:.3} m/s: wrong preset? (check geometry.tilt_deg, azimuths_deg, signs)",
                        self.config.max_error_velocity_mps
                    ),
                    &mut level_,
                );
            }
        }
        if c.backwards_resets > 0 {
            raise(level::OK, format!("{} backwards-time resets (bag restarted?)", c.backwards_resets), &mut level_);
        }
        let depth_wanted = self.config.depth.source != DepthSource::None;
        if depth_wanted && depth_age.is_none_or(|a| a.abs() > self.config.depth.timeout_s) {
            raise(
                level::WARN,
                format!("depth on {} missing or stale (timeout {} s)", self.config.depth.topic, self.config.depth.timeout_s),
                &mut level_,
            );
        }
        if c.incompatible_qos > 0 {
            raise(
                level::WARN,
                format!(
                    "{} publisher(s) with incompatible QoS not received (last: {})",
                    c.incompatible_qos,
                    self.last_incompatible_qos.clone().unwrap_or_default()
                ),
                &mut level_,
            );
        }
        if c.read_errors > 0 {
            raise(level::WARN, format!("{} input messages could not be decoded", c.read_errors), &mut level_);
        }
        if self.config.engine.method == dvl_gapfill_core::engine::Method::Model {
            if let Some((l, m)) = self.model_problem() {
                raise(l, m, &mut level_);
            }
        }
        if let Some((l, m)) = self.geometry_problem() {
            raise(l, m, &mut level_);
        }
        for m in c.refusal_warnings() {
            raise(level::WARN, m, &mut level_);
        }
        for (l, m) in self.aiding_problems() {
            raise(l, m, &mut level_);
        }
        (level_, msgs)
    }

    /// The diagnostics key-value list.
    fn diagnostic_values(&self, median_ev: Option<f64>, depth_age: Option<f64>) -> Vec<KeyValue> {
        let c = &self.counters;
        let stamp = self.last_stamp.unwrap_or(0.0);
        let rate = match (self.recent_stamps.front(), self.recent_stamps.back()) {
            (Some(a), Some(b)) if b > a => (self.recent_stamps.len() - 1) as f64 / (b - a),
            _ => 0.0,
        };
        let kv = |k: &str, v: String| KeyValue { key: k.to_string(), value: v };
        let mut values = vec![
            kv("input topic", self.config.input_topic.clone()),
            kv("input type", self.config.input_type.ros_name().to_string()),
            kv("input rate (header stamps) [Hz]", Fixed(rate, 2).to_string()),
            kv("inputs", c.inputs.to_string()),
            kv("twists published", c.twists.to_string()),
            kv("withheld", c.withheld.to_string()),
            kv("rejected", c.rejected.to_string()),
            kv("last stamp [s]", Fixed(stamp, 6).to_string()),
            kv("backwards resets", c.backwards_resets.to_string()),
            kv("gap resets", c.gap_resets.to_string()),
            kv("duplicate stamps", c.duplicates.to_string()),
            kv("last reset stamp [s]", self.last_reset_stamp.map(|t| Fixed(t, 6).to_string()).unwrap_or_default()),
            kv("current pattern", self.last_pattern.map(|p| p.name()).unwrap_or_default()),
            kv("models loaded", self.models_loaded.to_string()),
            kv("patterns without model", self.model_problems.to_string()),
            kv("fallbacks no_model", c.fallback_no_model.to_string()),
            kv("fallbacks warmup", c.fallback_warmup.to_string()),
            kv("fallbacks out of envelope", c.fallback_out_of_envelope.to_string()),
            kv("fallbacks rate mismatch", c.fallback_rate_mismatch.to_string()),
            kv("fallbacks model failed", c.fallback_model_failed.to_string()),
            kv("model inputs clamped to the envelope", c.model_envelope_clamped.to_string()),
            kv("samples with a beam excluded as faulty", c.excluded_samples.to_string()),
            kv("beams excluded as faulty (beams 1..4)", format!("{:?}", c.excluded_beams)),
            kv("suspect pings held for the next one (kept four beams)", format!("{} ({})", c.deferred, c.deferred_kept_four_beams)),
            kv("DVL ping period (stamps) [s]", self.engine.window().median_interval().map(|p| Fixed(p, 4).to_string()).unwrap_or_default()),
            kv("median |error velocity| [m/s]", median_ev.map(|m| Fixed(m, 4).to_string()).unwrap_or_default()),
            kv("error velocity limit [m/s]", format!("{}", self.config.max_error_velocity_mps)),
            kv("depth source", format!("{:?}", self.config.depth.source)),
            kv("depth age vs DVL stamp [s]", depth_age.map(|a| Fixed(a, 3).to_string()).unwrap_or_default()),
            kv("depth messages", c.depth_msgs.to_string()),
            kv("samples with stale depth", c.depth_stale.to_string()),
        ];
        values.extend(self.aiding_values());
        values.extend([
            kv("input read errors", c.read_errors.to_string()),
            kv("incompatible QoS publishers", c.incompatible_qos.to_string()),
            kv("last problem", self.last_problem.clone().unwrap_or_default()),
        ]);
        values.extend(c.refusal_values().map(|(k, v)| kv(k, v)));
        values.push(kv("geometry check", self.geometry_check_text()));
        if self.engine.self_scoring() {
            let sigma = self.config.engine.beam_sigma_mps * self.engine.beam_noise_ratio().sqrt();
            values.push(kv(
                "beam sigma in the covariance [m/s]",
                format!("{} (from the four-beam residuals when no sigma in the message)", Fixed(sigma, 4)),
            ));
            for r in self.engine.self_score() {
                values.push(kv(&format!("self-score {}", r.pattern), r.text()));
            }
            for r in self.engine.outage_scales() {
                values.push(kv(
                    &format!(
                        "outage roll-outs {} missing {} {}-{} s",
                        r.missing,
                        r.method.name(),
                        Fixed(r.age_from_s, 2),
                        Fixed(r.age_to_s, 0)
                    ),
                    r.text(),
                ));
            }
        }
        values
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    Some(v[v.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RosEnv;
    use dvl_gapfill_core::model::ModelBank;

    fn core(depth: DepthSource) -> NodeCore {
        let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
        cfg.depth.source = depth;
        NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg)
    }

    fn hdr(t: f64) -> Header {
        header(t, "dvl_link")
    }

    #[test]
    fn full_sample_gives_twist_with_engine_covariance_and_large_angular() {
        let mut c = core(DepthSource::None);
        let s = DvlSample::new(100.0, [Some(0.5), Some(0.1), Some(-0.4), Some(0.2)]);
        let mut e = Engine::new(c.config.engine.clone(), ModelBank::empty()).unwrap();
        let want = e.step(&s).unwrap();
        let o = c.on_input(Ok(s), &hdr(100.0));
        let t = o.twist.unwrap();
        assert_eq!(t.header.stamp, Time::from_secs_f64(100.0).unwrap());
        assert_eq!(t.header.frame_id, "dvl_link");
        let cov = want.covariance.unwrap();
        for r in 0..3 {
            for k in 0..3 {
                assert_eq!(t.twist.covariance[r * 6 + k], cov[(r, k)]);
            }
            assert_eq!(t.twist.covariance[(r + 3) * 6 + r + 3], 1e6);
            assert_eq!(t.twist.covariance[r * 6 + r + 3], 0.0);
        }
        assert_eq!(o.status.state, GapFillStatus::STATE_MEASURED);
        assert_eq!(o.status.pattern, "full");
    }

    #[test]
    fn the_status_carries_the_live_choice_on_partial_pings_and_leaves_it_empty_on_full_ones() {
        let mut c = core(DepthSource::None);
        let g = dvl_gapfill_core::geometry::BeamGeometry::new(c.config.engine.geometry.clone()).unwrap();
        let beams = |k: usize| {
            let v = nalgebra::Vector3::new(0.5 + 0.01 * (k as f64 * 0.3).sin(), 0.1, -0.05);
            std::array::from_fn(|i| Some(g.row(i).dot(&v)))
        };
        for k in 0..40 {
            let full = c.on_input(Ok(DvlSample::new(k as f64, beams(k))), &hdr(k as f64));
            assert_eq!(full.status.method, "", "full ping {k}");
            assert!(full.status.covariance_scale.is_nan() && full.status.score_rms.is_nan());
        }
        let mut partial: [Option<f64>; 4] = beams(40);
        partial[0] = None;
        partial[1] = None;
        let o = c.on_input(Ok(DvlSample::new(40.0, partial)), &hdr(40.0));
        let live = o.step.as_ref().and_then(|s| s.live).expect("a live choice on a partial ping");
        // no models: the prior is the plain hold, scored on 40 full pings
        assert_eq!(o.status.method, "hold");
        assert_eq!(o.status.method, live.method.name());
        assert_eq!(o.status.covariance_scale, live.covariance_scale);
        assert!(o.status.score_evidence > 30.0, "{}", o.status.score_evidence);
        assert!(o.status.score_rms.is_finite() && o.status.score_rms == o.status.hold_rms, "{o:?}");
    }

    #[test]
    fn no_beams_gives_status_without_twist() {
        let mut c = core(DepthSource::None);
        let o = c.on_input(Ok(DvlSample::new(1.0, [None; 4])), &hdr(1.0));
        assert!(o.twist.is_none());
        assert_eq!(o.status.state, GapFillStatus::STATE_WITHHELD);
        assert!(o.status.reason.contains("no_beams"), "{}", o.status.reason);
    }

    #[test]
    fn duplicates_and_backwards_are_counted_and_reported() {
        let mut c = core(DepthSource::None);
        let s = |t| DvlSample::new(t, [Some(0.5), Some(0.1), Some(-0.4), Some(0.2)]);
        c.on_input(Ok(s(10.0)), &hdr(10.0));
        let dup = c.on_input(Ok(s(10.0)), &hdr(10.0));
        assert!(dup.twist.is_none() && dup.status.reason.contains("duplicate"));
        let back = c.on_input(Ok(s(5.0)), &hdr(5.0));
        assert!(back.twist.is_some());
        assert!(back.status.reason.contains("backwards"));
        assert_eq!(c.counters().backwards_resets, 1);
        assert_eq!(c.counters().duplicates, 1);
        let d = c.diagnostics(Some(0.0));
        assert!(d.status[0].message.contains("backwards"), "{}", d.status[0].message);
    }

    #[test]
    fn depth_is_used_only_when_fresh_by_header_stamp() {
        let mut c = core(DepthSource::FluidPressure);
        c.on_depth(100.0, Some(12.0));
        let s = |t| DvlSample::new(t, [Some(0.5), Some(0.1), Some(-0.4), Some(0.2)]);
        c.on_input(Ok(s(101.0)), &hdr(101.0));
        assert_eq!(c.counters().depth_stale, 0);
        c.on_input(Ok(s(103.5)), &hdr(103.5));
        assert_eq!(c.counters().depth_stale, 1);
        assert_eq!(c.diagnostics(Some(0.0)).status[0].level, level::WARN);
    }

    #[test]
    fn wrong_geometry_warns_wrong_preset() {
        let mut c = core(DepthSource::None);
        // beams 1 and 2 swapped relative to the configured order (a tilt error alone
        // cannot show: opposite-beam sums do not depend on the tilt)
        let g = dvl_gapfill_core::geometry::BeamGeometry::new(dvl_gapfill_core::geometry::GeometryConfig::missbeamnet()).unwrap();
        for k in 0..20 {
            let mut b = g.beams_from_velocity(&nalgebra::Vector3::new(1.5, 0.2, 0.3));
            b.swap(0, 1);
            c.on_input(Ok(DvlSample::new(k as f64, b.map(Some))), &hdr(k as f64));
        }
        let d = c.diagnostics(Some(0.0));
        assert!(d.status[0].message.contains("wrong preset"), "{}", d.status[0].message);
        assert_eq!(d.status[0].level, level::WARN);
    }
}
