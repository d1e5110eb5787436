//! The model's input features before fitting: per-feature normalization and
//! training envelope over the training rows, the target scale, and the
//! initial metadata that carries them into the model file.

use super::dataset::MAX_ROLLOUT;
use super::example::Example;
use super::{TrainError, TrainOptions};
use crate::data::Record;
use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{HeldOut, HoldBase, ModelMeta, TargetKind, TrainingInfo, FORMAT};
use dvl_gapfill_core::pattern::Pattern;

/// The per-feature normalization computed from training rows.
/// Normalization (mean, std) and envelope (min, max) of each feature over the training rows.
/// Per-feature mean, standard deviation and `[min, max]` envelope.
type Normalization = (Vec<f64>, Vec<f64>, Vec<[f64; 2]>);

pub(super) fn normalization(rows: &[&[Record]], features: &[String], period: f64) -> Result<Normalization, TrainError> {
    let mut mean = Vec::new();
    let mut std = Vec::new();
    let mut env = Vec::new();
    for f in features {
        let pick: Option<fn(&Record) -> f64> = match f.as_str() {
            "vx" => Some(|r| r.velocity.x),
            "vy" => Some(|r| r.velocity.y),
            "vz" => Some(|r| r.velocity.z),
            "altitude" => Some(|r| r.altitude),
            _ => None,
        };
        match (pick, f.as_str()) {
            (Some(get), _) => {
                let (mut s, mut sq, mut n, mut lo, mut hi) = (0.0f64, 0.0f64, 0.0f64, f64::INFINITY, f64::NEG_INFINITY);
                for seg in rows {
                    for r in seg.iter() {
                        let x = get(r);
                        s += x;
                        sq += x * x;
                        n += 1.0;
                        lo = lo.min(x);
                        hi = hi.max(x);
                    }
                }
                let m = s / n.max(1.0);
                mean.push(m);
                std.push((sq / n.max(1.0) - m * m).max(1e-12).sqrt().max(1e-3));
                env.push([lo, hi]);
            }
            (None, "dvx" | "dvy" | "dvz") => {
                let c = match f.as_str() {
                    "dvx" => 0,
                    "dvy" => 1,
                    _ => 2,
                };
                let (mut sq, mut n, mut lo, mut hi) = (0.0f64, 0.0f64, f64::INFINITY, f64::NEG_INFINITY);
                for seg in rows {
                    for w in seg.windows(2) {
                        let x = w[1].velocity[c] - w[0].velocity[c];
                        sq += x * x;
                        n += 1.0;
                        lo = lo.min(x);
                        hi = hi.max(x);
                    }
                }
                mean.push(0.0);
                std.push((sq / n.max(1.0)).sqrt().max(1e-3));
                env.push([lo.min(0.0), hi.max(0.0)]);
            }
            (None, "filled_fraction") => {
                mean.push(0.25);
                std.push(0.25);
                env.push([0.0, 1.0]);
            }
            (None, "outage_age") => {
                mean.push(5.0);
                std.push(10.0);
                env.push([0.0, (MAX_ROLLOUT + 1) as f64 * period]);
            }
            _ => {
                return Err(TrainError::Option(format!(
                    "--features: `{f}` cannot be trained from MissBeamNet CSV (use vx, vy, vz, altitude, filled_fraction, outage_age)"
                )))
            }
        }
    }
    Ok((mean, std, env))
}

/// The model's metadata before fitting: features and their normalization over
/// `rows` (widened by `--amplitude`), geometry, period, provenance.
pub(super) fn initial_meta(
    p: Pattern,
    geometry: &GeometryConfig,
    rows: &[&[Record]],
    fingerprint: &str,
    o: &TrainOptions,
) -> Result<ModelMeta, TrainError> {
    let k = TargetKind::output_size(p);
    let features: Vec<String> = o.features.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
    let (mean, std, mut envelope) = normalization(rows, &features, o.period)?;
    if o.amplitude > 1.0 {
        if let Some(f) = features.iter().find(|f| !matches!(f.as_str(), "dvx" | "dvy" | "dvz")) {
            return Err(TrainError::Option(format!(
                "--amplitude {}: feature `{f}` is not linear in the velocity track (use --features dvx,dvy,dvz or --amplitude 1)",
                o.amplitude
            )));
        }
        envelope.iter_mut().for_each(|e| *e = [e[0] * o.amplitude, e[1] * o.amplitude]);
    }
    Ok(ModelMeta {
        format: FORMAT.into(),
        pattern: p.name(),
        target: TargetKind::for_pattern(p),
        window_len: o.window,
        sample_period_s: o.period,
        features,
        feature_mean: mean,
        feature_std: std,
        feature_envelope: envelope,
        target_scale: vec![1.0; k],
        hidden_size: o.hidden,
        geometry: geometry.clone(),
        data_fingerprint: fingerprint.into(),
        heldout: HeldOut { split: String::new(), samples: 0, velocity_rmse: 0.0, hold_velocity_rmse: 0.0 },
        error_covariance: vec![0.0; k * k],
        outage_scale: vec![[o.period, 1.0]],
        training: TrainingInfo {
            seed: o.seed,
            epochs: o.epochs,
            windows: 0,
            final_loss: 0.0,
            tool: format!("dvl_gapfill {}", env!("CARGO_PKG_VERSION")),
            sources: Vec::new(),
            ridge_weight: 0.0,
        },
        hold_base: HoldBase::AdaptiveHold,
    })
}

/// Target scale: RMS of the target per output (floored so a zero target stays finite).
pub(super) fn target_scale(ex: &[Example], k: usize) -> Vec<f64> {
    let mut ms = vec![0.0; k];
    for e in ex {
        for (m, t) in ms.iter_mut().zip(&e.target) {
            *m += t * t;
        }
    }
    ms.iter().map(|m| (m / ex.len().max(1) as f64).sqrt().max(1e-4)).collect()
}
