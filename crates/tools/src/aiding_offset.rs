//! The time offset between a DVL and its depth and attitude sensors, fitted
//! from a recording (`dvl_gapfill calibrate`): the offset `τ` (s, the aiding
//! stamps late by `τ`) at which the depth rate at `t + τ` agrees best with the
//! world-vertical part `d(t + τ)·u(t)` of the four-beam solves `u(t)`, as the
//! node pairs them (`depth.time_offset_s`, `attitude.time_offset_s`).
//!
//! A grid of offsets ([`OffsetGrid`]) is scored by the RMS disagreement; the
//! best one is refined by a parabola through it and its neighbours. The
//! disagreement left at the best offset is the depth rate's noise the node
//! will learn; the one at zero says what the offset is worth.

use nalgebra::{UnitQuaternion, Vector3};

use dvl_gapfill_core::vertical::down_in_dvl;

/// The depth rate (m/s, positive descending) and the attitude (DVL → NED)
/// at one aiding time, where the recording has them.
pub type AidingAt = Option<(f64, UnitQuaternion<f64>)>;

/// A recording's depth (stamp, s; depth, m) and attitude (stamp, s; DVL →
/// NED) messages, in stamp order, paired as the node pairs them: the
/// attitude slerped between its neighbours, the depth rate the difference of
/// the depths interpolated at `t − period_s` and `t`; nothing where a
/// neighbour is more than `max_gap_s` away (the node's `*.timeout_s`).
#[derive(Debug, Clone, Default)]
pub struct AidingSeries {
    /// Depth messages.
    pub depth_m: Vec<(f64, f64)>,
    /// Attitude messages.
    pub dvl_to_ned: Vec<(f64, UnitQuaternion<f64>)>,
}

/// The neighbours of `t` in `series` (stamp order), each at most `max_gap_s` from it.
fn neighbours<T: Copy>(series: &[(f64, T)], t: f64, max_gap_s: f64) -> Option<((f64, T), (f64, T))> {
    let j = series.partition_point(|(s, _)| *s <= t);
    let a = *series.get(j.checked_sub(1)?)?;
    if a.0 == t {
        return Some((a, a));
    }
    let b = *series.get(j)?;
    (t - a.0 <= max_gap_s && b.0 - t <= max_gap_s).then_some((a, b))
}

impl AidingSeries {
    /// The depth at `t`, m.
    fn depth_at(&self, t: f64, max_gap_s: f64) -> Option<f64> {
        let ((t0, d0), (t1, d1)) = neighbours(&self.depth_m, t, max_gap_s)?;
        Some(if t1 > t0 { d0 + (d1 - d0) * (t - t0) / (t1 - t0) } else { d0 })
    }

    /// The depth rate over the `period_s` before `t` and the attitude at `t`.
    pub fn at(&self, t: f64, period_s: f64, max_gap_s: f64) -> AidingAt {
        let rate = (self.depth_at(t, max_gap_s)? - self.depth_at(t - period_s, max_gap_s)?) / period_s;
        let ((t0, q0), (t1, q1)) = neighbours(&self.dvl_to_ned, t, max_gap_s)?;
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some((rate, q0.try_slerp(&q1, w, 1e-9).unwrap_or(q0)))
    }
}

/// The offsets tried, s: `min_s, min_s + step_s, …, max_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetGrid {
    /// Smallest offset, s.
    pub min_s: f64,
    /// Largest offset, s.
    pub max_s: f64,
    /// Step, s.
    pub step_s: f64,
}

impl Default for OffsetGrid {
    /// −3 … 3 s in steps of 0.05 s.
    fn default() -> Self {
        OffsetGrid { min_s: -3.0, max_s: 3.0, step_s: 0.05 }
    }
}

impl OffsetGrid {
    /// The offsets, s.
    pub fn offsets(&self) -> Vec<f64> {
        let n = ((self.max_s - self.min_s) / self.step_s).round().max(0.0) as usize;
        (0..=n).map(|k| self.min_s + k as f64 * self.step_s).collect()
    }
}

/// What [`fit_offset`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFit {
    /// The best offset, s (refined between grid points).
    pub offset_s: f64,
    /// RMS disagreement at the best grid offset, m/s.
    pub rms_mps: f64,
    /// RMS disagreement at offset 0, m/s (`None` when 0 is outside the grid
    /// or no ping could be paired there).
    pub rms_at_zero_mps: Option<f64>,
    /// Pings scored at the best offset.
    pub pings: usize,
    /// The score of every offset tried: (offset, s; RMS, m/s; pings).
    pub curve: Vec<(f64, f64, usize)>,
}

/// One recording for [`fit_offset`]: its four-beam solves (stamp, s;
/// velocity, m/s, DVL frame) and its aiding at a time ([`AidingAt`]).
pub struct Recording<'a> {
    /// The four-beam solves.
    pub solves: &'a [(f64, Vector3<f64>)],
    /// The depth rate and attitude at aiding time `t`, where the recording has them.
    pub aiding_at: Box<dyn FnMut(f64) -> AidingAt + 'a>,
}

/// Fits one offset over `recordings` (pooled: every paired ping counts
/// once). Offsets where fewer than `min_pings` pings pair are not scored;
/// `None` when no offset is.
pub fn fit_offset(grid: &OffsetGrid, recordings: &mut [Recording<'_>], min_pings: usize) -> Option<OffsetFit> {
    let mut curve = Vec::new();
    for tau in grid.offsets() {
        let (mut sq, mut n) = (0.0, 0usize);
        for rec in recordings.iter_mut() {
            for (t, u) in rec.solves {
                if let Some((rate, q)) = (rec.aiding_at)(t + tau) {
                    let e = rate - down_in_dvl(&q).dot(u);
                    if e.is_finite() {
                        sq += e * e;
                        n += 1;
                    }
                }
            }
        }
        if n >= min_pings.max(1) {
            curve.push((tau, (sq / n as f64).sqrt(), n));
        }
    }
    let best = (0..curve.len()).min_by(|&a, &b| curve[a].1.total_cmp(&curve[b].1))?;
    let offset_s = refine(&curve, best);
    let rms_at_zero_mps = curve.iter().find(|(tau, _, _)| tau.abs() < 1e-9).map(|c| c.1);
    Some(OffsetFit { offset_s, rms_mps: curve[best].1, rms_at_zero_mps, pings: curve[best].2, curve })
}

/// The minimum of the parabola through the best grid point and its
/// neighbours (the grid point itself at an edge or on a flat curve).
fn refine(curve: &[(f64, f64, usize)], best: usize) -> f64 {
    if best == 0 || best + 1 >= curve.len() {
        return curve[best].0;
    }
    let ((x0, y0, _), (x1, y1, _), (x2, y2, _)) = (curve[best - 1], curve[best], curve[best + 1]);
    let denom = (x0 - x1) * (x0 - x2) * (x1 - x2);
    let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denom;
    let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / denom;
    if a > 0.0 && denom.abs() > 0.0 {
        (-b / (2.0 * a)).clamp(x0, x2)
    } else {
        x1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle diving and climbing: its vertical velocity, m/s.
    fn w_mps(t: f64) -> f64 {
        0.3 * (0.2 * t).sin() + 0.1 * (0.05 * t).cos()
    }

    /// Solves of the diving vehicle at 1 Hz.
    fn solves() -> Vec<(f64, Vector3<f64>)> {
        (0..300).map(|k| (k as f64, Vector3::new(1.5, 0.0, w_mps(k as f64)))).collect()
    }

    /// Its aiding, stamped `late_s` late: level, so the depth rate is the DVL's z.
    fn aiding(late_s: f64) -> impl FnMut(f64) -> AidingAt {
        move |t: f64| (t > late_s && t < 300.0 + late_s).then(|| (w_mps(t - late_s), UnitQuaternion::identity()))
    }

    #[test]
    fn the_fit_finds_how_late_the_aiding_is_stamped_between_grid_points() {
        for late_s in [0.0, 1.0, 1.37, -0.6] {
            let solves = solves();
            let mut recs = [Recording { solves: &solves, aiding_at: Box::new(aiding(late_s)) }];
            let fit = fit_offset(&OffsetGrid::default(), &mut recs, 50).unwrap();
            assert!((fit.offset_s - late_s).abs() < 0.02, "{late_s}: {}", fit.offset_s);
            assert!(fit.rms_mps < 0.002, "{}", fit.rms_mps);
            if late_s != 0.0 {
                assert!(fit.rms_at_zero_mps.unwrap() > 5.0 * fit.rms_mps);
            }
        }
    }

    #[test]
    fn a_series_pairs_like_the_node_interpolated_and_not_across_gaps() {
        let series = AidingSeries {
            depth_m: vec![(0.0, 10.0), (1.0, 10.5), (2.0, 11.5), (9.0, 12.0)],
            dvl_to_ned: vec![(0.0, UnitQuaternion::identity()), (2.0, UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0))],
        };
        let (rate, q) = series.at(1.5, 1.0, 2.0).unwrap();
        assert!((rate - 0.75).abs() < 1e-12, "{rate}");
        assert!((q.euler_angles().2 - 0.75).abs() < 1e-12);
        assert_eq!(series.at(2.0, 1.0, 2.0).map(|a| a.0), Some(1.0), "at a message's stamp");
        assert_eq!(series.at(3.0, 1.0, 2.0), None, "7 s to the next depth");
        assert_eq!(series.at(-0.5, 1.0, 2.0), None, "before the first");
    }

    #[test]
    fn without_aiding_there_is_no_fit() {
        let solves = solves();
        let mut recs = [Recording { solves: &solves, aiding_at: Box::new(|_| None) }];
        assert_eq!(fit_offset(&OffsetGrid::default(), &mut recs, 1), None);
        assert_eq!(OffsetGrid { min_s: 0.0, max_s: 1.0, step_s: 0.5 }.offsets(), vec![0.0, 0.5, 1.0]);
    }
}
