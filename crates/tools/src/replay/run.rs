//! The replay loop: bag messages → [`NodeCore`] → output messages, scores and summary.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;

use super::mask::{MaskSpec, Masker};
use super::ReplayError;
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
    /// Hold fallbacks: no model, warm-up, out of envelope, rate mismatch.
    pub fallbacks: [u64; 4],
    /// First and last DVL stamp, s.
    pub span: Option<(f64, f64)>,
    /// Diagnostics arrays written.
    pub diagnostics: usize,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    /// Input topics that are the node's own outputs and were not copied.
    pub dropped_topics: Vec<String>,
    /// The default method's live self-scores at the end (empty when off).
    pub self_score: Vec<dvl_gapfill_core::self_score::PatternReport>,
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
            "fallbacks to hold: no_model {}, warmup {}, out_of_envelope {}, rate_mismatch {}\n",
            self.fallbacks[0], self.fallbacks[1], self.fallbacks[2], self.fallbacks[3]
        ));
        match self.span {
            Some((a, b)) => s.push_str(&format!("time span: {a:.3} .. {b:.3} s ({:.1} s of bag time)\n", b - a)),
            None => s.push_str("time span: (no samples)\n"),
        }
        if !self.self_score.is_empty() {
            s.push_str("self-scoring (shadow fills on full pings), per pattern at the end:\n");
            for r in &self.self_score {
                s.push_str(&format!("  {:5} {}\n", r.pattern.name(), r.text()));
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

fn find_topics(bag: &Bag, o: &ReplayOptions) -> Result<Topics, ReplayError> {
    let cfg = &o.config;
    let ns = &cfg.namespace;
    let input_name = resolve_topic(&cfg.input_topic, ns);
    let input = bag.require_topic(&input_name).map_err(|source| ReplayError::NoInputTopic { bag: o.bag_name.clone(), source })?;
    let found = &bag.topics[input].type_name;
    if !cfg.input_type.matches_type_name(found) {
        return Err(ReplayError::WrongType {
            bag: o.bag_name.clone(),
            topic: input_name,
            found: found.clone(),
            expected: cfg.input_type.ros_name().into(),
        });
    }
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
struct Scorer {
    primary: Method,
    extra: Vec<(Method, NodeCore)>,
    acc: BTreeMap<(Method, Pattern), Acc>,
}

impl Scorer {
    fn new(cfg: &NodeConfig, bank: &ModelBank) -> Result<Self, ReplayError> {
        let mut extra = Vec::new();
        for m in Method::ALL.into_iter().filter(|&m| m != cfg.engine.method) {
            let mut c = cfg.clone();
            c.engine.method = m;
            let engine = Engine::new(c.engine.clone(), bank.clone()).map_err(NodeError::from)?;
            extra.push((m, NodeCore::new(engine, c)));
        }
        Ok(Scorer { primary: cfg.engine.method, extra, acc: BTreeMap::new() })
    }

    fn on_depth(&mut self, event: DepthEvent) {
        for (_, c) in self.extra.iter_mut() {
            c.on_depth_event(event);
        }
    }

    /// Runs the other methods on `sample` and scores every method's fill of
    /// the hidden beams against the ping's four-beam truth.
    fn on_sample(&mut self, primary: &Outputs, sample: &Decoded, truth: Option<(&[f64; BEAMS], Vector3<f64>)>, masked: Pattern) {
        let scored = truth.filter(|_| masked.is_partial());
        if let Some((beams, reference)) = scored {
            add_score(&mut self.acc, self.primary, masked, primary, beams, &reference);
        }
        for (m, c) in self.extra.iter_mut() {
            let out = c.on_input(sample.sample.clone(), &sample.header);
            if let Some((beams, reference)) = scored {
                add_score(&mut self.acc, *m, masked, &out, beams, &reference);
            }
        }
    }

    fn rows(self, outage_s: f64) -> Vec<Row> {
        self.acc.into_iter().map(|((m, p), a)| a.row(m, p, outage_s)).collect()
    }
}

fn add_score(
    acc: &mut BTreeMap<(Method, Pattern), Acc>,
    m: Method,
    p: Pattern,
    o: &Outputs,
    truth_beams: &[f64; BEAMS],
    reference: &Vector3<f64>,
) {
    let Some(step) = &o.step else { return };
    acc.entry((m, p)).or_default().add(&step.beams, truth_beams, p, step.velocity, reference, None);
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
    }

    /// Takes the node's end counters.
    fn finish(&mut self, c: &Counters, episode: Option<Episode>, wall_s: f64) {
        self.episodes.extend(episode);
        self.withheld = c.withheld;
        self.rejected = c.rejected;
        self.fallbacks = [c.fallback_no_model, c.fallback_warmup, c.fallback_out_of_envelope, c.fallback_rate_mismatch];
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
    let mut scorer = o.mask.as_ref().map(|_| Scorer::new(cfg, &bank)).transpose()?;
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
    if cfg.engine.method == Method::Model && cfg.engine.self_score.tau_s > 0.0 {
        res.summary.self_score = core.engine().self_score();
    }
    if let Some(sc) = scorer {
        res.rows = sc.rows(o.mask.as_ref().map(MaskSpec::outage_s).unwrap_or(0.0));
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
