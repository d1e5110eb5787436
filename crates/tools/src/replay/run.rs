//! The replay loop: bag messages → [`NodeCore`] → output messages, scores and summary.

use std::collections::VecDeque;
use std::io::{Seek, Write};
use std::time::Instant;

use nalgebra::Vector3;

use super::mask::{MaskSpec, Masker};
use super::options::{ReplayOptions, ReplayOutput, SampleRecord};
use super::output::{open_channels, write_outputs, OutChannels};
use super::progress::Progress;
use super::scorer::{FullNees, Scorer};
use super::summary::Episode;
use super::topics::{dropped_topics, find_topics};
use super::ReplayError;
use dvl_gapfill_core::engine::{CleanSample, DvlSample, Engine, EngineConfig};
use dvl_gapfill_core::faults;
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::node::NodeError;
use dvl_gapfill_ros::pipeline::input::Decoded;
use dvl_gapfill_ros::pipeline::{decode_attitude, decode_depth, decode_input, load_models, NodeCore, Outputs};

use crate::bag::{Bag, McapBagWriter};

/// A ping as it arrived and as the node sees it after the mask.
struct MaskedPing {
    input_beams: [Option<f64>; BEAMS],
    full_beams: [f64; BEAMS],
    reference: Option<Vector3<f64>>,
    inconsistent: bool,
    flagged: bool,
    masked: Pattern,
    decoded: Decoded,
    /// The sample before the mask (the dead reckoning's unmasked run steps it).
    unmasked: Result<DvlSample, String>,
}

/// What [`mask_ping`] judges a full ping's beams with: is it a scoring reference?
struct ReferenceTest<'a> {
    /// The beam geometry of the four-beam solve and the residual test.
    geometry: &'a BeamGeometry,
    /// The engine's configuration: beam limits, σ and the fault test.
    engine: &'a EngineConfig,
    /// The running residual scale of the faulty-beam test.
    residual: &'a mut faults::ResidualScale,
}

/// The ping as it arrived, the mask applied; its four-beam solution is the
/// scoring reference unless its beams are inconsistent (the engine's own
/// faulty-beam test, [`faults::is_inconsistent`]) or the DVL flagged it
/// invalid ([`faults::flag_distrusts`]).
fn mask_ping(decoded: Decoded, test: ReferenceTest<'_>, masker: Option<&mut Masker>) -> MaskedPing {
    let ReferenceTest { geometry, engine, residual } = test;
    let Decoded { sample, header, device_velocity_mps, mut extras } = decoded;
    let input_beams = sample.as_ref().map(|x| x.beams).unwrap_or([None; BEAMS]);
    let full = input_beams.iter().all(|b| b.is_some());
    let full_beams = input_beams.map(|b| b.unwrap_or(f64::NAN));
    let clean = sample.as_ref().ok().and_then(|x| CleanSample::from_sample(x, engine.max_beam_mps, engine.beam_sigma_mps).ok());
    let flag = sample.as_ref().ok().and_then(|x| x.device_valid);
    let judged_inconsistent = clean.is_some_and(|c| residual.observe_and_judge(&engine.fault, geometry, &c, flag));
    let inconsistent = full && judged_inconsistent;
    let flagged = full && !inconsistent && faults::flag_distrusts(&engine.fault, flag);
    let reference = (full && !inconsistent && !flagged).then(|| geometry.solve_all(&full_beams));
    let masked = match (masker, full) {
        (Some(m), true) => m.pattern_at(header.stamp.to_secs_f64()),
        _ => Pattern::ALL_MEASURED,
    };
    let unmasked = sample.clone();
    let sample = sample.map(|x| x.masked(masked));
    // a beam that lost bottom lock has no range either
    for i in masked.missing_beams() {
        extras.range_m[i] = f64::NAN;
    }
    MaskedPing {
        input_beams,
        full_beams,
        reference,
        inconsistent,
        flagged,
        masked,
        decoded: Decoded { sample, header, device_velocity_mps, extras },
        unmasked,
    }
}

/// What answering a ping writes to: the core (for `/diagnostics`), the
/// scorer, and the output bag with its channels.
struct Ctx<'a, W: Write + Seek> {
    core: &'a mut NodeCore,
    scorer: Option<&'a mut Scorer>,
    out: Option<&'a mut McapBagWriter<W>>,
    channels: Option<&'a OutChannels>,
}

/// The node's answer to one ping, as released.
struct Answer<'a> {
    /// The ping answered.
    ping: &'a MaskedPing,
    /// When the answer is logged (the log time of the message that released it), ns.
    log_time_ns: u64,
    /// What the node published for it.
    outputs: Outputs,
}

/// What the answers add up to over a replay.
struct Tally<'a> {
    /// The replay's output: summary, records.
    res: &'a mut ReplayOutput,
    /// The outage episode running, if any.
    episode: &'a mut Option<Episode>,
    /// Stamp of the last `/diagnostics` written, s.
    last_diag_s: &'a mut Option<f64>,
}

/// The node's `answer.outputs` for `answer.ping` (logged at
/// `answer.log_time_ns`): scored, summed up in `tally`, written with
/// `/diagnostics` when due, and kept as a record if asked.
fn answer<W: Write + Seek>(ctx: Ctx<'_, W>, answer: Answer<'_>, tally: Tally<'_>, o: &ReplayOptions) -> Result<(), ReplayError> {
    let Answer { ping, log_time_ns, outputs } = answer;
    let Tally { res, episode, last_diag_s: last_diag } = tally;
    if let Some(sc) = ctx.scorer {
        sc.on_sample(&outputs, &ping.decoded, &ping.unmasked, ping.reference.map(|r| (&ping.full_beams, r)), ping.masked);
    }
    let stamp = ping.decoded.header.stamp.to_secs_f64();
    res.summary.on_sample(stamp, &outputs, episode);
    if let (Some(w), Some(ch)) = (ctx.out, ctx.channels) {
        let period = o.config.diagnostics_period_s.max(1e-3);
        let due = last_diag.is_none_or(|t| stamp - t >= period || stamp < t);
        let diagnostics = due.then(|| {
            *last_diag = Some(stamp);
            res.summary.diagnostics += 1;
            ctx.core.diagnostics(Some(0.0))
        });
        write_outputs(w, ch, log_time_ns, &outputs, diagnostics.as_ref())?;
    }
    if o.keep_records {
        res.records.push(SampleRecord { stamp, input_beams: ping.input_beams, masked: ping.masked, reference: ping.reference, outputs });
    }
    Ok(())
}

/// The outputs `released` answer the oldest pings of `unanswered`, in order
/// ([`answer`] each, logged at `log_time_ns`).
fn answer_released<W: Write + Seek>(
    released: Vec<Outputs>,
    log_time_ns: u64,
    unanswered: &mut VecDeque<MaskedPing>,
    ctx: Ctx<'_, W>,
    tally: Tally<'_>,
    o: &ReplayOptions,
) -> Result<(), ReplayError> {
    let (Ctx { core, mut scorer, mut out, channels }, Tally { res, episode, last_diag_s }) = (ctx, tally);
    for outputs in released {
        let Some(ping) = unanswered.pop_front() else { break };
        let ctx = Ctx { core: &mut *core, scorer: scorer.as_deref_mut(), out: out.as_deref_mut(), channels };
        let tally = Tally { res: &mut *res, episode: &mut *episode, last_diag_s: &mut *last_diag_s };
        answer(ctx, Answer { ping: &ping, log_time_ns, outputs }, tally, o)?;
    }
    Ok(())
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
    let mut residual = faults::ResidualScale::default();
    let mut scorer = o.mask.as_ref().map(|_| Scorer::new(cfg, &bank, geometry.clone())).transpose()?;
    let channels = out.as_deref_mut().map(|w| open_channels(w, bag, &topics, o)).transpose()?;
    let mut res = ReplayOutput::default();
    res.summary.dropped_topics = dropped_topics(bag, &topics, o);
    let (mut last_diag, mut episode): (Option<f64>, Option<Episode>) = (None, None);
    let (mut unanswered, mut last_log_time_ns): (VecDeque<MaskedPing>, u64) = (VecDeque::with_capacity(2), 0);
    let t0 = Instant::now();
    let mut progress = Progress { on: o.progress, total: bag.messages.len(), last: Instant::now() };
    for (k, msg) in bag.messages.iter().enumerate() {
        if let (Some(w), Some(ch)) = (out.as_deref_mut(), channels.as_ref().and_then(|c| c.copy[msg.topic])) {
            w.write(ch, msg.log_time_ns, &msg.data)?;
        }
        progress.tick(k);
        // an aiding message may release pings that waited for it: answered now, in order
        let released = if Some(msg.topic) == topics.depth {
            res.summary.depth_msgs += 1;
            decode_depth(&cfg.depth, &msg.data).map(|event| {
                scorer.iter_mut().for_each(|s| s.on_depth(event));
                core.on_depth_event(event)
            })
        } else if Some(msg.topic) == topics.attitude {
            res.summary.attitude_msgs += 1;
            decode_attitude(cfg.attitude.source, &msg.data).map(|event| {
                scorer.iter_mut().for_each(|s| s.on_attitude(event));
                core.on_attitude(event)
            })
        } else {
            None
        };
        if Some(msg.topic) == topics.depth || Some(msg.topic) == topics.attitude {
            let ctx = Ctx { core: &mut core, scorer: scorer.as_mut(), out: out.as_deref_mut(), channels: channels.as_ref() };
            let tally = Tally { res: &mut res, episode: &mut episode, last_diag_s: &mut last_diag };
            answer_released(released.unwrap_or_default(), msg.log_time_ns, &mut unanswered, ctx, tally, o)?;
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
        let test = ReferenceTest { geometry: &geometry, engine: &cfg.engine, residual: &mut residual };
        let ping = mask_ping(decoded, test, masker.as_mut());
        res.summary.references_skipped_inconsistent += u64::from(ping.inconsistent && masker.is_some());
        res.summary.references_skipped_flagged += u64::from(ping.flagged && masker.is_some());
        let released = core.on_message(ping.decoded.clone());
        // a deferred ping is answered with the next one (or at the end), first: answers keep their
        // order, and are logged when they are released, as the node would publish them
        unanswered.push_back(ping);
        last_log_time_ns = msg.log_time_ns;
        let ctx = Ctx { core: &mut core, scorer: scorer.as_mut(), out: out.as_deref_mut(), channels: channels.as_ref() };
        let tally = Tally { res: &mut res, episode: &mut episode, last_diag_s: &mut last_diag };
        answer_released(released, msg.log_time_ns, &mut unanswered, ctx, tally, o)?;
    }
    // what is still held at the end (pings waiting for their aiding, a deferred ping) is answered last
    let released = core.flush_all();
    let ctx = Ctx { core: &mut core, scorer: scorer.as_mut(), out, channels: channels.as_ref() };
    let tally = Tally { res: &mut res, episode: &mut episode, last_diag_s: &mut last_diag };
    answer_released(released, last_log_time_ns, &mut unanswered, ctx, tally, o)?;
    res.summary.finish(core.counters(), episode.take(), t0.elapsed().as_secs_f64());
    res.summary.model_passes = core.engine().pass_counts();
    if core.engine().self_scoring() {
        res.summary.self_score = core.engine().self_score();
        res.summary.outage_scales = core.engine().outage_scales();
        res.summary.beam_noise_ratio = Some(core.engine().beam_noise_ratio());
    }
    if let Some(mut sc) = scorer {
        res.dead_reckoning = sc.dead_reckoning();
        res.summary.reference_beam_sigma_mps = sc.beam_variance().map(f64::sqrt);
        res.rows = sc.rows(o.mask.as_ref().map(MaskSpec::outage_s).unwrap_or(0.0));
        res.summary.full_nees = FullNees::pool(&res.rows);
    }
    Ok(res)
}
