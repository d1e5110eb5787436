//! A validated model ready to run, and the choice of forward pass.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

#[cfg(feature = "candle")]
use super::candle::CandleLstm;
use super::error::ModelError;
use super::fused::{FusedLstm, LstmWeights, Scratch, SKIP_TENSOR};
use super::meta::ModelMeta;

/// Which forward pass the engine uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// The fused f32 pass (default; pinned to candle by the parity tests).
    #[default]
    Fused,
    /// candle-nn's LSTM module.
    Candle,
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fused" => Ok(Backend::Fused),
            "candle" => Ok(Backend::Candle),
            _ => Err(format!("unknown model backend `{s}`: expected fused or candle")),
        }
    }
}

/// A validated model ready to run.
#[derive(Debug, Clone)]
pub struct GapModel {
    /// Its metadata.
    pub meta: ModelMeta,
    /// Its weights.
    pub weights: LstmWeights,
    /// Where it came from.
    pub file: PathBuf,
    fused: FusedLstm,
    #[cfg(feature = "candle")]
    candle: Option<CandleLstm>,
    /// Normalized `[lo, hi]` per feature (envelope plus 10 % margin).
    bounds: Vec<[f32; 2]>,
    /// `error_covariance` as a matrix (target coordinates).
    pub error_covariance: nalgebra::DMatrix<f64>,
    /// [`GapModel::id`], formed once at construction (it labels every fill).
    id: String,
}

impl GapModel {
    /// Wraps weights and metadata (validated against each other).
    pub fn new(meta: ModelMeta, weights: LstmWeights, file: PathBuf, backend: Backend) -> Result<Self, ModelError> {
        let k = meta.output_size();
        if meta.error_covariance.len() != k * k {
            return Err(ModelError::Mismatch {
                file,
                field: "error_covariance".into(),
                expected: format!("{} numbers ({k}×{k})", k * k),
                found: meta.error_covariance.len().to_string(),
            });
        }
        let cov = nalgebra::DMatrix::from_row_slice(k, k, &meta.error_covariance);
        if k > 0 && cov.clone().cholesky().is_none() {
            return Err(ModelError::Mismatch {
                file,
                field: "error_covariance".into(),
                expected: "a positive-definite matrix".into(),
                found: format!("{:?}", meta.error_covariance),
            });
        }
        #[cfg(feature = "candle")]
        let candle = match backend {
            Backend::Candle => Some(CandleLstm::from_weights(&weights).map_err(|e| ModelError::Candle { file: file.clone(), source: e })?),
            Backend::Fused => None,
        };
        #[cfg(not(feature = "candle"))]
        if backend == Backend::Candle {
            return Err(ModelError::CandleNotBuilt);
        }
        let fused = weights.fused();
        let bounds = meta
            .feature_envelope
            .iter()
            .enumerate()
            .map(|(j, e)| {
                let margin = 0.1 * (e[1] - e[0]).max(1e-9);
                let n = |x: f64| ((x - meta.feature_mean[j]) / meta.feature_std[j]) as f32;
                [n(e[0] - margin), n(e[1] + margin)]
            })
            .collect();
        let id = model_id(&file, &meta);
        Ok(GapModel {
            id,
            meta,
            weights,
            file,
            fused,
            #[cfg(feature = "candle")]
            candle,
            error_covariance: cov,
            bounds,
        })
    }

    /// True when every step of a normalized input lies inside the training
    /// envelope (plus margin). Outside it the model's output is not trusted.
    pub fn in_envelope(&self, seq: &[f32]) -> bool {
        let n = self.bounds.len().max(1);
        seq.chunks_exact(n).all(|step| step.iter().zip(&self.bounds).all(|(x, b)| *x >= b[0] && *x <= b[1]))
    }

    /// Clamps every step of a normalized input into the training envelope
    /// (plus margin, as [`GapModel::in_envelope`] checks): the engine runs a
    /// 2-/3-missing model on the clamped input when the input lies outside,
    /// so the correction saturates at the edge of what the model has seen.
    pub fn clamp_to_envelope(&self, seq: &mut [f32]) {
        let n = self.bounds.len().max(1);
        for step in seq.chunks_exact_mut(n) {
            for (x, b) in step.iter_mut().zip(&self.bounds) {
                *x = x.clamp(b[0], b[1]);
            }
        }
    }

    /// Runs the model on a normalized sequence, returning outputs in target units
    /// (output · target_scale).
    pub fn predict(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f64]) -> Result<(), ModelError> {
        let k = self.meta.output_size();
        let skip = self.weights.skip_inputs();
        if skip > 0 && seq.len() != skip {
            return Err(ModelError::Mismatch {
                file: self.file.clone(),
                field: SKIP_TENSOR.into(),
                expected: format!("an input sequence of {skip} values (window + current step × features)"),
                found: seq.len().to_string(),
            });
        }
        let mut raw = [0f32; 4];
        #[cfg(feature = "candle")]
        if let Some(c) = &self.candle {
            let v = c.forward_one(seq).map_err(|e| ModelError::Candle { file: self.file.clone(), source: e })?;
            for (r, x) in raw.iter_mut().zip(v) {
                *r = x;
            }
            return self.scaled(&raw, out);
        }
        self.fused.forward(seq, scratch, &mut raw[..k]);
        self.scaled(&raw, out)
    }

    /// [`GapModel::predict`] on two sequences, in one sweep over the fused
    /// weights ([`super::FusedLstm::forward_pair`]; the same bits as two calls).
    pub fn predict_pair(&self, seqs: [&[f32]; 2], scratch: &mut [Scratch; 2], out: [&mut [f64]; 2]) -> Result<(), ModelError> {
        let [out0, out1] = out;
        let skip = self.weights.skip_inputs();
        #[cfg(feature = "candle")]
        let unfused = self.candle.is_some();
        #[cfg(not(feature = "candle"))]
        let unfused = false;
        if unfused || seqs[0].len() != seqs[1].len() || (skip > 0 && seqs[0].len() != skip) {
            // the checks and the other backend, one pass at a time
            let [s0, s1] = scratch;
            self.predict(seqs[0], s0, out0)?;
            return self.predict(seqs[1], s1, out1);
        }
        let k = self.meta.output_size();
        let (mut raw0, mut raw1) = ([0f32; 4], [0f32; 4]);
        self.fused.forward_pair(seqs, scratch, [&mut raw0[..k], &mut raw1[..k]]);
        self.scaled(&raw0, out0)?;
        self.scaled(&raw1, out1)
    }

    fn scaled(&self, raw: &[f32; 4], out: &mut [f64]) -> Result<(), ModelError> {
        let k = self.meta.output_size();
        for i in 0..k.min(out.len()) {
            out[i] = raw[i] as f64 * self.meta.target_scale[i];
        }
        Ok(())
    }

    /// Short identifier for status messages: `file-stem@fingerprint-prefix`
    /// (of the file and metadata the model was built from).
    pub fn id(&self) -> String {
        self.id.clone()
    }
}

/// `file-stem@fingerprint-prefix` (first 8 characters of the data fingerprint).
fn model_id(file: &std::path::Path, meta: &ModelMeta) -> String {
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("model");
    let fp: String = meta.data_fingerprint.chars().take(8).collect();
    format!("{stem}@{fp}")
}
