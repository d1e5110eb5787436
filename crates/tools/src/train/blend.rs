//! The ridge blend: the shipped output is `(1 − w)·LSTM + w·ridge`, `w` chosen
//! on the validation rows from [`WEIGHTS`]. Both parts are linear in their
//! outputs, so the blend lives in the model file itself: the head scaled by
//! `1 − w`, the ridge's intercept folded into the head bias and its slopes in
//! the optional `skip.weight` tensor. The engine runs it like any model.
//!
//! Why: on small data (two A50 recordings) the LSTM and the linear anchor make
//! partly independent errors, and their blend beats both on the held-out
//! recording (docs/training.md); on large data the validation rows pick w = 0
//! or small weights and nothing changes.

use candle_core::Tensor;
use dvl_gapfill_core::model::{CandleLstm, LstmWeights, ModelMeta};
use dvl_gapfill_core::pattern::Pattern;
use nalgebra::DMatrix;

use super::anchor::ridge_predict;
use super::example::velocity_rmse;
use super::example::Example;
use super::network::{predict_all, to_tensor};
use super::ridge::Ridge;
use super::{TrainError, TrainOptions};

/// Ridge weights tried (0 = the LSTM alone, 1 = the ridge alone).
pub const WEIGHTS: [f64; 11] = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0];

/// `lstm` with the ridge blended in at `weight`: what [`LstmWeights`] computes
/// is then `(1 − weight)·lstm(seq) + weight·ridge(seq)` in normalized target units.
pub fn blended(lstm: &LstmWeights, ridge: &Ridge, weight: f64) -> LstmWeights {
    let mut w = lstm.clone();
    let keep = (1.0 - weight) as f32;
    w.head_w.iter_mut().for_each(|x| *x *= keep);
    let d = ridge.coef.nrows() - 1;
    for (o, b) in w.head_b.iter_mut().enumerate() {
        *b = keep * *b + (weight * ridge.coef[(d, o)]) as f32;
    }
    w.skip_w = if weight == 0.0 {
        Vec::new()
    } else {
        (0..w.output).flat_map(|o| (0..d).map(move |r| (weight * ridge.coef[(r, o)]) as f32)).collect()
    };
    w
}

/// The weight of [`WEIGHTS`] whose blend of `lstm` and `ridge` has the smallest
/// velocity RMSE on `val_ex` (ties: the smaller weight), and that RMSE (m/s).
pub(super) fn choose(
    p: Pattern,
    lstm: &LstmWeights,
    ridge: &Ridge,
    val_ex: &[Example],
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    o: &TrainOptions,
) -> Result<(f64, f64), TrainError> {
    let ce = |source: candle_core::Error| TrainError::Candle { pattern: p, source };
    let scale = &meta.target_scale;
    let lstm_pred = if val_ex.is_empty() {
        Vec::new()
    } else {
        let (x, _): (Tensor, _) = to_tensor(val_ex, o.window + 1, meta.features.len(), scale).map_err(ce)?;
        predict_all(&CandleLstm::from_weights(lstm).map_err(ce)?, &x, scale).map_err(ce)?
    };
    let ridge_pred: Vec<Vec<f64>> = val_ex.iter().map(|e| ridge_predict(ridge, e, scale)).collect();
    let mut best = (0.0, f64::INFINITY);
    for weight in WEIGHTS {
        let pred: Vec<Vec<f64>> = lstm_pred
            .iter()
            .zip(&ridge_pred)
            .map(|(l, r)| l.iter().zip(r).map(|(l, r)| (1.0 - weight) * l + weight * r).collect())
            .collect();
        let rmse = velocity_rmse(val_ex, &pred, open, meta.target);
        if rmse < best.1 {
            best = (weight, rmse);
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::model::Scratch;

    fn tiny() -> LstmWeights {
        let (input, hidden, output) = (3, 4, 2);
        let mut seed = 0.0;
        let [w_ih, w_hh, b_ih, b_hh, head_w, head_b] = LstmWeights::shapes(input, hidden, output).map(|shape| {
            seed += 0.1;
            (0..shape.iter().product::<usize>()).map(|k| ((k as f32 * 0.61 + seed).sin()) * 0.4).collect::<Vec<f32>>()
        });
        LstmWeights { input, hidden, output, w_ih, w_hh, b_ih, b_hh, head_w, head_b, skip_w: Vec::new() }
    }

    #[test]
    fn blended_weights_compute_the_convex_mix_of_lstm_and_ridge_in_both_passes() {
        let lstm = tiny();
        let steps = 7;
        let d = steps * lstm.input;
        let coef = DMatrix::from_fn(d + 1, lstm.output, |r, c| ((r * 3 + c) as f64 * 0.37).cos() * 0.2);
        let ridge = Ridge { lambda: 1e-3, coef };
        let seq: Vec<f32> = (0..d).map(|k| ((k as f32) * 0.29).sin()).collect();
        let mut scratch = Scratch::default();
        let mut plain = [0f32; 2];
        lstm.fused().forward(&seq, &mut scratch, &mut plain);
        let r = ridge.predict(&seq);
        for weight in [0.0, 0.3, 1.0] {
            let b = blended(&lstm, &ridge, weight);
            let mut fused = [0f32; 2];
            b.fused().forward(&seq, &mut scratch, &mut fused);
            let candle = CandleLstm::from_weights(&b).unwrap().forward_one(&seq).unwrap();
            for k in 0..2 {
                let want = (1.0 - weight) * plain[k] as f64 + weight * r[k];
                assert!((fused[k] as f64 - want).abs() < 1e-5, "fused {weight}: {} vs {want}", fused[k]);
                assert!((candle[k] as f64 - want).abs() < 1e-5, "candle {weight}: {} vs {want}", candle[k]);
            }
        }
    }
}
