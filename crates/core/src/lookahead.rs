//! Deciding a suspect four-beam ping with the next ping in hand.
//!
//! A Janus residual says that a four-beam ping is inconsistent but not which
//! beam is off: only a prediction can ([`crate::faults`]). From one side the
//! best prediction is the last velocity, and on a manoeuvring vehicle it is off
//! by the acceleration times the period; on the A50's faulty pings it named
//! the wrong beam at 6 of 35 faulty pings. Between two clean neighbours the
//! velocity is known to second order, so a driver that may publish a suspect
//! ping one DVL period late does better:
//!
//! 1. it asks [`crate::engine::Engine::holds_for_next`] of each ping: a
//!    four-beam ping whose residual is over `fault.lookahead_gate_sigma`, on
//!    a DVL whose period is at most `fault.lookahead_max_s`, is held;
//! 2. when the next ping arrives it steps the held one with it
//!    ([`crate::engine::Engine::step_with_next`]), then the new one; without a
//!    next ping within `fault.lookahead_max_s` (the DVL stopped, or the
//!    recording ends) it steps the held one alone, deciding it from one side as
//!    before.
//!
//! The next ping counts only when it is a consistent four-beam ping at most
//! `lookahead_max_s` later. The prediction is then the linear interpolation
//! at the held ping ([`two_sided`]), counted in whole DVL periods to each
//! neighbour (`a`, `b`, each at least one): a DVL pings at whole periods, and
//! message stamps jitter (the A50 stamps on arrival: 9 % of the intervals of
//! `wl_dvl_slow_rectangle` are under 50 ms where the DVL's own `time` field
//! says about 107 ms; weighted by those stamps, one faulty ping 7 ms after its
//! neighbour was decided from that side alone, wrongly: 0.27 m/s off). Its
//! beam variance is the learnt (or stand-in) one-period variance times the
//! bridge factor `a·b/(a+b)` (½ midway), what a random-walk velocity pinned at
//! both ends leaves. The four-beam solve is a candidate too,
//! so a held ping whose four beams agree with both neighbours best is published
//! as measured; that is why the hold's gate may be lower than the one-sided
//! `residual_gate_sigma`.
//!
//! What it costs: latency of one DVL period on held pings only (2–7 % of
//! the A50's four-beam pings); a downstream filter that fuses by stamp
//! (robot_localization with `smooth_lagged_data: true`) takes them at their
//! own time. Nothing changes on a DVL whose period is longer than
//! `lookahead_max_s`, nor on pings under the gate.

use nalgebra::Vector3;

use crate::faults::Prediction;

/// The next ping's four-beam solve: the far side of a two-sided prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NextSolve {
    /// Its stamp, s.
    pub stamp: f64,
    /// Its four-beam least-squares velocity, m/s.
    pub velocity: Vector3<f64>,
}

/// The prediction at `stamp` between `last` (the window's last entry: stamp,
/// velocity) and `next`, with `var_per_period_mps2` the one-period beam
/// variance and `period_s` the DVL's period: the linear interpolation, and the
/// variance times the bridge factor `a·b/(a+b)`, `a`, `b` the whole periods to
/// each side (rounded, at least one: [`whole_periods`]). No device velocity:
/// between two measured neighbours it knows less than they do.
pub fn two_sided(last: (f64, Vector3<f64>), next: &NextSolve, stamp: f64, var_per_period_mps2: f64, period_s: f64) -> Prediction {
    let (last_stamp, last_velocity) = last;
    let a = whole_periods(stamp - last_stamp, period_s);
    let b = whole_periods(next.stamp - stamp, period_s);
    let velocity = last_velocity + (next.velocity - last_velocity) * (a / (a + b));
    Prediction { velocity, beam_var_mps2: var_per_period_mps2 * a * b / (a + b), periods: a, device: None, two_sided: true }
}

/// `dt_s` in whole DVL periods of `period_s`: rounded, at least one.
pub fn whole_periods(dt_s: f64, period_s: f64) -> f64 {
    (dt_s / period_s).round().max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn midway_the_prediction_is_the_mean_of_the_neighbours_with_half_the_one_period_variance() {
        let next = NextSolve { stamp: 10.2, velocity: Vector3::new(1.2, 0.0, 0.1) };
        let p = two_sided((10.0, Vector3::new(1.0, 0.2, 0.1)), &next, 10.1, 0.004, 0.1);
        assert!((p.velocity - Vector3::new(1.1, 0.1, 0.1)).norm() < 1e-12, "{}", p.velocity);
        assert!((p.beam_var_mps2 - 0.002).abs() < 1e-12, "{}", p.beam_var_mps2);
        assert!(p.two_sided && p.device.is_none());
    }

    #[test]
    fn a_lost_ping_on_one_side_makes_the_prediction_lean_to_the_other() {
        let next = NextSolve { stamp: 12.0, velocity: Vector3::new(3.0, 0.0, 0.0) };
        let p = two_sided((9.0, Vector3::zeros()), &next, 11.0, 1.0, 1.0);
        assert!((p.velocity.x - 2.0).abs() < 1e-12, "{}", p.velocity);
        assert!((p.beam_var_mps2 - 2.0 / 3.0).abs() < 1e-12, "{}", p.beam_var_mps2);
        assert!((p.periods - 2.0).abs() < 1e-12);
    }

    #[test]
    fn stamps_that_bunch_count_as_whole_periods() {
        // the A50 stamps on arrival: a ping 7 ms after its neighbour is still a period after it
        let next = NextSolve { stamp: 20.124, velocity: Vector3::new(1.2, 0.0, 0.0) };
        let p = two_sided((20.0, Vector3::new(1.0, 0.0, 0.0)), &next, 20.007, 0.004, 0.1);
        assert!((p.velocity.x - 1.1).abs() < 1e-12, "{}", p.velocity);
        assert_eq!(whole_periods(0.26, 0.1), 3.0);
    }
}
