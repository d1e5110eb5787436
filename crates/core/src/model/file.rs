//! Reading, validating and writing model files (safetensors, metadata in the header).

use std::collections::HashMap;
use std::path::Path;

use super::error::ModelError;
use super::fused::{LstmWeights, SKIP_TENSOR, TENSOR_NAMES};
use super::gap_model::{Backend, GapModel};
use super::meta::{ModelMeta, TargetKind, FORMAT, KNOWN_FEATURES};
use crate::geometry::GeometryConfig;
use crate::pattern::Pattern;

/// What a loader expects a model to match.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    /// The geometry in use.
    pub geometry: GeometryConfig,
    /// The window length in use.
    pub window_len: usize,
    /// Tolerated relative mismatch of the sample period (e.g. 0.5 = ±50 %); `None` skips the check.
    pub sample_period_s: Option<f64>,
}

fn mismatch(file: &Path, field: &str, expected: impl ToString, found: impl ToString) -> ModelError {
    ModelError::Mismatch { file: file.to_path_buf(), field: field.into(), expected: expected.to_string(), found: found.to_string() }
}

/// Serializes a model to safetensors bytes.
pub fn to_bytes(meta: &ModelMeta, w: &LstmWeights) -> Result<Vec<u8>, ModelError> {
    let shapes = LstmWeights::shapes(w.input, w.hidden, w.output);
    let bytes: Vec<Vec<u8>> = w.tensors().iter().map(|t| t.iter().flat_map(|x| x.to_le_bytes()).collect()).collect();
    let mut views = Vec::new();
    for ((name, b), shape) in TENSOR_NAMES.iter().zip(&bytes).zip(shapes) {
        let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape, b)
            .map_err(|e| ModelError::Format { file: "<memory>".into(), why: e.to_string() })?;
        views.push((name.to_string(), view));
    }
    let skip_bytes: Vec<u8> = w.skip_w.iter().flat_map(|x| x.to_le_bytes()).collect();
    if !w.skip_w.is_empty() {
        let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![w.output, w.skip_inputs()], &skip_bytes)
            .map_err(|e| ModelError::Format { file: "<memory>".into(), why: e.to_string() })?;
        views.push((SKIP_TENSOR.to_string(), view));
    }
    safetensors::serialize(views, Some(meta.to_header())).map_err(|e| ModelError::Format { file: "<memory>".into(), why: e.to_string() })
}

/// Writes a model file atomically: the bytes go to a temporary file beside
/// `path`, which is then renamed over it, so an interrupted write never leaves
/// a half-written model (the old file stays until the rename).
pub fn save(path: &Path, meta: &ModelMeta, w: &LstmWeights) -> Result<(), ModelError> {
    let b = to_bytes(meta, w)?;
    write_atomic(path, &b).map_err(|e| ModelError::Io { file: path.to_path_buf(), source: e })
}

/// Writes `bytes` to `path` through a temporary file in the same folder
/// (`.<name>.tmp-<pid>`) and a rename; the temporary file is removed on failure.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "model".into());
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Parses and validates a model file's bytes against the expectation.
pub fn from_bytes(file: &Path, bytes: &[u8], expect: &Expectation, backend: Backend) -> Result<GapModel, ModelError> {
    let (_, header) =
        safetensors::SafeTensors::read_metadata(bytes).map_err(|e| ModelError::Format { file: file.to_path_buf(), why: e.to_string() })?;
    let st =
        safetensors::SafeTensors::deserialize(bytes).map_err(|e| ModelError::Format { file: file.to_path_buf(), why: e.to_string() })?;
    let map: HashMap<String, String> = header.metadata().clone().unwrap_or_default();
    let meta = ModelMeta::from_header(file, &map)?;
    validate_meta(file, &meta, expect)?;
    let input = meta.features.len();
    let (hidden, output) = (meta.hidden_size, meta.output_size());
    let shapes = LstmWeights::shapes(input, hidden, output);
    let mut data: Vec<Vec<f32>> = Vec::new();
    for (name, shape) in TENSOR_NAMES.iter().zip(shapes) {
        data.push(tensor_f32(file, &st, name, &shape)?);
    }
    // the optional linear skip path reads the whole sequence: window plus current step
    let skip_shape = [output, (meta.window_len + 1) * input];
    let skip_w = match st.tensor(SKIP_TENSOR) {
        Ok(_) => tensor_f32(file, &st, SKIP_TENSOR, &skip_shape)?,
        Err(_) => Vec::new(),
    };
    let mut it = data.into_iter();
    let mut next = || it.next().unwrap_or_default();
    let weights = LstmWeights {
        input,
        hidden,
        output,
        w_ih: next(),
        w_hh: next(),
        b_ih: next(),
        b_hh: next(),
        head_w: next(),
        head_b: next(),
        skip_w,
    };
    GapModel::new(meta, weights, file.to_path_buf(), backend)
}

/// One f32 tensor of the file, checked for presence, dtype, shape and finite values.
fn tensor_f32(file: &Path, st: &safetensors::SafeTensors<'_>, name: &str, shape: &[usize]) -> Result<Vec<f32>, ModelError> {
    let t = st.tensor(name).map_err(|_| mismatch(file, name, format!("tensor of shape {shape:?}"), "no such tensor"))?;
    if t.dtype() != safetensors::Dtype::F32 {
        return Err(mismatch(file, name, "dtype F32", format!("{:?}", t.dtype())));
    }
    if t.shape() != shape {
        return Err(mismatch(file, name, format!("shape {shape:?}"), format!("{:?}", t.shape())));
    }
    let v: Vec<f32> = t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(mismatch(file, name, "finite weights", "NaN or infinity"));
    }
    Ok(v)
}

fn validate_meta(file: &Path, m: &ModelMeta, e: &Expectation) -> Result<(), ModelError> {
    if m.format != FORMAT {
        return Err(mismatch(file, "format", FORMAT, &m.format));
    }
    let p = m.pattern().ok_or_else(|| mismatch(file, "pattern", "a pattern name like m12", &m.pattern))?;
    if !p.is_partial() {
        return Err(mismatch(file, "pattern", "one of the 14 partial patterns", &m.pattern));
    }
    if let Some(stem) = file.file_stem().and_then(|s| s.to_str()) {
        let want = file_stem(p);
        if stem != want && stem.starts_with("lstm_") {
            return Err(mismatch(
                file,
                "pattern",
                format!("{} (from the file name)", p.name()),
                format!("{} in a file named {stem}", m.pattern),
            ));
        }
    }
    if m.target != TargetKind::for_pattern(p) {
        return Err(mismatch(file, "target", format!("{:?}", TargetKind::for_pattern(p)), format!("{:?}", m.target)));
    }
    let k = TargetKind::output_size(p);
    if m.target_scale.len() != k {
        return Err(mismatch(file, "target_scale", format!("{k} values"), m.target_scale.len()));
    }
    if m.window_len != e.window_len {
        return Err(mismatch(file, "window_len", e.window_len, m.window_len));
    }
    if let Some(period) = e.sample_period_s {
        if !(m.sample_period_s.is_finite() && m.sample_period_s > 0.0) || (m.sample_period_s / period - 1.0).abs() > 0.5 {
            return Err(mismatch(file, "sample_period_s", format!("≈ {period} s (the configured DVL period)"), m.sample_period_s));
        }
    }
    let same_geom = (m.geometry.tilt_deg - e.geometry.tilt_deg).abs() < 1e-6
        && m.geometry.azimuths_deg.iter().zip(&e.geometry.azimuths_deg).all(|(a, b)| (a - b).abs() < 1e-6)
        && m.geometry.signs == e.geometry.signs;
    if !same_geom {
        return Err(mismatch(file, "geometry", format!("{:?} (from the config)", e.geometry), format!("{:?}", m.geometry)));
    }
    if m.features.is_empty() {
        return Err(mismatch(file, "features", "at least one feature", "none"));
    }
    for f in &m.features {
        if !KNOWN_FEATURES.contains(&f.as_str()) {
            return Err(mismatch(file, "features", format!("names from {KNOWN_FEATURES:?}"), f));
        }
    }
    let n = m.features.len();
    if m.feature_mean.len() != n || m.feature_std.len() != n {
        return Err(mismatch(
            file,
            "feature_mean/feature_std",
            format!("{n} values each"),
            format!("{} and {}", m.feature_mean.len(), m.feature_std.len()),
        ));
    }
    if m.feature_envelope.len() != n || m.feature_envelope.iter().any(|e| !(e[0].is_finite() && e[1].is_finite() && e[0] <= e[1])) {
        return Err(mismatch(file, "feature_envelope", format!("{n} finite [min, max] pairs"), format!("{:?}", m.feature_envelope)));
    }
    if m.feature_std.iter().any(|s| !(s.is_finite() && *s > 0.0)) || m.feature_mean.iter().any(|s| !s.is_finite()) {
        return Err(mismatch(file, "feature_std", "finite positive values", format!("{:?}", m.feature_std)));
    }
    if m.target_scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(mismatch(file, "target_scale", "finite positive values", format!("{:?}", m.target_scale)));
    }
    if m.hidden_size == 0 || m.hidden_size > 4096 {
        return Err(mismatch(file, "hidden_size", "1..=4096", m.hidden_size));
    }
    if m.outage_scale.iter().any(|k| !(k[0].is_finite() && k[1].is_finite() && k[1] > 0.0)) {
        return Err(mismatch(file, "outage_scale", "finite (age, positive scale) knots", format!("{:?}", m.outage_scale)));
    }
    Ok(())
}

/// Loads one file checked for consistency only, not against a configuration
/// (its own geometry, window and period are the expectation): for fine-tuning
/// from, or inspecting, a bank trained for another DVL.
pub fn load_as_trained(path: &Path, backend: Backend) -> Result<GapModel, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| ModelError::Io { file: path.to_path_buf(), source: e })?;
    let (_, header) =
        safetensors::SafeTensors::read_metadata(&bytes).map_err(|e| ModelError::Format { file: path.to_path_buf(), why: e.to_string() })?;
    let meta = ModelMeta::from_header(path, &header.metadata().clone().unwrap_or_default())?;
    let own = Expectation { geometry: meta.geometry.clone(), window_len: meta.window_len, sample_period_s: Some(meta.sample_period_s) };
    from_bytes(path, &bytes, &own, backend)
}

/// Loads one file.
pub fn load(path: &Path, expect: &Expectation, backend: Backend) -> Result<GapModel, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| ModelError::Io { file: path.to_path_buf(), source: e })?;
    from_bytes(path, &bytes, expect, backend)
}

/// File stem of a pattern's model: `lstm_m12`.
pub fn file_stem(p: Pattern) -> String {
    format!("lstm_{}", p.name())
}
