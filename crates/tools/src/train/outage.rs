//! The trained outage growth: how a model's normalized error grows with outage age.
//!
//! The engine fills an outage with the model fed its own fills, and the error
//! covariance calibrated on single samples is multiplied by the growth
//! `s(age)` stored in the model (`outage_scale`). [`calibrate_outage`]
//! measures it with the engine itself on the rows the calibration twin never
//! trained on: from **every** ping of those rows that has a full window
//! behind it, an outage of up to [`OUTAGE_LEN`] periods is run on a copy of
//! the engine (the other pings stay measured), and NEES/k of each model fill
//! is pooled per age. Overlapping outages are not independent, but they use
//! all the rows: with back-to-back outages after an 8-ping warm-up, a few
//! hundred held-out pings (the Water Linked A50 case: seven 5 s blocks) gave
//! about fourteen outages, half of them cut short by the block's end, and the
//! growth at each age rested on a handful of them.
//!
//! The per-age means are then made non-decreasing by a count-weighted
//! isotonic fit (pool adjacent violators, [`non_decreasing_fit`]), floored at
//! 1 (the single-sample calibration): an outage's error does not shrink with
//! age, and unlike a running maximum the fit is not pulled up by the noisiest
//! age.

use std::path::PathBuf;

use dvl_gapfill_core::consistency::open_nees;
use dvl_gapfill_core::engine::CalibrationConfig;
use dvl_gapfill_core::engine::{Engine, EngineConfig, Fill, Method};
use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{self, GapModel, LstmWeights, ModelBank, ModelMeta};
use dvl_gapfill_core::pattern::Pattern;

use super::{TrainError, TrainOptions};
use crate::data::Record;

/// Ages (in periods) at which the outage covariance growth is sampled.
pub const OUTAGE_KNOTS: [f64; 10] = [1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0];

/// Longest calibration outage, periods (the last knot).
pub const OUTAGE_LEN: usize = 30;

/// At most this many outages are started per model (evenly spread over the
/// rows): enough for a steady mean, bounded cost on long data sets.
pub const MAX_OUTAGE_STARTS: usize = 3000;

/// Sums and counts of NEES/k per outage age (index = age in periods).
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthSamples {
    /// Sum of NEES/k of the model fills at each age.
    pub sums: Vec<f64>,
    /// Number of model fills at each age.
    pub counts: Vec<usize>,
}

/// Measures the outage growth of the model (`meta`, `w`) on `rows` (segments
/// the calibration twin did not train on) and returns its knots
/// `[age_s, scale]` (see the module docs).
pub fn calibrate_outage(
    meta: &ModelMeta,
    w: &LstmWeights,
    geometry: &GeometryConfig,
    rows: &[&[Record]],
    o: &TrainOptions,
) -> Result<Vec<[f64; 2]>, TrainError> {
    let p = meta
        .pattern()
        .ok_or_else(|| TrainError::Option(format!("internal: model metadata names no partial pattern (`{}`)", meta.pattern)))?;
    let m = GapModel::new(meta.clone(), w.clone(), PathBuf::from("calibration"), model::Backend::Fused)?;
    let mut bank = ModelBank::default();
    bank.insert(m);
    let cfg = EngineConfig {
        geometry: geometry.clone(),
        sample_period_s: o.period,
        max_outage_s: 1e9,
        method: Method::Model,
        // the static calibration is what training measures: no online self-scoring in it
        self_score: CalibrationConfig { tau_s: 0.0, ..CalibrationConfig::default() },
        ..EngineConfig::default()
    };
    let engine = Engine::new(cfg, bank)?;
    let samples = growth_samples(engine, p, rows, o)?;
    Ok(knots(&samples, o.period))
}

/// Runs the calibration outages of pattern `p` on `rows` (module docs).
fn growth_samples(mut engine: Engine, p: Pattern, rows: &[&[Record]], o: &TrainOptions) -> Result<GrowthSamples, TrainError> {
    let first = o.window + 2;
    let starts: usize = rows.iter().map(|seg| seg.len().saturating_sub(first + 1)).sum();
    let stride = starts.div_ceil(MAX_OUTAGE_STARTS).max(1);
    let mut out = GrowthSamples { sums: vec![0.0; OUTAGE_LEN + 1], counts: vec![0; OUTAGE_LEN + 1] };
    let mut stamp = 0.0;
    let mut start_no = 0usize;
    for seg in rows {
        // `reset` forgets the previous segment; the stamps keep increasing
        // (with a margin) as a recording's would
        engine.reset();
        stamp += 1000.0 * o.period;
        let t0 = stamp;
        for (k, r) in seg.iter().enumerate() {
            let t = t0 + k as f64 * o.period;
            if k >= first && k + 1 < seg.len() {
                if start_no.is_multiple_of(stride) {
                    let clock = OutageClock { start_stamp_s: t, period_s: o.period };
                    outage_from(engine.clone(), p, &seg[k..], clock, &mut out)?;
                }
                start_no += 1;
            }
            engine.step(&r.sample(t))?;
        }
        stamp = t0 + seg.len() as f64 * o.period;
    }
    Ok(out)
}

/// The stamps of one calibration outage's pings.
#[derive(Debug, Clone, Copy)]
struct OutageClock {
    /// Stamp of its first ping, s.
    start_stamp_s: f64,
    /// Interval between its pings, s.
    period_s: f64,
}

/// One outage of `p` over `rows` (up to [`OUTAGE_LEN`] of them), stamped as
/// `clock` says: adds NEES/k of each model fill to `out` at its age.
fn outage_from(mut engine: Engine, p: Pattern, rows: &[Record], clock: OutageClock, out: &mut GrowthSamples) -> Result<(), TrainError> {
    let OutageClock { start_stamp_s: t, period_s: period } = clock;
    for (j, r) in rows.iter().take(OUTAGE_LEN).enumerate() {
        let step = engine.step(&r.sample(t + j as f64 * period).masked(p))?;
        let (Some(v), Some(c)) = (step.velocity, step.covariance) else { continue };
        if step.fill != Some(Fill::Model) {
            continue;
        }
        let (nees, k) = open_nees(engine.open_basis(p), &(v - r.velocity), &c);
        let age = (step.outage_age_s / period).round() as usize;
        if age <= OUTAGE_LEN && k > 0 && nees.is_finite() {
            // the engine used the model's scale 1 (its first knot): NEES/k is the growth itself
            out.sums[age] += nees / k as f64;
            out.counts[age] += 1;
        }
    }
    Ok(())
}

/// The knots `[age_s, scale]` at [`OUTAGE_KNOTS`] (those with samples) of the
/// non-decreasing fit of the per-age means, floored at 1; one knot of scale 1
/// at one period when nothing was measured.
pub fn knots(s: &GrowthSamples, period_s: f64) -> Vec<[f64; 2]> {
    let ages: Vec<usize> = (1..s.counts.len()).filter(|&a| s.counts[a] > 0).collect();
    let means: Vec<f64> = ages.iter().map(|&a| s.sums[a] / s.counts[a] as f64).collect();
    let weights: Vec<f64> = ages.iter().map(|&a| s.counts[a] as f64).collect();
    let fit = non_decreasing_fit(&means, &weights);
    let mut out = Vec::new();
    for a in OUTAGE_KNOTS {
        if let Some(i) = ages.iter().position(|&x| x == a as usize) {
            out.push([a * period_s, fit[i].max(1.0)]);
        }
    }
    if out.is_empty() {
        out.push([period_s, 1.0]);
    }
    out
}

/// The weighted least-squares non-decreasing fit of `values` (weights
/// `weights`, same length): pool adjacent violators.
pub fn non_decreasing_fit(values: &[f64], weights: &[f64]) -> Vec<f64> {
    // blocks of (weighted mean, total weight, length)
    let mut blocks: Vec<(f64, f64, usize)> = Vec::with_capacity(values.len());
    for (&v, &w) in values.iter().zip(weights) {
        blocks.push((v, w, 1));
        while blocks.len() >= 2 && blocks[blocks.len() - 2].0 > blocks[blocks.len() - 1].0 {
            let (Some((m2, w2, n2)), Some((m1, w1, n1))) = (blocks.pop(), blocks.pop()) else { break };
            let w = w1 + w2;
            let m = if w > 0.0 { (m1 * w1 + m2 * w2) / w } else { (m1 + m2) / 2.0 };
            blocks.push((m, w, n1 + n2));
        }
    }
    blocks.into_iter().flat_map(|(m, _, n)| std::iter::repeat_n(m, n)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_pools_adjacent_violators_by_weight_and_keeps_an_increasing_run() {
        assert_eq!(non_decreasing_fit(&[1.0, 2.0, 3.0], &[1.0, 1.0, 1.0]), vec![1.0, 2.0, 3.0]);
        // 3 then 1 with weights 1 and 3: pooled to (3 + 3) / 4 = 1.5
        assert_eq!(non_decreasing_fit(&[3.0, 1.0, 4.0], &[1.0, 3.0, 1.0]), vec![1.5, 1.5, 4.0]);
        // a late violation pools back over earlier blocks
        // 3, 0 pool to 1.5, below 2: pooled again to (2 + 3 + 0) / 3
        let late = non_decreasing_fit(&[1.0, 2.0, 3.0, 0.0], &[1.0, 1.0, 1.0, 1.0]);
        assert_eq!(late[0], 1.0);
        assert!(late[1..].iter().all(|x| (x - 5.0 / 3.0).abs() < 1e-12), "{late:?}");
        assert!(non_decreasing_fit(&[], &[]).is_empty());
    }

    #[test]
    fn a_noisy_high_age_does_not_lift_the_older_knots_as_a_running_maximum_would() {
        let mut s = GrowthSamples { sums: vec![0.0; OUTAGE_LEN + 1], counts: vec![0; OUTAGE_LEN + 1] };
        for a in 1..=OUTAGE_LEN {
            // well-measured growth 1 + a/10, one age with a single wild value
            let (mean, n) = if a == 4 { (40.0, 1) } else { (1.0 + a as f64 / 10.0, 100) };
            s.sums[a] = mean * n as f64;
            s.counts[a] = n;
        }
        let k = knots(&s, 0.1);
        assert_eq!(k.len(), OUTAGE_KNOTS.len());
        let at = |age: f64| k.iter().find(|x| (x[0] - age * 0.1).abs() < 1e-12).map(|x| x[1]).unwrap();
        assert!(at(30.0) < 4.2 + 1e-9, "{k:?}");
        assert!(at(6.0) < 2.0, "the wild age-4 value pooled with its neighbours only: {k:?}");
        assert!(k.windows(2).all(|w| w[1][1] >= w[0][1]), "non-decreasing: {k:?}");
        assert!(k.iter().all(|x| x[1] >= 1.0));
    }

    #[test]
    fn no_samples_give_one_knot_of_scale_one() {
        let s = GrowthSamples { sums: vec![0.0; 4], counts: vec![0; 4] };
        assert_eq!(knots(&s, 0.5), vec![[0.5, 1.0]]);
    }
}
