//! Shadow roll-outs: the outage covariance learnt from the DVL's own pings.
//!
//! The shadow fills of [`super::self_score`] score every pattern one ping
//! after a full ping: they calibrate the first outage ping, not the tenth. In
//! a sustained outage the engine feeds its window with its own fills, and how
//! fast the error then grows depends on the vehicle's dynamics, which no
//! training set fixes for every vehicle (the trained growth `s(age)` was too
//! cautious on unseen Snapir missions and too confident on the A50; see
//! docs/journal.md, 2026-12-25).
//!
//! A roll-out replays such an outage on pings whose truth is known. On a full
//! (four-beam) ping it starts for one pattern with one or two measured beams,
//! with a copy of the engine's window. On each following full ping it hides
//! the pattern's beams, fills them with the method the self-scoring currently
//! chooses and at the age since the start, scores the fill against the ping's
//! four-beam solution (NEES in the open directions, the reference's noise
//! taken out, under the covariance the engine would publish *without* the
//! roll-out scale) and feeds the fill, not the truth, into its own window, as
//! the engine does in a real outage. It ends at [`ROLLOUT_MAX_S`] (or the
//! engine's `max_outage_s`), when time resets or a ping has no velocity, and
//! on a partial ping that lacks a beam it measures; a partial ping that has
//! them carries it on, filled from that ping's beams but unscored (no truth
//! for its hidden beams: [`Rollouts::keep_through`]).
//!
//! # Mirrors of real outages
//! A roll-out from a full ping only sees ages up to the next outage. When
//! outages are longer than the full stretches between them, no roll-out
//! ever sees their old ages with the truth. So on the first partial ping of
//! an outage the engine also starts a *mirror* ([`Rollouts::mirror_outage`]):
//! a roll-out of that pattern from the engine's own window, aged from the
//! last solved (≥ 3-beam) ping, carried through the outage as the engine fills it, scored
//! once on the full ping that ends the outage (what the engine would have
//! published had the outage lasted one ping longer), and ended there.
//!
//! # What is learnt, and how it is applied
//! Mean NEES/dimension per missing-beam count (2 or 3, pooled over the
//! patterns: the growth is a property of the dynamics more than of the beam
//! pair), per method and per age bucket ([`AGE_EDGES_S`]: up to 2, 4, 8, 16 s;
//! ages from 1.5 sample periods on, where the one-ping shadow calibration
//! stops). A roll-out adds one value per bucket, the mean of its scores
//! there: consecutive scores of one roll-out share one drift and are not
//! independent, so counting them one by one would overstate the evidence
//! (and let a noisy short memory widen the covariance on chance). The
//! published open-direction covariance of an outage at age `a` is
//! multiplied by `γ(a)` = that mean, as the self-scoring's `κ` is: only once
//! [`super::self_score::MIN_EVIDENCE`] effective values reject 1, clamped to
//! [[`super::self_score::KAPPA_MIN`], [`super::self_score::KAPPA_MAX`]]. Two
//! memories again (τ and [`super::self_score::KAPPA_LONG_MEMORY`]·τ): the
//! larger scale applies when both have evidence (widen fast, shrink slowly),
//! the long one alone otherwise. Older than the last bucket, or in a bucket no
//! roll-out reached, the nearest younger bucket with evidence applies (the
//! ratio to the trained growth is carried forward, not extrapolated). Where no
//! bucket at or below the age has evidence yet ([`Rollouts::learnt_scale`]
//! `None`), the engine lets the one-ping κ widen but not shrink the outage
//! covariance (`max(κ, 1)`): a one-ping error far below the prior says
//! nothing yet about the error seconds into an outage.
//!
//! # The outage guard
//! A roll-out whose method is not the plain hold also runs the plain hold
//! beside it, on a second window fed by the hold's own fills (what the engine
//! would have published had it held through the whole outage). Per missing
//! count, method and age bucket it keeps the paired difference of the squared
//! velocity errors, e²(method) − e²(hold), again one value per roll-out and
//! bucket. Where that difference is measurably positive (at least
//! [`super::self_score::MIN_EVIDENCE`] values and mean − [`SWITCH_Z`]·se > 0,
//! in either memory: fall back fast), the engine fills outages of that age
//! with the plain hold instead ([`Rollouts::hold_is_better`]): in sustained
//! outages, too, the default method is never measurably worse than the hold.
//! Unlike the covariance scale the guard is kept per pattern (one wrong model
//! must not switch off the good ones of the same missing count), so it needs
//! more DVL time: a tenth of the roll-outs each. At 1 Hz (ten at once, 16 s
//! each) a pattern gets a roll-out every 16 s, 30 values in about 8 min; at
//! 10 Hz (one at a time) one every 160 s, and the long memory (10·τ, 600 s by
//! default) then holds only about 7.5 effective values. The mirrors add one
//! value per real outage of the pattern (in the bucket of its length plus a
//! period): with outages of a pattern about every 40 s or more often the
//! guard gets its 30 values at 10 Hz with the default τ; with rarer ones it
//! needs `self_score.tau_s` raised (about 250 s for the roll-outs alone).
//! The guarded fill is the plain hold from the window's hold track (the
//! plan's `HoldStart::HoldTrack`), not from the last published velocity, so an
//! outage the guard takes over mid-way does not inherit the drift of the
//! method it replaces. The hold track's NEES feeds the hold's `γ`, so the
//! guarded fill comes with a learnt covariance as well.
//!
//! # Cost
//! As many roll-outs run at once as models are shadow-scored per full ping
//! ([`super::self_score::model_shadows_per_ping`], at most the 10 patterns;
//! fewer under a pass budget, [`CalibrationConfig::rollouts_at_once`]):
//! one at 10 Hz, all ten at 1 Hz, so the cost per second of DVL time is the
//! same at any rate: one extra fill per roll-out and full ping, plus one hold
//! fill (far cheaper than a model pass) for the guard. In the first 16 s of an outage each
//! partial ping also fills the roll-outs it carries (its mirror and the
//! regular ones whose pattern hides more beams), with their hold tracks.

use nalgebra::{Matrix3, Vector3};

use super::candidates::{slot, CANDIDATES, SLOTS};
use super::evidence::{forgetting, scale_from, Ew, KAPPA_LONG_MEMORY, MIN_EVIDENCE, SWITCH_Z};
use super::outage_report::OutageScaleReport;
use super::Truth;
use crate::config::CalibrationConfig;
use crate::outcome::Method;
use crate::pattern::Pattern;
use crate::state_space::VelocityBelief;
use crate::window::Window;

/// Longest roll-out, s of DVL time.
pub(crate) const ROLLOUT_MAX_S: f64 = 16.0;
/// Upper edges of the age buckets, s (the first starts at 1.5 sample periods).
pub(crate) const AGE_EDGES_S: [f64; 4] = [2.0, 4.0, 8.0, 16.0];
const BUCKETS: usize = AGE_EDGES_S.len();
/// The one- and two-beam patterns roll-outs run for.
const OUTAGE_PATTERNS: usize = 10;

/// The patterns a roll-out runs for: one or two measured beams (open directions).
fn outage_patterns() -> impl Iterator<Item = Pattern> {
    Pattern::partial().into_iter().filter(|p| (1..=2).contains(&p.measured_count()))
}

/// Index of the pooled group of `p`: 0 = two missing beams, 1 = three.
fn group(p: Pattern) -> Option<usize> {
    match p.measured_count() {
        2 => Some(0),
        1 => Some(1),
        _ => None,
    }
}

/// Where a real outage stands on one of its partial pings ([`Rollouts::mirror_outage`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct OutageSpan {
    /// Stamp of the partial ping, s.
    pub(super) stamp_s: f64,
    /// Stamp of the last solved (≥ 3-beam) ping before it, s.
    pub(super) last_solved_stamp_s: f64,
}

/// One running roll-out.
#[derive(Debug, Clone)]
pub(crate) struct Rollout {
    /// Unique among the roll-outs of one [`Rollouts`] (scores name it).
    pub id: u64,
    /// The pattern hidden.
    pub pattern: Pattern,
    /// The method filling it (the self-scored choice at the start).
    pub method: Method,
    /// Stamp of the full ping it started on, s.
    pub start_stamp: f64,
    /// The roll-out's own window: the engine's at the start, then its own fills.
    pub window: Window,
    /// The plain hold's window beside it (the engine's at the start, then the
    /// hold's fills); `None` when the method is the plain hold itself.
    pub hold_window: Option<Window>,
    /// The state-space base's belief, carried as the roll-out fills (the
    /// engine's at the start; `None` when the base had none): a `state_space`
    /// roll-out predicts from it, not from the base, which sees the pings whole.
    pub belief: Option<VelocityBelief>,
    /// A mirror of a real outage ([`Rollouts::mirror_outage`]): it ends once
    /// it is scored, on the first full ping after the outage.
    pub mirror: bool,
    /// The age bucket being scored and its sums: one roll-out gives one value
    /// per bucket (its scores there are not independent: the same drift, one
    /// ping apart).
    bucket_acc: Option<BucketAcc>,
}

/// A roll-out's bucket sums to add to the statistics ([`Rollouts::flush`]):
/// the roll-out ended, or moved on to an older bucket.
#[derive(Debug, Clone, Copy)]
struct ClosedBucket {
    /// The roll-out's hidden pattern.
    pattern: Pattern,
    /// The method filling it.
    method: Method,
    /// Its sums in the bucket (`None` when nothing was scored yet).
    acc: Option<BucketAcc>,
}

impl ClosedBucket {
    /// The bucket roll-out `r` is scoring now.
    fn of(r: &Rollout) -> Self {
        ClosedBucket { pattern: r.pattern, method: r.method, acc: r.bucket_acc }
    }
}

/// Sums of one roll-out's scores in one age bucket.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BucketAcc {
    bucket: usize,
    /// Σ NEES/dim of the method's fills, and their count.
    nees: f64,
    n: usize,
    /// Σ NEES/dim of the hold track, Σ e²(method) − e²(hold), and their count.
    hold_nees: f64,
    sq_diff: f64,
    hold_n: usize,
}

impl BucketAcc {
    fn new(bucket: usize) -> Self {
        BucketAcc { bucket, nees: 0.0, n: 0, hold_nees: 0.0, sq_diff: 0.0, hold_n: 0 }
    }

    fn add(&mut self, sc: &RolloutScore) {
        self.nees += sc.nees_per_dim;
        self.n += 1;
        if let Some(h) = sc.hold.filter(|h| h.nees_per_dim.is_finite() && h.sq_error_m2ps2.is_finite()) {
            self.hold_nees += h.nees_per_dim;
            self.sq_diff += sc.sq_error_m2ps2 - h.sq_error_m2ps2;
            self.hold_n += 1;
        }
    }
}

/// The plain hold's fill beside a roll-out, scored on the same full ping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HoldScore {
    /// NEES / dimension under the hold's covariance without the roll-out scale.
    pub nees_per_dim: f64,
    /// Squared velocity error against the four-beam solution, (m/s)².
    pub sq_error_m2ps2: f64,
}

/// One roll-out fill scored on a full ping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RolloutScore {
    /// The roll-out's [`Rollout::id`] (its pattern and method).
    pub rollout_id: u64,
    /// Outage age of the fill, s.
    pub age_s: f64,
    /// NEES / dimension under the covariance without the roll-out scale.
    pub nees_per_dim: f64,
    /// Squared velocity error against the four-beam solution, (m/s)².
    pub sq_error_m2ps2: f64,
    /// The plain hold beside it (`None` when the method is the hold).
    pub hold: Option<HoldScore>,
}

/// One statistic in both memories: τ and [`KAPPA_LONG_MEMORY`]·τ.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Memories {
    short: Ew,
    long: Ew,
}

impl Memories {
    fn decay(&mut self, lambda: f64, lambda_long: f64) {
        self.short.decay(lambda);
        self.long.decay(lambda_long);
    }

    fn add(&mut self, x: f64) {
        self.short.add(x);
        self.long.add(x);
    }
}

/// Per age bucket and method slot.
type Cells = [[Memories; SLOTS]; BUCKETS];

/// Running roll-outs and their statistics.
#[derive(Debug, Clone)]
pub(crate) struct Rollouts {
    tau_s: f64,
    period_s: f64,
    concurrent: usize,
    max_age_s: f64,
    active: Vec<Rollout>,
    /// The next [`Rollout::id`].
    next_id: u64,
    /// [`outage_patterns`], in rotation order.
    patterns: Vec<Pattern>,
    /// Rotation position in `patterns`.
    next: usize,
    last_stamp: Option<f64>,
    /// Index in `patterns` by pattern bits (`None`: not rolled out).
    pattern_slot: [Option<usize>; 16],
    /// NEES/dim, `[group][bucket][method slot]`.
    nees: [Cells; 2],
    /// e²(method) − e²(hold), `[pattern][bucket][method slot]` (pattern as in `patterns`).
    vs_hold: [Cells; OUTAGE_PATTERNS],
}

impl Rollouts {
    /// No roll-outs yet, for a DVL pinging every `period_s` whose engine
    /// withholds outages older than `max_outage_s`.
    pub(super) fn new(config: CalibrationConfig, period_s: f64, max_outage_s: f64) -> Self {
        let patterns: Vec<Pattern> = outage_patterns().collect();
        let mut pattern_slot = [None; 16];
        for (i, p) in patterns.iter().enumerate() {
            pattern_slot[p.bits() as usize & 15] = Some(i);
        }
        Rollouts {
            tau_s: config.tau_s,
            period_s,
            concurrent: config.rollouts_at_once(period_s).min(patterns.len()),
            max_age_s: ROLLOUT_MAX_S.min(max_outage_s),
            active: Vec::new(),
            next_id: 0,
            patterns,
            next: 0,
            last_stamp: None,
            pattern_slot,
            nees: Default::default(),
            vs_hold: Default::default(),
        }
    }

    /// The age bucket of `age_s`, `None` below 1.5 sample periods (the
    /// one-ping shadow calibration's range) or when not finite.
    fn bucket(&self, age_s: f64) -> Option<usize> {
        if !age_s.is_finite() || age_s <= 1.5 * self.period_s {
            return None;
        }
        Some(AGE_EDGES_S.iter().position(|&e| age_s <= e).unwrap_or(BUCKETS - 1))
    }

    /// The running roll-outs.
    pub(super) fn active(&self) -> &[Rollout] {
        &self.active
    }

    /// The running roll-outs, to advance.
    pub(super) fn active_mut(&mut self) -> &mut [Rollout] {
        &mut self.active
    }

    /// Ends every running roll-out (a ping without truth, a time reset),
    /// keeping what they scored.
    pub(super) fn abort(&mut self) {
        self.end_where(|_| true);
    }

    /// Ends the roll-outs that cannot go on through the partial ping at
    /// `stamp` with pattern `ping`: those that need a beam it lacks, and
    /// those that reached their length. The others go on (the engine fills
    /// them on this ping, unscored: it has no truth for their hidden beams).
    pub(super) fn keep_through(&mut self, stamp: f64, ping: Pattern) {
        let max_age = self.max_age_s;
        self.end_where(|r| ping.bits() & !r.pattern.bits() != 0 || stamp - r.start_stamp >= max_age);
    }

    /// Ends the roll-outs with these ids (their fill failed).
    pub(super) fn end_failed(&mut self, ids: &[u64]) {
        if !ids.is_empty() {
            self.end_where(|r| ids.contains(&r.id));
        }
    }

    /// Ends the roll-outs `ends` picks, keeping what they scored.
    fn end_where(&mut self, ends: impl Fn(&Rollout) -> bool) {
        let done: Vec<_> = self.active.iter().filter(|r| ends(r)).map(ClosedBucket::of).collect();
        self.active.retain(|r| !ends(r));
        for d in done {
            self.flush(d);
        }
    }

    /// Adds a roll-out's bucket means (one value each) to the statistics.
    fn flush(&mut self, closed: ClosedBucket) {
        let ClosedBucket { pattern, method, acc } = closed;
        let (Some(a), Some(g), Some(j), Some(h)) = (acc, group(pattern), slot(method), slot(Method::Hold)) else { return };
        let b = a.bucket;
        if a.n > 0 {
            self.nees[g][b][j].add(a.nees / a.n as f64);
        }
        if a.hold_n > 0 && j != h {
            let n = a.hold_n as f64;
            self.nees[g][b][h].add(a.hold_nees / n);
            if let Some(i) = self.pattern_index(pattern) {
                self.vs_hold[i][b][j].add(a.sq_diff / n);
            }
        }
    }

    /// Forgets everything.
    pub(super) fn reset(&mut self) {
        self.active.clear();
        self.next = 0;
        self.last_stamp = None;
        self.nees = Default::default();
        self.vs_hold = Default::default();
    }

    /// Adds the scores of one full ping at `stamp` (one per running roll-out
    /// at most) and ends the roll-outs that reached their length, whose fill
    /// failed (`failed` ids) or that mirror an outage and were scored.
    pub(super) fn record(&mut self, stamp: f64, scores: &[RolloutScore], failed: &[u64]) {
        let lambda = forgetting(&mut self.last_stamp, stamp, self.tau_s);
        let lambda_long = lambda.powf(1.0 / KAPPA_LONG_MEMORY);
        for m in self.nees.iter_mut().chain(self.vs_hold.iter_mut()).flatten().flatten() {
            m.decay(lambda, lambda_long);
        }
        let mut done = Vec::new();
        let mut scored = Vec::new();
        for sc in scores.iter().filter(|s| s.nees_per_dim.is_finite()) {
            let Some(b) = self.bucket(sc.age_s) else { continue };
            let Some(i) = self.active.iter().position(|r| r.id == sc.rollout_id) else { continue };
            scored.push(sc.rollout_id);
            let r = &mut self.active[i];
            match &mut r.bucket_acc {
                Some(acc) if acc.bucket == b => acc.add(sc),
                _ => {
                    done.push(ClosedBucket::of(r));
                    let mut acc = BucketAcc::new(b);
                    acc.add(sc);
                    r.bucket_acc = Some(acc);
                }
            }
        }
        for d in done {
            self.flush(d);
        }
        let max_age = self.max_age_s;
        self.end_where(|r| stamp - r.start_stamp >= max_age || failed.contains(&r.id) || (r.mirror && scored.contains(&r.id)));
    }

    /// Starts roll-outs on the full ping at `stamp` (after it entered
    /// `window`) until [`Self::concurrent`] run (mirrors of real outages not
    /// counted), in rotation over the patterns, with the base's `belief`
    /// after it; `method_of` gives the method the engine would fill with.
    pub(super) fn start(&mut self, stamp: f64, window: &Window, belief: Option<VelocityBelief>, method_of: impl Fn(Pattern) -> Method) {
        let n = self.patterns.len();
        let mut tries = 0;
        while self.active.iter().filter(|r| !r.mirror).count() < self.concurrent && tries < n {
            let p = self.patterns[self.next % n];
            self.next = (self.next + 1) % n;
            tries += 1;
            if self.active.iter().any(|r| r.pattern == p && !r.mirror) {
                continue;
            }
            self.push(p, method_of(p), stamp, (window, belief), false);
        }
    }

    /// Mirrors the engine's real outage of pattern `p` on one of its partial
    /// pings: a roll-out from the engine's `window` as it is now, aged from
    /// the last solved (≥ 3-beam) ping at `last_solved_stamp`, that the engine carries
    /// through the outage as it fills it and that ends once scored, on the
    /// first full ping after it: what the engine would have published there
    /// had the outage lasted one ping longer. Real outages are often longer
    /// than the stretches of full pings between them, which is all a
    /// roll-out from a full ping can use. Nothing when `p` is not rolled out,
    /// the outage at `stamp` is older than a roll-out's length, or a roll-out
    /// of `p` from that ping already runs (it is the same one). `belief` is the
    /// base's, as the engine's window, before the ping.
    pub(super) fn mirror_outage(&mut self, p: Pattern, span: OutageSpan, window: &Window, belief: Option<VelocityBelief>, method: Method) {
        let OutageSpan { stamp_s: stamp, last_solved_stamp_s: last_solved_stamp } = span;
        let running = self.active.iter().any(|r| r.pattern == p && r.start_stamp == last_solved_stamp);
        if self.pattern_index(p).is_some() && !running && stamp - last_solved_stamp < self.max_age_s {
            self.push(p, method, last_solved_stamp, (window, belief), true);
        }
    }

    /// Adds a roll-out from the engine's window and the base's belief.
    fn push(&mut self, pattern: Pattern, method: Method, start_stamp: f64, from: (&Window, Option<VelocityBelief>), mirror: bool) {
        let (window, belief) = from;
        let hold_window = (method != Method::Hold).then(|| window.clone());
        let id = self.next_id;
        self.next_id += 1;
        let window = window.clone();
        self.active.push(Rollout { id, pattern, method, start_stamp, window, hold_window, belief, mirror, bucket_acc: None });
    }

    /// The scale `γ` on the open-direction covariance of pattern `p` filled by
    /// `method` at outage age `age_s` (1 below 1.5 periods or without evidence).
    #[cfg(test)]
    fn scale(&self, p: Pattern, method: Method, age_s: f64) -> f64 {
        self.learnt_scale(p, method, age_s).unwrap_or(1.0)
    }

    /// The learnt `γ` of pattern `p` filled by `method` at outage age `age_s`
    /// when roll-outs have evidence for that age (or a younger one); `None`
    /// below 1.5 periods or without evidence.
    pub(super) fn learnt_scale(&self, p: Pattern, method: Method, age_s: f64) -> Option<f64> {
        let (Some(g), Some(b), Some(j)) = (group(p), self.bucket(age_s), slot(method)) else { return None };
        self.learnt_in(g, b, j)
    }

    /// True when `age_s` is an outage age the roll-outs learn (past 1.5
    /// periods: older than the one-ping shadow calibration).
    pub(super) fn is_outage_age(&self, age_s: f64) -> bool {
        self.bucket(age_s).is_some()
    }

    /// `γ` of group `g`, bucket `b`, method slot `j`: from the nearest bucket
    /// at or below `b` with evidence (`None` when none has).
    fn learnt_in(&self, g: usize, b: usize, j: usize) -> Option<f64> {
        let k = g + 1;
        (0..=b).rev().find(|&bb| self.nees[g][bb][j].long.n_eff() >= MIN_EVIDENCE).map(|bb| {
            let m = &self.nees[g][bb][j];
            let long = scale_from(&m.long, k);
            if m.short.n_eff() >= MIN_EVIDENCE {
                long.max(scale_from(&m.short, k))
            } else {
                long
            }
        })
    }

    /// True when the roll-outs show `method` measurably worse than the plain
    /// hold for pattern `p` at outage age `age_s` (see the module docs): the
    /// engine then fills with the hold. False below 1.5
    /// periods, without evidence, and for the hold itself.
    pub(super) fn hold_is_better(&self, p: Pattern, method: Method, age_s: f64) -> bool {
        let (Some(i), Some(b), Some(j)) = (self.pattern_index(p), self.bucket(age_s), slot(method)) else { return false };
        method != Method::Hold && self.worse_in(i, b, j)
    }

    /// Index of `p` in the roll-out patterns.
    fn pattern_index(&self, p: Pattern) -> Option<usize> {
        self.pattern_slot[p.bits() as usize & 15]
    }

    /// The guard of roll-out pattern `g`, bucket `b`, method slot `j`, from the
    /// nearest bucket at or below `b` with evidence in either memory.
    fn worse_in(&self, g: usize, b: usize, j: usize) -> bool {
        let worse = |e: &Ew| {
            let (mean, se) = e.mean_and_se();
            e.n_eff() >= MIN_EVIDENCE && mean - SWITCH_Z * se > 0.0
        };
        (0..=b)
            .rev()
            .find(|&bb| self.vs_hold[g][bb][j].long.n_eff() >= MIN_EVIDENCE)
            .is_some_and(|bb| worse(&self.vs_hold[g][bb][j].short) || worse(&self.vs_hold[g][bb][j].long))
    }

    /// Names of the patterns of group `g` whose `method` the guard replaces
    /// by the hold in bucket `b`.
    fn guarded(&self, g: usize, b: usize, method: Method) -> Vec<String> {
        let Some(j) = slot(method).filter(|_| method != Method::Hold) else { return Vec::new() };
        (0..self.patterns.len())
            .filter(|&i| group(self.patterns[i]) == Some(g) && self.worse_in(i, b, j))
            .map(|i| self.patterns[i].name())
            .collect()
    }

    /// The learnt scales of every missing count, scored method and bucket.
    pub(super) fn report(&self) -> Vec<OutageScaleReport> {
        let mut out = Vec::new();
        for g in 0..2 {
            for (j, &m) in CANDIDATES.iter().enumerate() {
                for b in 0..BUCKETS {
                    let l = &self.nees[g][b][j].long;
                    if l.w <= 0.0 {
                        continue;
                    }
                    let from = if b == 0 { 1.5 * self.period_s } else { AGE_EDGES_S[b - 1] };
                    out.push(OutageScaleReport {
                        missing: g + 2,
                        method: m,
                        age_from_s: from,
                        age_to_s: AGE_EDGES_S[b],
                        evidence: l.n_eff(),
                        nees_per_dim: Some(l.mean()),
                        scale: self.learnt_in(g, b, j).unwrap_or(1.0),
                        hold_instead: self.guarded(g, b, m),
                    });
                }
            }
        }
        out
    }
}

/// NEES/dimension of a roll-out fill `v` with covariance `cov` against the
/// four-beam solution `truth` (with its covariance) in `open`'s directions.
pub(super) fn score_fill(open: &nalgebra::DMatrix<f64>, v: &Vector3<f64>, cov: &Matrix3<f64>, truth: &Truth) -> f64 {
    let (nees, k) = crate::consistency::open_nees_debiased(open, &(v - truth.velocity_mps), cov, &truth.covariance_m2ps2);
    if k == 0 {
        f64::NAN
    } else {
        nees / k as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::window::WindowConfig;

    fn m12() -> Pattern {
        Pattern::partial().into_iter().find(|p| p.name() == "m12").unwrap_or(Pattern::ALL_MEASURED)
    }

    /// The outage of a ping at `stamp_s` since a solved one at `last_solved_stamp_s`.
    fn span(stamp_s: f64, last_solved_stamp_s: f64) -> OutageSpan {
        OutageSpan { stamp_s, last_solved_stamp_s }
    }

    /// The id of the running (not mirroring) roll-out of `p`.
    fn id_of(r: &mut Rollouts, p: Pattern) -> u64 {
        r.active_mut().iter().find(|x| x.pattern == p && !x.mirror).map_or(u64::MAX, |x| x.id)
    }

    /// `n` roll-outs of m12, each scored at `ages` with `nees`.
    fn fed(r: &mut Rollouts, nees: f64, ages: &[f64], n: usize) {
        let w = Window::new(WindowConfig::default());
        for i in 0..n {
            let t0 = 10.0 * i as f64;
            r.start(t0, &w, None, |_| Method::Model);
            let rollout_id = id_of(r, m12());
            for &a in ages {
                let sc = RolloutScore { rollout_id, age_s: a, nees_per_dim: nees, sq_error_m2ps2: 0.0, hold: None };
                r.record(t0 + a, &[sc], &[]);
            }
            r.abort();
        }
    }

    /// `n` roll-outs of m12 scored at age 3 s, the method's squared error
    /// `method_se` and the hold's `hold_se` (alternating ± 10 % spread).
    fn fed_pair(r: &mut Rollouts, method_se: f64, hold_se: f64, n: usize) {
        let w = Window::new(WindowConfig::default());
        for i in 0..n {
            let t0 = 20.0 * i as f64;
            r.start(t0, &w, None, |_| Method::Model);
            let rollout_id = id_of(r, m12());
            let wiggle = if i % 2 == 0 { 1.1 } else { 0.9 };
            let hold = Some(HoldScore { nees_per_dim: 1.0, sq_error_m2ps2: hold_se });
            let sc = RolloutScore { rollout_id, age_s: 3.0, nees_per_dim: 1.0, sq_error_m2ps2: method_se * wiggle, hold };
            r.record(t0 + 3.0, &[sc], &[]);
            r.abort();
        }
    }

    #[test]
    fn the_guard_picks_the_hold_only_where_the_method_is_measurably_worse_in_outages() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        fed_pair(&mut r, 4e-4, 1e-4, 20);
        assert!(!r.hold_is_better(m12(), Method::Model, 3.0), "20 roll-outs are too few");
        fed_pair(&mut r, 4e-4, 1e-4, 40);
        assert!(r.hold_is_better(m12(), Method::Model, 3.0), "4x the hold's squared error, 60 roll-outs");
        assert!(r.hold_is_better(m12(), Method::Model, 12.0), "older outages carry the youngest evidence forward");
        assert!(!r.hold_is_better(m12(), Method::Model, 1.0), "one period old: the single-ping self-scoring's range");
        assert!(!r.hold_is_better(m12(), Method::Hold, 3.0), "the hold is never guarded against itself");
        let line = r.report().iter().find(|x| x.method == Method::Model).map(|x| x.text()).unwrap_or_default();
        assert!(line.contains("hold fills"), "{line}");
        // the hold track's NEES is evidence for the hold's own outage scale
        assert!(r.report().iter().any(|x| x.method == Method::Hold && x.evidence >= MIN_EVIDENCE));
        let mut better = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        fed_pair(&mut better, 1e-4, 4e-4, 100);
        assert!(!better.hold_is_better(m12(), Method::Model, 3.0), "a method better than the hold keeps filling");
        let mut level = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        fed_pair(&mut level, 1e-4, 1e-4, 100);
        assert!(!level.hold_is_better(m12(), Method::Model, 3.0), "level with the hold (within the spread): no switch");
    }

    #[test]
    fn scale_is_one_until_evidence_then_the_mean_nees() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        fed(&mut r, 0.4, &[3.0, 3.5, 4.0], 20);
        assert_eq!(r.scale(m12(), Method::Model, 3.0), 1.0, "20 roll-outs are too few (one value each per bucket)");
        fed(&mut r, 0.4, &[3.0], 200);
        let g = r.scale(m12(), Method::Model, 3.0);
        // identical values: the shrink's confidence limit is their mean (up to rounding in the spread)
        assert!((g - 0.4).abs() < 1e-6, "{g}");
        assert_eq!(r.scale(m12(), Method::Model, 1.0), 1.0, "one period old: the one-ping calibration's range");
        assert_eq!(r.scale(m12(), Method::Hold, 3.0), 1.0, "another method has no evidence");
    }

    #[test]
    fn older_ages_carry_the_youngest_evidence_forward_and_younger_ones_do_not() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        fed(&mut r, 3.0, &[3.0], 200);
        assert!((r.scale(m12(), Method::Model, 12.0) - 3.0).abs() < 1e-9);
        assert!((r.scale(m12(), Method::Model, 40.0) - 3.0).abs() < 1e-9);
        assert_eq!(r.scale(m12(), Method::Model, 2.0), 1.0, "bucket (1.5, 2] s has no scores");
    }

    #[test]
    fn a_consistent_fill_keeps_scale_one() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        fed(&mut r, 1.0, &[3.0, 6.0], 100);
        assert_eq!(r.scale(m12(), Method::Model, 3.0), 1.0);
    }

    #[test]
    fn the_guard_arrays_hold_one_row_per_roll_out_pattern() {
        assert_eq!(outage_patterns().count(), OUTAGE_PATTERNS);
    }

    #[test]
    fn a_mirror_of_a_real_outage_is_scored_once_on_the_full_ping_that_ends_it() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        let w = Window::new(WindowConfig::default());
        r.mirror_outage(m12(), span(1.0, 0.0), &w, None, Method::Model);
        r.mirror_outage(m12(), span(1.0, 0.0), &w, None, Method::Model);
        assert_eq!(r.active_mut().len(), 1, "one mirror per pattern and outage");
        r.keep_through(5.0, m12());
        assert_eq!(r.active_mut().len(), 1, "the outage's own pings carry it");
        let rollout_id = r.active_mut()[0].id;
        let sc = RolloutScore { rollout_id, age_s: 11.0, nees_per_dim: 2.0, sq_error_m2ps2: 0.0, hold: None };
        r.record(11.0, &[sc], &[]);
        assert!(r.active_mut().is_empty(), "ended once scored");
        let old = r.report().into_iter().find(|x| x.age_from_s == 8.0).map_or(0.0, |x| x.evidence);
        assert!(old > 0.0, "its score counts at its age, 8-16 s");
        r.mirror_outage(m12(), span(12.0, 11.0), &w, None, Method::Model);
        r.start(12.0, &w, None, |_| Method::Model);
        assert_eq!(r.active_mut().len(), 11, "mirrors do not take the regular roll-outs' places");
        r.abort();
        r.mirror_outage(m12(), span(ROLLOUT_MAX_S, 0.0), &w, None, Method::Model);
        assert!(r.active_mut().is_empty(), "no mirror of an outage older than a roll-out");
    }

    #[test]
    fn partial_pings_end_only_the_roll_outs_that_need_a_beam_they_lack() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        let w = Window::new(WindowConfig::default());
        r.start(0.0, &w, None, |_| Method::Model);
        r.keep_through(1.0, m12());
        let mut left: Vec<String> = r.active_mut().iter().map(|x| x.pattern.name()).collect();
        left.sort();
        assert_eq!(left, ["m12", "m123", "m124"], "the patterns that hide beams 1 and 2 go on");
        r.keep_through(ROLLOUT_MAX_S, m12());
        assert!(r.active_mut().is_empty(), "and end at their length");
    }

    #[test]
    fn roll_outs_rotate_end_at_their_length_and_abort() {
        let mut r = Rollouts::new(CalibrationConfig::default(), 1.0, 30.0);
        let w = Window::new(WindowConfig::default());
        r.start(0.0, &w, None, |_| Method::Model);
        assert_eq!(r.active_mut().len(), 10, "1 Hz: all ten one-/two-beam patterns at once");
        r.record(ROLLOUT_MAX_S - 1.0, &[], &[]);
        assert_eq!(r.active_mut().len(), 10);
        r.record(ROLLOUT_MAX_S, &[], &[]);
        assert!(r.active_mut().is_empty(), "ended at the roll-out length");
        let mut fast = Rollouts::new(CalibrationConfig::default(), 0.1, 30.0);
        fast.start(0.0, &w, None, |_| Method::Model);
        fast.record(0.1, &[], &[]);
        fast.start(0.1, &w, None, |_| Method::Model);
        assert_eq!(fast.active_mut().len(), 1, "10 Hz: one at a time");
        fast.abort();
        assert!(fast.active_mut().is_empty());
    }
}
