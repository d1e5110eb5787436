//! The engine: one DVL sample in → completed beams, velocity, covariance and
//! status out. Plain synchronous Rust with no ROS in it; the live node, bag
//! replay, evaluation and training all call [`Engine::step`] (the node and
//! replay [`Engine::step_with_next`] for a suspect ping they deferred).
//!
//! One step, in order ([`Engine::step`]):
//! 1. validate the sample ([`CleanSample::from_sample`]);
//! 2. apply the time rules to its stamp (duplicate → error; a gap or a
//!    backwards jump resets the history);
//! 3. screen it for faulty beams ([`crate::faults`]: an excluded beam is
//!    missing from here on, marked [`BeamSource::Excluded`]; a ping a driver
//!    deferred to the next one, [`Engine::step_with_next`], from both sides:
//!    [`crate::defer`]);
//! 4. its outage age (time since the last solved, ≥ 3-beam, sample);
//! 5. plan the fill ([`crate::calibration`]: method, covariance factors, guard);
//! 6. fill ([`crate::estimator`]);
//! 7. let the calibrator learn from the ping (before it enters the window;
//!    a ping with an excluded beam is no four-beam reference);
//! 8. record it in the window; from a four-beam ping, start roll-outs;
//! 9. answer ([`StepOutput`]; withheld when a covariance in it is not finite
//!    or not positive semi-definite: [`crate::output_guard`]).
//!
//! The types a driver hands in and gets back are re-exported here
//! (`engine::{Engine, EngineConfig, DvlSample, StepOutput, …}`).

pub use crate::config::{CalibrationConfig, EngineConfig, DEFAULT_PASSES_PER_PING};
pub use crate::error::EngineError;
pub use crate::estimator::PERIOD_TOLERANCE;
pub use crate::outcome::{Estimate, Fallback, Fill, LiveChoice, Method, StepOutput, UnknownMethod, Withheld};
pub use crate::sample::{BeamReject, CleanSample, DvlSample, BAD_VELOCITY_SENTINEL_MPS};

use crate::beam_covariance::completed_beam_covariance;
use crate::calibration::{Calibrator, OutageScaleReport, PatternReport, Ping};
use crate::defer::{self, NeighbourSolve};
use crate::estimator::{window_entry, Estimator, FillPlan};
use crate::faults::{self, Prediction, ResidualContext, Screened, Screener};
use crate::geometry::{BeamGeometry, BEAMS};
use crate::model::{ModelBank, PassCounts};
use crate::output_guard;
use crate::pattern::Pattern;
use crate::vertical::{self, DepthRowUse};
use crate::window::{BeamSource, TimeEvent, Window};
use nalgebra::{DMatrix, Matrix3, Matrix4};

/// The gap-filling engine: the fill maths, the window, the outage clock and
/// the online calibration.
#[derive(Debug, Clone)]
pub struct Engine {
    est: Estimator,
    window: Window,
    /// Stamp of the last solved (≥ 3-beam) sample: where outage ages count from.
    last_solved_stamp: Option<f64>,
    calib: Calibrator,
    /// The faulty-beam screening and what it has learnt.
    screener: Screener,
}

/// What the engine publishes for a sample before it is recorded
/// ([`Engine::plan_and_fill`]).
struct Planned {
    /// The fill, with the published covariance.
    estimate: Estimate,
    /// The self-scored choice, for the status.
    live: Option<LiveChoice>,
    /// The completed beams' 4 × 4 covariance.
    beam_covariance: Option<Matrix4<f64>>,
    /// Whether the fill used the depth rate.
    depth_row: DepthRowUse,
}

/// How a step went besides its fill, for [`Engine::answer`].
struct StepFacts {
    /// What the time rules said of the stamp.
    time_event: TimeEvent,
    /// Outage age, s (∞ without an earlier solved sample).
    age_s: f64,
    /// The four-beam error velocity as measured, m/s.
    error_velocity: Option<f64>,
}

impl Engine {
    /// Builds an engine; the window keeps the DVL's pings at its own rate.
    pub fn new(config: EngineConfig, bank: ModelBank) -> Result<Self, EngineError> {
        let geometry = BeamGeometry::new(config.geometry.clone())?;
        check_config(&config)?;
        let calib = Calibrator::new(&config, |p| bank.get(p).is_some());
        let window = Window::new(config.window);
        let screener = Screener::new(config.fault);
        let est = Estimator::new(config, geometry, bank);
        Ok(Engine { window, est, last_solved_stamp: None, calib, screener })
    }

    /// One step: validate, apply the time rules, plan, fill, learn, record,
    /// answer (the module docs list the order). Errors leave the state unchanged.
    pub fn step(&mut self, s: &DvlSample) -> Result<StepOutput, EngineError> {
        self.step_with_next(s, None)
    }

    /// [`Engine::step`] for a ping a driver deferred ([`Engine::defers`])
    /// with the ping that came after it, `next` (not stepped yet): a consistent
    /// four-beam `next` at most `fault.lookahead_max_s` later makes the
    /// faulty-beam screening two-sided ([`crate::defer`]); any other
    /// `next`, or `None`, gives exactly [`Engine::step`].
    pub fn step_with_next(&mut self, s: &DvlSample, next: Option<&DvlSample>) -> Result<StepOutput, EngineError> {
        let clean = self.est.clean(s)?;
        let next = next.and_then(|n| self.next_solve(clean.stamp, n));
        let time_event = self.admit(clean.stamp)?;
        let error_velocity = self.error_velocity(&clean);
        let (screened, prediction) = self.screen(clean, s, next.as_ref());
        self.screener.learn(self.est.geometry(), &screened, prediction.as_ref());
        let clean = &screened.sample;
        let age_s = self.outage_age(clean, time_event);
        let planned = self.plan_and_fill(&screened, age_s);
        let est = &planned.estimate;
        let flagged = faults::flag_distrusts(&self.est.config().fault, s.device_valid);
        self.screener.learn_device_agreement(&screened, est.velocity.as_ref().ok(), s);
        let time_ok = time_event == TimeEvent::Ok;
        let ping = Ping { clean, published: est, time_ok, last_solved_stamp: self.last_solved_stamp, flagged };
        self.calib.observe(&mut self.est, &self.window, &ping);
        self.record(clean, est, age_s);
        if ping.is_reference() {
            self.calib.start_rollouts(clean.stamp, &self.window, &self.est);
        }
        Ok(self.answer(&screened, planned, StepFacts { time_event, age_s, error_velocity }))
    }

    /// What [`Engine::step`] would publish for `s` now, without recording
    /// anything (window, outage age, calibration stay as they are): the fill
    /// of the default method with its self-scored choice and calibration.
    /// Evaluation asks this of every pattern on a ping whose truth is known
    /// ("had these beams been missing here, the node would have published").
    pub fn preview(&mut self, s: &DvlSample) -> Result<Estimate, EngineError> {
        let clean = self.est.clean(s)?;
        let ev = self.window.check(clean.stamp);
        if ev == TimeEvent::Duplicate {
            return Err(EngineError::DuplicateStamp(clean.stamp));
        }
        if !matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) {
            let screened = self.screen(clean, s, None).0;
            let age = self.outage_age(&screened.sample, ev);
            return Ok(self.plan_and_fill(&screened, age).estimate);
        }
        // the step would start from an empty window (and, going backwards, a fresh calibration)
        let empty = Window::new(*self.window.config());
        let saved_window = std::mem::replace(&mut self.window, empty);
        let saved_calib = (ev == TimeEvent::BackwardsReset).then(|| {
            let mut fresh = self.calib.clone();
            fresh.reset();
            std::mem::replace(&mut self.calib, fresh)
        });
        let screened = self.screen(clean, s, None).0;
        let age = self.outage_age(&screened.sample, ev);
        let est = self.plan_and_fill(&screened, age).estimate;
        self.window = saved_window;
        if let Some(calib) = saved_calib {
            self.calib = calib;
        }
        Ok(est)
    }

    /// What the engine would estimate for `sample` against `window` (a history
    /// of one's own, e.g. the true one) with `age_s` since the last solved
    /// sample, with the configured method and the static calibration, without
    /// touching the engine's own window: a shadow fill, for scoring a method
    /// on a ping whose truth is known.
    pub fn shadow_estimate(&mut self, sample: &DvlSample, window: &Window, age_s: f64) -> Result<Estimate, EngineError> {
        let clean = self.est.clean(sample)?;
        let plan = FillPlan::fixed(self.est.config().method);
        Ok(self.est.fill(&clean, age_s, window, &plan))
    }

    /// Forgets all history (as after a backwards jump in time).
    pub fn reset(&mut self) {
        self.window.clear();
        self.est.reset_base(true);
        self.est.depth_aid_mut().reset();
        self.last_solved_stamp = None;
        self.calib.reset();
    }

    /// Validates a raw sample with the configured limits ([`CleanSample::from_sample`]).
    pub fn clean(&self, s: &DvlSample) -> Result<CleanSample, EngineError> {
        self.est.clean(s)
    }

    /// The time rules for `stamp`: a duplicate is an error; a gap or a
    /// backwards jump resets the outage clock (and, backwards, the calibration).
    fn admit(&mut self, stamp: f64) -> Result<TimeEvent, EngineError> {
        let ev = self.window.check(stamp);
        if ev == TimeEvent::Duplicate {
            return Err(EngineError::DuplicateStamp(stamp));
        }
        self.window.admit(stamp);
        if matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) {
            self.last_solved_stamp = None;
            self.est.reset_base(ev == TimeEvent::BackwardsReset);
        }
        if ev == TimeEvent::BackwardsReset {
            self.calib.reset();
        }
        Ok(ev)
    }

    /// The four-beam error velocity of `clean` as measured (before screening), m/s.
    fn error_velocity(&self, clean: &CleanSample) -> Option<f64> {
        (clean.pattern == Pattern::ALL_MEASURED).then(|| self.est.geometry().error_velocity(&clean.beams))
    }

    /// True when a driver that may publish late should defer `s` to the next
    /// ping and then call [`Engine::step_with_next`] ([`crate::defer`]): a
    /// four-beam ping over `fault.lookahead_gate_sigma` (or trusted-flagged),
    /// with a window to predict from and no time reset, on a DVL whose period
    /// is at most `fault.lookahead_max_s`. Changes nothing.
    pub fn defers(&self, s: &DvlSample) -> bool {
        if !defer::can_defer(self.est.config(), &self.window) {
            return false;
        }
        let Ok(clean) = self.est.clean(s) else { return false };
        defer::should_defer(&self.window, &self.screener, self.est.geometry(), &clean, self.context(s))
    }

    /// The four-beam solve of `next` when it can be the far side of a
    /// two-sided prediction for the ping at `stamp` ([`defer::next_solve`]).
    fn next_solve(&self, stamp: f64, next: &DvlSample) -> Option<NeighbourSolve> {
        let c = self.est.clean(next).ok()?;
        defer::next_solve(self.est.config(), &self.screener, self.est.geometry(), stamp, &c, self.context(next))
    }

    /// What the residual of `s` is judged with ([`Screener::context`]).
    fn context(&self, s: &DvlSample) -> ResidualContext {
        self.screener.context(s.device_valid, self.calib.beam_noise_ratio())
    }

    /// Screens `clean` for faulty beams ([`crate::faults`]) against the
    /// window's last velocity, whose beam variance is the learnt innovation
    /// scale (the hold's σ until learnt) times the periods since that entry
    /// (at least one), or, with the `next` ping's solve, against the
    /// interpolation between the two ([`defer::two_sided`]); with the
    /// prediction it used.
    fn screen(&self, clean: CleanSample, s: &DvlSample, next: Option<&NeighbourSolve>) -> (Screened, Option<Prediction>) {
        let cfg = self.est.config();
        let per_period = self.screener.var_per_period(cfg.hold_sigma_mps.powi(2));
        let prediction = self.window.last().map(|last| match next {
            Some(n) => {
                let last = NeighbourSolve { stamp: last.stamp, velocity: last.velocity };
                defer::two_sided(&last, n, clean.stamp, per_period, cfg.sample_period_s)
            }
            None => self.screener.one_sided(last, &clean, per_period, cfg.sample_period_s),
        });
        (self.screener.screen(self.est.geometry(), clean, self.context(s), prediction.as_ref()), prediction)
    }

    /// The outage age of `clean` (0 with ≥ 3 beams; ∞ with no earlier
    /// solved sample or after a time reset `ev`).
    fn outage_age(&self, clean: &CleanSample, ev: TimeEvent) -> f64 {
        if clean.pattern.measured_count() >= 3 {
            return 0.0;
        }
        match self.last_solved_stamp {
            Some(t) if !matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) => clean.stamp - t,
            _ => f64::INFINITY,
        }
    }

    /// What the engine publishes for `screened` at outage age `age`: the
    /// calibrator's plan, filled against the engine's window, the covariance
    /// floored and widened by the exclusion's ambiguity.
    fn plan_and_fill(&mut self, screened: &Screened, age: f64) -> Planned {
        let clean = &screened.sample;
        let (plan, live) = self.calib.plan(clean.pattern, age);
        let mut est = self.est.fill(clean, age, &self.window, &plan);
        let depth_row = self.aid_with_depth(clean, &mut est);
        let mut beam_cov = None;
        if let Some(c) = est.covariance.as_mut() {
            let floor_mps = self.est.config().min_sigma_mps;
            let unfloored = *c;
            // a four-beam exclusion adds how unsure the faulty beam's choice is
            *c = floor_covariance(c, floor_mps) + screened.ambiguity.unwrap_or_else(Matrix3::zeros);
            // the measured beams' variance as the fill used it (floored as the velocity is)
            let var = match est.measured_beam_var_mps2 {
                Some(used) => used.map(|v| v.max(floor_mps * floor_mps)),
                None => clean.weights.map(|w| if w > 0.0 { (plan.beam_var_scale / w).max(floor_mps * floor_mps) } else { f64::NAN }),
            };
            beam_cov = Some(completed_beam_covariance(self.est.geometry(), clean.pattern, &var, &unfloored, c));
        }
        for i in (0..BEAMS).filter(|&i| screened.excluded[i]) {
            if est.source[i] == BeamSource::Filled {
                est.source[i] = BeamSource::Excluded;
            }
        }
        // the default method with no model for this pattern: say so, as the model method always did
        let open = (1..=2).contains(&clean.pattern.measured_count());
        if self.est.config().method == Method::Model
            && plan.method != Method::Model
            && open
            && est.velocity.is_ok()
            && self.est.bank().get(clean.pattern).is_none()
        {
            est.fallback = Some(Fallback::NoModel);
        }
        Planned { estimate: est, live, beam_covariance: beam_cov, depth_row }
    }

    /// Conditions the fill `est` of `clean` on the ping's depth rate where
    /// the measured beams leave directions open ([`crate::vertical`]): the
    /// velocity, its covariance and the filled beams; what the row did.
    fn aid_with_depth(&self, clean: &CleanSample, est: &mut Estimate) -> DepthRowUse {
        let (Ok(v), Some(cov)) = (est.velocity, est.covariance) else {
            return DepthRowUse::NotNeeded;
        };
        if clean.pattern.measured_count() >= 3 {
            return DepthRowUse::NotNeeded;
        }
        let open = self.est.open_basis(clean.pattern);
        let scored = self.calib.active();
        match vertical::condition(&self.est.config().depth_row, self.est.depth_aid(), scored, (clean, open), &v, &cov) {
            Ok(aided) => {
                est.velocity = Ok(aided.velocity);
                est.covariance = Some(aided.covariance);
                let geometry = self.est.geometry();
                for i in (0..BEAMS).filter(|&i| est.source[i] == BeamSource::Filled) {
                    est.beams[i] = geometry.row(i).dot(&aided.velocity);
                }
                DepthRowUse::Used
            }
            Err(why) => why,
        }
    }

    /// Records `clean` (estimated as `est` at outage age `age`): the outage
    /// clock, the depth rate's noise, and the window when it has a velocity.
    fn record(&mut self, clean: &CleanSample, est: &Estimate, age: f64) {
        if clean.pattern.measured_count() >= 3 {
            self.last_solved_stamp = Some(clean.stamp);
        }
        if let (true, Ok(u), Some(cov)) = (clean.pattern == Pattern::ALL_MEASURED, est.velocity, est.covariance) {
            self.est.depth_aid_mut().noise.observe(clean, &u, &cov);
        }
        // only the state_space method and the default one (a self-scoring candidate) read the
        // base: the others pay nothing for it
        if matches!(self.est.config().method, Method::StateSpace | Method::Model) {
            self.est.learn_base(clean, est.velocity.as_ref().ok(), self.calib.beam_noise_ratio());
        }
        if let Ok(v) = est.velocity {
            let next = window_entry(clean, est, v, age, &self.window);
            self.window.push(next);
        }
    }

    /// The answer for `screened`, published as `planned`, with the step's `facts`.
    fn answer(&self, screened: &Screened, planned: Planned, facts: StepFacts) -> StepOutput {
        let Planned { estimate: est, live, beam_covariance: beam_cov, depth_row } = planned;
        let StepFacts { time_event: ev, age_s: age, error_velocity } = facts;
        let ok = est.velocity.is_ok();
        let clean = &screened.sample;
        output_guard::guarded(StepOutput {
            stamp: clean.stamp,
            pattern: clean.pattern,
            beams: est.beams,
            source: est.source,
            rejected: clean.rejected,
            device_velocity_rejected: clean.device_velocity_rejected,
            excluded: screened.why,
            velocity: est.velocity.ok(),
            covariance: if ok { est.covariance } else { None },
            beam_covariance: beam_cov.filter(|_| ok),
            fill: if ok { est.fill } else { None },
            withheld: est.velocity.err(),
            fallback: est.fallback,
            model_id: est.model_id,
            envelope_clamped: est.envelope_clamped && ok,
            outage_age_s: if age.is_finite() { age } else { 0.0 },
            error_velocity,
            time_event: ev,
            live: if ok { live } else { None },
            depth_row,
        })
    }

    /// The configuration in force.
    pub fn config(&self) -> &EngineConfig {
        self.est.config()
    }

    /// The beam geometry.
    pub fn geometry(&self) -> &BeamGeometry {
        self.est.geometry()
    }

    /// The model bank.
    pub fn bank(&self) -> &ModelBank {
        self.est.bank()
    }

    /// The window (read-only).
    pub fn window(&self) -> &Window {
        &self.window
    }

    /// Orthonormal basis of the open directions of a pattern.
    pub fn open_basis(&self, p: Pattern) -> &DMatrix<f64> {
        self.est.open_basis(p)
    }

    /// True when the online self-scoring runs ([`crate::calibration`]): the
    /// default method (`model`) with a positive forgetting time constant.
    pub fn self_scoring(&self) -> bool {
        self.calib.active()
    }

    /// The live self-scores of the 14 partial patterns (meaningful when
    /// [`Engine::self_scoring`]).
    pub fn self_score(&self) -> Vec<PatternReport> {
        self.calib.report()
    }

    /// The outage covariance scales learnt by the shadow roll-outs
    /// (meaningful when [`Engine::self_scoring`]).
    pub fn outage_scales(&self) -> Vec<OutageScaleReport> {
        self.calib.outage_scales()
    }

    /// The factor ρ on the measured beams' variance in the published
    /// covariance: with the default method's self-scoring, the running
    /// beam-noise ratio (mean four-beam residual χ² over four-beam pings, i.e.
    /// actual / configured beam variance; 1 until enough pings); 1 with
    /// self-scoring off or an explicit method.
    pub fn beam_noise_ratio(&self) -> f64 {
        self.calib.beam_noise_ratio()
    }

    /// How many model passes the engine ran and how many repeated passes it
    /// answered from the last pass of the same model on the same input
    /// ([`crate::model::memo`]); for benchmarks and tests.
    pub fn pass_counts(&self) -> PassCounts {
        self.est.pass_counts()
    }

    /// Turns the reuse of repeated model passes on (the default) or off. The
    /// outputs are the same bits either way (a reused pass is the same model on
    /// the same input; pinned by `tests/pass_reuse.rs`); off is that test's
    /// reference.
    pub fn set_pass_reuse(&mut self, on: bool) {
        self.est.set_pass_reuse(on);
    }

    /// Pairs a pattern's shadow pass with its roll-out's step in one weight
    /// sweep (on), or runs each alone (off). The default is what pays off on
    /// this CPU ([`crate::model::Isa::pairs_pay_off`]); the outputs are the
    /// same bits either way (pinned by `tests/pass_reuse.rs`). Needs the reuse on.
    pub fn set_pass_pairing(&mut self, on: bool) {
        self.est.set_pass_pairing(on);
    }
}

/// `c` with every eigenvalue raised to at least `floor_mps²` (the published
/// σ floor); `c` itself, bit for bit, when it is already above (or the floor is 0).
fn floor_covariance(c: &Matrix3<f64>, floor_mps: f64) -> Matrix3<f64> {
    let floor = floor_mps * floor_mps;
    if floor <= 0.0 {
        return *c;
    }
    let eig = c.symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= floor) {
        return *c;
    }
    let raised = eig.eigenvalues.map(|l| l.max(floor));
    eig.eigenvectors * Matrix3::from_diagonal(&raised) * eig.eigenvectors.transpose()
}

/// Checks the numbers of `config` that the geometry does not.
fn check_config(config: &EngineConfig) -> Result<(), EngineError> {
    let positive = |x: f64| x.is_finite() && x > 0.0;
    for (name, v) in [
        ("sample_period_s", config.sample_period_s),
        ("beam_sigma_mps", config.beam_sigma_mps),
        ("max_beam_mps", config.max_beam_mps),
        ("max_speed_mps", config.max_speed_mps),
        ("max_outage_s", config.max_outage_s),
        ("hold_sigma_mps", config.hold_sigma_mps),
        ("window.max_gap_s", config.window.max_gap_s),
    ] {
        if !positive(v) {
            return Err(EngineError::Config(format!("`{name}` must be a finite positive number, got {v}")));
        }
    }
    config.fault.check().map_err(EngineError::Config)?;
    if !(config.min_sigma_mps.is_finite() && config.min_sigma_mps >= 0.0) {
        return Err(EngineError::Config(format!(
            "`min_sigma_mps` must be 0 (none) or a finite positive number, got {}",
            config.min_sigma_mps
        )));
    }
    if config.window.length == 0 || config.window.length > 64 {
        return Err(EngineError::Config(format!("`window.length` must be 1..=64, got {}", config.window.length)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sigma_floor_raises_only_the_directions_below_it() {
        let c = Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-8, 4e-4, 1e-2));
        assert_eq!(floor_covariance(&c, 0.0), c);
        assert_eq!(floor_covariance(&c, 1e-4), c, "already above: the same bits");
        let f = floor_covariance(&c, 0.002);
        let e = f.symmetric_eigenvalues();
        assert!(e.iter().all(|&l| l >= 0.002f64.powi(2) * (1.0 - 1e-9)), "{e:?}");
        assert!((f[(1, 1)] - 4e-4).abs() < 1e-15 && (f[(2, 2)] - 1e-2).abs() < 1e-15, "{f}");
    }
}
