//! Training one pattern end to end ([`train_pattern`]): hold-base choice,
//! the shipped network and its calibration twin, the ridge blend, the error
//! covariance and outage growth calibrated out of sample.

use std::time::Instant;

use nalgebra::{DMatrix, Vector3};

use super::anchor::{fit_ridge, fit_ridge_at};
use super::dataset::{examples, mirror_rows};
use super::example::velocity_rmse;
use super::example::Example;
use super::features::{initial_meta, target_scale};
use super::fit::{fit, Fitted};
use super::network::{predict_all, to_tensor};
use super::outage::calibrate_outage;
#[cfg(doc)]
use super::ridge;
use super::ridge::Ridge;
use super::{blend, init, TrainContext, TrainError, TrainEvent, TrainOptions};
use crate::data::Record;
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{CandleLstm, HeldOut, HoldBase, LstmWeights, ModelMeta, TargetKind};
use dvl_gapfill_core::pattern::Pattern;

/// What training one pattern produced.
#[derive(Debug, Clone)]
pub struct Trained {
    /// Metadata written to the file.
    pub meta: ModelMeta,
    /// Weights.
    pub weights: LstmWeights,
    /// Training loss per epoch (normalized MSE).
    pub loss_history: Vec<f64>,
    /// Validation velocity RMSE per epoch, m/s.
    pub val_history: Vec<f64>,
    /// Seconds spent.
    pub seconds: f64,
    /// The linear anchor fitted on the same rows ([`ridge`]); `None` for one missing beam.
    pub ridge: Option<Ridge>,
}

/// Trains one pattern on `train` segments, selecting and calibrating on `val` segments.
#[allow(clippy::too_many_arguments)]
pub fn train_pattern(
    p: Pattern,
    geometry: &GeometryConfig,
    train: &[&[Record]],
    val: &[&[Record]],
    calib: &[&[Record]],
    ctx: &TrainContext<'_>,
    o: &TrainOptions,
    mut progress: impl FnMut(&TrainEvent),
) -> Result<Trained, TrainError> {
    let (fingerprint, split) = (ctx.fingerprint, ctx.split);
    let t0 = Instant::now();
    let g = BeamGeometry::new(geometry.clone())?;
    let open = g.open_basis(p);
    let kind = TargetKind::for_pattern(p);
    // The shipped model trains on `train` and `calib`; a twin trained without the
    // calibration rows gives the out-of-sample residuals the covariance and the
    // outage growth are calibrated on (cross-validation style).
    let full: Vec<&[Record]> = train.iter().chain(calib.iter()).copied().collect();
    let mut meta = initial_meta(p, geometry, &full, fingerprint, o)?;
    meta.training.sources = ctx.sources.to_vec();
    let val = if val.is_empty() { calib } else { val };
    let mut val_ex = examples(val, p, &g, &meta, &open, o);
    meta.hold_base = choose_hold_base(&o.hold_base, kind, &val_ex)?;
    if !meta.hold_base.is_adaptive() {
        val_ex = examples(val, p, &g, &meta, &open, o);
    }
    let hold_pred = vec![vec![0.0; meta.output_size()]; val_ex.len()];
    let hold_rmse = velocity_rmse(&val_ex, &hold_pred, &open, kind);
    meta.target_scale = target_scale(&examples(&full, p, &g, &meta, &open, o), meta.output_size());
    let mirrored: Vec<Vec<Record>> = if o.mirror { full.iter().map(|seg| mirror_rows(seg, &g)).collect() } else { Vec::new() };
    fn with_mirror<'a>(segs: &[&'a [Record]], mirrored: &'a [Vec<Record>]) -> Vec<&'a [Record]> {
        segs.iter().copied().chain(mirrored.iter().take(segs.len()).map(|m| m.as_slice())).collect()
    }
    // `train` is a prefix of `full`, so the first train.len() mirrored segments are its mirror
    let start = ctx.init.and_then(|bank| init::transferred(bank, p, &g, &meta));
    if let Some(t) = &start {
        progress(&TrainEvent::Note(format!("{p}: fine-tuning from {} (alignment {:.3})", t.from, t.alignment)));
        meta.training.sources.push(format!("init: {}", t.from));
    } else if ctx.init.is_some() {
        progress(&TrainEvent::Note(format!(
            "{p}: no model of the --init bank fits (features, hidden size, open directions); random start"
        )));
    }
    let init_w = start.as_ref().map(|t| &t.weights);
    let mut twin = fit(p, &g, &meta, &open, &with_mirror(train, &mirrored), &val_ex, o, init_w, 1, &mut progress)?;
    let mut fitted = fit(p, &g, &meta, &open, &with_mirror(&full, &mirrored), &val_ex, o, init_w, 0, &mut progress)?;
    let anchor =
        if kind == TargetKind::OpenVelocity { fit_ridge(&examples(&full, p, &g, &meta, &open, o), &val_ex, &open, &meta) } else { None };
    if let (Some(ridge), true) = (&anchor, o.ridge_blend) {
        // the twin's ridge sees the twin's rows only, so the calibration stays out of sample
        let twin_ridge = fit_ridge_at(&examples(train, p, &g, &meta, &open, o), ridge.lambda, &meta);
        let (weight, rmse) = blend::choose(p, &fitted.weights, ridge, &val_ex, &meta, &open, o)?;
        if let (Some(twin_ridge), true) = (twin_ridge, weight > 0.0 && !val_ex.is_empty()) {
            fitted.weights = blend::blended(&fitted.weights, ridge, weight);
            fitted.best_val = rmse;
            twin.weights = blend::blended(&twin.weights, &twin_ridge, weight);
            meta.training.ridge_weight = weight;
        }
    }
    // every row the twin did not train on: the calibration blocks and the validation rows
    let held_out: Vec<&[Record]> =
        calib.iter().chain(val.iter().filter(|v| !calib.iter().any(|c| std::ptr::eq(*c, **v)))).copied().collect();
    meta.error_covariance = residual_covariance(p, &examples(&held_out, p, &g, &meta, &open, o), &meta, &twin.weights, o)?;
    meta.heldout = HeldOut {
        split: split.into(),
        samples: val_ex.len(),
        velocity_rmse: if kind == TargetKind::OpenVelocity { fitted.best_val } else { 0.0 },
        hold_velocity_rmse: hold_rmse,
    };
    meta.training.windows = fitted.windows;
    meta.training.epochs = fitted.epochs_run;
    meta.training.final_loss = fitted.loss_history.last().copied().unwrap_or(f64::NAN);
    if kind == TargetKind::OpenVelocity {
        meta.outage_scale = calibrate_outage(&meta, &twin.weights, geometry, &held_out, o)?;
    }
    let Fitted { weights, loss_history, val_history, .. } = fitted;
    Ok(Trained { meta, weights, loss_history, val_history, seconds: t0.elapsed().as_secs_f64(), ridge: anchor })
}

/// The hold the model of pattern kind `kind` corrects, from `--hold-base`
/// (`choice`); `auto`: the plain hold unless the adaptive hold has the lower
/// velocity RMSE on the validation examples `val_ex` (built on the adaptive
/// hold, which carries both), the adaptive hold without validation rows and
/// for one missing beam (whose target does not use it).
fn choose_hold_base(choice: &str, kind: TargetKind, val_ex: &[Example]) -> Result<HoldBase, TrainError> {
    let rmse = |f: fn(&Example) -> Vector3<f64>| val_ex.iter().map(|e| (f(e) - e.v_true).norm_squared()).sum::<f64>();
    match choice {
        "hold" => Ok(HoldBase::Hold),
        "adaptive_hold" => Ok(HoldBase::AdaptiveHold),
        "auto" if kind == TargetKind::BeamResidual || val_ex.is_empty() => Ok(HoldBase::AdaptiveHold),
        "auto" if rmse(|e| e.v_adaptive) < rmse(|e| e.v_plain) => Ok(HoldBase::AdaptiveHold),
        "auto" => Ok(HoldBase::Hold),
        other => Err(TrainError::Option(format!("--hold-base {other}: expected auto, hold or adaptive_hold"))),
    }
}

/// The error covariance (second moment of the twin's residual, target units,
/// row-major) on the held-out single-sample examples `cal_ex`.
fn residual_covariance(
    p: Pattern,
    cal_ex: &[Example],
    meta: &ModelMeta,
    twin: &LstmWeights,
    o: &TrainOptions,
) -> Result<Vec<f64>, TrainError> {
    let k = meta.output_size();
    if cal_ex.is_empty() {
        return Err(TrainError::NotEnoughData { pattern: p, what: "no calibration rows".into() });
    }
    let ce = |source: candle_core::Error| TrainError::Candle { pattern: p, source };
    let (xc, _) = to_tensor(cal_ex, o.window + 1, meta.features.len(), &meta.target_scale).map_err(ce)?;
    let net_twin = CandleLstm::from_weights(twin).map_err(ce)?;
    let pred = predict_all(&net_twin, &xc, &meta.target_scale).map_err(ce)?;
    let mut cov = DMatrix::<f64>::zeros(k, k);
    for (e, d) in cal_ex.iter().zip(&pred) {
        let r = DMatrix::from_fn(k, 1, |j, _| e.target[j] - d[j]);
        cov += &r * r.transpose();
    }
    cov /= cal_ex.len() as f64;
    for j in 0..k {
        cov[(j, j)] = cov[(j, j)].max(1e-12);
    }
    Ok((0..k * k).map(|i| cov[(i / k, i % k)]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example_with(plain_err: f64, adaptive_err: f64) -> Example {
        let v_true = Vector3::new(1.0, 0.0, 0.0);
        let v_plain = v_true + Vector3::new(0.0, plain_err, 0.0);
        let v_adaptive = v_true + Vector3::new(0.0, adaptive_err, 0.0);
        Example { seq: Vec::new(), target: Vec::new(), v_hold: v_adaptive, v_plain, v_adaptive, v_true }
    }

    #[test]
    fn auto_hold_base_is_the_plain_hold_unless_the_adaptive_hold_validates_better() {
        let two = TargetKind::OpenVelocity;
        let plain_better = [example_with(0.01, 0.02), example_with(-0.02, 0.02)];
        let adaptive_better = [example_with(0.03, 0.02), example_with(-0.02, 0.01)];
        let tie = [example_with(0.02, 0.02)];
        assert_eq!(choose_hold_base("auto", two, &plain_better).unwrap(), HoldBase::Hold);
        assert_eq!(choose_hold_base("auto", two, &adaptive_better).unwrap(), HoldBase::AdaptiveHold);
        assert_eq!(choose_hold_base("auto", two, &tie).unwrap(), HoldBase::Hold);
        // no validation rows, or one missing beam (its target ignores the base): as before the option
        assert_eq!(choose_hold_base("auto", two, &[]).unwrap(), HoldBase::AdaptiveHold);
        assert_eq!(choose_hold_base("auto", TargetKind::BeamResidual, &plain_better).unwrap(), HoldBase::AdaptiveHold);
        // explicit choices win over the validation rows
        assert_eq!(choose_hold_base("adaptive_hold", two, &plain_better).unwrap(), HoldBase::AdaptiveHold);
        assert_eq!(choose_hold_base("hold", two, &adaptive_better).unwrap(), HoldBase::Hold);
        let e = choose_hold_base("kalman", two, &tie).unwrap_err().to_string();
        assert!(e.contains("--hold-base kalman") && e.contains("auto, hold or adaptive_hold"), "{e}");
    }
}
