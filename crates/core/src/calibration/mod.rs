//! Online calibration of the default method: what the engine learns from the
//! DVL's own four-beam pings, owned by one [`Calibrator`].
//!
//! * [`self_score`]: on every four-beam ping, shadow fills of the 14 partial
//!   patterns (had those beams been missing here) scored against the ping's
//!   four-beam solve: the per-pattern method choice and the open-direction
//!   covariance factor `κ`; the four-beam residuals give the beam-noise ratio `ρ`.
//! * [`rollout`]: shadow outages replayed on pings whose truth is known
//!   (roll-outs from four-beam pings, mirrors of real outages): the outage
//!   factor `γ(age)` and the outage guard (the plain hold where the method is
//!   measurably worse at that age).
//!
//! The engine asks two things: [`Calibrator::plan`] (how to fill this sample:
//! method, `κ·γ`, `ρ`, guard) and [`Calibrator::observe`] (learn from this ping,
//! before it enters the window), then [`Calibrator::start_rollouts`] once a
//! four-beam ping has entered it. Only the default method (`model`) with
//! `self_score.tau_s > 0` calibrates; otherwise every plan is the configured
//! method with `κ = ρ = 1`.

mod candidates;
mod evidence;
mod outage_report;
mod pooled;
mod rollout;
mod self_score;

#[allow(unused_imports)]
pub(crate) use candidates::CANDIDATES;
#[allow(unused_imports)] // the constants the module docs and the engine's tests name
pub(crate) use evidence::{KAPPA_LONG_MEMORY, KAPPA_MAX, KAPPA_MIN};
pub use evidence::{MIN_EVIDENCE, SWITCH_Z};
pub use outage_report::OutageScaleReport;
#[allow(unused_imports)]
pub(crate) use rollout::{AGE_EDGES_S, ROLLOUT_MAX_S};
pub use self_score::PatternReport;
#[allow(unused_imports)]
pub(crate) use self_score::{model_shadows_per_ping, MODEL_SHADOW_CYCLE_S};

use nalgebra::{Matrix3, Vector3};

use crate::config::EngineConfig;
use crate::estimator::{window_entry, Estimator, FillPlan, HoldStart, PairedFill};
use crate::faults::residual_chi2;
use crate::outcome::{Estimate, LiveChoice, Method};
use crate::pattern::Pattern;
use crate::sample::CleanSample;
use crate::state_space::{ShadowBeliefs, VelocityBelief};
use crate::vertical::ShadowTrial;
use crate::window::Window;
use candidates::SLOTS;
use rollout::{HoldScore, OutageSpan, RolloutScore, Rollouts};
use self_score::{SelfScore, ShadowError};

/// One ping as the calibrator observes it, before it enters the window.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ping<'a> {
    /// The validated sample.
    pub(crate) clean: &'a CleanSample,
    /// What the engine published for it.
    pub(crate) published: &'a Estimate,
    /// The time rules accepted its stamp as is (no reset).
    pub(crate) time_ok: bool,
    /// Stamp of the last solved (≥ 3-beam) sample before it, s.
    pub(crate) last_solved_stamp: Option<f64>,
    /// The DVL flagged the ping invalid and the screening counts the flag
    /// ([`crate::faults::flag_distrusts`]): no reference.
    pub(crate) flagged: bool,
}

impl Ping<'_> {
    /// A four-beam ping (nothing excluded) with a velocity, an unbroken
    /// history and no invalid flag from the DVL: a truth for every partial pattern.
    pub(crate) fn is_reference(&self) -> bool {
        self.clean.pattern == Pattern::ALL_MEASURED && self.published.velocity.is_ok() && self.time_ok && !self.flagged
    }
}

/// A four-beam ping's solve as the truth the shadow fills and roll-outs are
/// scored against.
#[derive(Debug, Clone, Copy)]
struct Truth {
    /// The four-beam velocity, m/s.
    velocity_mps: Vector3<f64>,
    /// Its covariance at the measured beam noise, (m/s)².
    covariance_m2ps2: Matrix3<f64>,
}

/// What one roll-out step fills ([`roll_step`]).
#[derive(Debug, Clone, Copy)]
struct RollStep {
    /// The pattern hidden.
    pattern: Pattern,
    /// The method filling it.
    method: Method,
    /// Outage age of the fill, s.
    age_s: f64,
}

/// The self-scores, roll-outs (with mirrors and the outage guard) and the
/// covariance factors they give.
#[derive(Debug, Clone)]
pub(crate) struct Calibrator {
    /// The configured method: only `model` calibrates.
    configured: Method,
    score: SelfScore,
    rollouts: Rollouts,
}

impl Calibrator {
    /// Empty scores for the engine configured as `config` (its calibration
    /// parameters, method, ping period and outage limit); `has_model(p)` tells
    /// which patterns have a loaded model.
    pub(crate) fn new(config: &EngineConfig, has_model: impl Fn(Pattern) -> bool) -> Self {
        let (calibration, period_s) = (config.self_score, config.sample_period_s);
        Calibrator {
            configured: config.method,
            score: SelfScore::new(calibration, period_s, has_model),
            rollouts: Rollouts::new(calibration, period_s, config.max_outage_s),
        }
    }

    /// True when the online calibration runs: the default method with a
    /// positive forgetting time constant.
    pub(crate) fn active(&self) -> bool {
        self.score.enabled() && self.configured == Method::Model
    }

    /// Forgets everything (after a backwards jump in time).
    pub(crate) fn reset(&mut self) {
        self.score.reset();
        self.rollouts.reset();
    }

    /// The plan for a sample of pattern `p` at outage age `age_s`: the
    /// self-scored method (the plain hold where the outage guard acts, held
    /// from the hold track), `κ` times the roll-outs' `γ(age)` and `ρ`; and,
    /// for partial patterns while calibrating, the choice for the status.
    pub(crate) fn plan(&self, p: Pattern, age_s: f64) -> (FillPlan, Option<LiveChoice>) {
        let active = self.active();
        let mut method = self.score.method(p, self.configured);
        let guard = active && self.rollouts.hold_is_better(p, method, age_s);
        if guard {
            // the outage guard: at this age the roll-outs show the method worse than the hold
            method = Method::Hold;
        }
        let outage_age = self.rollouts.is_outage_age(age_s);
        let mut kappa =
            if outage_age { self.score.outage_kappa(p, method, self.configured) } else { self.score.kappa(p, method, self.configured) };
        if active {
            match self.rollouts.learnt_scale(p, method, age_s) {
                // an outage older than one ping: the roll-outs' scale on top
                Some(gamma) => kappa *= gamma,
                // not learnt yet: a shrink measured on single pings is not carried to older ages
                None if outage_age => kappa = kappa.max(1.0),
                None => {}
            }
        }
        let live = (active && p.is_partial()).then(|| {
            let r = self.score.pattern_report(p);
            LiveChoice {
                method,
                default_choice: r.default_choice,
                outage_guard: guard,
                covariance_scale: kappa,
                evidence: r.evidence,
                rms_mps: r.rms_of(method),
                hold_rms_mps: r.rms_of(Method::Hold),
            }
        });
        let hold_start = if guard { HoldStart::HoldTrack } else { HoldStart::LastVelocity };
        (FillPlan { method, open_cov_scale: kappa, beam_var_scale: self.beam_noise_ratio(), hold_start, belief: None }, live)
    }

    /// Learns from `ping` against the engine's window `w` (before the ping
    /// enters it): a four-beam ping scores the shadow fills and advances the
    /// roll-outs; a partial ping with a velocity carries the roll-outs it can
    /// (and mirrors the engine's outage); any other ping ends them.
    pub(crate) fn observe(&mut self, est: &mut Estimator, w: &Window, ping: &Ping) {
        if !self.active() {
            return;
        }
        let c = ping.clean;
        if c.pattern.is_partial() && ping.published.velocity.is_ok() && ping.time_ok {
            // no truth for every pattern here: the roll-outs that can go on are filled, unscored
            self.carry_rollouts(est, w, c, ping.last_solved_stamp);
        } else if !ping.is_reference() {
            // no velocity, or the history broke: a roll-out cannot go on
            self.rollouts.abort();
        }
        if c.pattern != Pattern::ALL_MEASURED {
            return;
        }
        // the reference's covariance at the configured σ (the residual rescales it)
        let cov = est.geometry().normal_matrix(Pattern::ALL_MEASURED, &c.weights).try_inverse();
        if let (Ok(v), Some(cov)) = (ping.published.velocity, cov) {
            let shadow_age = ping.last_solved_stamp.map_or(f64::INFINITY, |t| c.stamp - t);
            // the reference's covariance at the measured beam noise, for both scorings
            let truth = Truth { velocity_mps: v, covariance_m2ps2: cov * self.observe_residual(est, c, &v) };
            if w.last().is_some() && shadow_age.is_finite() && ping.is_reference() {
                self.pair_passes(est, w, c, shadow_age);
            }
            if w.last().is_some() && shadow_age.is_finite() {
                self.shadow_score(est, w, c, &truth, shadow_age);
            }
            if ping.is_reference() {
                self.advance_rollouts(est, c, &truth);
            }
        }
    }

    /// Starts roll-outs from the four-beam ping at `stamp` that has just
    /// entered the engine's window `w`.
    pub(crate) fn start_rollouts(&mut self, stamp: f64, w: &Window, est: &Estimator) {
        if self.active() {
            let (score, configured) = (&self.score, self.configured);
            self.rollouts.start(stamp, w, est.base_belief(), |p| score.method(p, configured));
        }
    }

    /// The four-beam residual χ² (1 dof, [`residual_chi2`]) of `c` against its solve `v`: the beam
    /// noise against the configured σ; returns the running ratio ρ.
    fn observe_residual(&mut self, est: &Estimator, c: &CleanSample, v: &Vector3<f64>) -> f64 {
        self.score.observe_residual(c.stamp, residual_chi2(est.geometry(), c, v))
    }

    /// Runs the model pass of each running model roll-out's next step on the
    /// four-beam ping `c` together with the shadow fill of the same pattern
    /// (against the engine's window `w` at `shadow_age`), one weight sweep for
    /// both ([`Estimator::pair_passes`]); the shadow scoring and the roll-outs
    /// then find their outputs in the pass memo. Changes no output bit.
    fn pair_passes(&self, est: &mut Estimator, w: &Window, c: &CleanSample, shadow_age: f64) {
        for r in self.rollouts.active().iter().filter(|r| r.method == Method::Model && r.pattern.measured_count() <= 2) {
            if self.score.candidates(r.pattern).any(|(_, m)| m == Method::Model) {
                let shadow = PairedFill { window: w, age_s: shadow_age };
                let step = PairedFill { window: &r.window, age_s: c.stamp - r.start_stamp };
                est.pair_passes(&c.masked(r.pattern), shadow, step);
            }
        }
    }

    /// Shadow fills of every partial pattern for the four-beam ping `c`
    /// against window `w`, scored against its solve `truth` (its covariance
    /// with ρ applied); `age` is what the outage age would have been.
    fn shadow_score(&mut self, est: &mut Estimator, w: &Window, c: &CleanSample, truth: &Truth, age: f64) {
        // the state-space base's fills of every open pattern, from one prediction
        let base_fills = est.state_space_shadows(c, age);
        for p in Pattern::partial() {
            let masked = c.masked(p);
            let mut errs = [None; SLOTS];
            let mut cands = [None; SLOTS];
            for (j, m) in self.score.candidates(p) {
                cands[j] = Some(m);
            }
            for (j, m) in cands.iter().enumerate().filter_map(|(j, m)| m.map(|m| (j, m))) {
                let fill = if m == Method::StateSpace {
                    base_fills.as_ref().and_then(|f| f.by_pattern[p.bits() as usize]).map(|b| ShadowFill {
                        velocity_mps: b.velocity,
                        covariance_m2ps2: Some(b.covariance),
                        beams_mps: est.geometry().beams_from_velocity(&b.velocity),
                    })
                } else {
                    let a = if p.measured_count() >= 3 { 0.0 } else { age };
                    let e = est.fill(&masked, a, w, &FillPlan::fixed(m));
                    e.velocity.ok().map(|v| ShadowFill { velocity_mps: v, covariance_m2ps2: e.covariance, beams_mps: e.beams })
                };
                let Some(fill) = fill else { continue };
                let reference_noise = match (m, &base_fills) {
                    (Method::StateSpace, Some(shadows)) => state_space_reference_noise(p, truth, shadows),
                    _ => truth.covariance_m2ps2,
                };
                errs[j] = Some(shadow_error(est, p, c, truth, &fill, &reference_noise));
            }
            self.score.update(p, c.stamp, &errs);
            self.try_depth_row(est, w, &masked, truth, age);
        }
    }

    /// Scores the depth-rate row on the fill the engine would publish for
    /// `masked` (its plan: method and covariance factors) against `truth`
    /// ([`crate::vertical::DepthAid::observe_shadow`]); nothing without depth
    /// and attitude or where three beams or more are measured.
    fn try_depth_row(&self, est: &mut Estimator, w: &Window, masked: &CleanSample, truth: &Truth, age: f64) {
        let p = masked.pattern;
        if p.measured_count() > 2 || masked.depth_rate_mps.is_none() || masked.dvl_to_ned.is_none() {
            return;
        }
        let plan = self.plan(p, age).0;
        let e = est.fill(masked, age, w, &plan);
        if let (Ok(v), Some(cov)) = (e.velocity, e.covariance) {
            let open = est.open_basis(p).clone();
            let trial = ShadowTrial { pattern: p, clean: masked, open: &open, truth_mps: &truth.velocity_mps };
            let config = est.config().depth_row;
            est.depth_aid_mut().observe_shadow(&config, trial, &v, &cov);
        }
    }

    /// Advances every running roll-out by the four-beam ping `c`: fill the
    /// hidden pattern against the roll-out's window, score it against `c`'s
    /// solve `truth`, feed the fill into that window; the same for the plain
    /// hold beside it (the outage guard).
    fn advance_rollouts(&mut self, est: &mut Estimator, c: &CleanSample, truth: &Truth) {
        let mut scores = Vec::new();
        let mut failed = Vec::new();
        for r in self.rollouts.active_mut() {
            let age = c.stamp - r.start_stamp;
            let step = RollStep { pattern: r.pattern, method: r.method, age_s: age };
            let Some((v, Some(cov))) = roll_step(est, &self.score, c, step, (&mut r.window, &mut r.belief)) else {
                failed.push(r.id);
                continue;
            };
            let nees_per_dim = rollout::score_fill(est.open_basis(r.pattern), &v, &cov, truth);
            let hold = r.hold_window.as_mut().and_then(|w| {
                let step = RollStep { method: Method::Hold, ..step };
                let (v, cov) = roll_step(est, &self.score, c, step, (w, &mut None))?;
                let nees_per_dim = rollout::score_fill(est.open_basis(r.pattern), &v, &cov?, truth);
                Some(HoldScore { nees_per_dim, sq_error_m2ps2: (v - truth.velocity_mps).norm_squared() })
            });
            let sq_error_m2ps2 = (v - truth.velocity_mps).norm_squared();
            scores.push(RolloutScore { rollout_id: r.id, age_s: age, nees_per_dim, sq_error_m2ps2, hold });
        }
        self.rollouts.record(c.stamp, &scores, &failed);
    }

    /// Carries the roll-outs through the partial ping `c` (time in order):
    /// mirrors the engine's own outage (window `w`, last solved sample at
    /// `last_solved_stamp`), ends the roll-outs that need a beam `c` lacks,
    /// and fills the others (and their hold tracks) from `c`'s beams, unscored.
    fn carry_rollouts(&mut self, est: &mut Estimator, w: &Window, c: &CleanSample, last_solved_stamp: Option<f64>) {
        if let Some(t0) = last_solved_stamp {
            let method = self.score.method(c.pattern, self.configured);
            let span = OutageSpan { stamp_s: c.stamp, last_solved_stamp_s: t0 };
            self.rollouts.mirror_outage(c.pattern, span, w, est.base_belief(), method);
        }
        self.rollouts.keep_through(c.stamp, c.pattern);
        let mut failed = Vec::new();
        for r in self.rollouts.active_mut() {
            let age = c.stamp - r.start_stamp;
            let step = RollStep { pattern: r.pattern, method: r.method, age_s: age };
            let method_ok = roll_step(est, &self.score, c, step, (&mut r.window, &mut r.belief)).is_some();
            let hold_step = RollStep { method: Method::Hold, ..step };
            let hold_ok = r.hold_window.as_mut().is_none_or(|w| roll_step(est, &self.score, c, hold_step, (w, &mut None)).is_some());
            if !(method_ok && hold_ok) {
                failed.push(r.id);
            }
        }
        self.rollouts.end_failed(&failed);
    }

    /// The factor ρ on the measured beams' variance: the running beam-noise
    /// ratio while calibrating, 1 otherwise.
    pub(crate) fn beam_noise_ratio(&self) -> f64 {
        if self.active() {
            self.score.noise_ratio()
        } else {
            1.0
        }
    }

    /// The live self-scores of the 14 partial patterns.
    pub(crate) fn report(&self) -> Vec<PatternReport> {
        self.score.report()
    }

    /// The outage covariance scales learnt by the roll-outs.
    pub(crate) fn outage_scales(&self) -> Vec<OutageScaleReport> {
        self.rollouts.report()
    }
}

/// One shadow fill: what a method would have published had the pattern's beams been missing.
#[derive(Debug, Clone, Copy)]
struct ShadowFill {
    /// The velocity, m/s.
    velocity_mps: Vector3<f64>,
    /// Its covariance, (m/s)², uncalibrated.
    covariance_m2ps2: Option<Matrix3<f64>>,
    /// The completed beams, m/s (the missing ones filled).
    beams_mps: [f64; crate::geometry::BEAMS],
}

/// The score of `fill` of pattern `p` on the four-beam ping `c` whose solve
/// is `truth`: the squared velocity error plus the filled beams', and the
/// open-direction NEES with `reference_noise` (the reference's noise as it
/// reaches the difference) taken out.
fn shadow_error(
    est: &Estimator,
    p: Pattern,
    c: &CleanSample,
    truth: &Truth,
    fill: &ShadowFill,
    reference_noise: &Matrix3<f64>,
) -> ShadowError {
    let dv = fill.velocity_mps - truth.velocity_mps;
    let beam_se: f64 = p.missing_beams().map(|i| (fill.beams_mps[i] - c.beams[i]).powi(2)).sum();
    let open_k = 3usize.saturating_sub(p.measured_count());
    let nees = match fill.covariance_m2ps2 {
        Some(cov) if open_k > 0 => Some(crate::consistency::open_nees_debiased(est.open_basis(p), &dv, &cov, reference_noise)),
        _ => None,
    };
    ShadowError { sq_error: dv.norm_squared() + beam_se, nees }
}

/// The four-beam reference's noise as it reaches the state-space base's
/// shadow fill of `p` minus the reference: the base's open directions are
/// corrected by the ping's own measured beams (through the prediction's
/// correlations), so its error shares noise with the reference,
/// `Cov(fill − ref) = P + R − C − Cᵀ` ([`ShadowBeliefs::error_cross_covariance`]),
/// and `R − C − Cᵀ` is what the NEES takes out; `R` alone reads low where the
/// beams are noisy (κ collapsed on the noisy-DVL bench). `R` when the base has no fill of `p`.
fn state_space_reference_noise(p: Pattern, truth: &Truth, shadows: &ShadowBeliefs) -> Matrix3<f64> {
    let r = truth.covariance_m2ps2;
    match shadows.by_pattern[p.bits() as usize] {
        Some(post) => {
            let cross = shadows.error_cross_covariance(&post, &r);
            r - cross - cross.transpose()
        }
        None => r,
    }
}

/// One roll-out step on ping `c`: hides `step.pattern`, fills it with
/// `step.method` at outage age `step.age_s` against the roll-out's window and
/// base belief `state` (under that method's κ, without the roll-out scale) and
/// feeds the fill into both, as the engine does in a real outage. The fill's
/// velocity and covariance; `None` when it has no velocity (nothing is fed
/// then), or a `state_space` roll-out has no belief of its own.
fn roll_step(
    est: &mut Estimator,
    score: &SelfScore,
    c: &CleanSample,
    step: RollStep,
    state: (&mut Window, &mut Option<VelocityBelief>),
) -> Option<(Vector3<f64>, Option<Matrix3<f64>>)> {
    let RollStep { pattern: p, method, age_s: age } = step;
    let (w, belief) = state;
    let masked = c.masked(p);
    let state_space = method == Method::StateSpace;
    let kappa = score.outage_kappa(p, method, Method::Model);
    if state_space && belief.is_none() {
        return None;
    }
    let e = est.fill(&masked, age, w, &FillPlan { belief: *belief, ..FillPlan::scaled(method, kappa) });
    let v = e.velocity.ok()?;
    let next = window_entry(&masked, &e, v, age, w);
    w.push(next);
    if state_space {
        *belief = est.carry_belief(*belief, &masked, 1.0);
    }
    Some((v, e.covariance))
}
