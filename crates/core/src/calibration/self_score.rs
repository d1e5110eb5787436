//! Online self-scoring ("shadow fills"): every ping with four measured beams
//! is a labelled example for every partial pattern. On each such ping the
//! engine computes, for each of the 14 partial patterns, what the plain hold,
//! the adaptive hold, the pattern's model (when one is loaded) and, with one
//! or two beams left, the state-space base ([`crate::state_space`]) would have
//! filled had those beams been missing (the
//! estimator's fills against the engine's own window, [`super::Calibrator`]), and scores each fill against
//! the ping's four-beam solution. From the running scores it
//!
//! * **chooses the method** per pattern for the default method (`model`): the
//!   incumbent is replaced by a challenger only when the challenger's squared
//!   error is *significantly* lower (paired test on the same pings); so the
//!   choice is never measurably worse than the plain hold for long;
//! * **calibrates the covariance** per pattern and method: the open-direction
//!   covariance is scaled by `κ` = the running mean of NEES / dimension, so the
//!   running NEES stays at its dimension; `κ` is applied only when the
//!   consistency test rejects `κ = 1` (otherwise the trained / static
//!   calibration stands).
//!
//! # The statistics and their constants
//! Each score is an exponentially forgetting mean: a full ping at `t` weighs
//! `exp(−(t_now − t)/τ)`. `τ` ([`CalibrationConfig::tau_s`], default
//! [`DEFAULT_TAU_S`](crate::config::DEFAULT_TAU_S) = 60 s) is chosen from the time scales, not from a score:
//! long enough for ≥ [`MIN_EVIDENCE`] effective pings at 1 Hz (an exponential
//! window holds `n_eff ≈ 2τ/Δt` pings: 120 at 1 Hz, 1200 at 10 Hz), short
//! enough that a change of dynamics (a new survey leg, another seabed) is
//! followed within about a minute. The error of a fill is the squared norm of
//! its velocity error plus the squared errors of its filled beams (for one
//! missing beam the velocity is solved from three beams and only the filled
//! beam differs between methods).
//!
//! * Evidence: `n_eff = (Σw)²/Σw²`; nothing is decided below
//!   [`MIN_EVIDENCE`] = 30 effective pings (where the paired mean is close to
//!   normal).
//! * Switch: challenger `c` replaces incumbent `i` when
//!   `mean(d) + z·sd(d)/√n_eff < 0`, `d = e²_c − e²_i` on the same pings,
//!   `z` = [`SWITCH_Z`] = 3 (one-sided 0.13 %: the test is repeated on every
//!   ping, so a stricter level than the usual 2 keeps false switches rare).
//! * Covariance: `κ = mean(NEES/k)`, NEES against the four-beam solution with
//!   that solution's own noise taken out (its mean is `k` for a consistent
//!   covariance even when the reference is noisy); applied when `|κ − 1| > z·√(2/(k·n_eff))`
//!   (the standard deviation of a mean of `n_eff` χ²_k/k values under a
//!   consistent covariance), clamped to [[`KAPPA_MIN`], [`KAPPA_MAX`]]; a
//!   shrink applies the upper confidence limit `mean + z·se` (z = [`SHRINK_Z`](super::evidence::SHRINK_Z), the values' own
//!   spread), never the point estimate ([`scale_from`](super::evidence::scale_from)).
//!   Two memories: the τ mean and a [`KAPPA_LONG_MEMORY`]·τ mean each give a
//!   scale, the larger applies: the scale widens within τ when fills turn
//!   overconfident but shrinks only as fast as the long memory (a calm
//!   minute says little about the next manoeuvre; with one memory the scale
//!   collapsed on calm legs and the manoeuvres after them were overconfident
//!   on the MissBeamNet test split; docs/journal.md, 2026-12-25).
//! * Model evidence: a pattern's model is shadow-scored in rotation, about
//!   once per [`MODEL_SHADOW_CYCLE_S`] of DVL time ([`model_shadows_per_ping`]:
//!   1 model per full ping at 10 Hz, 10 at 1 Hz), so a 1 Hz DVL reaches
//!   [`MIN_EVIDENCE`] for its models within τ as a 10 Hz one does. Under a
//!   pass budget ([`CalibrationConfig::passes_per_ping`]) fewer run; the
//!   model's squared errors and the paired differences with it then forget
//!   at the share that still runs (`model_rate`: ⅕ at 1 Hz with budget 4),
//!   so the paired test keeps about the effective pings it has without a
//!   budget, gathered over a longer time: a budget slows the choice, it does
//!   not freeze it (forgetting in time kept the paired test under
//!   [`MIN_EVIDENCE`] and a model far worse than the hold for good;
//!   docs/journal.md, 2026-12-25). The
//!   NEES means forget in time (κ pools over the patterns of one size).
//! * Evidence, as reported ([`PatternReport::evidence`], `score_evidence` in
//!   `GapFillStatus`): the paired test's, the fewest effective pings over the
//!   challengers of the method in use, counting only the pings both were
//!   scored on; the test's z beside it ([`PatternReport::decision_z`]).
//! * Prior (too little evidence): the pattern's model when one is loaded (it
//!   passed the geometry, rate and window checks and was selected against the
//!   hold offline), the plain hold otherwise (the state-space base replaces
//!   it on evidence); `κ = 1`.
//!
//! The four-beam reference carries its own noise; for a DVL whose beam noise
//! is small against the fill error (as the A50's is; docs/journal.md,
//! 2026-12-25) it adds little to the scores and to NEES. The same
//! residuals give the beam-noise ratio `ρ` ([`SelfScore::noise_ratio`]) that
//! scales the measured beams' variance in the published covariance.

use super::candidates::{slot, CANDIDATES, MODEL_SLOT, SLOTS};
use super::evidence::{forgetting, scale_of_memories, Ew, KAPPA_LONG_MEMORY, KAPPA_MAX, KAPPA_MIN, MIN_EVIDENCE, SWITCH_Z};
use super::pooled::PooledNees;
use crate::config::CalibrationConfig;
use crate::fixed::{push_fixed_or_dash, Fixed};
use crate::outcome::Method;
use crate::pattern::Pattern;

/// Every pattern's model is shadow-scored about once per this many seconds of
/// full pings (in rotation over the 14 patterns): the cost budget is set per
/// second of DVL time, not per ping, so a 1 Hz DVL gathers as much model
/// evidence per [`DEFAULT_TAU_S`](crate::config::DEFAULT_TAU_S) as a 10 Hz one (about `2τ/1.4 s` ≈ 86
/// effective pings per pattern, over [`MIN_EVIDENCE`]).
pub(crate) const MODEL_SHADOW_CYCLE_S: f64 = 1.4;

/// Models shadow-scored per full ping at ping period `period_s`:
/// `⌈14·period/`[`MODEL_SHADOW_CYCLE_S`]`⌉` within 1..=14 (1 at 10 Hz, 10 at 1 Hz).
pub(crate) fn model_shadows_per_ping(period_s: f64) -> u64 {
    let k = (14.0 * period_s / MODEL_SHADOW_CYCLE_S - 1e-9).ceil();
    if k.is_finite() {
        (k as u64).clamp(1, 14)
    } else {
        1
    }
}

/// Pairs of candidates, `SLOTS·(SLOTS − 1)/2`.
const PAIRS: usize = SLOTS * (SLOTS - 1) / 2;

impl CalibrationConfig {
    /// Models shadow-scored per full ping at ping period `period_s`:
    /// [`model_shadows_per_ping`], at most half the pass budget (rounded up).
    pub(crate) fn model_shadows(&self, period_s: f64) -> u64 {
        let rotation = model_shadows_per_ping(period_s);
        match self.passes_per_ping {
            0 => rotation,
            b => rotation.min(u64::from(b.div_ceil(2))),
        }
    }

    /// Roll-outs running at once (each a model pass per full ping): as many as
    /// models are shadow-scored per ping without a budget, at most half the
    /// budget (rounded down, at least one).
    pub(crate) fn rollouts_at_once(&self, period_s: f64) -> usize {
        let rotation = model_shadows_per_ping(period_s) as usize;
        match self.passes_per_ping {
            0 => rotation,
            b => rotation.min((b as usize / 2).max(1)),
        }
    }
}

/// What one method's shadow fill scored on one full ping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ShadowError {
    /// Squared error: |v̂ − v|² + Σ over filled beams (b̂ − b)², m²/s².
    pub(crate) sq_error: f64,
    /// NEES in the open directions and their dimension, under the fill's
    /// uncalibrated covariance, with the four-beam reference's own noise taken
    /// out ([`crate::consistency::open_nees_debiased`]; `None` when nothing is
    /// open or no covariance).
    pub(crate) nees: Option<(f64, usize)>,
}

impl ShadowError {
    /// NEES/k and k where the NEES counts (finite, something open).
    fn nees_per_dim(&self) -> Option<(f64, usize)> {
        self.nees.filter(|(x, k)| x.is_finite() && *k > 0).map(|(x, k)| (x / k as f64, k))
    }
}

/// The running scores of one pattern.
#[derive(Debug, Clone, Default, PartialEq)]
struct PatternScore {
    last_stamp: Option<f64>,
    /// Per candidate: squared error.
    err: [Ew; SLOTS],
    /// Per candidate: NEES/k.
    nees: [Ew; SLOTS],
    /// Per candidate: NEES/k over [`KAPPA_LONG_MEMORY`] × τ.
    nees_long: [Ew; SLOTS],
    nees_k: [usize; SLOTS],
    /// Paired differences e²_a − e²_b for the pairs a < b, in the order of [`pair_index`].
    pair: [Ew; PAIRS],
    /// Which candidates were scored.
    seen: [bool; SLOTS],
    /// The current choice (slot), `None` = the default one.
    chosen: Option<usize>,
}

/// How fast one pattern's scores forget ([`PatternScore::update`]).
#[derive(Debug, Clone, Copy)]
struct Forgetting {
    /// The forgetting time constant, s of DVL time.
    tau_s: f64,
    /// The model's evidence forgets at this share of the holds' rate (1
    /// without a pass budget).
    model_rate: f64,
}

/// The paired difference e²_a − e²_b of two candidates' squared errors on
/// the pings where both were scored ([`PatternScore::paired`]).
#[derive(Debug, Clone, Copy)]
struct PairedDiff {
    /// Its mean, (m/s)².
    mean_m2ps2: f64,
    /// The standard error of the mean, (m/s)².
    se_m2ps2: f64,
    /// Effective number of pings behind it.
    n_eff: f64,
}

/// The index of the pair of slots `a ≠ b` in [`PatternScore::pair`] (the
/// pairs `(lo, hi)`, `lo < hi`, in lexicographic order: (0,1), (0,2), …) and
/// the sign that turns its `e²_lo − e²_hi` into `e²_a − e²_b`.
fn pair_index(a: usize, b: usize) -> (usize, f64) {
    let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
    (lo * (2 * SLOTS - lo - 1) / 2 + (hi - lo - 1), sign)
}

/// The pairs of slots `(lo, hi)`, `lo < hi`, in the order of [`pair_index`].
fn slot_pairs() -> impl Iterator<Item = (usize, usize)> {
    (0..SLOTS).flat_map(|a| (a + 1..SLOTS).map(move |b| (a, b)))
}

impl PatternScore {
    /// The paired tests behind the choice `inc` (a slot): over the challengers
    /// scored beside it, the fewest effective pings and the smallest z
    /// (`mean/se` of e²_challenger − e²_chosen: positive when the chosen fills
    /// better; 0 for a tie with no spread). Only pings where both were scored
    /// count, so a model shadow-scored in rotation or under a pass budget
    /// counts only its own pings. `None` when no challenger was scored beside it.
    fn decision(&self, inc: usize) -> Option<(f64, f64)> {
        self.challengers(inc)
            .map(|(_, PairedDiff { mean_m2ps2: mean, se_m2ps2: se, n_eff: n })| {
                let z = match mean {
                    _ if se > 0.0 => mean / se,
                    m if m > 0.0 => f64::INFINITY,
                    m if m < 0.0 => f64::NEG_INFINITY,
                    _ => 0.0,
                };
                (n, z)
            })
            .reduce(|a, b| (a.0.min(b.0), a.1.min(b.1)))
    }

    /// Adds one full ping's errors. The model's squared errors and the paired
    /// differences with it forget at `rate.model_rate` times the holds' rate (1
    /// without a pass budget; under one, the share of the budget-free model
    /// shadows that still run), so they keep as many effective pings as
    /// without a budget, over a longer time. The NEES means forget in time.
    fn update(&mut self, stamp: f64, rate: Forgetting, errs: &[Option<ShadowError>; SLOTS]) {
        let Forgetting { tau_s, model_rate } = rate;
        let lambda = forgetting(&mut self.last_stamp, stamp, tau_s);
        let lambda_long = lambda.powf(1.0 / KAPPA_LONG_MEMORY);
        let lambda_model = if model_rate < 1.0 { lambda.powf(model_rate) } else { lambda };
        for j in 0..SLOTS {
            self.err[j].decay(if j == MODEL_SLOT { lambda_model } else { lambda });
            self.nees[j].decay(lambda);
            self.nees_long[j].decay(lambda_long);
        }
        for (a, b) in slot_pairs() {
            // a pair with the model forgets at the model's rate
            let with_model = a == MODEL_SLOT || b == MODEL_SLOT;
            self.pair[pair_index(a, b).0].decay(if with_model { lambda_model } else { lambda });
        }
        for (j, e) in errs.iter().enumerate() {
            let Some(e) = e else { continue };
            self.seen[j] = true;
            self.err[j].add(e.sq_error);
            if let Some((x, k)) = e.nees_per_dim() {
                self.nees[j].add(x);
                self.nees_long[j].add(x);
                self.nees_k[j] = k;
            }
        }
        for (a, b) in slot_pairs() {
            if let (Some(x), Some(y)) = (errs[a], errs[b]) {
                self.pair[pair_index(a, b).0].add(x.sq_error - y.sq_error);
            }
        }
    }

    /// Mean, standard error and effective count of e²_a − e²_b on the pings
    /// where both were scored.
    fn paired(&self, a: usize, b: usize) -> PairedDiff {
        let (i, sign) = pair_index(a, b);
        let p = &self.pair[i];
        let (mean, se) = p.mean_and_se();
        PairedDiff { mean_m2ps2: sign * mean, se_m2ps2: se, n_eff: p.n_eff() }
    }

    /// The challengers of slot `inc` scored beside it, each with its paired
    /// mean, standard error and effective count of e²_challenger − e²_inc
    /// ([`PatternScore::paired`]).
    fn challengers(&self, inc: usize) -> impl Iterator<Item = (usize, PairedDiff)> + '_ {
        (0..SLOTS).filter(move |&c| c != inc && self.seen[c] && self.seen[inc]).map(move |c| (c, self.paired(c, inc)))
    }

    /// Re-decides the choice from the incumbent `inc`.
    fn decide(&mut self, inc: usize) {
        let mut best: Option<(usize, f64)> = None;
        for (c, PairedDiff { mean_m2ps2: mean, se_m2ps2: se, n_eff: n }) in self.challengers(inc) {
            if n >= MIN_EVIDENCE && mean + SWITCH_Z * se < 0.0 && best.is_none_or(|(_, m)| mean < m) {
                best = Some((c, mean));
            }
        }
        if let Some((c, _)) = best {
            self.chosen = Some(c);
        }
    }

    /// The covariance scale of candidate `j`: widen fast, shrink slowly. Each
    /// of the τ and the [`KAPPA_LONG_MEMORY`]·τ means gives a scale (1 unless
    /// it rejects 1, see [`scale_from`](super::evidence::scale_from)); the larger applies. A calm minute
    /// after a manoeuvre keeps the scale the manoeuvre needed until the long
    /// memory, too, says the fills got better. With `pooled`, a mean short of
    /// evidence takes its group's ([`PooledNees`]).
    fn kappa(&self, j: usize, missing: usize, pooled: Option<&PooledNees>) -> f64 {
        let k = self.nees_k[j];
        match pooled {
            Some(pooled) => pooled.kappa(missing, j, &self.nees[j], &self.nees_long[j], k),
            None => scale_of_memories(&self.nees[j], &self.nees_long[j], k),
        }
    }
}

/// One pattern's live scores, for diagnostics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PatternReport {
    /// The pattern.
    #[serde(serialize_with = "ser_pattern")]
    pub pattern: Pattern,
    /// Effective number of full pings behind the choice: of the paired tests
    /// between the method in use and its challengers, the fewest (only pings
    /// where both were scored count; a model shadow-scored in rotation or
    /// under a pass budget adds only the pings it ran on). The method's own
    /// scored pings when no challenger was scored beside it. The choice can
    /// move only from [`MIN_EVIDENCE`] on.
    pub evidence: f64,
    /// How firm the choice is: the smallest paired z of the method in use
    /// against its challengers (`mean/se` of e²_challenger − e²_chosen, so
    /// positive when the method in use fills better; a challenger replaces it
    /// below −[`SWITCH_Z`]); `None` without a challenger scored beside it.
    pub decision_z: Option<f64>,
    /// RMS error (√ mean squared error, m/s) per candidate in [`CANDIDATES`]
    /// order; `None` when not scored.
    pub rms: [Option<f64>; SLOTS],
    /// The method in use for this pattern (with the default method).
    pub chosen: Method,
    /// Whether the choice is still the default one (the model where loaded,
    /// else the plain hold): too little or no decisive evidence yet. Named
    /// `prior` in JSON and `method_is_prior` in `GapFillStatus`.
    #[serde(rename = "prior")]
    pub default_choice: bool,
    /// Covariance scale applied to the chosen method's open directions.
    pub kappa: f64,
    /// Running mean NEES/dimension of the chosen method, uncalibrated (`None` when none).
    pub nees_per_dim: Option<f64>,
}

impl PatternReport {
    /// The running RMS error of method `m`'s shadow fills, m/s (`None` when
    /// not scored, or `m` is not one of [`CANDIDATES`]).
    pub fn rms_of(&self, m: Method) -> Option<f64> {
        slot(m).and_then(|j| self.rms[j])
    }

    /// One line for `/diagnostics` and replay's summary: evidence, RMS per
    /// method, the method in use and its lead over the challengers (z), the
    /// covariance factor.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        // one buffer: the diagnostics write this for 14 patterns every period
        let mut s = String::with_capacity(160);
        let _ = write!(s, "{} full pings; RMS [m/s] ", Fixed(self.evidence, 0));
        for (k, (m, r)) in CANDIDATES.iter().zip(&self.rms).enumerate() {
            if k > 0 {
                s.push_str(", ");
            }
            s.push_str(m.name());
            s.push(' ');
            push_fixed_or_dash(&mut s, *r, 4);
        }
        let _ = write!(s, "; using {}{} (lead z ", self.chosen.name(), if self.default_choice { " (prior)" } else { "" });
        push_fixed_or_dash(&mut s, self.decision_z, 1);
        let _ = write!(s, "); cov x{} (raw NEES/dim ", Fixed(self.kappa, 2));
        push_fixed_or_dash(&mut s, self.nees_per_dim, 2);
        s.push(')');
        s
    }
}

fn ser_pattern<S: serde::Serializer>(p: &Pattern, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&p.name())
}

/// The per-pattern self-scores of one engine.
#[derive(Debug, Clone)]
pub(crate) struct SelfScore {
    config: CalibrationConfig,
    /// The four-beam residual χ² (1 dof) over full pings, and its weights.
    residual: Ew,
    residual_stamp: Option<f64>,
    /// Full pings scored so far (the model shadows rotate over the patterns).
    full_pings: u64,
    pats: Vec<PatternScore>,
    /// The shadow NEES pooled over the patterns of one size.
    pooled: PooledNees,
    /// Which patterns have a model (the default choice).
    has_model: [bool; 16],
    /// Models shadow-scored per full ping ([`model_shadows_per_ping`]).
    model_shadows: u64,
    /// `model_shadows` over the budget-free count: the model's evidence
    /// forgets at this share of the rate in time (1 without a budget).
    model_rate: f64,
}

impl SelfScore {
    /// Empty scores for a DVL pinging every `period_s` seconds; `has_model(p)`
    /// tells which patterns have a loaded model.
    pub(super) fn new(config: CalibrationConfig, period_s: f64, has_model: impl Fn(Pattern) -> bool) -> Self {
        let model_shadows = config.model_shadows(period_s);
        let mut hm = [false; 16];
        for p in Pattern::partial() {
            hm[p.bits() as usize] = has_model(p);
        }
        SelfScore {
            config,
            residual: Ew::default(),
            residual_stamp: None,
            full_pings: 0,
            pats: vec![PatternScore::default(); 16],
            pooled: PooledNees::default(),
            has_model: hm,
            model_shadows,
            model_rate: model_shadows as f64 / model_shadows_per_ping(period_s) as f64,
        }
    }

    /// Adds a full ping's four-beam residual `χ²` (`Σ wᵢ rᵢ²`, 1 degree of
    /// freedom) and returns the running beam-noise variance ratio
    /// `ρ = mean χ²` (actual / configured beam variance; 1 until
    /// [`MIN_EVIDENCE`] pings): the factor on the four-beam solution's
    /// covariance when its noise is taken out of the shadow NEES, and on the
    /// measured beams' variance in the published covariance
    /// ([`crate::engine::Engine::beam_noise_ratio`]).
    pub(super) fn observe_residual(&mut self, stamp: f64, chi2: f64) -> f64 {
        if chi2.is_finite() && stamp.is_finite() {
            let lambda = forgetting(&mut self.residual_stamp, stamp, self.config.tau_s);
            self.residual.decay(lambda);
            self.residual.add(chi2);
        }
        self.full_pings += 1;
        self.noise_ratio()
    }

    /// The running beam-noise variance ratio (see [`SelfScore::observe_residual`]).
    pub(super) fn noise_ratio(&self) -> f64 {
        if self.residual.n_eff() < MIN_EVIDENCE {
            return 1.0;
        }
        self.residual.mean().clamp(KAPPA_MIN, KAPPA_MAX)
    }

    /// True when self-scoring runs (`tau_s > 0`).
    pub(super) fn enabled(&self) -> bool {
        self.config.tau_s.is_finite() && self.config.tau_s > 0.0
    }

    /// The candidates to score for `p` on the current full ping: the holds
    /// always; the state-space base where the pattern leaves a direction open
    /// (with three beams every method but the model is the same solve); the model where one is loaded, for [`CalibrationConfig::model_shadows`]
    /// patterns per full ping in rotation (an LSTM pass costs far more than a
    /// hold fill; the measured costs are in docs/performance.md).
    pub(super) fn candidates(&self, p: Pattern) -> impl Iterator<Item = (usize, Method)> + '_ {
        let turn = Pattern::partial().iter().position(|&q| q == p).unwrap_or(0) as u64;
        let rotation = (self.full_pings.saturating_sub(1) * self.model_shadows) % 14;
        let due = (turn + 14 - rotation) % 14 < self.model_shadows;
        let model = self.has_model[p.bits() as usize & 15] && due;
        let open = p.measured_count() <= 2;
        CANDIDATES.into_iter().enumerate().filter(move |(_, m)| match m {
            Method::Model => model,
            Method::StateSpace => open,
            _ => true,
        })
    }

    /// The default choice's slot: the model where one is loaded, else the
    /// plain hold (the state-space base replaces it on evidence: started from
    /// it, the real A50's 2 s outages came out overconfident before any
    /// evidence, docs/journal.md 2026-12-25).
    fn default_slot(&self, p: Pattern) -> usize {
        if self.has_model[p.bits() as usize & 15] {
            MODEL_SLOT
        } else {
            0
        }
    }

    /// Adds one full ping's shadow errors for `p` (in [`CANDIDATES`] order)
    /// and re-decides the choice.
    pub(super) fn update(&mut self, p: Pattern, stamp: f64, errs: &[Option<ShadowError>; SLOTS]) {
        if !self.enabled() || !p.is_partial() || !stamp.is_finite() {
            return;
        }
        let default = self.default_slot(p);
        let s = &mut self.pats[p.bits() as usize];
        s.update(stamp, Forgetting { tau_s: self.config.tau_s, model_rate: self.model_rate }, errs);
        let inc = s.chosen.unwrap_or(default);
        s.decide(inc);
        for (j, e) in errs.iter().enumerate() {
            if let Some((x, k)) = e.and_then(|e| e.nees_per_dim()) {
                self.pooled.add(p.missing_count(), stamp, self.config.tau_s, j, x, k);
            }
        }
    }

    /// The method for `p` when the configured method is `configured`: the
    /// self-scored choice for the default `model`, the configured one otherwise.
    pub(super) fn method(&self, p: Pattern, configured: Method) -> Method {
        if configured != Method::Model || !self.enabled() || !p.is_partial() {
            return configured;
        }
        let s = &self.pats[p.bits() as usize];
        CANDIDATES[s.chosen.unwrap_or_else(|| self.default_slot(p))]
    }

    /// The covariance scale of a one-ping fill of `p` by `m` under the
    /// configured method `configured` (1 until the evidence rejects it, and
    /// always 1 for an explicitly configured method: only the default method
    /// self-calibrates). Where the pattern's own shadows are short of evidence
    /// its group's pooled ones stand in ([`PooledNees`]).
    pub(super) fn kappa(&self, p: Pattern, m: Method, configured: Method) -> f64 {
        self.kappa_from(p, m, configured, Some(&self.pooled))
    }

    /// The scale `κ` under the outage scale `γ` (roll-outs, outage ages):
    /// the pattern's own evidence only, as `γ` was learnt on top of it. (The
    /// pooled one-ping scale there made the MissBeamNet test's outages with
    /// short full stretches between them overconfident under a pass budget,
    /// docs/journal.md 2026-12-24.)
    pub(super) fn outage_kappa(&self, p: Pattern, m: Method, configured: Method) -> f64 {
        self.kappa_from(p, m, configured, None)
    }

    fn kappa_from(&self, p: Pattern, m: Method, configured: Method, pooled: Option<&PooledNees>) -> f64 {
        match slot(m) {
            Some(j) if configured == Method::Model && self.enabled() && p.is_partial() => {
                self.pats[p.bits() as usize].kappa(j, p.missing_count(), pooled)
            }
            _ => 1.0,
        }
    }

    /// Forgets everything (after a time reset).
    pub(super) fn reset(&mut self) {
        self.pats = vec![PatternScore::default(); 16];
        self.pooled = PooledNees::default();
        self.residual = Ew::default();
        self.residual_stamp = None;
        self.full_pings = 0;
    }

    /// The live scores of the 14 partial patterns.
    pub(super) fn report(&self) -> Vec<PatternReport> {
        Pattern::partial().into_iter().map(|p| self.pattern_report(p)).collect()
    }

    /// The live scores of partial pattern `p` (all empty for another pattern).
    pub(super) fn pattern_report(&self, p: Pattern) -> PatternReport {
        let s = &self.pats[p.bits() as usize & 15];
        let chosen = self.method(p, Method::Model);
        let j = slot(chosen).unwrap_or(0);
        let rms = std::array::from_fn(|c| (s.seen[c] && s.err[c].w > 0.0).then(|| s.err[c].mean().sqrt()));
        let decision = s.decision(j);
        PatternReport {
            pattern: p,
            evidence: decision.map_or_else(|| s.err[j].n_eff(), |(n, _)| n),
            decision_z: decision.map(|(_, z)| z),
            rms,
            chosen,
            default_choice: s.chosen.is_none(),
            kappa: self.kappa(p, chosen, Method::Model),
            nees_per_dim: (s.nees[j].w > 0.0).then(|| s.nees[j].mean()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(x: f64) -> Option<ShadowError> {
        Some(ShadowError { sq_error: x, nees: Some((x / 0.01, 1)) })
    }

    #[test]
    fn model_shadows_are_budgeted_per_second_so_a_1_hz_dvl_scores_every_model_often() {
        assert_eq!(model_shadows_per_ping(0.1), 1);
        assert_eq!(model_shadows_per_ping(1.0 / 26.0), 1);
        assert_eq!(model_shadows_per_ping(1.0), 10);
        assert_eq!(model_shadows_per_ping(5.0), 14);
        assert_eq!(model_shadows_per_ping(f64::NAN), 1);
        for (period_s, full_pings) in [(1.0, 14u64), (0.1, 140)] {
            let mut s = SelfScore::new(CalibrationConfig::default(), period_s, |_| true);
            let mut scored = [0u64; 16];
            for _ in 0..full_pings {
                s.observe_residual(0.0, 1.0);
                for p in Pattern::partial() {
                    scored[p.bits() as usize] += s.candidates(p).filter(|(_, m)| *m == Method::Model).count() as u64;
                }
            }
            // 14 s of pings: every model about ten times, at either rate
            for p in Pattern::partial() {
                assert!((10..=14).contains(&scored[p.bits() as usize]), "{period_s} s: {} scored {}", p.name(), scored[p.bits() as usize]);
            }
        }
    }

    #[test]
    fn kappa_widens_within_tau_but_shrinks_only_as_the_long_memory_allows() {
        let p = Pattern::from_missing(&[0, 1]);
        let nees = |x: f64| Some(ShadowError { sq_error: 0.001, nees: Some((2.0 * x, 2)) });
        let mut s = SelfScore::new(CalibrationConfig::default(), 1.0, |_| false);
        // 5 minutes of fills 4× overconfident (a manoeuvring stretch), 1 Hz
        for k in 0..300 {
            s.update(p, k as f64, &[nees(4.0), nees(4.0), None, None]);
        }
        let widened = s.kappa(p, Method::Hold, Method::Model);
        assert!((widened - 4.0).abs() < 0.1, "{widened}");
        // then 3 minutes of calm fills (NEES/k 0.1): the τ mean says shrink, the long memory does not yet
        for k in 300..480 {
            s.update(p, k as f64, &[nees(0.1), nees(0.1), None, None]);
        }
        let after_calm = s.kappa(p, Method::Hold, Method::Model);
        assert!(after_calm > 1.0, "shrank too soon: {after_calm}");
        // a fresh score that only saw the calm stretch shrinks
        let mut fresh = SelfScore::new(CalibrationConfig::default(), 1.0, |_| false);
        for k in 0..600 {
            fresh.update(p, k as f64, &[nees(0.1), nees(0.1), None, None]);
        }
        let calm = fresh.kappa(p, Method::Hold, Method::Model);
        assert!(calm < 0.2, "{calm}");
    }

    #[test]
    fn under_a_budget_a_pattern_short_of_its_own_evidence_widens_with_its_group() {
        // 1 Hz, budget 4: two model shadows per full ping, each model every 5 s; every
        // model's fills 3× overconfident, the holds' consistent
        let config = CalibrationConfig { passes_per_ping: 4, ..CalibrationConfig::default() };
        let mut s = SelfScore::new(config, 1.0, |_| true);
        let shadow = |x: f64, k: usize| Some(ShadowError { sq_error: 0.001, nees: Some((x * k as f64, k)) });
        for t in 0..120 {
            s.observe_residual(t as f64, 1.0);
            for p in Pattern::partial() {
                let k = p.missing_count() - 1;
                let mut errs = [shadow(1.0, k), shadow(1.0, k), None, None];
                if s.candidates(p).any(|(_, m)| m == Method::Model) {
                    errs[2] = shadow(3.0, k);
                }
                s.update(p, t as f64, &errs);
            }
        }
        let p = Pattern::from_missing(&[0, 1]);
        let own = &s.pats[p.bits() as usize].nees[2];
        assert!(own.n_eff() < MIN_EVIDENCE, "own evidence {}", own.n_eff());
        let kappa = s.kappa(p, Method::Model, Method::Model);
        assert!((kappa - 3.0).abs() < 0.3, "pooled κ {kappa}");
        // at outage ages the pattern's own evidence only: not enough, κ = 1
        assert_eq!(s.outage_kappa(p, Method::Model, Method::Model), 1.0);
    }

    #[test]
    fn prior_until_evidence_then_the_significant_winner() {
        let p = Pattern::from_missing(&[0, 1]);
        let mut s = SelfScore::new(CalibrationConfig::default(), 1.0, |_| true);
        assert_eq!(s.method(p, Method::Model), Method::Model);
        assert_eq!(s.method(p, Method::Hold), Method::Hold);
        // the model is clearly worse than the hold: after enough pings the hold takes over
        for k in 0..200 {
            let j = if k % 2 == 0 { 1.0 } else { 0.5 };
            s.update(p, k as f64 * 0.1, &[err(0.001 * j), err(0.0012 * j), err(0.004 * j), None]);
            if k < 20 {
                assert_eq!(s.method(p, Method::Model), Method::Model, "{k}");
            }
        }
        assert_eq!(s.method(p, Method::Model), Method::Hold);
        let r = s.report().into_iter().find(|r| r.pattern == p).unwrap();
        assert!(!r.default_choice && r.evidence > MIN_EVIDENCE);
    }

    /// Two minutes (or `secs`) at 1 Hz of pattern m12 under `passes_per_ping`, the model
    /// scored when due with `model_sq(t)`, the holds with their own; returns the scores.
    fn run_budgeted(passes_per_ping: u32, secs: usize, model_sq: impl Fn(f64) -> f64) -> SelfScore {
        let p = Pattern::from_missing(&[0, 1]);
        let e = |x: f64| Some(ShadowError { sq_error: x, nees: None });
        let mut s = SelfScore::new(CalibrationConfig { passes_per_ping, ..CalibrationConfig::default() }, 1.0, |_| true);
        for t in 0..secs {
            s.observe_residual(t as f64, 1.0);
            let j = 1.0 + 0.5 * (t as f64 * 0.7).sin();
            let model = s.candidates(p).any(|(_, m)| m == Method::Model).then(|| model_sq(t as f64));
            s.update(p, t as f64, &[e(0.002 * j), e(0.0015 * j), model.and_then(e), None]);
        }
        s
    }

    #[test]
    fn the_evidence_is_the_choices_paired_pings_so_a_pass_budget_shows_in_it() {
        let p = Pattern::from_missing(&[0, 1]);
        // the model fills best (by 30–50 %), its scores vary from ping to ping
        let model = |t: f64| 0.0010 * (1.0 + 0.5 * (t * 0.7).sin()) * (1.0 + 0.3 * t.cos());
        // no budget: the model every 1.4 s, 86 pings in two minutes (the holds had 120)
        let free = run_budgeted(0, 120, model).pattern_report(p);
        assert!((50.0..86.0).contains(&free.evidence), "{free:?}");
        assert!(free.decision_z.is_some_and(|z| z > SWITCH_Z), "{free:?}");
        // budget 4: two model shadows a ping over 14 patterns, each model every 7 s: 17 pings
        let budgeted = run_budgeted(4, 120, model).pattern_report(p);
        assert!(budgeted.evidence <= 17.0 && budgeted.evidence > 10.0, "{budgeted:?}");
        assert!(budgeted.decision_z.is_some_and(|z| z > 0.0 && z < free.decision_z.unwrap_or(0.0)), "{budgeted:?}");
        assert_eq!(budgeted.chosen, Method::Model);
    }

    #[test]
    fn under_a_pass_budget_a_model_worse_than_the_hold_is_still_replaced() {
        let p = Pattern::from_missing(&[0, 1]);
        // the model fills twice as badly as the plain hold; budget 4 at 1 Hz scores it every 7 s,
        // about 17 paired pings per τ in time: its evidence forgets at a fifth of the rate, so
        // it reaches MIN_EVIDENCE and the hold takes over (forgetting in time froze the choice)
        let model = |t: f64| 0.004 * (1.0 + 0.5 * (t * 0.7).sin());
        let s = run_budgeted(4, 600, model);
        assert_eq!(s.method(p, Method::Model), Method::AdaptiveHold, "{:?}", s.pattern_report(p));
        let r = s.pattern_report(p);
        assert!(!r.default_choice && r.evidence >= MIN_EVIDENCE, "{r:?}");
    }

    #[test]
    fn no_switch_on_a_tie_and_kappa_one_when_consistent() {
        let p = Pattern::from_missing(&[2]);
        let mut s = SelfScore::new(CalibrationConfig::default(), 1.0, |_| false);
        for k in 0..500 {
            let e = if k % 2 == 0 { 0.02 } else { 0.0 };
            // hold and adaptive hold alternate being better: no significant winner
            let (a, b) = if k % 4 < 2 { (e, 0.01) } else { (0.01, e) };
            s.update(p, k as f64, &[Some(ShadowError { sq_error: a, nees: Some((1.0, 1)) }), err(b), None, None]);
        }
        assert_eq!(s.method(p, Method::Model), Method::Hold);
        assert_eq!(s.kappa(p, Method::Hold, Method::Model), 1.0);
    }

    #[test]
    fn off_means_the_configured_method() {
        let p = Pattern::from_missing(&[0]);
        let mut s = SelfScore::new(CalibrationConfig { tau_s: 0.0, ..CalibrationConfig::default() }, 1.0, |_| false);
        for k in 0..100 {
            s.update(p, k as f64, &[err(1.0), err(0.0), None, None]);
        }
        assert_eq!(s.method(p, Method::Model), Method::Model);
        assert_eq!(s.kappa(p, Method::Hold, Method::Model), 1.0);
    }

    #[test]
    fn the_state_space_base_is_a_candidate_where_a_direction_is_open() {
        let s = SelfScore::new(CalibrationConfig::default(), 1.0, |p| p == Pattern::from_missing(&[0, 1]));
        let with_model = Pattern::from_missing(&[0, 1]);
        let no_model = Pattern::from_missing(&[2, 3]);
        let three_beams = Pattern::from_missing(&[0]);
        assert_eq!(s.method(with_model, Method::Model), Method::Model);
        assert_eq!(s.method(no_model, Method::Model), Method::Hold, "until evidence: the plain hold");
        assert_eq!(s.method(three_beams, Method::Model), Method::Hold, "three beams: one solve for every method");
        let has = |p: Pattern| s.candidates(p).any(|(_, m)| m == Method::StateSpace);
        assert!(has(with_model) && has(no_model) && has(Pattern::from_missing(&[0, 1, 2])));
        assert!(!has(three_beams));
        assert_eq!(CANDIDATES[MODEL_SLOT], Method::Model);
        // every pair of slots has its own index
        let mut seen = [false; PAIRS];
        for (a, b) in slot_pairs() {
            let (i, sign) = pair_index(a, b);
            assert!(!seen[i] && sign == 1.0 && pair_index(b, a) == (i, -1.0));
            seen[i] = true;
        }
        assert!(seen.iter().all(|&x| x));
    }
}
