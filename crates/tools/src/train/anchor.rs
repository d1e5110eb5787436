//! The ridge anchor on training examples: its rows (the LSTM's normalized
//! inputs and scaled targets), the fit with λ chosen on validation or given,
//! and its prediction in target units. The ridge itself is [`Ridge`].

use nalgebra::DMatrix;

use super::example::velocity_rmse;
use super::example::Example;
use super::ridge::Ridge;
use dvl_gapfill_core::model::ModelMeta;

/// The ridge anchor on `train_ex`, λ chosen by velocity RMSE on `val_ex`
/// (targets normalized by the model's target scale, as the LSTM sees them).
pub(super) fn fit_ridge(train_ex: &[Example], val_ex: &[Example], open: &DMatrix<f64>, meta: &ModelMeta) -> Option<Ridge> {
    let (x, ys) = ridge_rows(train_ex, &meta.target_scale);
    let y: Vec<&[f64]> = ys.iter().map(Vec::as_slice).collect();
    Ridge::select(&x, &y, |r| {
        let pred: Vec<Vec<f64>> = val_ex.iter().map(|e| ridge_predict(r, e, &meta.target_scale)).collect();
        velocity_rmse(val_ex, &pred, open, meta.target)
    })
}

/// The ridge on `ex` at a given λ (targets normalized by the target scale), for
/// the calibration twin; `None` when there are no rows or the fit is singular.
pub(super) fn fit_ridge_at(ex: &[Example], lambda: f64, meta: &ModelMeta) -> Option<Ridge> {
    let (x, ys) = ridge_rows(ex, &meta.target_scale);
    let y: Vec<&[f64]> = ys.iter().map(Vec::as_slice).collect();
    Ridge::fit(&x, &y, lambda)
}

/// The ridge's inputs (the LSTM's normalized sequence) and targets (divided
/// by the target scale) of every example.
fn ridge_rows<'a>(ex: &'a [Example], scale: &[f64]) -> (Vec<&'a [f32]>, Vec<Vec<f64>>) {
    let x = ex.iter().map(|e| e.seq.as_slice()).collect();
    let y = ex.iter().map(|e| e.target.iter().zip(scale).map(|(t, s)| t / s).collect()).collect();
    (x, y)
}

/// The ridge's prediction for `e`, in target units.
pub(super) fn ridge_predict(r: &Ridge, e: &Example, scale: &[f64]) -> Vec<f64> {
    r.predict(&e.seq).iter().zip(scale).map(|(y, s)| y * s).collect()
}
