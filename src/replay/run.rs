//! The replay loop: bag messages → [`NodeCore`] → output messages, scores and summary.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;

use super::mask::{MaskSpec, Masker};
use super::ReplayError;
use crate::bag::{Bag, BagMessage, McapBagWriter, TopicInfo};
use crate::engine::{DvlSample, Method};
use crate::eval::{Acc, Row};
use crate::geometry::{BeamGeometry, BEAMS};
use crate::msgs::builtin_interfaces::Time;
use crate::msgs::diagnostic_msgs::DiagnosticArray;
use crate::msgs::dvl_gapfill_msgs::{DvlBeams, GapFillStatus};
use crate::msgs::geometry_msgs::TwistWithCovarianceStamped;
use crate::msgs::sensor_msgs::FluidPressure;
use crate::msgs::std_msgs::{Float64, Header};
use crate::msgs::{convert, decode, dvl_msgs, encode, marine_acoustic_msgs, RosMessage};
use crate::node::{build_engine, NodeCore, Outputs};
use crate::params::{DepthSource, InputType, NodeConfig};
use crate::pattern::Pattern;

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
}

impl ReplayOptions {
    /// Options for `config` with no mask, no progress, records kept.
    pub fn new(config: NodeConfig) -> Self {
        ReplayOptions { config, mask: None, seed: 1, progress: false, keep_records: true, bag_name: String::new() }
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
    /// Hold fallbacks: no model, warm-up, out of envelope.
    pub fallbacks: [u64; 3],
    /// First and last DVL stamp, s.
    pub span: Option<(f64, f64)>,
    /// Diagnostics arrays written.
    pub diagnostics: usize,
    /// Wall time of the loop, s.
    pub wall_s: f64,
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
            "fallbacks to hold: no_model {}, warmup {}, out_of_envelope {}\n",
            self.fallbacks[0], self.fallbacks[1], self.fallbacks[2]
        ));
        match self.span {
            Some((a, b)) => s.push_str(&format!("time span: {a:.3} .. {b:.3} s ({:.1} s of bag time)\n", b - a)),
            None => s.push_str("time span: (no samples)\n"),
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
            schema: Some(crate::msgs::schema_text::<DvlBeams>()),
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

type Decoded = (Result<DvlSample, String>, Header);

fn decode_input(ty: InputType, data: &[u8]) -> Result<Decoded, String> {
    match ty {
        InputType::DvlBeams => {
            let m: DvlBeams = decode(data).map_err(|e| e.to_string())?;
            Ok((Ok(convert::from_dvl_beams(&m)), m.header))
        }
        InputType::MarineAcousticDvl => {
            let m: marine_acoustic_msgs::Dvl = decode(data).map_err(|e| e.to_string())?;
            Ok((Ok(convert::from_marine_dvl(&m)), m.header))
        }
        InputType::WaterLinkedDvl => {
            let m: dvl_msgs::Dvl = decode(data).map_err(|e| e.to_string())?;
            Ok((convert::from_waterlinked_dvl(&m).map_err(|e| e.to_string()), m.header))
        }
    }
}

/// Types the bag may name for an input type (rosbag2 writes `pkg/msg/Name`).
fn type_matches(ty: InputType, found: &str) -> bool {
    found.is_empty() || found == ty.ros_name() || found.replace("/msg/", "/") == ty.ros_name().replace("/msg/", "/")
}

struct Scorer {
    extra: Vec<(Method, NodeCore)>,
    acc: BTreeMap<(Method, Pattern), Acc>,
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

/// Replays `bag` through [`NodeCore`], writing inputs and outputs to `out` when given.
pub fn replay<W: Write + Seek>(bag: &Bag, mut out: Option<&mut McapBagWriter<W>>, o: &ReplayOptions) -> Result<ReplayOutput, ReplayError> {
    let cfg = &o.config;
    let ns = &cfg.namespace;
    let input_topic = resolve_topic(&cfg.input_topic, ns);
    let in_idx = bag.topic_index(&input_topic).ok_or_else(|| ReplayError::NoInputTopic {
        bag: o.bag_name.clone(),
        topic: input_topic.clone(),
        available: bag.topics.iter().map(|t| format!("{} ({})", t.name, t.type_name)).collect::<Vec<_>>().join(", "),
    })?;
    let found = &bag.topics[in_idx].type_name;
    if !type_matches(cfg.input_type, found) {
        return Err(ReplayError::WrongType {
            bag: o.bag_name.clone(),
            topic: input_topic,
            found: found.clone(),
            expected: cfg.input_type.ros_name().into(),
        });
    }
    let depth_idx = match cfg.depth.source {
        DepthSource::None => None,
        _ => bag.topic_index(&resolve_topic(&cfg.depth.topic, ns)),
    };
    let mut core = NodeCore::new(build_engine(cfg)?, cfg.clone());
    let geometry =
        BeamGeometry::new(cfg.engine.geometry.clone()).map_err(|e| ReplayError::Node(crate::node::NodeError::Engine(e.into())))?;
    let mut masker = o.mask.clone().map(|m| Masker::new(m, o.seed));
    let mut scorer = match &o.mask {
        Some(_) => {
            let mut extra = Vec::new();
            for m in [Method::Hold, Method::AdaptiveHold, Method::Average, Method::VirtualBeam, Method::Model] {
                if m == cfg.engine.method {
                    continue;
                }
                let mut c = cfg.clone();
                c.engine.method = m;
                extra.push((m, NodeCore::new(build_engine(&c)?, c)));
            }
            Some(Scorer { extra, acc: BTreeMap::new() })
        }
        None => None,
    };

    // output channels: inputs copied, then twist, status, diagnostics
    let mut copy_ch: Vec<Option<u16>> = vec![None; bag.topics.len()];
    let mut out_ch = None;
    if let Some(w) = out.as_deref_mut() {
        for (i, t) in bag.topics.iter().enumerate() {
            let schema = t.schema.clone().or_else(|| known_schema(&t.type_name)).unwrap_or_default();
            let ty = if t.type_name.contains("/msg/") || t.type_name.is_empty() {
                t.type_name.clone()
            } else {
                t.type_name.replacen('/', "/msg/", 1)
            };
            copy_ch[i] = Some(w.add_topic(&t.name, &ty, &schema, &t.offered_qos_profiles)?);
        }
        out_ch = Some((
            w.add_typed_topic::<TwistWithCovarianceStamped>(&resolve_topic(&cfg.twist_topic, ns))?,
            w.add_typed_topic::<GapFillStatus>(&resolve_topic(&cfg.status_topic, ns))?,
            w.add_typed_topic::<DiagnosticArray>(&resolve_topic(&cfg.diagnostics_topic, ns))?,
        ));
    }

    let mut res = ReplayOutput::default();
    let s = &mut res.summary;
    let period = cfg.diagnostics_period_s.max(1e-3);
    let mut last_diag: Option<f64> = None;
    let mut episode: Option<Episode> = None;
    let t0 = Instant::now();
    let total = bag.messages.len();
    let mut last_progress = Instant::now();
    for (k, msg) in bag.messages.iter().enumerate() {
        if let (Some(w), Some(ch)) = (out.as_deref_mut(), copy_ch[msg.topic]) {
            w.write(ch, msg.log_time_ns, &msg.data)?;
        }
        if o.progress && (last_progress.elapsed().as_millis() >= 200 || k + 1 == total) {
            last_progress = Instant::now();
            eprint!("\rreplay: {:>5.1} % ({}/{} messages)", 100.0 * (k + 1) as f64 / total.max(1) as f64, k + 1, total);
            if k + 1 == total {
                eprintln!();
            }
        }
        if Some(msg.topic) == depth_idx {
            s.depth_msgs += 1;
            on_depth(&mut core, cfg, &msg.data);
            if let Some(sc) = scorer.as_mut() {
                for (_, c) in sc.extra.iter_mut() {
                    on_depth(c, cfg, &msg.data);
                }
            }
            continue;
        }
        if msg.topic != in_idx {
            continue;
        }
        let (sample, header) = match decode_input(cfg.input_type, &msg.data) {
            Ok(d) => d,
            Err(why) => {
                s.undecodable += 1;
                log::warn!("{}: message {k} on {input_topic} does not decode: {why}", o.bag_name);
                continue;
            }
        };
        s.samples += 1;
        let input_beams = sample.as_ref().map(|x| x.beams).unwrap_or([None; BEAMS]);
        let full = input_beams.iter().all(|b| b.is_some());
        let full_beams = input_beams.map(|b| b.unwrap_or(f64::NAN));
        let reference = full.then(|| geometry.solve_all(&full_beams));
        let masked = match (masker.as_mut(), full) {
            (Some(m), true) => m.pattern_at(header.stamp.to_secs_f64()),
            _ => Pattern::ALL_MEASURED,
        };
        let sample = sample.map(|mut x| {
            for i in masked.missing_beams() {
                x.beams[i] = None;
                x.beam_sigma[i] = None;
            }
            x
        });
        let outputs = core.on_input(sample.clone(), &header);
        if let Some(sc) = scorer.as_mut() {
            if let (Some(r), true) = (reference, masked.is_partial()) {
                add_score(&mut sc.acc, cfg.engine.method, masked, &outputs, &full_beams, &r);
            }
            for (m, c) in sc.extra.iter_mut() {
                let eo = c.on_input(sample.clone(), &header);
                if let (Some(r), true) = (reference, masked.is_partial()) {
                    add_score(&mut sc.acc, *m, masked, &eo, &full_beams, &r);
                }
            }
        }
        // summary
        let stamp = header.stamp.to_secs_f64();
        *s.patterns.entry(outputs.status.pattern.clone()).or_default() += 1;
        s.span = Some(match s.span {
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
                None => episode = Some(Episode { start: stamp, duration_s: 0.0, samples: 1 }),
            }
        } else if let Some(mut e) = episode.take() {
            e.duration_s = stamp - e.start;
            s.episodes.push(e);
        }
        if let (Some(w), Some((tw, st, dg))) = (out.as_deref_mut(), out_ch) {
            if let Some(t) = &outputs.twist {
                w.write(tw, msg.log_time_ns, &encode(t).map_err(|source| ReplayError::Encode { what: "twist", source })?)?;
            }
            w.write(st, msg.log_time_ns, &encode(&outputs.status).map_err(|source| ReplayError::Encode { what: "status", source })?)?;
            if last_diag.is_none_or(|t| stamp - t >= period || stamp < t) {
                last_diag = Some(stamp);
                let d = core.diagnostics(Some(0.0));
                w.write(dg, msg.log_time_ns, &encode(&d).map_err(|source| ReplayError::Encode { what: "diagnostics", source })?)?;
                s.diagnostics += 1;
            }
        }
        if outputs.twist.is_some() {
            s.twists += 1;
        }
        if o.keep_records {
            res.records.push(SampleRecord { stamp, input_beams, masked, reference, outputs });
        }
    }
    if let Some(e) = episode.take() {
        s.episodes.push(e);
    }
    let c = core.counters();
    s.withheld = c.withheld;
    s.rejected = c.rejected;
    s.fallbacks = [c.fallback_no_model, c.fallback_warmup, c.fallback_out_of_envelope];
    s.wall_s = t0.elapsed().as_secs_f64();
    if let Some(sc) = scorer {
        let outage_s = o.mask.as_ref().map(MaskSpec::outage_s).unwrap_or(0.0);
        res.rows = sc.acc.into_iter().map(|((m, p), a)| a.row(m, p, outage_s)).collect();
    }
    Ok(res)
}

fn on_depth(core: &mut NodeCore, cfg: &NodeConfig, data: &[u8]) {
    let d = &cfg.depth;
    match d.source {
        DepthSource::FluidPressure => {
            if let Ok(m) = decode::<FluidPressure>(data) {
                core.on_depth(
                    m.header.stamp.to_secs_f64(),
                    convert::depth_from_fluid_pressure(&m, d.p_atm_pa, d.rho_kg_m3, d.gravity_mps2),
                );
            }
        }
        DepthSource::Depth => {
            if let Ok(m) = decode::<Float64>(data) {
                core.on_unstamped_depth(convert::depth_from_float64(&m));
            }
        }
        DepthSource::None => {}
    }
}

/// Schema text for the types this crate defines, by ROS name (`pkg/msg/Name` or `pkg/Name`).
fn known_schema(type_name: &str) -> Option<String> {
    use crate::msgs::schema_text;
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
pub fn pings_bag(pings: &[crate::sim::SimPing], topic: &str) -> Result<Bag, ReplayError> {
    let mut bag = dvl_beams_bag(topic, pings.len());
    for p in pings {
        let m = crate::node::fake::dvl_beams(p, "dvl_link");
        let t = &m.header.stamp;
        let log_time_ns = u64::try_from(t.sec).unwrap_or(0) * 1_000_000_000 + u64::from(t.nanosec);
        let data = encode(&m).map_err(|source| ReplayError::Encode { what: "simulated DvlBeams", source })?;
        bag.messages.push(BagMessage { topic: 0, log_time_ns, data });
    }
    Ok(bag)
}
