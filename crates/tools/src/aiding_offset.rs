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

/// Fits the offset over four-beam solves `solves` (stamp, s; velocity, m/s,
/// DVL frame): `pair(t)` gives the depth rate (m/s, positive descending) and
/// the attitude (DVL → NED) at aiding time `t`, or `None` where the
/// recording has none. Offsets where fewer than `min_pings` pings pair are
/// not scored; `None` when no offset is.
pub fn fit_offset(
    grid: &OffsetGrid,
    solves: &[(f64, Vector3<f64>)],
    min_pings: usize,
    mut pair: impl FnMut(f64) -> AidingAt,
) -> Option<OffsetFit> {
    let mut curve = Vec::new();
    for tau in grid.offsets() {
        let (mut sq, mut n) = (0.0, 0usize);
        for (t, u) in solves {
            if let Some((rate, q)) = pair(t + tau) {
                let e = rate - down_in_dvl(&q).dot(u);
                if e.is_finite() {
                    sq += e * e;
                    n += 1;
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
            let fit = fit_offset(&OffsetGrid::default(), &solves(), 50, aiding(late_s)).unwrap();
            assert!((fit.offset_s - late_s).abs() < 0.02, "{late_s}: {}", fit.offset_s);
            assert!(fit.rms_mps < 0.002, "{}", fit.rms_mps);
            if late_s != 0.0 {
                assert!(fit.rms_at_zero_mps.unwrap() > 5.0 * fit.rms_mps);
            }
        }
    }

    #[test]
    fn without_aiding_there_is_no_fit() {
        assert_eq!(fit_offset(&OffsetGrid::default(), &solves(), 1, |_| None), None);
        assert_eq!(OffsetGrid { min_s: 0.0, max_s: 1.0, step_s: 0.5 }.offsets(), vec![0.0, 0.5, 1.0]);
    }
}
