//! The replay loop: bag messages → [`NodeCore`] → output messages, scores and summary.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;
use std::time::Instant;

use nalgebra::{Matrix3, Vector3};

use super::mask::{MaskSpec, Masker};
use super::{InputTopicError, ReplayError};
use dvl_gapfill_core::engine::{Engine, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::model::ModelBank;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::diagnostic_msgs::DiagnosticArray;
use dvl_gapfill_msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_msgs::sensor_msgs::FluidPressure;
use dvl_gapfill_msgs::std_msgs::{Float64, Header};
use dvl_gapfill_msgs::{dvl_msgs, encode, marine_acoustic_msgs, RosMessage};
use dvl_gapfill_ros::node::NodeError;
use dvl_gapfill_ros::params::{DepthSource, NodeConfig};
use dvl_gapfill_ros::pipeline::input::Decoded;
use dvl_gapfill_ros::pipeline::{decode_depth, decode_input, load_models, Counters, DepthEvent, NodeCore, Outputs};

use crate::bag::{Bag, BagMessage, McapBagWriter, TopicInfo};
use crate::eval::{Acc, Row};

/// Replay options.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The node configuration (topics, input type, engine, models).
    pub config: NodeConfig,
    /// Beams to hide, and score.
    pub mask: Option<MaskSpec>,
    /// Mask seed.
    pub seed: u64,
    /// Print a progress line on stderr.
    pub progress: bool,
    /// Keep one [`SampleRecord`] per DVL sample (for the report and tests).
    pub keep_records: bool,
    /// Bag name for messages.
    pub bag_name: String,
    /// Copy topics of the input that are the node's own outputs (twist,
    /// status, diagnostics) into the output too; by default they are dropped,
    /// since the output would then hold two streams on each.
    pub keep_output_topics: bool,
}

impl ReplayOptions {
    /// Options for `config` with no mask, no progress, records kept.
    pub fn new(config: NodeConfig) -> Self {
        ReplayOptions {
            config,
            mask: None,
            seed: 1,
            progress: false,
            keep_records: true,
            bag_name: String::new(),
            keep_output_topics: false,
        }
    }
}

/// One DVL sample as replay saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRecord {
    /// Header stamp, s.
    pub stamp: f64,
    /// Beams as they arrived (before the mask); `None` = not valid.
    pub input_beams: [Option<f64>; BEAMS],
    /// Beams the mask hid.
    pub masked: Pattern,
    /// The four-beam solution of the ping (only when it arrived with four beams).
    pub reference: Option<Vector3<f64>>,
    /// What the node produced.
    pub outputs: Outputs,
}

/// An outage episode: consecutive samples with fewer than three measured beams.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Episode {
    /// First stamp, s.
    pub start: f64,
    /// Duration to the next ≥ 3-beam sample (or the last sample), s.
    pub duration_s: f64,
    /// Samples in it.
    pub samples: usize,
}

/// End-of-replay summary.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    /// DVL samples replayed.
    pub samples: usize,
    /// Input messages that did not decode (skipped, counted).
    pub undecodable: usize,
    /// Depth messages.
    pub depth_msgs: usize,
    /// Twists written.
    pub twists: usize,
    /// Samples withheld.
    pub withheld: u64,
    /// Samples rejected.
    pub rejected: u64,
    /// Pattern name → samples (after the mask).
    pub patterns: BTreeMap<String, usize>,
    /// Outage episodes.
    pub episodes: Vec<Episode>,
    /// Hold fallbacks: no model, warm-up, out of envelope, rate mismatch, model failed.
    pub fallbacks: [u64; 5],
    /// Fills whose model input was clamped into the training envelope.
    pub envelope_clamped: u64,
    /// Partial pings per self-scored method (the status message's `method`;
    /// empty when self-scoring is off).
    pub live_methods: BTreeMap<String, u64>,
    /// Partial pings the outage guard filled with the plain hold.
    pub outage_guarded: u64,
    /// First and last DVL stamp, s.
    pub span: Option<(f64, f64)>,
    /// Diagnostics arrays written.
    pub diagnostics: usize,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    /// Input topics that are the node's own outputs and were not copied.
    pub dropped_topics: Vec<String>,
    /// The default method's live self-scores at the end (empty when off).
    pub self_score: Vec<dvl_gapfill_core::calibration::PatternReport>,
    /// The outage covariance scales learnt by the shadow roll-outs at the end (empty when off).
    pub outage_scales: Vec<dvl_gapfill_core::calibration::OutageScaleReport>,
    /// The engine's beam-noise ratio at the end ([`Engine::beam_noise_ratio`](dvl_gapfill_core::engine::Engine::beam_noise_ratio);
    /// with the default method's self-scoring only).
    pub beam_noise_ratio: Option<f64>,
    /// With `--mask`: the beam noise σ measured from the four-beam residuals,
    /// m/s (the reference's noise in the full-state NEES, see [`Row::full_nees`]).
    pub reference_beam_sigma_mps: Option<f64>,
    /// With `--mask`: the full-state NEES per method and missing count.
    pub full_nees: Vec<FullNees>,
}

/// The full-state NEES of one method at one missing-beam count, pooled over
/// its patterns' rows ([`Row::full_nees`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FullNees {
    /// Method name.
    pub method: String,
    /// Missing beams (1–3).
    pub missing: usize,
    /// Mean NEES (dimension 3).
    pub mean: f64,
    /// Share inside the 95 % χ²₃ ellipsoid.
    pub inside95: f64,
    /// Samples.
    pub samples: usize,
}

impl FullNees {
    /// Pools `rows` (weighted by their full-NEES sample counts) per method and
    /// missing count, sorted by method and missing count.
    pub fn pool(rows: &[Row]) -> Vec<FullNees> {
        // the pooling of `train --holdout` and `eval --bag`, on this one replay's rows
        let mut pool = super::pooled::Pool::default();
        pool.add("", rows);
        let mut out: Vec<FullNees> = pool
            .scores()
            .into_iter()
            .filter_map(|s| {
                Some(FullNees {
                    mean: s.full_nees?,
                    inside95: s.full_inside95?,
                    samples: s.full_nees_samples,
                    method: s.method,
                    missing: s.missing,
                })
            })
            .collect();
        out.sort_by(|a, b| (a.method.as_str(), a.missing).cmp(&(b.method.as_str(), b.missing)));
        out
    }
}

impl Summary {
    /// Samples per wall-clock second.
    pub fn throughput(&self) -> f64 {
        self.samples as f64 / self.wall_s.max(1e-9)
    }

    /// The human-readable end summary.
    pub fn text(&self) -> String {
        let mut s = format!(
            "replay: {} samples ({} undecodable), {} twists, {} withheld, {} rejected, {} depth messages, {} diagnostics\n",
            self.samples, self.undecodable, self.twists, self.withheld, self.rejected, self.depth_msgs, self.diagnostics
        );
        let n = self.samples.max(1) as f64;
        let mut pats: Vec<_> = self.patterns.iter().collect();
        pats.sort_by(|a, b| b.1.cmp(a.1));
        s.push_str("patterns: ");
        s.push_str(&pats.iter().map(|(p, c)| format!("{p} {c} ({:.1} %)", 100.0 * **c as f64 / n)).collect::<Vec<_>>().join(", "));
        s.push('\n');
        let total: f64 = self.episodes.iter().map(|e| e.duration_s).sum();
        let longest = self.episodes.iter().map(|e| e.duration_s).fold(0.0, f64::max);
        s.push_str(&format!("outage episodes (< 3 beams): {}, total {:.1} s, longest {:.1} s", self.episodes.len(), total, longest));
        let shown: Vec<String> = self.episodes.iter().take(10).map(|e| format!("{:.1} s @ {:.1}", e.duration_s, e.start)).collect();
        if !shown.is_empty() {
            s.push_str(&format!(" [{}{}]", shown.join(", "), if self.episodes.len() > 10 { ", ..." } else { "" }));
        }
        s.push('\n');
        s.push_str(&format!(
            "fallbacks to hold: no_model {}, warmup {}, out_of_envelope {}, rate_mismatch {}, model_failed {}; model inputs clamped to the envelope: {}\n",
            self.fallbacks[0], self.fallbacks[1], self.fallbacks[2], self.fallbacks[3], self.fallbacks[4], self.envelope_clamped
        ));
        match self.span {
            Some((a, b)) => s.push_str(&format!("time span: {a:.3} .. {b:.3} s ({:.1} s of bag time)\n", b - a)),
            None => s.push_str("time span: (no samples)\n"),
        }
        if let Some(x) = self.beam_noise_ratio {
            s.push_str(&format!("beam variance factor in the covariance (four-beam residuals / configured sigma^2) at the end: {x:.3}\n"));
        }
        if !self.live_methods.is_empty() {
            let used: Vec<String> = self.live_methods.iter().map(|(m, c)| format!("{m} {c}")).collect();
            s.push_str(&format!("self-scored method on partial pings: {} (outage guard: {})\n", used.join(", "), self.outage_guarded));
        }
        if !self.self_score.is_empty() {
            s.push_str("self-scoring (shadow fills on full pings), per pattern at the end:\n");
            for r in &self.self_score {
                s.push_str(&format!("  {:5} {}\n", r.pattern.name(), r.text()));
            }
        }
        if !self.outage_scales.is_empty() {
            s.push_str("outage roll-outs (shadow outages on full pings), covariance scale at the end:\n");
            for r in &self.outage_scales {
                s.push_str(&format!("  {}\n", r.text()));
            }
        }
        if !self.full_nees.is_empty() {
            s.push_str(&format!(
                "full-state NEES vs the four-beam solution (dim 3, reference noise included, beam sigma {} m/s from the four-beam residual; 95 % ellipsoid: 7.815):\n",
                self.reference_beam_sigma_mps.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into())
            ));
            for f in &self.full_nees {
                s.push_str(&format!(
                    "  {:13} {} missing: mean {:.2}, inside {:.1} % ({} samples)\n",
                    f.method,
                    f.missing,
                    f.mean,
                    100.0 * f.inside95,
                    f.samples
                ));
            }
        }
        s.push_str(&format!("throughput: {:.0} samples/s ({:.2} s wall)", self.throughput(), self.wall_s));
        s
    }
}

/// What a replay returns.
#[derive(Debug, Clone, Default)]
pub struct ReplayOutput {
    /// Summary.
    pub summary: Summary,
    /// Score rows (eval schema) when a mask was given.
    pub rows: Vec<Row>,
    /// Per-sample records (when `keep_records`).
    pub records: Vec<SampleRecord>,
}

/// A topic name as the bag stores it: absolute, relative names resolved in `namespace`.
pub fn resolve_topic(topic: &str, namespace: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        let ns = namespace.trim_end_matches('/');
        format!("{ns}/{topic}")
    }
}

/// An empty bag with one `DvlBeams` topic (schema embedded), room for `capacity` messages.
fn dvl_beams_bag(topic: &str, capacity: usize) -> Bag {
    Bag {
        topics: vec![TopicInfo {
            name: topic.to_string(),
            type_name: DvlBeams::ROS_TYPE.into(),
            serialization_format: "cdr".into(),
            schema: Some(dvl_gapfill_msgs::schema_text::<DvlBeams>()),
            offered_qos_profiles: String::new(),
        }],
        messages: Vec::with_capacity(capacity),
    }
}

/// A MissBeamNet CSV as a bag: `DvlBeams` on `topic` at 1 Hz, stamps `k·1 s`.
pub fn csv_bag(path: &Path, topic: &str) -> Result<Bag, ReplayError> {
    let rows = crate::data::load_csv(path)?;
    let mut bag = dvl_beams_bag(topic, rows.len());
    for (k, r) in rows.iter().enumerate() {
        let m = DvlBeams {
            header: Header { stamp: Time { sec: k as i32, nanosec: 0 }, frame_id: "dvl_link".into() },
            velocity: r.beams,
            valid: [true; BEAMS],
            range: [f64::NAN; BEAMS],
            velocity_variance: [0.0; BEAMS],
            altitude: r.altitude,
        };
        let data = encode(&m).map_err(|source| ReplayError::Encode { what: "DvlBeams from CSV", source })?;
        bag.messages.push(BagMessage { topic: 0, log_time_ns: k as u64 * 1_000_000_000, data });
    }
    Ok(bag)
}

/// Where the replayed topics are in the bag.
struct Topics {
    input: usize,
    depth: Option<usize>,
    input_name: String,
    /// Topics of the bag that are the node's own outputs (twist, status, diagnostics).
    outputs: Vec<usize>,
}

/// The configured input topic of `cfg` in `bag`: its index and resolved name,
/// checked to have the configured input type (replay and training read
/// recordings through this one lookup).
pub fn input_topic(bag: &Bag, cfg: &NodeConfig) -> Result<(usize, String), InputTopicError> {
    let name = resolve_topic(&cfg.input_topic, &cfg.namespace);
    let index = bag.require_topic(&name)?;
    let found = &bag.topics[index].type_name;
    if !cfg.input_type.matches_type_name(found) {
        return Err(InputTopicError::WrongType { topic: name, found: found.clone(), expected: cfg.input_type.ros_name().into() });
    }
    Ok((index, name))
}

fn find_topics(bag: &Bag, o: &ReplayOptions) -> Result<Topics, ReplayError> {
    let cfg = &o.config;
    let ns = &cfg.namespace;
    let (input, input_name) = input_topic(bag, cfg).map_err(|source| ReplayError::Input { bag: o.bag_name.clone(), source })?;
    let depth = match cfg.depth.source {
        DepthSource::None => None,
        _ => bag.topic_index(&resolve_topic(&cfg.depth.topic, ns)),
    };
    let outputs = output_topics(cfg).iter().filter_map(|t| bag.topic_index(t)).collect();
    Ok(Topics { input, depth, input_name, outputs })
}

/// The node's output topics (twist, status, diagnostics), resolved.
pub fn output_topics(cfg: &NodeConfig) -> [String; 3] {
    let ns = &cfg.namespace;
    [resolve_topic(&cfg.twist_topic, ns), resolve_topic(&cfg.status_topic, ns), resolve_topic(&cfg.diagnostics_topic, ns)]
}

/// Channels of the output MCAP: the copied input topics, then twist, status, diagnostics.
struct OutChannels {
    copy: Vec<Option<u16>>,
    twist: u16,
    status: u16,
    diagnostics: u16,
}

fn open_channels<W: Write + Seek>(
    w: &mut McapBagWriter<W>,
    bag: &Bag,
    topics: &Topics,
    o: &ReplayOptions,
) -> Result<OutChannels, ReplayError> {
    let mut copy = vec![None; bag.topics.len()];
    for (i, t) in bag.topics.iter().enumerate() {
        if topics.outputs.contains(&i) && !o.keep_output_topics {
            continue;
        }
        let schema = t.schema.clone().or_else(|| known_schema(&t.type_name)).unwrap_or_default();
        let ty = if t.type_name.contains("/msg/") || t.type_name.is_empty() {
            t.type_name.clone()
        } else {
            t.type_name.replacen('/', "/msg/", 1)
        };
        copy[i] = Some(w.add_topic(&t.name, &ty, &schema, &t.offered_qos_profiles)?);
    }
    let [twist, status, diagnostics] = output_topics(&o.config);
    Ok(OutChannels {
        copy,
        twist: w.add_typed_topic::<TwistWithCovarianceStamped>(&twist)?,
        status: w.add_typed_topic::<GapFillStatus>(&status)?,
        diagnostics: w.add_typed_topic::<DiagnosticArray>(&diagnostics)?,
    })
}

/// The other methods run on the same (masked) pings, and the score sums.
///
/// # Full-state NEES
/// Besides the errors, every fill with a covariance is scored by its
/// full-state NEES against the ping's four-beam solution, reference noise
/// included: `e = v_out − v_ref`, `S = C_out + C_ref`, `NEES = eᵀS⁻¹e`
/// (dimension 3; inside the 95 % ellipsoid when ≤ χ²₃(0.95) = 7.815).
/// `C_out` is the covariance the node published; `C_ref = σ̂²(AᵀA)⁻¹` is the
/// covariance of the reference, the unweighted four-beam least-squares
/// solution, with `σ̂²` the beam noise variance measured on the same
/// recording: the mean, over every ping that arrived with four beams, of the
/// unit-weight residual `Σᵢ rᵢ²` of that solution (one degree of freedom, so
/// its mean is `σ²` for white beam noise of equal σ). It is measured from the
/// data, not taken from the engine's `beam_sigma_mps`, so a wrong configured
/// σ shows in the score instead of cancelling; it sees only the noise along
/// the redundant direction (beam errors that the geometry cannot see are common
/// to fill and reference). The values are computed at the end, when `σ̂²` is
/// known.
///
/// Fill and reference share the measured beams, so `e` is not independent of
/// the reference's noise and `S` is not its covariance: even for a consistent
/// `C_out` the mean is `tr(S⁻¹ Cov e)`, below 3 (for 1 and 2 missing beams far
/// below: the measured directions of `e` only carry the four-beam residual).
struct Scorer {
    primary: Method,
    extra: Vec<(Method, NodeCore)>,
    acc: BTreeMap<(Method, Pattern), Acc>,
    geometry: BeamGeometry,
    /// Fills awaiting `C_ref`: (method, pattern, `v_out − v_ref`, `C_out`).
    pending: Vec<(Method, Pattern, Vector3<f64>, Matrix3<f64>)>,
    /// Σ over four-beam pings of the unit-weight residual Σᵢ rᵢ², and their count.
    residual_ss: f64,
    residual_n: usize,
}

impl Scorer {
    fn new(cfg: &NodeConfig, bank: &ModelBank, geometry: BeamGeometry) -> Result<Self, ReplayError> {
        let mut extra = Vec::new();
        for m in Method::ALL.into_iter().filter(|&m| m != cfg.engine.method) {
            let mut c = cfg.clone();
            c.engine.method = m;
            let engine = Engine::new(c.engine.clone(), bank.clone()).map_err(NodeError::from)?;
            extra.push((m, NodeCore::new(engine, c)));
        }
        Ok(Scorer {
            primary: cfg.engine.method,
            extra,
            acc: BTreeMap::new(),
            geometry,
            pending: Vec::new(),
            residual_ss: 0.0,
            residual_n: 0,
        })
    }

    fn on_depth(&mut self, event: DepthEvent) {
        for (_, c) in self.extra.iter_mut() {
            c.on_depth_event(event);
        }
    }

    /// Runs the other methods on `sample` and scores every method's fill of
    /// the hidden beams against the ping's four-beam truth.
    fn on_sample(&mut self, primary: &Outputs, sample: &Decoded, truth: Option<(&[f64; BEAMS], Vector3<f64>)>, masked: Pattern) {
        if let Some((beams, reference)) = truth {
            let ss: f64 = (0..BEAMS).map(|i| (beams[i] - self.geometry.row(i).dot(&reference)).powi(2)).sum();
            if ss.is_finite() {
                self.residual_ss += ss;
                self.residual_n += 1;
            }
        }
        let scored = truth.filter(|_| masked.is_partial());
        if let Some((beams, reference)) = scored {
            self.add_score(self.primary, masked, primary, beams, &reference);
        }
        for j in 0..self.extra.len() {
            let (m, c) = &mut self.extra[j];
            let m = *m;
            let out = c.on_input(sample.sample.clone(), &sample.header);
            if let Some((beams, reference)) = scored {
                self.add_score(m, masked, &out, beams, &reference);
            }
        }
    }

    /// Scores one fill; its full-state NEES waits for `C_ref` ([`Scorer::rows`]).
    fn add_score(&mut self, m: Method, p: Pattern, o: &Outputs, truth_beams: &[f64; BEAMS], reference: &Vector3<f64>) {
        let Some(step) = &o.step else { return };
        self.acc.entry((m, p)).or_default().add(&step.beams, truth_beams, p, step.velocity, reference, None);
        if let (Some(v), Some(c)) = (step.velocity, step.covariance) {
            self.pending.push((m, p, v - reference, c));
        }
    }

    /// The beam noise variance measured from the four-beam residuals (`None`
    /// before any four-beam ping).
    fn beam_variance(&self) -> Option<f64> {
        (self.residual_n > 0).then(|| self.residual_ss / self.residual_n as f64)
    }

    fn rows(mut self, outage_s: f64) -> Vec<Row> {
        let ata = self.geometry.normal_matrix(Pattern::ALL_MEASURED, &[1.0; BEAMS]).try_inverse();
        if let (Some(s2), Some(ata)) = (self.beam_variance(), ata) {
            let c_ref = ata * s2;
            for (m, p, e, c_out) in std::mem::take(&mut self.pending) {
                let x = (c_out + c_ref).try_inverse().map_or(f64::INFINITY, |si| (e.transpose() * si * e)[(0, 0)]);
                self.acc.entry((m, p)).or_default().add_full_nees(x);
            }
        }
        self.acc.into_iter().map(|((m, p), a)| a.row(m, p, outage_s)).collect()
    }
}

impl Summary {
    /// Counts one replayed sample (pattern, span, outage episodes, twists).
    fn on_sample(&mut self, stamp: f64, outputs: &Outputs, episode: &mut Option<Episode>) {
        *self.patterns.entry(outputs.status.pattern.clone()).or_default() += 1;
        self.span = Some(match self.span {
            Some((a, b)) => (a.min(stamp), b.max(stamp)),
            None => (stamp, stamp),
        });
        let measured = outputs.step.as_ref().map(|st| st.pattern.measured_count()).unwrap_or(0);
        if measured < 3 {
            match episode.as_mut() {
                Some(e) => {
                    e.samples += 1;
                    e.duration_s = stamp - e.start;
                }
                None => *episode = Some(Episode { start: stamp, duration_s: 0.0, samples: 1 }),
            }
        } else if let Some(mut e) = episode.take() {
            e.duration_s = stamp - e.start;
            self.episodes.push(e);
        }
        if outputs.twist.is_some() {
            self.twists += 1;
        }
        if !outputs.status.method.is_empty() {
            *self.live_methods.entry(outputs.status.method.clone()).or_default() += 1;
            self.outage_guarded += u64::from(outputs.status.outage_guard);
        }
    }

    /// Takes the node's end counters.
    fn finish(&mut self, c: &Counters, episode: Option<Episode>, wall_s: f64) {
        self.episodes.extend(episode);
        self.withheld = c.withheld;
        self.rejected = c.rejected;
        self.fallbacks =
            [c.fallback_no_model, c.fallback_warmup, c.fallback_out_of_envelope, c.fallback_rate_mismatch, c.fallback_model_failed];
        self.envelope_clamped = c.model_envelope_clamped;
        self.wall_s = wall_s;
    }
}

/// A ping as it arrived and as the node sees it after the mask.
struct MaskedPing {
    input_beams: [Option<f64>; BEAMS],
    full_beams: [f64; BEAMS],
    reference: Option<Vector3<f64>>,
    masked: Pattern,
    decoded: Decoded,
}

fn mask_ping(decoded: Decoded, geometry: &BeamGeometry, masker: Option<&mut Masker>) -> MaskedPing {
    let Decoded { sample, header, device_velocity_mps } = decoded;
    let input_beams = sample.as_ref().map(|x| x.beams).unwrap_or([None; BEAMS]);
    let full = input_beams.iter().all(|b| b.is_some());
    let full_beams = input_beams.map(|b| b.unwrap_or(f64::NAN));
    let reference = full.then(|| geometry.solve_all(&full_beams));
    let masked = match (masker, full) {
        (Some(m), true) => m.pattern_at(header.stamp.to_secs_f64()),
        _ => Pattern::ALL_MEASURED,
    };
    let sample = sample.map(|x| x.masked(masked));
    MaskedPing { input_beams, full_beams, reference, masked, decoded: Decoded { sample, header, device_velocity_mps } }
}

/// Writes one sample's outputs (and `/diagnostics` every `period_s` of bag time).
fn write_outputs<W: Write + Seek>(
    w: &mut McapBagWriter<W>,
    ch: &OutChannels,
    log_time_ns: u64,
    outputs: &Outputs,
    diagnostics: Option<&DiagnosticArray>,
) -> Result<(), ReplayError> {
    let enc = |what: &'static str| move |source| ReplayError::Encode { what, source };
    if let Some(t) = &outputs.twist {
        w.write(ch.twist, log_time_ns, &encode(t).map_err(enc("twist"))?)?;
    }
    w.write(ch.status, log_time_ns, &encode(&outputs.status).map_err(enc("status"))?)?;
    if let Some(d) = diagnostics {
        w.write(ch.diagnostics, log_time_ns, &encode(d).map_err(enc("diagnostics"))?)?;
    }
    Ok(())
}

/// A progress line on stderr at most every 200 ms.
struct Progress {
    on: bool,
    total: usize,
    last: Instant,
}

impl Progress {
    fn tick(&mut self, k: usize) {
        if self.on && (self.last.elapsed().as_millis() >= 200 || k + 1 == self.total) {
            self.last = Instant::now();
            eprint!("\rreplay: {:>5.1} % ({}/{} messages)", 100.0 * (k + 1) as f64 / self.total.max(1) as f64, k + 1, self.total);
            if k + 1 == self.total {
                eprintln!();
            }
        }
    }
}

/// Replays `bag` through [`NodeCore`], writing inputs and outputs to `out` when given.
pub fn replay<W: Write + Seek>(bag: &Bag, mut out: Option<&mut McapBagWriter<W>>, o: &ReplayOptions) -> Result<ReplayOutput, ReplayError> {
    let cfg = &o.config;
    let topics = find_topics(bag, o)?;
    // one bank for the node and the scorer's other methods: its problems are logged once
    let bank = load_models(cfg);
    let mut core = NodeCore::new(Engine::new(cfg.engine.clone(), bank.clone()).map_err(NodeError::from)?, cfg.clone());
    let geometry = BeamGeometry::new(cfg.engine.geometry.clone()).map_err(|e| NodeError::Engine(e.into()))?;
    let mut masker = o.mask.clone().map(|m| Masker::new(m, o.seed));
    let mut scorer = o.mask.as_ref().map(|_| Scorer::new(cfg, &bank, geometry.clone())).transpose()?;
    let channels = out.as_deref_mut().map(|w| open_channels(w, bag, &topics, o)).transpose()?;
    let mut res = ReplayOutput::default();
    res.summary.dropped_topics = dropped_topics(bag, &topics, o);
    let period = cfg.diagnostics_period_s.max(1e-3);
    let (mut last_diag, mut episode): (Option<f64>, Option<Episode>) = (None, None);
    let t0 = Instant::now();
    let mut progress = Progress { on: o.progress, total: bag.messages.len(), last: Instant::now() };
    for (k, msg) in bag.messages.iter().enumerate() {
        if let (Some(w), Some(ch)) = (out.as_deref_mut(), channels.as_ref().and_then(|c| c.copy[msg.topic])) {
            w.write(ch, msg.log_time_ns, &msg.data)?;
        }
        progress.tick(k);
        if Some(msg.topic) == topics.depth {
            res.summary.depth_msgs += 1;
            if let Some(event) = decode_depth(&cfg.depth, &msg.data) {
                core.on_depth_event(event);
                scorer.iter_mut().for_each(|s| s.on_depth(event));
            }
            continue;
        }
        if msg.topic != topics.input {
            continue;
        }
        let decoded = match decode_input(cfg.input_type, &msg.data) {
            Ok(d) => d,
            Err(why) => {
                res.summary.undecodable += 1;
                log::warn!("{}: message {k} on {} does not decode: {why}", o.bag_name, topics.input_name);
                continue;
            }
        };
        res.summary.samples += 1;
        let ping = mask_ping(decoded, &geometry, masker.as_mut());
        let outputs = core.on_decoded(ping.decoded.clone());
        if let Some(sc) = scorer.as_mut() {
            sc.on_sample(&outputs, &ping.decoded, ping.reference.map(|r| (&ping.full_beams, r)), ping.masked);
        }
        let stamp = ping.decoded.header.stamp.to_secs_f64();
        res.summary.on_sample(stamp, &outputs, &mut episode);
        if let (Some(w), Some(ch)) = (out.as_deref_mut(), channels.as_ref()) {
            let due = last_diag.is_none_or(|t| stamp - t >= period || stamp < t);
            let diagnostics = due.then(|| {
                last_diag = Some(stamp);
                res.summary.diagnostics += 1;
                core.diagnostics(Some(0.0))
            });
            write_outputs(w, ch, msg.log_time_ns, &outputs, diagnostics.as_ref())?;
        }
        if o.keep_records {
            res.records.push(SampleRecord {
                stamp,
                input_beams: ping.input_beams,
                masked: ping.masked,
                reference: ping.reference,
                outputs,
            });
        }
    }
    res.summary.finish(core.counters(), episode.take(), t0.elapsed().as_secs_f64());
    if core.engine().self_scoring() {
        res.summary.self_score = core.engine().self_score();
        res.summary.outage_scales = core.engine().outage_scales();
        res.summary.beam_noise_ratio = Some(core.engine().beam_noise_ratio());
    }
    if let Some(sc) = scorer {
        res.summary.reference_beam_sigma_mps = sc.beam_variance().map(f64::sqrt);
        res.rows = sc.rows(o.mask.as_ref().map(MaskSpec::outage_s).unwrap_or(0.0));
        res.summary.full_nees = FullNees::pool(&res.rows);
    }
    Ok(res)
}

/// The node's output topics found in the input bag and not copied (unless kept).
fn dropped_topics(bag: &Bag, topics: &Topics, o: &ReplayOptions) -> Vec<String> {
    if o.keep_output_topics {
        return Vec::new();
    }
    topics.outputs.iter().map(|&i| bag.topics[i].name.clone()).collect()
}

/// Schema text for the types this crate defines, by ROS name (`pkg/msg/Name` or `pkg/Name`).
fn known_schema(type_name: &str) -> Option<String> {
    use dvl_gapfill_msgs::schema_text;
    let n = type_name.replace("/msg/", "/");
    let m = |t: &str| t.replace("/msg/", "/") == n;
    if m(DvlBeams::ROS_TYPE) {
        Some(schema_text::<DvlBeams>())
    } else if m(marine_acoustic_msgs::Dvl::ROS_TYPE) {
        Some(schema_text::<marine_acoustic_msgs::Dvl>())
    } else if m(dvl_msgs::Dvl::ROS_TYPE) {
        Some(schema_text::<dvl_msgs::Dvl>())
    } else if m(FluidPressure::ROS_TYPE) {
        Some(schema_text::<FluidPressure>())
    } else if m(Float64::ROS_TYPE) {
        Some(schema_text::<Float64>())
    } else {
        None
    }
}

/// Simulated pings as an input bag: `DvlBeams` on `topic`, receive time = header stamp.
pub fn pings_bag(pings: &[dvl_gapfill_core::sim::SimPing], topic: &str) -> Result<Bag, ReplayError> {
    let mut bag = dvl_beams_bag(topic, pings.len());
    for p in pings {
        let m = dvl_gapfill_ros::fake::dvl_beams(p, "dvl_link");
        let t = &m.header.stamp;
        let log_time_ns = u64::try_from(t.sec).unwrap_or(0) * 1_000_000_000 + u64::from(t.nanosec);
        let data = encode(&m).map_err(|source| ReplayError::Encode { what: "simulated DvlBeams", source })?;
        bag.messages.push(BagMessage { topic: 0, log_time_ns, data });
    }
    Ok(bag)
}
