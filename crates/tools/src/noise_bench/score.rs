//! The masks, the engine runs and the scores of one cell.
//!
//! Each seed's runs are masked once ([`masks`]) and every method steps through
//! the same masked pings with an engine of its own per run. A masked ping with
//! 2 or 3 beams missing is scored in the mask pattern's open directions
//! ([`Engine::open_basis`](dvl_gapfill_core::engine::Engine::open_basis)): the
//! squared length of the projected error, and its NEES under the published
//! covariance divided by the open dimension. A ping the engine withheld is
//! counted, not scored; a method without a covariance has no NEES.

use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use serde::Serialize;

use dvl_gapfill_core::consistency::open_nees;
use dvl_gapfill_core::engine::Method;
use dvl_gapfill_core::pattern::Pattern;

use super::cells::{BenchPing, Cell, CellSource};
use super::{engine_for, BenchError, BASELINES, MASK_PROBABILITY, MISSING_COUNTS};

/// Salt of a seed's mask generator (the recordings' noise uses another).
const MASK_SALT: u64 = 0x3a5c_0000_0000_0003;

/// One method's scores on one missing count, pooled over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodScore {
    /// The method.
    pub method: Method,
    /// Missing beams (2 or 3).
    pub missing: usize,
    /// Masked pings with a published velocity (scored).
    pub fills: usize,
    /// Masked pings the engine withheld a velocity on (not scored).
    pub withheld: usize,
    /// RMS length of the velocity error projected on the open directions, m/s
    /// (`None` without fills).
    pub open_rmse_mps: Option<f64>,
    /// Mean NEES per open dimension under the published covariance (`None`
    /// when the method publishes none; 1 = consistent).
    pub nees_per_dim: Option<f64>,
    /// Fills behind [`MethodScore::nees_per_dim`].
    pub nees_fills: usize,
}

/// The default method against the best baseline ([`BASELINES`]) on one missing count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ratio {
    /// Missing beams (2 or 3).
    pub missing: usize,
    /// The default method (`model`).
    pub default_method: Method,
    /// Its open-direction RMSE, m/s.
    pub default_rmse_mps: Option<f64>,
    /// The baseline with the smallest open-direction RMSE.
    pub best: Option<Method>,
    /// That baseline's RMSE, m/s.
    pub best_rmse_mps: Option<f64>,
    /// Default ÷ best (the acceptance: ≤ 1.02 in every cell, ≤ 0.9 at 0.03 m/s).
    pub ratio: Option<f64>,
}

/// One cell's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellResult {
    /// The cell's name.
    pub name: String,
    /// Where the pings came from.
    pub source: CellSource,
    /// Beam noise σ (simulated or added), m/s.
    pub beam_noise_mps: f64,
    /// The configured beam σ (`engine.beam_sigma_mps`), m/s.
    pub beam_sigma_mps: f64,
    /// The configured ping period (`engine.sample_period_s`), s.
    pub sample_period_s: f64,
    /// The bank the model method ran with.
    pub bank: String,
    /// The seeds pooled.
    pub seeds: Vec<u64>,
    /// Every method × missing count, in [`Method::ALL`] order.
    pub scores: Vec<MethodScore>,
    /// The default method against the best baseline, per missing count.
    pub ratios: Vec<Ratio>,
}

impl CellResult {
    /// The score of `method` on `missing` beams.
    pub fn score(&self, method: Method, missing: usize) -> Option<&MethodScore> {
        self.scores.iter().find(|s| s.method == method && s.missing == missing)
    }

    /// The ratio on `missing` beams.
    pub fn ratio(&self, missing: usize) -> Option<&Ratio> {
        self.ratios.iter().find(|r| r.missing == missing)
    }
}

/// Running sums of one method on one missing count.
#[derive(Debug, Default, Clone, Copy)]
struct Sums {
    open_se_mps2: f64,
    fills: usize,
    withheld: usize,
    nees_per_dim: f64,
    nees_fills: usize,
}

impl Sums {
    /// Adds one masked ping: its error (`None` = withheld) in the open
    /// directions `open`, and its NEES under `cov` if there is one.
    fn add(&mut self, open: &DMatrix<f64>, err: Option<Vector3<f64>>, cov: Option<&Matrix3<f64>>) {
        let Some(err) = err else {
            self.withheld += 1;
            return;
        };
        let projected = open.transpose() * nalgebra::DVector::from_column_slice(err.as_slice());
        self.open_se_mps2 += projected.norm_squared();
        self.fills += 1;
        if let Some(cov) = cov {
            let (nees, dim) = open_nees(open, &err, cov);
            if dim > 0 && nees.is_finite() {
                self.nees_per_dim += nees / dim as f64;
                self.nees_fills += 1;
            }
        }
    }

    fn score(&self, method: Method, missing: usize) -> MethodScore {
        MethodScore {
            method,
            missing,
            fills: self.fills,
            withheld: self.withheld,
            open_rmse_mps: (self.fills > 0).then(|| (self.open_se_mps2 / self.fills as f64).sqrt()),
            nees_per_dim: (self.nees_fills > 0).then(|| self.nees_per_dim / self.nees_fills as f64),
            nees_fills: self.nees_fills,
        }
    }
}

/// One ping's mask: with [`MASK_PROBABILITY`] a 2- or 3-missing pattern (the
/// count drawn uniformly, then the pattern), else all four beams.
fn draw_mask(rng: &mut rand::rngs::StdRng) -> Pattern {
    if !rng.gen_bool(MASK_PROBABILITY) {
        return Pattern::ALL_MEASURED;
    }
    let missing = MISSING_COUNTS[rng.gen_range(0..MISSING_COUNTS.len())];
    let choices: Vec<Pattern> = Pattern::partial().into_iter().filter(|p| p.missing_count() == missing).collect();
    choices[rng.gen_range(0..choices.len())]
}

/// The masks of one seed's runs: all four beams in each run's first half,
/// [`draw_mask`] in its second half.
pub fn masks(runs: &[Vec<BenchPing>], seed: u64) -> Vec<Vec<Pattern>> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ MASK_SALT);
    runs.iter()
        .map(|run| (0..run.len()).map(|k| if k < run.len() / 2 { Pattern::ALL_MEASURED } else { draw_mask(&mut rng) }).collect())
        .collect()
}

/// Steps a fresh engine with `method` through one masked run, adding the
/// masked pings to `sums` (one slot per [`MISSING_COUNTS`]).
fn score_run(cell: &Cell, method: Method, run: &[BenchPing], masks: &[Pattern], sums: &mut [Sums]) -> Result<(), BenchError> {
    let mut engine = engine_for(cell, method)?;
    for (ping, &mask) in run.iter().zip(masks) {
        let out = engine.step(&ping.sample(mask)).map_err(|source| BenchError::Engine { cell: cell.name.clone(), method, source })?;
        let Some(slot) = MISSING_COUNTS.iter().position(|&c| c == mask.missing_count()) else { continue };
        let err = out.velocity.map(|v| v - ping.truth_mps);
        sums[slot].add(engine.open_basis(mask), err, out.covariance.as_ref());
    }
    Ok(())
}

/// Scores every [`Method::ALL`] on `cell` over `seeds`.
pub fn score_cell(cell: &Cell, seeds: &[u64]) -> Result<CellResult, BenchError> {
    let mut sums = vec![[Sums::default(); MISSING_COUNTS.len()]; Method::ALL.len()];
    for &seed in seeds {
        let runs = cell.runs(seed);
        let masks = masks(&runs, seed);
        for (m, &method) in Method::ALL.iter().enumerate() {
            for (run, mask) in runs.iter().zip(&masks) {
                score_run(cell, method, run, mask, &mut sums[m])?;
            }
        }
    }
    let mut scores = Vec::new();
    for (m, &method) in Method::ALL.iter().enumerate() {
        scores.extend(MISSING_COUNTS.iter().zip(&sums[m]).map(|(&missing, s)| s.score(method, missing)));
    }
    let ratios = MISSING_COUNTS.iter().map(|&missing| ratio(&scores, missing)).collect();
    Ok(CellResult {
        name: cell.name.clone(),
        source: cell.source.clone(),
        beam_noise_mps: cell.beam_noise_mps,
        beam_sigma_mps: cell.engine.beam_sigma_mps,
        sample_period_s: cell.engine.sample_period_s,
        bank: cell.bank_note.clone(),
        seeds: seeds.to_vec(),
        scores,
        ratios,
    })
}

/// The default method's RMSE against the best [`BASELINES`] one on `missing` beams.
fn ratio(scores: &[MethodScore], missing: usize) -> Ratio {
    let rmse = |m: Method| scores.iter().find(|s| s.method == m && s.missing == missing).and_then(|s| s.open_rmse_mps);
    let default_method = Method::default();
    let best = BASELINES.iter().filter_map(|&m| rmse(m).map(|r| (m, r))).fold(None, |best: Option<(Method, f64)>, (m, r)| match best {
        Some((_, b)) if b <= r => best,
        _ => Some((m, r)),
    });
    let default_rmse_mps = rmse(default_method);
    let ratio = match (default_rmse_mps, best) {
        (Some(d), Some((_, b))) if b > 0.0 => Some(d / b),
        _ => None,
    };
    Ratio { missing, default_method, default_rmse_mps, best: best.map(|b| b.0), best_rmse_mps: best.map(|b| b.1), ratio }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn run(n: usize) -> Vec<BenchPing> {
        let ping =
            |k: usize| BenchPing { stamp_s: k as f64, beams: [0.0; 4], altitude_m: None, depth_m: None, truth_mps: Vector3::zeros() };
        (0..n).map(ping).collect()
    }

    #[test]
    fn masks_leave_the_first_half_whole_and_hide_two_or_three_beams_on_about_thirty_percent_of_the_rest() {
        let runs = vec![run(4000), run(2001)];
        let m = masks(&runs, 2);
        assert_eq!(m, masks(&runs, 2), "seeded");
        assert_ne!(m, masks(&runs, 3));
        for (run, mask) in runs.iter().zip(&m) {
            assert_eq!(mask.len(), run.len());
            let (first, second) = mask.split_at(run.len() / 2);
            assert!(first.iter().all(|p| *p == Pattern::ALL_MEASURED));
            assert!(second.iter().all(|p| *p == Pattern::ALL_MEASURED || MISSING_COUNTS.contains(&p.missing_count())));
            let share = second.iter().filter(|p| p.is_partial()).count() as f64 / second.len() as f64;
            assert!((share - MASK_PROBABILITY).abs() < 0.05, "{share}");
            let three = second.iter().filter(|p| p.missing_count() == 3).count() as f64 / second.len() as f64;
            assert!((three - MASK_PROBABILITY / 2.0).abs() < 0.04, "{three}");
        }
    }
}
