//! The aiding sensors' short histories and their pairing at a ping: the
//! attitude ([`AttitudeHistory`], slerped at the ping's target stamp) and the
//! depth ([`DepthHistory`], its rate over the ping period before the target).
//! Every message is checked before it enters a history and refused with a
//! counted reason ([`Refusal`], [`Refusals`]): not finite, not a unit
//! quaternion, a stamp that does not increase, a jump faster than the limit.

use std::collections::VecDeque;

use nalgebra::UnitQuaternion;

use super::attitude::{unit_quaternion, QuaternionError};

/// How much history is kept at least, s of message stamps (the wait for the
/// aiding of a held ping is bounded by its offset and timeout, at most 5 + a
/// timeout; a longer timeout keeps a longer history).
pub const HISTORY_S: f64 = 10.0;

/// At most this many messages are kept per history (a 400 Hz IMU for 10 s).
pub const HISTORY_MAX_MSGS: usize = 4096;

/// Why an aiding message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// A value (or the stamp) is NaN or infinite, or the message holds none.
    #[error("not finite")]
    NotFinite,
    /// A quaternion whose norm is more than 0.01 from 1.
    #[error("not a unit quaternion")]
    NonUnit,
    /// The stamp is not after the last accepted message's.
    #[error("stamp not increasing")]
    NotIncreasing,
    /// The change from the last accepted message implies a rate over the limit.
    #[error("jumping")]
    Jumping,
}

/// Refused aiding messages, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// Not finite (NaN or ±inf, or no value).
    pub not_finite: u64,
    /// Not a unit quaternion.
    pub non_unit: u64,
    /// Stamp not increasing.
    pub not_increasing: u64,
    /// Jumping (over the rate limit).
    pub jumping: u64,
    /// Histories cleared because a stamp went back by more than the history
    /// (a restarted recording): the message is accepted.
    pub restarts: u64,
}

impl Refusals {
    /// Counts one refusal.
    pub fn count(&mut self, why: Refusal) {
        match why {
            Refusal::NotFinite => self.not_finite += 1,
            Refusal::NonUnit => self.non_unit += 1,
            Refusal::NotIncreasing => self.not_increasing += 1,
            Refusal::Jumping => self.jumping += 1,
        }
    }

    /// All refusals (restarts are not refusals).
    pub fn total(&self) -> u64 {
        self.not_finite + self.non_unit + self.not_increasing + self.jumping
    }

    /// `not finite N, non-unit N, not increasing N, jumping N` (and restarts when any).
    pub fn text(&self) -> String {
        let mut s = format!(
            "not finite {}, non-unit {}, stamp not increasing {}, jumping {}",
            self.not_finite, self.non_unit, self.not_increasing, self.jumping
        );
        if self.restarts > 0 {
            s.push_str(&format!(", history restarts {}", self.restarts));
        }
        s
    }
}

/// A stamped history of accepted messages, oldest first, with the checks
/// every new message passes.
#[derive(Debug, Clone)]
struct History<T> {
    items: VecDeque<(f64, T)>,
    horizon_s: f64,
}

impl<T: Copy> History<T> {
    fn new(horizon_s: f64) -> Self {
        History { items: VecDeque::new(), horizon_s: horizon_s.max(HISTORY_S) }
    }

    fn newest_stamp(&self) -> Option<f64> {
        self.items.back().map(|(t, _)| *t)
    }

    /// Checks `stamp` against the last accepted one and `jump(last, dt)`, then
    /// keeps the value. A stamp back by more than the horizon restarts the history.
    fn push(&mut self, stamp: f64, value: T, restarts: &mut u64, jumps: impl Fn(&T, f64) -> bool) -> Result<(), Refusal> {
        if !stamp.is_finite() {
            return Err(Refusal::NotFinite);
        }
        if let Some(&(last_t, last)) = self.items.back() {
            if stamp < last_t - self.horizon_s {
                self.items.clear();
                *restarts += 1;
            } else if stamp <= last_t {
                return Err(Refusal::NotIncreasing);
            } else if jumps(&last, stamp - last_t) {
                return Err(Refusal::Jumping);
            }
        }
        self.items.push_back((stamp, value));
        while self.items.front().is_some_and(|(t, _)| stamp - *t > self.horizon_s) || self.items.len() > HISTORY_MAX_MSGS {
            self.items.pop_front();
        }
        Ok(())
    }

    /// The messages either side of `at` (the same one twice on an exact
    /// stamp), each within `timeout_s` of it.
    fn bracket(&self, at: f64, timeout_s: f64) -> Option<((f64, T), (f64, T))> {
        let k = self.items.partition_point(|(t, _)| *t < at);
        let after = *self.items.get(k)?;
        let before = if after.0 == at { after } else { *self.items.get(k.checked_sub(1)?)? };
        (at - before.0 <= timeout_s && after.0 - at <= timeout_s).then_some((before, after))
    }
}

/// The accepted attitude messages (orientation as received: body to world).
#[derive(Debug, Clone)]
pub struct AttitudeHistory {
    history: History<UnitQuaternion<f64>>,
    max_rate_rad_s: f64,
}

impl AttitudeHistory {
    /// An empty history that refuses turns faster than `max_rate_dps` and
    /// keeps at least `horizon_s` (at least [`HISTORY_S`]).
    pub fn new(max_rate_dps: f64, horizon_s: f64) -> Self {
        AttitudeHistory { history: History::new(horizon_s), max_rate_rad_s: max_rate_dps.to_radians() }
    }

    /// Checks and keeps one message (`[x, y, z, w]` at `stamp_s`).
    pub fn push(&mut self, stamp_s: f64, xyzw: [f64; 4], restarts: &mut u64) -> Result<(), Refusal> {
        let q = unit_quaternion(xyzw).map_err(|e| match e {
            QuaternionError::NotFinite => Refusal::NotFinite,
            QuaternionError::NonUnit => Refusal::NonUnit,
        })?;
        let limit = self.max_rate_rad_s;
        self.history.push(stamp_s, q, restarts, |last, dt| last.angle_to(&q) > limit * dt)
    }

    /// The newest accepted stamp, s.
    pub fn newest_stamp(&self) -> Option<f64> {
        self.history.newest_stamp()
    }

    /// The orientation at `at_s`, slerped between the messages around it (both
    /// within `timeout_s`); `None` when they are not there.
    pub fn at(&self, at_s: f64, timeout_s: f64) -> Option<UnitQuaternion<f64>> {
        let ((ta, qa), (tb, qb)) = self.history.bracket(at_s, timeout_s)?;
        if tb <= ta {
            return Some(qa);
        }
        let f = (at_s - ta) / (tb - ta);
        // opposite rotations (a half turn apart) have no single path: the nearer end
        Some(qa.try_slerp(&qb, f, 1e-9).unwrap_or(if f < 0.5 { qa } else { qb }))
    }
}

/// The accepted depths, m.
#[derive(Debug, Clone)]
pub struct DepthHistory {
    history: History<f64>,
    max_rate_mps: f64,
}

impl DepthHistory {
    /// An empty history that refuses depth changes faster than `max_rate_mps`
    /// and keeps at least `horizon_s` (at least [`HISTORY_S`]).
    pub fn new(max_rate_mps: f64, horizon_s: f64) -> Self {
        DepthHistory { history: History::new(horizon_s), max_rate_mps }
    }

    /// Checks and keeps one depth (`None` = the message gave none: not finite).
    pub fn push(&mut self, stamp_s: f64, depth_m: Option<f64>, restarts: &mut u64) -> Result<(), Refusal> {
        let d = depth_m.filter(|d| d.is_finite()).ok_or(Refusal::NotFinite)?;
        let limit = self.max_rate_mps;
        self.history.push(stamp_s, d, restarts, |last, dt| (d - last).abs() > limit * dt)
    }

    /// An unstamped depth valid at `stamp_s` (the latest DVL stamp): one at
    /// the same stamp as the last replaces it.
    pub fn push_unstamped(&mut self, stamp_s: f64, depth_m: Option<f64>, restarts: &mut u64) -> Result<(), Refusal> {
        if self.history.newest_stamp() == Some(stamp_s) && depth_m.is_some_and(f64::is_finite) {
            let last = self.history.items.pop_back();
            let pushed = self.push(stamp_s, depth_m, restarts);
            if pushed.is_err() {
                self.history.items.extend(last);
            }
            return pushed;
        }
        self.push(stamp_s, depth_m, restarts)
    }

    /// The newest accepted stamp, s.
    pub fn newest_stamp(&self) -> Option<f64> {
        self.history.newest_stamp()
    }

    /// The depth at `at_s`, interpolated between the messages around it (both
    /// within `timeout_s`).
    pub fn at(&self, at_s: f64, timeout_s: f64) -> Option<f64> {
        let ((ta, da), (tb, db)) = self.history.bracket(at_s, timeout_s)?;
        Some(if tb <= ta { da } else { da + (db - da) * (at_s - ta) / (tb - ta) })
    }

    /// The depth rate (m/s, positive descending) over `[at_s − period_s, at_s]`:
    /// the least-squares slope of the depths in it when there are at least
    /// three, else the difference of the interpolated depths at its ends; both
    /// ends bracketed by messages within `timeout_s`, else `None`.
    pub fn rate(&self, at_s: f64, period_s: f64, timeout_s: f64) -> Option<f64> {
        if period_s.is_nan() || period_s <= 0.0 {
            return None;
        }
        let from = at_s - period_s;
        let (d0, d1) = (self.at(from, timeout_s)?, self.at(at_s, timeout_s)?);
        let inside: Vec<(f64, f64)> = self.history.items.iter().copied().filter(|(t, _)| *t >= from && *t <= at_s).collect();
        if inside.len() >= 3 {
            if let Some(slope) = least_squares_slope(&inside) {
                return Some(slope);
            }
        }
        Some((d1 - d0) / period_s)
    }
}

/// The slope of the least-squares line through `points` (`None` when their
/// stamps do not spread).
fn least_squares_slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    let (mt, md) = points.iter().fold((0.0, 0.0), |(a, b), (t, d)| (a + t / n, b + d / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), (t, d)| (a + (t - mt) * (d - md), b + (t - mt).powi(2)));
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;
    fn yaw(deg: f64) -> [f64; 4] {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, deg.to_radians());
        [q.i, q.j, q.k, q.w]
    }

    #[test]
    fn the_attitude_is_slerped_between_its_neighbours_within_the_timeout() {
        let mut h = AttitudeHistory::new(180.0, HISTORY_S);
        let mut r = 0;
        h.push(10.0, yaw(0.0), &mut r).unwrap();
        h.push(10.2, yaw(20.0), &mut r).unwrap();
        let (_, _, y) = h.at(10.05, 1.0).unwrap().euler_angles();
        assert!((y.to_degrees() - 5.0).abs() < 1e-9, "{}", y.to_degrees());
        assert_eq!(h.at(10.2, 1.0).map(|q| q.euler_angles().2.to_degrees().round()), Some(20.0));
        assert!(h.at(10.25, 1.0).is_none(), "nothing after the target yet");
        assert!(h.at(9.9, 1.0).is_none(), "nothing before it");
        assert!(h.at(10.1, 0.05).is_none(), "the neighbours are farther than the timeout");
    }

    #[test]
    fn attitude_messages_are_refused_with_their_reason() {
        let mut h = AttitudeHistory::new(180.0, HISTORY_S);
        let mut r = 0;
        h.push(1.0, yaw(0.0), &mut r).unwrap();
        assert_eq!(h.push(1.1, [f64::NAN, 0.0, 0.0, 1.0], &mut r), Err(Refusal::NotFinite));
        assert_eq!(h.push(1.1, [0.0, 0.0, 0.0, 1.2], &mut r), Err(Refusal::NonUnit));
        assert_eq!(h.push(1.0, yaw(1.0), &mut r), Err(Refusal::NotIncreasing));
        assert_eq!(h.push(0.9, yaw(1.0), &mut r), Err(Refusal::NotIncreasing));
        // 90 deg in 0.1 s is 900 deg/s
        assert_eq!(h.push(1.1, yaw(90.0), &mut r), Err(Refusal::Jumping));
        assert_eq!(h.push(1.1, yaw(10.0), &mut r), Ok(()));
        assert_eq!(h.push(f64::NAN, yaw(10.0), &mut r), Err(Refusal::NotFinite));
        // a recording restarted 100 s earlier: the history starts again
        assert_eq!(h.push(-99.0, yaw(50.0), &mut r), Ok(()));
        assert_eq!((r, h.newest_stamp()), (1, Some(-99.0)));
    }

    #[test]
    fn the_depth_rate_is_the_least_squares_slope_or_the_end_difference() {
        let mut h = DepthHistory::new(5.0, HISTORY_S);
        let mut r = 0;
        // 10 Hz depth descending at 0.3 m/s with alternating 1 cm noise
        for k in 0..30 {
            let t = 100.0 + 0.1 * k as f64;
            h.push(t, Some(20.0 + 0.3 * (t - 100.0) + if k % 2 == 0 { 0.01 } else { -0.01 }), &mut r).unwrap();
        }
        let ls = h.rate(102.0, 1.0, 1.0).unwrap();
        assert!((ls - 0.3).abs() < 0.01, "{ls}");
        // 1 Hz depth: two messages span the window, the interpolated ends give the rate
        let mut h = DepthHistory::new(5.0, HISTORY_S);
        h.push(10.0, Some(5.0), &mut r).unwrap();
        h.push(11.0, Some(5.2), &mut r).unwrap();
        h.push(12.0, Some(5.6), &mut r).unwrap();
        let rate = h.rate(11.5, 1.0, 2.0).unwrap();
        assert!((rate - 0.3).abs() < 1e-12, "(5.4 - 5.1) / 1 s, {rate}");
        assert_eq!(h.rate(12.5, 1.0, 2.0), None, "the window's end is not bracketed yet");
        assert_eq!(h.rate(11.5, 1.0, 0.4), None, "the ends are farther than the timeout from a message");
    }

    #[test]
    fn depth_messages_are_refused_with_their_reason_and_unstamped_ones_replace_at_one_stamp() {
        let mut h = DepthHistory::new(5.0, HISTORY_S);
        let mut r = 0;
        h.push(1.0, Some(10.0), &mut r).unwrap();
        assert_eq!(h.push(2.0, Some(f64::NAN), &mut r), Err(Refusal::NotFinite));
        assert_eq!(h.push(2.0, None, &mut r), Err(Refusal::NotFinite));
        assert_eq!(h.push(1.0, Some(10.1), &mut r), Err(Refusal::NotIncreasing));
        assert_eq!(h.push(2.0, Some(16.0), &mut r), Err(Refusal::Jumping), "6 m in 1 s over 5 m/s");
        assert_eq!(h.push(2.0, Some(12.0), &mut r), Ok(()));
        assert_eq!(h.push_unstamped(2.0, Some(12.5), &mut r), Ok(()));
        assert_eq!(h.at(2.0, 1.0), Some(12.5));
        assert_eq!(h.push_unstamped(2.0, Some(40.0), &mut r), Err(Refusal::Jumping));
        assert_eq!(h.at(2.0, 1.0), Some(12.5), "a refused replacement keeps the one before");
    }

    #[test]
    fn histories_are_bounded() {
        let mut h = AttitudeHistory::new(180.0, HISTORY_S);
        let mut r = 0;
        for k in 0..20_000 {
            h.push(k as f64 * 0.001, yaw(0.0), &mut r).unwrap();
        }
        assert!(h.history.items.len() <= HISTORY_MAX_MSGS);
        let mut h = DepthHistory::new(5.0, HISTORY_S);
        for k in 0..100 {
            h.push(k as f64, Some(1.0), &mut r).unwrap();
        }
        assert!(h.history.items.front().is_some_and(|(t, _)| *t >= 99.0 - HISTORY_S));
    }
}
