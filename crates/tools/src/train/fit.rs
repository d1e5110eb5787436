//! The training loop of one network: AdamW with cosine learning-rate decay
//! over shuffled mini-batches, best epoch kept on validation, and the
//! shortcut for exact (zero) targets.

use candle_core::{DType, Device, Tensor};
use candle_nn::Optimizer;
use nalgebra::DMatrix;
use rand::seq::SliceRandom;
use rand::SeedableRng;

use super::dataset::training_examples;
use super::example::velocity_rmse;
use super::example::Example;
use super::network::{optimizer, predict_all, seeded_varmap, to_tensor, varmap_of, weights_of, OptimizerError};
use super::validate::validation_rmse;
use super::{TrainError, TrainEvent, TrainOptions};
use crate::data::Record;
use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::model::{CandleLstm, LstmWeights, ModelMeta, TargetKind};
use dvl_gapfill_core::pattern::Pattern;

/// One fitted network.
pub(super) struct Fitted {
    pub(super) best_val: f64,
    pub(super) weights: LstmWeights,
    pub(super) loss_history: Vec<f64>,
    pub(super) val_history: Vec<f64>,
    pub(super) windows: usize,
    /// Epochs actually run (0 for an exact target).
    pub(super) epochs_run: usize,
}

/// A one-missing-beam target (beam residual, m/s) whose RMS over the training
/// windows is below this is exact: the beams are a linear function of the
/// velocity (synthesized data), so the best model predicts zero and fitting
/// one only costs time. Real DVL beams carry noise of millimetres per second.
pub const EXACT_TARGET_RMS_MPS: f64 = 1e-6;

/// True when every training target is (numerically) zero: see [`EXACT_TARGET_RMS_MPS`].
fn exact_target(ex: &[Example]) -> bool {
    let n: usize = ex.iter().map(|e| e.target.len()).sum();
    let ss: f64 = ex.iter().flat_map(|e| e.target.iter()).map(|t| t * t).sum();
    n > 0 && (ss / n as f64).sqrt() < EXACT_TARGET_RMS_MPS
}

/// The fit of an exact target: a seeded network whose output head is zero
/// (it predicts a zero residual, the least-squares solve of the three beams).
fn exact_fit(
    p: Pattern,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    val_ex: &[Example],
    train_ex: &[Example],
    o: &TrainOptions,
    rng: &mut rand::rngs::StdRng,
) -> Result<Fitted, TrainError> {
    let ce = |source: candle_core::Error| TrainError::Candle { pattern: p, source };
    let k = meta.output_size();
    let vm = seeded_varmap(rng, meta.features.len(), o.hidden, k).map_err(ce)?;
    let mut weights = weights_of(&vm, meta.features.len(), o.hidden, k).map_err(ce)?;
    weights.head_w.iter_mut().chain(weights.head_b.iter_mut()).for_each(|w| *w = 0.0);
    let best_val = validation_rmse(val_ex, &vec![vec![0.0; k]; val_ex.len()], open, meta.target);
    // the training loss (normalized MSE) of the zero prediction
    let n = train_ex.len().max(1) as f64;
    let loss =
        train_ex.iter().flat_map(|e| e.target.iter().zip(&meta.target_scale)).map(|(t, s)| (t / s).powi(2)).sum::<f64>() / (n * k as f64);
    Ok(Fitted { best_val, weights, loss_history: vec![loss], val_history: vec![best_val], windows: train_ex.len(), epochs_run: 0 })
}

/// Trains one network for pattern `p` on `train` segments, selecting the epoch on `val_ex`.
#[allow(clippy::too_many_arguments)]
pub(super) fn fit(
    p: Pattern,
    g: &BeamGeometry,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    train: &[&[Record]],
    val_ex: &[Example],
    o: &TrainOptions,
    init: Option<&LstmWeights>,
    twin_tag: usize,
    progress: &mut impl FnMut(&TrainEvent),
) -> Result<Fitted, TrainError> {
    let kind = meta.target;
    let k = meta.output_size();
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed ^ (p.bits() as u64) << 32 ^ (twin_tag as u64) << 40);
    let w = o.window;
    let train_ex = training_examples(train, p, g, meta, open, o, &mut rng);
    if train_ex.is_empty() || val_ex.is_empty() {
        return Err(TrainError::NotEnoughData {
            pattern: p,
            what: format!("not enough rows to train ({} train, {} validation windows)", train_ex.len(), val_ex.len()),
        });
    }
    if kind == TargetKind::BeamResidual && exact_target(&train_ex) {
        progress(&TrainEvent::Exact { pattern: p, twin: twin_tag > 0, epochs: o.epochs });
        return exact_fit(p, meta, open, val_ex, &train_ex, o, &mut rng);
    }
    let steps = w + 1;
    let feats = meta.features.len();
    let ce = |source: candle_core::Error| TrainError::Candle { pattern: p, source };
    let (xt, yt) = to_tensor(&train_ex, steps, feats, &meta.target_scale).map_err(ce)?;
    let (xv, _) = to_tensor(val_ex, steps, feats, &meta.target_scale).map_err(ce)?;
    let vm = match init {
        Some(w) => varmap_of(w),
        None => seeded_varmap(&mut rng, feats, o.hidden, k),
    }
    .map_err(ce)?;
    let vb = candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    let net = CandleLstm::new(vb, feats, o.hidden, k).map_err(ce)?;
    let mut opt = optimizer(&vm, o.lr).map_err(|e| match e {
        OptimizerError::Lock => TrainError::Option("internal: the candle VarMap lock is poisoned".into()),
        OptimizerError::Candle(source) => TrainError::Candle { pattern: p, source },
    })?;
    let hold_pred = vec![vec![0.0; k]; val_ex.len()];
    let hold_rmse = velocity_rmse(val_ex, &hold_pred, open, kind);
    let n = train_ex.len();
    let mut idx: Vec<u32> = (0..n as u32).collect();
    let mut best: Option<(f64, LstmWeights)> = None;
    let mut loss_history = Vec::new();
    let mut val_history = Vec::new();
    let batches = n.div_ceil(o.batch);
    let total_steps = (o.epochs * batches).max(1);
    let mut step = 0usize;
    for epoch in 0..o.epochs {
        idx.shuffle(&mut rng);
        let mut loss_sum = 0.0;
        for b in 0..batches {
            let lr = o.lr / 20.0 + 0.5 * (o.lr - o.lr / 20.0) * (1.0 + (std::f64::consts::PI * step as f64 / total_steps as f64).cos());
            opt.set_learning_rate(lr);
            step += 1;
            let ids = &idx[b * o.batch..((b + 1) * o.batch).min(n)];
            let it = Tensor::from_slice(ids, ids.len(), &Device::Cpu).map_err(ce)?;
            let xb = xt.index_select(&it, 0).map_err(ce)?;
            let yb = yt.index_select(&it, 0).map_err(ce)?;
            let pred = net.forward(&xb).map_err(ce)?;
            let loss = candle_nn::loss::mse(&pred, &yb).map_err(ce)?;
            opt.backward_step(&loss).map_err(ce)?;
            loss_sum += loss.to_scalar::<f32>().map_err(ce)? as f64;
        }
        let loss = loss_sum / batches as f64;
        loss_history.push(loss);
        let pred = predict_all(&net, &xv, &meta.target_scale).map_err(ce)?;
        let vr = validation_rmse(val_ex, &pred, open, kind);
        val_history.push(vr);
        // with validation rows: keep the best epoch; without (val_fraction 0): the last
        if best.as_ref().is_none_or(|(b, _)| vr < *b || o.val_fraction <= 0.0) {
            best = Some((vr, weights_of(&vm, feats, o.hidden, k).map_err(ce)?));
        }
        progress(&TrainEvent::Epoch {
            pattern: p,
            twin: twin_tag > 0,
            epoch: epoch + 1,
            epochs: o.epochs,
            loss,
            val: vr,
            hold: hold_rmse,
            beam_residual: kind == TargetKind::BeamResidual,
        });
    }
    let (best_val, weights) = best.ok_or_else(|| TrainError::Option("--epochs 0: no epochs run (use --epochs 1 or more)".into()))?;
    Ok(Fitted { best_val, weights, loss_history, val_history, windows: n, epochs_run: o.epochs })
}
