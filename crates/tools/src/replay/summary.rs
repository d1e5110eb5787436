//! The end-of-replay [`Summary`]: counts gathered sample by sample (patterns,
//! outage episodes, fallbacks) and its human-readable text, kept apart from
//! the replay loop and from the scoring against the four-beam solution.

use std::collections::BTreeMap;

use super::scorer::FullNees;
use dvl_gapfill_ros::pipeline::aiding::Refusals;
use dvl_gapfill_ros::pipeline::{Counters, Outputs};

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

/// Refused messages by reason (JSON form of [`Refusals`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RefusalSummary {
    /// Not finite (NaN, ±inf, or no value).
    pub not_finite: u64,
    /// Not a unit quaternion.
    pub non_unit: u64,
    /// Stamp not increasing.
    pub not_increasing: u64,
    /// Jumping (over the rate limit).
    pub jumping: u64,
    /// Histories restarted by a stamp far back.
    pub restarts: u64,
}

impl From<Refusals> for RefusalSummary {
    fn from(r: Refusals) -> Self {
        RefusalSummary {
            not_finite: r.not_finite,
            non_unit: r.non_unit,
            not_increasing: r.not_increasing,
            jumping: r.jumping,
            restarts: r.restarts,
        }
    }
}

/// The aiding inputs' counters at the end of a replay (the node's
/// `/diagnostics` counters of depth and attitude).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AidingSummary {
    /// Depth messages refused, by reason.
    pub depth_refused: RefusalSummary,
    /// Samples with a depth source but no depth rate.
    pub depth_rate_missing: u64,
    /// Attitude messages refused, by reason.
    pub attitude_refused: RefusalSummary,
    /// Samples with an attitude source but no attitude (missing or stale).
    pub attitude_missing: u64,
    /// Pings held for aiding stamped after them.
    pub held_for_aiding: u64,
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
    /// Attitude messages (`attitude.topic`, with an attitude source).
    pub attitude_msgs: usize,
    /// Aiding messages refused and pings without aiding ([`AidingSummary`]).
    pub aiding: AidingSummary,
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
    /// Samples with a beam excluded as faulty ([`dvl_gapfill_core::faults`]).
    pub excluded_samples: u64,
    /// Beams excluded as faulty, per beam (beam 1 first).
    pub excluded_beams: [u64; 4],
    /// Suspect four-beam pings deferred to the next one and decided from both
    /// sides where it came in time ([`dvl_gapfill_core::defer`]); JSON
    /// `held_for_next`.
    #[serde(rename = "held_for_next")]
    pub deferred: u64,
    /// Deferred pings published with all four beams; JSON `held_kept_four_beams`.
    #[serde(rename = "held_kept_four_beams")]
    pub deferred_kept_four_beams: u64,
    /// Pings refused because their `velocity_mode` is not bottom track
    /// (`marine_acoustic_msgs/Dvl` water track; counted in `rejected` too).
    pub not_bottom_track: u64,
    /// Samples whose DVL velocity was refused as evidence (not finite, or
    /// faster than `engine.max_beam_mps`).
    pub device_velocity_refused: u64,
    /// Samples withheld because the covariance to publish was not finite or
    /// not positive semi-definite (counted in `withheld` too).
    pub invalid_covariance: u64,
    /// With `--mask`: four-beam pings not used as a scoring reference because
    /// their beams are inconsistent (a faulty beam; the engine's own test).
    pub references_skipped_inconsistent: u64,
    /// With `--mask`: consistent four-beam pings not used as a reference
    /// because the DVL flagged them invalid (`fault.device_flag` not `ignore`).
    pub references_skipped_flagged: u64,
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
    /// The model passes of the node's engine (fills, shadow fills, roll-outs;
    /// not the `--mask` scorer's): the cost of the self-scoring, counted.
    pub model_passes: dvl_gapfill_core::model::PassCounts,
    /// The engine's beam-noise ratio at the end ([`Engine::beam_noise_ratio`](dvl_gapfill_core::engine::Engine::beam_noise_ratio);
    /// with the default method's self-scoring only).
    pub beam_noise_ratio: Option<f64>,
    /// With `--mask`: the beam noise σ measured from the four-beam residuals,
    /// m/s (the reference's noise in the full-state NEES, see [`Row::full_nees`](crate::eval::Row::full_nees)).
    pub reference_beam_sigma_mps: Option<f64>,
    /// With `--mask`: the full-state NEES per method and missing count.
    pub full_nees: Vec<FullNees>,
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
        s.push_str(&format!(
            "faulty beams excluded: {} samples, per beam {:?}; suspect pings deferred to the next one: {} ({} kept four beams)\n",
            self.excluded_samples, self.excluded_beams, self.deferred, self.deferred_kept_four_beams
        ));
        s.push_str(&format!(
            "refused: {} pings not bottom track, {} DVL velocities (not finite or over engine.max_beam_mps); withheld for a covariance not finite or not PSD: {}\n",
            self.not_bottom_track, self.device_velocity_refused, self.invalid_covariance
        ));
        if self.attitude_msgs > 0 || self.aiding != AidingSummary::default() {
            let a = &self.aiding;
            let r = |x: &RefusalSummary| {
                format!("not finite {}, non-unit {}, not increasing {}, jumping {}", x.not_finite, x.non_unit, x.not_increasing, x.jumping)
            };
            s.push_str(&format!(
                "aiding: {} attitude messages, refused {}; depth refused {}; samples without attitude {}, without a depth rate {}; pings held for their aiding {}\n",
                self.attitude_msgs,
                r(&a.attitude_refused),
                r(&a.depth_refused),
                a.attitude_missing,
                a.depth_rate_missing,
                a.held_for_aiding
            ));
        }
        match self.span {
            Some((a, b)) => s.push_str(&format!("time span: {a:.3} .. {b:.3} s ({:.1} s of bag time)\n", b - a)),
            None => s.push_str("time span: (no samples)\n"),
        }
        let m = &self.model_passes;
        s.push_str(&format!(
            "model passes: {} run ({:.2} per sample), {} answered from the memo, {} run paired ({} used)\n",
            m.run,
            m.run as f64 / n,
            m.reused,
            m.paired,
            m.paired_used
        ));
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
                "full-state NEES vs the four-beam solution (dim 3, reference noise included, beam sigma {} m/s from the four-beam residual; 95 % ellipsoid: 7.815; skipped as references: {} inconsistent four-beam pings, {} flagged invalid by the DVL):\n",
                self.reference_beam_sigma_mps.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into()),
                self.references_skipped_inconsistent,
                self.references_skipped_flagged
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

impl Summary {
    /// Counts one replayed sample (pattern, span, outage episodes, twists).
    pub(super) fn on_sample(&mut self, stamp: f64, outputs: &Outputs, episode: &mut Option<Episode>) {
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
    pub(super) fn finish(&mut self, c: &Counters, episode: Option<Episode>, wall_s: f64) {
        self.episodes.extend(episode);
        self.withheld = c.withheld;
        self.rejected = c.rejected;
        self.fallbacks =
            [c.fallback_no_model, c.fallback_warmup, c.fallback_out_of_envelope, c.fallback_rate_mismatch, c.fallback_model_failed];
        self.envelope_clamped = c.model_envelope_clamped;
        self.excluded_samples = c.excluded_samples;
        self.excluded_beams = c.excluded_beams;
        (self.deferred, self.deferred_kept_four_beams) = (c.deferred, c.deferred_kept_four_beams);
        (self.not_bottom_track, self.device_velocity_refused, self.invalid_covariance) =
            (c.not_bottom_track, c.device_velocity_refused, c.invalid_covariance);
        self.aiding = AidingSummary {
            depth_refused: c.depth_refused.into(),
            depth_rate_missing: c.depth_rate_missing,
            attitude_refused: c.attitude_refused.into(),
            attitude_missing: c.attitude_stale,
            held_for_aiding: c.aiding_waits,
        };
        self.wall_s = wall_s;
    }
}
