//! Deferring a suspect four-beam ping to decide it with the next ping in hand.
//!
//! A Janus residual says that a four-beam ping is inconsistent but not which
//! beam is off: only a prediction can ([`crate::faults`]). From one side the
//! best prediction is the last velocity, and on a manoeuvring vehicle it is off
//! by the acceleration times the period, so it can name the wrong beam. Between
//! two clean neighbours the velocity is known to second order, so a driver that
//! may publish a suspect ping one DVL period late does better. The whole of it
//! is here: the decision ([`can_defer`], [`should_defer`], [`next_solve`], [`two_sided`]), the
//! deferred ping a driver keeps ([`Deferral`]) and the rule that releases it.
//!
//! 1. The driver offers each ping to its [`Deferral`], which keeps it when the
//!    engine says so ([`crate::engine::Engine::defers`]): a four-beam ping
//!    whose residual is over `fault.lookahead_gate_sigma`, on a DVL whose
//!    period is at most `fault.lookahead_max_s`.
//! 2. When the next ping arrives, the driver takes the deferred one
//!    ([`Deferral::take`]) and steps it with the new one as its next
//!    ([`crate::engine::Engine::step_with_next`]), then offers the new one.
//!    Without a next ping within [`Deferral::max_wait`] (the DVL stopped, or
//!    the recording ends) it takes the deferred one and steps it alone,
//!    deciding it from one side as before.
//!
//! The next ping counts only when it is a consistent four-beam ping at most
//! `lookahead_max_s` later. The prediction is then the linear interpolation
//! at the deferred ping ([`two_sided`]), counted in whole DVL periods to each
//! neighbour (`a`, `b`, each at least one): a DVL pings at whole periods, and
//! message stamps jitter (a DVL that stamps on arrival bunches its stamps; a
//! ping weighted by such a stamp could be decided from one side alone). Its
//! beam variance is the learnt (or stand-in) one-period variance times the
//! bridge factor `a·b/(a+b)` (½ midway), what a random-walk velocity pinned at
//! both ends leaves. The four-beam solve is a candidate too, so a deferred ping
//! whose four beams agree with both neighbours best is published as measured;
//! that is why the deferring gate may be lower than the one-sided
//! `residual_gate_sigma`.
//!
//! What it costs: latency of one DVL period on deferred pings only; a
//! downstream filter that fuses by stamp (robot_localization with
//! `smooth_lagged_data: true`) takes them at their own time. Nothing changes
//! on a DVL whose period is longer than `lookahead_max_s`, nor on pings under
//! the gate. Measured figures: `docs/journal.md`.

use std::time::Duration;

use nalgebra::Vector3;

use crate::config::EngineConfig;
use crate::faults::{Prediction, ResidualContext, Screener};
use crate::geometry::BeamGeometry;
use crate::pattern::Pattern;
use crate::sample::CleanSample;
use crate::window::{TimeEvent, Window};

/// A four-beam solve of a neighbouring ping: one side of a two-sided prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NeighbourSolve {
    /// Its stamp, s.
    pub(crate) stamp: f64,
    /// Its four-beam least-squares velocity, m/s.
    pub(crate) velocity: Vector3<f64>,
}

/// True when any ping may wait for the next one: deferring is on at the
/// configured DVL period and the window has a velocity to predict from (the
/// cheap half of the decision, asked before a ping is validated).
pub(crate) fn can_defer(config: &EngineConfig, window: &Window) -> bool {
    config.fault.defers_at(config.sample_period_s) && window.last().is_some()
}

/// True when the ping `clean` should wait for the next one, where
/// [`can_defer`] holds: its stamp needs no time reset and it is suspect
/// ([`Screener::is_suspect`], judged in `ctx`).
pub(crate) fn should_defer(
    window: &Window,
    screener: &Screener,
    geometry: &BeamGeometry,
    clean: &CleanSample,
    ctx: ResidualContext,
) -> bool {
    window.check(clean.stamp) == TimeEvent::Ok && screener.is_suspect(geometry, clean, ctx)
}

/// The four-beam solve of `next` (validated, judged in `ctx`) when it can be
/// the far side of a two-sided prediction for the ping at `stamp`: at most
/// `fault.lookahead_max_s` later, four beams, consistent.
pub(crate) fn next_solve(
    config: &EngineConfig,
    screener: &Screener,
    geometry: &BeamGeometry,
    stamp: f64,
    next: &CleanSample,
    ctx: ResidualContext,
) -> Option<NeighbourSolve> {
    let dt = next.stamp - stamp;
    if !(config.fault.defers_at(config.sample_period_s) && dt > 0.0 && dt <= config.fault.lookahead_max_s) {
        return None;
    }
    if next.pattern != Pattern::ALL_MEASURED || screener.is_inconsistent(geometry, next, ctx) {
        return None;
    }
    let velocity = geometry.solve(next.pattern, &next.beams, &next.weights)?;
    Some(NeighbourSolve { stamp: next.stamp, velocity })
}

/// The prediction at `stamp` between `last` (the window's last entry) and
/// `next`, with `var_per_period_mps2` the one-period beam variance and
/// `period_s` the DVL's period: the linear interpolation, and the variance
/// times the bridge factor `a·b/(a+b)`, `a`, `b` the whole periods to each
/// side (rounded, at least one: [`whole_periods`]). No device velocity:
/// between two measured neighbours it knows less than they do.
pub(crate) fn two_sided(last: &NeighbourSolve, next: &NeighbourSolve, stamp: f64, var_per_period_mps2: f64, period_s: f64) -> Prediction {
    let a = whole_periods(stamp - last.stamp, period_s);
    let b = whole_periods(next.stamp - stamp, period_s);
    let velocity = last.velocity + (next.velocity - last.velocity) * (a / (a + b));
    Prediction { velocity, beam_var_mps2: var_per_period_mps2 * a * b / (a + b), periods: a, device: None, two_sided: true }
}

/// `dt_s` in whole DVL periods of `period_s`: rounded, at least one.
pub(crate) fn whole_periods(dt_s: f64, period_s: f64) -> f64 {
    (dt_s / period_s).round().max(1.0)
}

/// The ping a driver defers (any type of its own, `T`: the decoded message
/// with whatever it carries), and the rule that releases it: with the next
/// message ([`Deferral::take`] on its arrival), or alone after
/// [`Deferral::max_wait`] without one.
#[derive(Debug, Clone)]
pub struct Deferral<T> {
    deferred: Option<T>,
    max_wait_s: f64,
}

impl<T> Deferral<T> {
    /// Nothing deferred yet, for pings of an engine configured as `config`
    /// (already checked: [`crate::engine::Engine::new`] refuses a
    /// `fault.lookahead_max_s` outside its range).
    pub fn new(config: &EngineConfig) -> Self {
        Deferral { deferred: None, max_wait_s: config.fault.lookahead_max_s }
    }

    /// On a new message: the deferred ping, to be stepped first, with the new
    /// message's sample as its next ([`crate::engine::Engine::step_with_next`]);
    /// at the end of the wait or of a recording: the deferred ping, to be
    /// stepped alone. `None` when nothing waits.
    pub fn take(&mut self) -> Option<T> {
        self.deferred.take()
    }

    /// Keeps `item` for the next message when `defers` (the engine's verdict
    /// on its sample, [`crate::engine::Engine::defers`]) is true, and gives
    /// it back, to be stepped now, otherwise. Call it after [`Deferral::take`]
    /// has released (and the driver has stepped) any earlier one.
    pub fn offer(&mut self, item: T, defers: bool) -> Option<T> {
        if defers && self.deferred.is_none() {
            self.deferred = Some(item);
            None
        } else {
            Some(item)
        }
    }

    /// True while a ping waits.
    pub fn is_waiting(&self) -> bool {
        self.deferred.is_some()
    }

    /// How long a deferred ping waits for the next message at most
    /// (`fault.lookahead_max_s`).
    pub fn max_wait(&self) -> Duration {
        Duration::from_secs_f64(self.max_wait_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solve(stamp: f64, v: [f64; 3]) -> NeighbourSolve {
        NeighbourSolve { stamp, velocity: Vector3::from(v) }
    }

    #[test]
    fn midway_the_prediction_is_the_mean_of_the_neighbours_with_half_the_one_period_variance() {
        let p = two_sided(&solve(10.0, [1.0, 0.2, 0.1]), &solve(10.2, [1.2, 0.0, 0.1]), 10.1, 0.004, 0.1);
        assert!((p.velocity - Vector3::new(1.1, 0.1, 0.1)).norm() < 1e-12, "{}", p.velocity);
        assert!((p.beam_var_mps2 - 0.002).abs() < 1e-12, "{}", p.beam_var_mps2);
        assert!(p.two_sided && p.device.is_none());
    }

    #[test]
    fn a_lost_ping_on_one_side_makes_the_prediction_lean_to_the_other() {
        let p = two_sided(&solve(9.0, [0.0; 3]), &solve(12.0, [3.0, 0.0, 0.0]), 11.0, 1.0, 1.0);
        assert!((p.velocity.x - 2.0).abs() < 1e-12, "{}", p.velocity);
        assert!((p.beam_var_mps2 - 2.0 / 3.0).abs() < 1e-12, "{}", p.beam_var_mps2);
        assert!((p.periods - 2.0).abs() < 1e-12);
    }

    #[test]
    fn stamps_that_bunch_count_as_whole_periods() {
        // a DVL that stamps on arrival: a ping 7 ms after its neighbour is still a period after it
        let p = two_sided(&solve(20.0, [1.0, 0.0, 0.0]), &solve(20.124, [1.2, 0.0, 0.0]), 20.007, 0.004, 0.1);
        assert!((p.velocity.x - 1.1).abs() < 1e-12, "{}", p.velocity);
        assert_eq!(whole_periods(0.26, 0.1), 3.0);
    }

    #[test]
    fn a_deferral_keeps_one_ping_until_it_is_taken_and_gives_back_what_it_does_not_keep() {
        let mut d = Deferral::new(&EngineConfig::default());
        assert_eq!(d.offer(1, false), Some(1), "not suspect: stepped now");
        assert_eq!(d.offer(2, true), None);
        assert!(d.is_waiting());
        assert_eq!(d.offer(3, true), Some(3), "one at a time: take the first before offering another");
        assert_eq!(d.take(), Some(2));
        assert!(!d.is_waiting() && d.take().is_none());
        assert_eq!(d.max_wait(), Duration::from_secs_f64(0.25));
    }
}
