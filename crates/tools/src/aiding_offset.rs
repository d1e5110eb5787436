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
use dvl_gapfill_ros::params::NodeConfig;
use dvl_gapfill_ros::pipeline::aiding::{AttitudeHistory, DepthHistory, HISTORY_S};
use dvl_gapfill_ros::pipeline::attitude::dvl_to_ned;

/// The depth rate (m/s, positive descending) and the attitude (DVL → NED)
/// at one aiding time, where the recording has them.
pub type AidingAt = Option<(f64, UnitQuaternion<f64>)>;

/// A recording's depth (stamp, s; depth, m, `None` when the message holds
/// none) and attitude (stamp, s; orientation `[x, y, z, w]` as received)
/// messages, in the order they came. [`AidingSeries::pair`] streams them
/// through the node's own histories ([`AttitudeHistory`], [`DepthHistory`])
/// and pairs each ping as the node does (`NodeCore`): the same checks,
/// slerp, depth slope, timeouts and DVL → NED conversion.
#[derive(Debug, Clone, Default)]
pub struct AidingSeries {
    /// Depth messages.
    pub depth_m: Vec<(f64, Option<f64>)>,
    /// Attitude messages.
    pub attitude_xyzw: Vec<(f64, [f64; 4])>,
}

impl AidingSeries {
    /// The aiding of pings stamped `stamps` (ascending) at `stamp + offset_s`,
    /// paired with `config`'s parameters (its own offsets are not used).
    pub fn pair(&self, config: &NodeConfig, stamps: &[f64], offset_s: f64) -> Vec<AidingAt> {
        let (a, d) = (&config.attitude, &config.depth);
        let mut attitude = AttitudeHistory::new(a.max_rate_dps, HISTORY_S);
        let mut depth = DepthHistory::new(config.engine.max_beam_mps, HISTORY_S);
        let (mut next_a, mut next_d, mut restarts) = (0, 0, 0u64);
        let mounting = a.dvl_to_body();
        stamps
            .iter()
            .map(|t| {
                let target = t + offset_s;
                // every message the pairing at `target` can use: up to a timeout after it
                while let Some(&(ts, xyzw)) = self.attitude_xyzw.get(next_a).filter(|(ts, _)| *ts <= target + a.timeout_s) {
                    let _ = attitude.push(ts, xyzw, &mut restarts);
                    next_a += 1;
                }
                while let Some(&(ts, dm)) = self.depth_m.get(next_d).filter(|(ts, _)| *ts <= target + d.timeout_s) {
                    let _ = depth.push(ts, dm, &mut restarts);
                    next_d += 1;
                }
                let rate = depth.rate(target, config.engine.sample_period_s, d.timeout_s)?;
                let q = attitude.at(target, a.timeout_s)?;
                Some((rate, dvl_to_ned(&q, a.world_frame, &mounting)))
            })
            .collect()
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
/// velocity, m/s, DVL frame, ascending) and their aiding at an offset.
pub struct Recording<'a> {
    /// The four-beam solves.
    pub solves: &'a [(f64, Vector3<f64>)],
    /// The depth rate and attitude of every solve at offset `τ` (s), in
    /// solve order ([`AidingSeries::pair`]).
    pub paired: Box<dyn FnMut(f64) -> Vec<AidingAt> + 'a>,
}

/// Fits one offset over `recordings` (pooled: every paired ping counts
/// once). Offsets where fewer than `min_pings` pings pair are not scored;
/// `None` when no offset is.
pub fn fit_offset(grid: &OffsetGrid, recordings: &mut [Recording<'_>], min_pings: usize) -> Option<OffsetFit> {
    let mut curve = Vec::new();
    for tau in grid.offsets() {
        let (mut sq, mut n) = (0.0, 0usize);
        for rec in recordings.iter_mut() {
            for ((_, u), aiding) in rec.solves.iter().zip((rec.paired)(tau)) {
                if let Some((rate, q)) = aiding {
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

    /// Its aiding at offset `τ`, stamped `late_s` late: level, so the depth rate is the DVL's z.
    fn aiding(late_s: f64, solves: &[(f64, Vector3<f64>)]) -> impl FnMut(f64) -> Vec<AidingAt> + '_ {
        move |tau: f64| {
            let at = |t: f64| (t > late_s && t < 300.0 + late_s).then(|| (w_mps(t - late_s), UnitQuaternion::identity()));
            solves.iter().map(|(t, _)| at(t + tau)).collect()
        }
    }

    #[test]
    fn the_fit_finds_how_late_the_aiding_is_stamped_between_grid_points() {
        for late_s in [0.0, 1.0, 1.37, -0.6] {
            let solves = solves();
            let mut recs = [Recording { solves: &solves, paired: Box::new(aiding(late_s, &solves)) }];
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
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
        let series = AidingSeries {
            depth_m: vec![(0.0, Some(10.0)), (1.0, Some(10.5)), (2.0, Some(11.5)), (9.0, Some(12.0))],
            attitude_xyzw: vec![(0.0, [0.0, 0.0, 0.0, 1.0]), (2.0, [yaw.i, yaw.j, yaw.k, yaw.w])],
        };
        // NED world and FRD body, no mounting: the orientation is the DVL's; period 1 s, timeouts 2 s
        let mut config = NodeConfig::defaults(&dvl_gapfill_ros::params::RosEnv::default()).expect("defaults");
        config.attitude.world_frame = dvl_gapfill_ros::pipeline::attitude::WorldFrame::Ned;
        (config.attitude.timeout_s, config.depth.timeout_s, config.engine.sample_period_s) = (2.0, 2.0, 1.0);
        let paired = series.pair(&config, &[-0.5, 1.5, 2.0, 3.0], 0.0);
        let (rate, q) = paired[1].unwrap();
        assert!((rate - 0.75).abs() < 1e-12, "{rate}");
        assert!((q.euler_angles().2 - 0.75).abs() < 1e-12);
        assert_eq!(paired[2].map(|a| a.0), Some(1.0), "at a message's stamp");
        assert_eq!(paired[3], None, "7 s to the next depth");
        assert_eq!(paired[0], None, "before the first");
    }

    #[test]
    fn without_aiding_there_is_no_fit() {
        let solves = solves();
        let mut recs = [Recording { solves: &solves, paired: Box::new(|_| vec![None; solves.len()]) }];
        assert_eq!(fit_offset(&OffsetGrid::default(), &mut recs, 1), None);
        assert_eq!(OffsetGrid { min_s: 0.0, max_s: 1.0, step_s: 0.5 }.offsets(), vec![0.0, 0.5, 1.0]);
    }
}
