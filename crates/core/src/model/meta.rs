//! Model metadata: what a file's output means, where it was trained and how
//! well it held out, stored as JSON in the safetensors header.

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::ModelError;

use nalgebra::Vector3;

use crate::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use crate::pattern::Pattern;

/// Version of the model file layout this build reads and writes.
pub const FORMAT: &str = "dvl_gapfill/lstm-v1";

/// Feature names a model may ask for, per window step.
pub(crate) const KNOWN_FEATURES: &[&str] = &["vx", "vy", "vz", "altitude", "depth", "filled_fraction", "outage_age", "dvx", "dvy", "dvz"];

/// What the model output means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetKind {
    /// Velocity correction along the open basis (2–3 beams missing).
    OpenVelocity,
    /// Missing-beam residual against the exact 3-beam solution (1 beam missing).
    BeamResidual,
}

impl TargetKind {
    /// The target used for a pattern.
    pub fn for_pattern(p: Pattern) -> TargetKind {
        if p.missing_count() == 1 {
            TargetKind::BeamResidual
        } else {
            TargetKind::OpenVelocity
        }
    }

    /// Output dimension for a pattern.
    pub fn output_size(p: Pattern) -> usize {
        match Self::for_pattern(p) {
            TargetKind::BeamResidual => 1,
            TargetKind::OpenVelocity => 3usize.saturating_sub(p.measured_count()),
        }
    }
}

/// The hold a 2-/3-missing model corrects: the engine adds the model's
/// open-direction output to this hold of the window's hold track.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoldBase {
    /// The jitter-adaptive hold ([`crate::adaptive`]); models written before
    /// this field existed.
    #[default]
    AdaptiveHold,
    /// The plain hold: the previous velocity, measured beams exact.
    Hold,
}

impl HoldBase {
    /// True for the adaptive hold.
    pub fn is_adaptive(self) -> bool {
        self == HoldBase::AdaptiveHold
    }

    /// This hold for pattern `p` with measured `beams`, from the hold track
    /// `track` (oldest first) and its last value `last`: what training builds
    /// its targets on and the engine adds the model's output to.
    pub fn hold(self, g: &BeamGeometry, p: Pattern, beams: &[f64; BEAMS], track: &[Vector3<f64>], last: &Vector3<f64>) -> Vector3<f64> {
        match self {
            HoldBase::AdaptiveHold => crate::adaptive::hold(g, p, beams, track, last),
            HoldBase::Hold => g.minimal_correction(p, beams, last),
        }
    }
}

/// Held-out scores recorded when the model was trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// What the rows were ("validation rows 21406..23242 of train_data.csv", ...).
    pub split: String,
    /// Number of scored samples.
    pub samples: usize,
    /// Velocity RMSE of this model, pooled over x/y/z, m/s.
    pub velocity_rmse: f64,
    /// Velocity RMSE on the same samples of the hold the model corrects
    /// ([`ModelMeta::hold_base`]), m/s.
    pub hold_velocity_rmse: f64,
}

/// Training provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    /// RNG seed.
    pub seed: u64,
    /// Epochs run.
    pub epochs: usize,
    /// Training windows per epoch.
    pub windows: usize,
    /// Final training loss (normalized MSE).
    pub final_loss: f64,
    /// Tool and version.
    pub tool: String,
    /// The recordings or data files trained on (names; empty in models written
    /// before this field existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sources: Vec<String>,
    /// Weight of the ridge anchor in the shipped output (`skip.weight` holds it,
    /// the LSTM head carries 1 − weight); 0 = the LSTM alone (and in models
    /// written before this field existed).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub ridge_weight: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Everything the safetensors header says about a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelMeta {
    /// Layout version, [`FORMAT`].
    pub format: String,
    /// The missing-beam pattern this model fills.
    pub pattern: String,
    /// What the output means.
    pub target: TargetKind,
    /// Past samples read (the window length).
    pub window_len: usize,
    /// Sample period the model was trained at, s.
    pub sample_period_s: f64,
    /// Per-step input features, in order.
    pub features: Vec<String>,
    /// Normalization: mean of each feature.
    pub feature_mean: Vec<f64>,
    /// Normalization: standard deviation of each feature.
    pub feature_std: Vec<f64>,
    /// Training envelope `[min, max]` of each feature; inputs beyond it (plus a
    /// 10 % margin) make the engine fall back to the physics hold.
    pub feature_envelope: Vec<[f64; 2]>,
    /// Output scale: target = output · scale (per output).
    pub target_scale: Vec<f64>,
    /// LSTM hidden size.
    pub hidden_size: usize,
    /// Beam geometry the model was trained for.
    pub geometry: GeometryConfig,
    /// SHA-256 of the training split (beams, altitude, velocity as little-endian f64;
    /// the rows before the calibration blocks are added back for the final fit).
    pub data_fingerprint: String,
    /// Held-out error.
    pub heldout: HeldOut,
    /// Calibrated covariance of the model's error in target coordinates (row-major).
    pub error_covariance: Vec<f64>,
    /// Covariance growth in sustained outages: `(age_s, scale)` knots, piecewise linear.
    pub outage_scale: Vec<[f64; 2]>,
    /// Training provenance.
    pub training: TrainingInfo,
    /// The hold the model corrects (metadata entry `hold_base`, optional:
    /// without it, the adaptive hold).
    #[serde(default)]
    pub hold_base: HoldBase,
}

impl ModelMeta {
    /// The pattern, parsed.
    pub fn pattern(&self) -> Option<Pattern> {
        Pattern::parse(&self.pattern)
    }

    /// Output dimension.
    pub fn output_size(&self) -> usize {
        self.target_scale.len()
    }

    /// Covariance scale at an outage age (s), linear between knots and beyond the last.
    pub fn outage_scale_at(&self, age_s: f64) -> f64 {
        scale_at(&self.outage_scale, age_s)
    }

    /// Metadata as the string map stored in the safetensors header (one key per field).
    pub fn to_header(&self) -> HashMap<String, String> {
        let v = serde_json::to_value(self).unwrap_or(serde_json::Value::Null);
        let mut out = HashMap::new();
        if let serde_json::Value::Object(map) = v {
            for (k, val) in map {
                let s = match val {
                    serde_json::Value::String(s) => s,
                    other => other.to_string(),
                };
                out.insert(k, s);
            }
        }
        out
    }

    /// Parses the header map, naming the first missing or malformed field.
    pub fn from_header(file: &Path, header: &HashMap<String, String>) -> Result<ModelMeta, ModelError> {
        let fields = [
            "format",
            "pattern",
            "target",
            "window_len",
            "sample_period_s",
            "features",
            "feature_mean",
            "feature_std",
            "feature_envelope",
            "target_scale",
            "hidden_size",
            "geometry",
            "data_fingerprint",
            "heldout",
            "error_covariance",
            "outage_scale",
            "training",
        ];
        let mut obj = serde_json::Map::new();
        for f in fields {
            let raw = header.get(f).ok_or_else(|| ModelError::Mismatch {
                file: file.to_path_buf(),
                field: f.to_string(),
                expected: "a metadata entry".into(),
                found: "nothing".into(),
            })?;
            let string_field = matches!(f, "format" | "pattern" | "data_fingerprint" | "target");
            let val = if string_field {
                serde_json::Value::String(raw.clone())
            } else {
                serde_json::from_str(raw).map_err(|e| ModelError::Mismatch {
                    file: file.to_path_buf(),
                    field: f.to_string(),
                    expected: "valid JSON".into(),
                    found: format!("{raw:?} ({e})"),
                })?
            };
            obj.insert(f.to_string(), val);
        }
        // optional entries (absent in models written before they existed)
        if let Some(raw) = header.get("hold_base") {
            obj.insert("hold_base".into(), serde_json::Value::String(raw.clone()));
        }
        // serde_path_to_error names the field that failed to deserialize
        let whole = serde_json::Value::Object(obj);
        serde_path_to_error::deserialize(whole).map_err(|e| ModelError::Mismatch {
            file: file.to_path_buf(),
            field: e.path().to_string(),
            expected: "well-typed metadata".into(),
            found: e.inner().to_string(),
        })
    }
}

/// Piecewise-linear lookup over `(x, y)` knots, extrapolating the last segment.
pub(crate) fn scale_at(knots: &[[f64; 2]], x: f64) -> f64 {
    match knots.len() {
        0 => 1.0,
        1 => knots[0][1],
        n => {
            if x <= knots[0][0] {
                return knots[0][1];
            }
            for w in knots.windows(2) {
                if x <= w[1][0] {
                    let t = (x - w[0][0]) / (w[1][0] - w[0][0]).max(1e-12);
                    return w[0][1] + t * (w[1][1] - w[0][1]);
                }
            }
            let (a, b) = (knots[n - 2], knots[n - 1]);
            let slope = ((b[1] - a[1]) / (b[0] - a[0]).max(1e-12)).max(0.0);
            b[1] + slope * (x - b[0])
        }
    }
}
