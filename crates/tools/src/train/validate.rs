//! Scores on held-out examples: the velocity and validation RMSE used for
//! model selection, and the comparison of the holds, the ridge anchor and
//! the trained model ([`compare_on`]).

use nalgebra::{DMatrix, Vector3};

use super::anchor::ridge_predict;
use super::dataset::examples;
use super::example::{velocity_rmse, Example};
use super::network::{predict_all, to_tensor};
use super::{TrainError, TrainOptions, Trained};
use crate::data::Record;
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::model::{CandleLstm, TargetKind};
use dvl_gapfill_core::pattern::Pattern;

/// The validation score of predictions: velocity RMSE for open-velocity
/// targets, the beam residual's RMSE for one missing beam.
pub(super) fn validation_rmse(val_ex: &[Example], pred: &[Vec<f64>], open: &DMatrix<f64>, kind: TargetKind) -> f64 {
    match kind {
        TargetKind::OpenVelocity => velocity_rmse(val_ex, pred, open, kind),
        TargetKind::BeamResidual => {
            (val_ex.iter().zip(pred).map(|(e, d)| (e.target[0] - d[0]).powi(2)).sum::<f64>() / val_ex.len() as f64).sqrt()
        }
    }
}

/// Velocity RMSE (m/s, pooled over x/y/z) of the methods on the same held-out single samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Samples scored.
    pub samples: usize,
    /// The plain hold.
    pub hold: f64,
    /// The adaptive hold (what the model corrects).
    pub adaptive_hold: f64,
    /// The ridge anchor (NaN when none).
    pub ridge: f64,
    /// The trained model.
    pub model: f64,
}

/// Scores the plain hold, the adaptive hold, the ridge anchor and the trained
/// model on every single-sample window of `segs` (full history, pattern `p`
/// hidden on the current ping), the examples training itself builds.
pub fn compare_on(
    p: Pattern,
    geometry: &GeometryConfig,
    t: &Trained,
    segs: &[&[Record]],
    o: &TrainOptions,
) -> Result<Comparison, TrainError> {
    let g = BeamGeometry::new(geometry.clone())?;
    let open = g.open_basis(p);
    let ex = examples(segs, p, &g, &t.meta, &open, o);
    if ex.is_empty() {
        return Ok(Comparison::default());
    }
    let rmse = |f: &dyn Fn(&Example) -> Vector3<f64>| {
        (ex.iter().map(|e| (f(e) - e.v_true).norm_squared()).sum::<f64>() / (3.0 * ex.len() as f64)).sqrt()
    };
    let ce = |source: candle_core::Error| TrainError::Candle { pattern: p, source };
    let (x, _) = to_tensor(&ex, o.window + 1, t.meta.features.len(), &t.meta.target_scale).map_err(ce)?;
    let net = CandleLstm::from_weights(&t.weights).map_err(ce)?;
    let pred = predict_all(&net, &x, &t.meta.target_scale).map_err(ce)?;
    let ridge = match &t.ridge {
        Some(r) => {
            let rp: Vec<Vec<f64>> = ex.iter().map(|e| ridge_predict(r, e, &t.meta.target_scale)).collect();
            velocity_rmse(&ex, &rp, &open, t.meta.target)
        }
        None => f64::NAN,
    };
    let model = match t.meta.target {
        TargetKind::OpenVelocity => velocity_rmse(&ex, &pred, &open, t.meta.target),
        TargetKind::BeamResidual => {
            // the engine fills the beam (three-beam value + residual) and solves all four
            let i = p.missing_beams().next().unwrap_or(0);
            let mut unit = [0.0; BEAMS];
            unit[i] = 1.0;
            let along = g.solve_all(&unit);
            let se: f64 = ex.iter().zip(&pred).map(|(e, d)| (e.v_hold + along * d[0] - e.v_true).norm_squared()).sum();
            (se / (3.0 * ex.len() as f64)).sqrt()
        }
    };
    Ok(Comparison { samples: ex.len(), hold: rmse(&|e| e.v_plain), adaptive_hold: rmse(&|e| e.v_adaptive), ridge, model })
}
