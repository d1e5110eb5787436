//! Training the per-pattern LSTMs in Rust with candle on CPU.
//!
//! For each pattern the model learns the correction to the adaptive hold (see
//! [`dvl_gapfill_core::model`]): inputs are the window's past samples and the current hold
//! estimate; the target lives only in the directions the measured beams leave
//! open, so measured beams stay exact by construction. With `--augment F` a
//! share F of the training windows (0 by default) have their last 1–30 history
//! samples replaced by a hold roll-out of the same pattern, so the model also
//! sees windows filled during a sustained outage. Model selection (best epoch), error-covariance calibration
//! and outage growth are all done on validation rows that are neither test nor
//! training rows.

use std::time::Instant;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{Optimizer, VarMap};
use nalgebra::{DMatrix, Vector3};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

pub mod bank;
pub mod blend;
pub mod blocks;
pub mod from_bags;
pub mod init;
pub mod outage;
pub mod prepare;
pub mod report;
pub mod ridge;

pub use bank::{stage, train_bank, Rows, Staged};
pub use blocks::{split_blocks, BlockSplit};

use crate::data::{self, Record};
use dvl_gapfill_core::adaptive;
use dvl_gapfill_core::engine::{build_features, CurrentStep};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::model::{
    CandleLstm, HeldOut, HoldBase, LstmWeights, ModelBank, ModelMeta, TargetKind, TrainingInfo, FORMAT, TENSOR_NAMES,
};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::window::{BeamSource, WindowSample};
use outage::calibrate_outage;
pub use outage::OUTAGE_KNOTS;
use ridge::Ridge;

/// Why training could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A training option is not usable (the message names the flag and what to use).
    #[error("{0}")]
    Option(String),
    /// Too few rows or windows for a pattern.
    #[error("pattern {pattern}: {what}")]
    NotEnoughData {
        /// The pattern.
        pattern: Pattern,
        /// What is missing, with counts.
        what: String,
    },
    /// The beam geometry is invalid.
    #[error("geometry: {0}")]
    Geometry(#[from] dvl_gapfill_core::geometry::GeometryError),
    /// candle failed on a tensor operation.
    #[error("pattern {pattern}: candle: {source}")]
    Candle {
        /// The pattern being trained.
        pattern: Pattern,
        /// The candle error.
        #[source]
        source: candle_core::Error,
    },
    /// The trained model could not be built, saved or loaded.
    #[error(transparent)]
    Model(#[from] dvl_gapfill_core::model::ModelError),
    /// The engine refused the calibration configuration.
    #[error(transparent)]
    Engine(#[from] dvl_gapfill_core::engine::EngineError),
    /// A data file could not be read.
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
    /// A recording could not be read as training data.
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// The training recordings hold too few full pings.
    #[error(
        "the training recordings hold {found} full (four-beam) pings; need at least {needed}: record longer or add recordings ({detail})"
    )]
    TooFewPings {
        /// Full pings found.
        found: usize,
        /// Full pings needed.
        needed: usize,
        /// Per recording.
        detail: String,
    },
    /// A held-out recording could not be replayed.
    #[error(transparent)]
    Replay(#[from] crate::replay::ReplayError),
    /// The bank could not be staged or installed.
    #[error(transparent)]
    Install(#[from] bank::InstallError),
}

/// Hyper-parameters.
#[derive(Debug, Clone, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct TrainOptions {
    /// LSTM hidden size.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 64))]
    pub hidden: usize,
    /// Epochs (the best epoch on validation is kept).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 12))]
    pub epochs: usize,
    /// Mini-batch size.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 256))]
    pub batch: usize,
    /// Peak learning rate (AdamW, no weight decay, cosine decay to lr/20).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 3e-3))]
    pub lr: f64,
    /// RNG seed (initialization, shuffling, augmentation).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 7))]
    pub seed: u64,
    /// Share of the clean training rows (the last ones) kept for validation (model
    /// selection: best epoch). 0 = no validation rows, keep the last epoch.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.15))]
    pub val_fraction: f64,
    /// Share of the remaining rows, in blocks spread over all dives, held out for calibration.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.15))]
    pub calib_fraction: f64,
    /// Share of training windows whose history is a hold roll-out of an outage of
    /// 1–30 samples (outage augmentation; 0 by default: it cost single-sample accuracy on test).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.0))]
    pub augment: f64,
    /// Window length (past samples).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 6))]
    pub window: usize,
    /// Sample period of the data, s.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    pub period: f64,
    /// Per-step input features (comma list). The default, velocity changes
    /// between steps, generalizes across dives best on the public data; absolute
    /// velocity and altitude overfit to the training dives (altitude: training
    /// rows span 16–40 m, test rows 0.2–78 m).
    #[cfg_attr(feature = "cli", arg(long, default_value = "dvx,dvy,dvz"))]
    pub features: String,
    /// Also train on every training row mirrored port↔starboard (y → −y, beams
    /// recomputed from the mirrored velocity): twice the windows, assuming the
    /// vehicle's dynamics are left-right symmetric. On by default (it lowered the
    /// validation error of all ten 2-/3-missing models by 8–20 %); `--mirror false` turns it off.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = true, action = clap::ArgAction::Set))]
    pub mirror: bool,
    /// Amplitude augmentation: every training window (history, current hold and
    /// target) is multiplied by a factor drawn log-uniformly from [1/A, A], and the
    /// input envelope is widened by A. Valid because the velocity-change features and
    /// the target are linear in the velocity track; needs features `dvx,dvy,dvz` only.
    /// 1 = off.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    pub amplitude: f64,
    /// History dropout: each window sample (outside an outage roll-out) is, with
    /// this probability, replaced by the one-ping adaptive-hold fill of a random
    /// partial pattern, as the engine's window holds it after a real dropout.
    /// 0 = off (clean history only).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.0))]
    pub history_dropout: f64,
    /// Blend the ridge anchor into each 2-/3-missing model: output
    /// (1 − w)·LSTM + w·ridge, w in 0, 0.1, …, 1 chosen on the validation rows
    /// (stored in the model file; w = 0 is the LSTM alone). `--ridge-blend false`
    /// ships the LSTM alone.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = true, action = clap::ArgAction::Set))]
    pub ridge_blend: bool,
    /// The hold each 2-/3-missing model corrects: `hold` (the previous
    /// velocity), `adaptive_hold` (the jitter-adaptive reference, the only base
    /// before this option existed) or `auto`: per pattern, the plain hold unless
    /// the adaptive hold has the lower velocity RMSE on the validation rows.
    /// Stored in the model file (`hold_base`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "auto"))]
    pub hold_base: String,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            hidden: 64,
            epochs: 12,
            batch: 256,
            lr: 3e-3,
            seed: 7,
            val_fraction: 0.15,
            calib_fraction: 0.15,
            augment: 0.0,
            window: 6,
            period: 1.0,
            features: "dvx,dvy,dvz".into(),
            mirror: true,
            amplitude: 1.0,
            history_dropout: 0.0,
            ridge_blend: true,
            hold_base: "auto".into(),
        }
    }
}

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

/// The per-feature normalization computed from training rows.
/// Normalization (mean, std) and envelope (min, max) of each feature over the training rows.
/// Per-feature mean, standard deviation and `[min, max]` envelope.
type Normalization = (Vec<f64>, Vec<f64>, Vec<[f64; 2]>);

fn normalization(rows: &[&[Record]], features: &[String], period: f64) -> Result<Normalization, TrainError> {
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

/// Longest outage (samples) simulated by the training augmentation.
pub const MAX_ROLLOUT: usize = 30;

/// One training/validation example.
struct Example {
    seq: Vec<f32>,
    target: Vec<f64>,
    /// The model's base hold ([`ModelMeta::hold_base`]): the output corrects it.
    v_hold: Vector3<f64>,
    /// The plain hold's velocity (from the previous velocity, measured beams exact).
    v_plain: Vector3<f64>,
    /// The adaptive hold's velocity (the three-beam solution for one missing beam).
    v_adaptive: Vector3<f64>,
    v_true: Vector3<f64>,
}

/// Builds the example for row `k` of `seg` (needs `k ≥ window`), with the last
/// `filled` history samples replaced by a hold roll-out of pattern `p`, and
/// the history slots in `holes` (index, pattern) filled by a one-ping adaptive
/// hold of that pattern (history dropout, [`TrainOptions::history_dropout`]).
#[allow(clippy::too_many_arguments)]
fn example(
    seg: &[Record],
    k: usize,
    p: Pattern,
    filled: usize,
    holes: &[(usize, Pattern)],
    g: &BeamGeometry,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    period: f64,
) -> Example {
    let w = meta.window_len;
    let mut hist: Vec<WindowSample> = (k - w..k).map(|t| seg[t].window_sample(t as f64 * period)).collect();
    let mut prev = seg[k - 1].velocity;
    if filled > 0 {
        // the hold track of an outage that started `filled` samples before row k,
        // each step started from the adaptive reference over the track, as in the engine
        prev = seg[k - filled - 1].velocity;
        let mut track: Vec<Vector3<f64>> = seg[(k - filled).saturating_sub(w)..k - filled].iter().map(|r| r.velocity).collect();
        for t in k - filled..k {
            let v = meta.hold_base.hold(g, p, &seg[t].beams, &track, &prev);
            if track.len() >= w {
                track.remove(0);
            }
            track.push(v);
            if t + w >= k {
                let slot = &mut hist[t + w - k];
                for i in p.missing_beams() {
                    slot.beams[i] = g.row(i).dot(&v);
                    slot.source[i] = BeamSource::Filled;
                }
                slot.velocity = v;
                slot.prior = v;
                slot.outage_age_s = (t + filled + 1 - k) as f64 * period;
            }
            prev = v;
        }
    }
    for &(j, q) in holes {
        let t = k - w + j;
        // the first row of a segment has no predecessor: its hold starts from itself
        let last = if j > 0 { hist[j - 1].velocity } else { seg[t.saturating_sub(1)].velocity };
        let track: Vec<Vector3<f64>> = hist[..j].iter().map(|e| e.prior).collect();
        let v = adaptive::hold(g, q, &seg[t].beams, &track, &last);
        let slot = &mut hist[j];
        for i in q.missing_beams() {
            slot.beams[i] = g.row(i).dot(&v);
            slot.source[i] = BeamSource::Filled;
        }
        slot.velocity = v;
        slot.prior = v;
        if j + 1 == w {
            prev = v;
        }
    }
    let cur = &seg[k];
    let (v_now, v_adaptive, target) = match meta.target {
        TargetKind::OpenVelocity => {
            // the engine's model track: the model's base hold over the window's hold track
            let track: Vec<Vector3<f64>> = hist.iter().map(|e| e.prior).collect();
            let vh = meta.hold_base.hold(g, p, &cur.beams, &track, &prev);
            let va = adaptive::hold(g, p, &cur.beams, &track, &prev);
            let d = open.transpose() * (cur.velocity - vh);
            (vh, va, d.iter().copied().collect())
        }
        TargetKind::BeamResidual => {
            let vx = g.solve(p, &cur.beams, &[1.0; BEAMS]).unwrap_or(prev);
            let i = p.missing_beams().next().unwrap_or(0);
            (vx, vx, vec![cur.beams[i] - g.row(i).dot(&vx)])
        }
    };
    let mut seq = Vec::new();
    build_features(
        meta,
        hist.iter(),
        &CurrentStep {
            velocity: v_now,
            altitude: Some(cur.altitude),
            depth: None,
            filled_fraction: p.missing_count() as f64 / BEAMS as f64,
            outage_age_s: (filled + 1) as f64 * period,
        },
        &mut seq,
    );
    let v_plain = g.minimal_correction(p, &cur.beams, &prev);
    Example { seq, target, v_hold: v_now, v_plain, v_adaptive, v_true: cur.velocity }
}

fn seeded_varmap(rng: &mut rand::rngs::StdRng, input: usize, hidden: usize, output: usize) -> candle_core::Result<VarMap> {
    let vm = VarMap::new();
    let bound = 1.0 / (hidden as f64).sqrt();
    let shapes = LstmWeights::shapes(input, hidden, output);
    {
        let mut data = vm.data().lock().map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
        for (name, shape) in TENSOR_NAMES.iter().zip(shapes) {
            let n: usize = shape.iter().product();
            let v: Vec<f32> = (0..n).map(|_| rng.gen_range(-bound..bound) as f32).collect();
            let t = Tensor::from_vec(v, shape.as_slice(), &Device::Cpu)?;
            data.insert(name.to_string(), Var::from_tensor(&t)?);
        }
    }
    Ok(vm)
}

/// A VarMap holding `w` (fine-tuning start).
fn varmap_of(w: &LstmWeights) -> candle_core::Result<VarMap> {
    let vm = VarMap::new();
    let shapes = LstmWeights::shapes(w.input, w.hidden, w.output);
    {
        let mut data = vm.data().lock().map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
        for ((name, shape), values) in TENSOR_NAMES.iter().zip(shapes).zip(w.tensors()) {
            let t = Tensor::from_slice(values, shape.as_slice(), &Device::Cpu)?;
            data.insert(name.to_string(), Var::from_tensor(&t)?);
        }
    }
    Ok(vm)
}

fn weights_of(vm: &VarMap, input: usize, hidden: usize, output: usize) -> candle_core::Result<LstmWeights> {
    let data = vm.data().lock().map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
    let get = |n: &str| -> candle_core::Result<Vec<f32>> {
        data.get(n).ok_or_else(|| candle_core::Error::Msg(format!("missing var {n}")))?.as_tensor().flatten_all()?.to_vec1::<f32>()
    };
    Ok(LstmWeights {
        input,
        hidden,
        output,
        w_ih: get(TENSOR_NAMES[0])?,
        w_hh: get(TENSOR_NAMES[1])?,
        b_ih: get(TENSOR_NAMES[2])?,
        b_hh: get(TENSOR_NAMES[3])?,
        head_w: get(TENSOR_NAMES[4])?,
        head_b: get(TENSOR_NAMES[5])?,
        skip_w: Vec::new(),
    })
}

fn to_tensor(ex: &[Example], steps: usize, feats: usize, scale: &[f64]) -> candle_core::Result<(Tensor, Tensor)> {
    let k = scale.len();
    let x: Vec<f32> = ex.iter().flat_map(|e| e.seq.iter().copied()).collect();
    let y: Vec<f32> = ex.iter().flat_map(|e| e.target.iter().enumerate().map(|(j, t)| (t / scale[j]) as f32)).collect();
    Ok((Tensor::from_vec(x, (ex.len(), steps, feats), &Device::Cpu)?, Tensor::from_vec(y, (ex.len(), k), &Device::Cpu)?))
}

/// Velocity RMSE (pooled over x/y/z) of predictions `d` (target units) on examples.
fn velocity_rmse(ex: &[Example], pred: &[Vec<f64>], open: &DMatrix<f64>, kind: TargetKind) -> f64 {
    let mut se = 0.0;
    for (e, d) in ex.iter().zip(pred) {
        let mut v = e.v_hold;
        if kind == TargetKind::OpenVelocity {
            for j in 0..d.len() {
                for r in 0..3 {
                    v[r] += open[(r, j)] * d[j];
                }
            }
        }
        se += (v - e.v_true).norm_squared();
    }
    (se / (3.0 * ex.len().max(1) as f64)).sqrt()
}

fn predict_all(net: &CandleLstm, x: &Tensor, scale: &[f64]) -> candle_core::Result<Vec<Vec<f64>>> {
    let out = net.forward(x)?.to_vec2::<f32>()?;
    Ok(out.into_iter().map(|row| row.iter().zip(scale).map(|(o, s)| *o as f64 * s).collect()).collect())
}

/// What training reports while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// One epoch of one network finished.
    Epoch {
        /// The pattern.
        pattern: Pattern,
        /// The calibration twin (trained without the calibration rows) rather than the shipped network.
        twin: bool,
        /// Epoch number, 1-based.
        epoch: usize,
        /// Epochs per network.
        epochs: usize,
        /// Mean training loss (normalized MSE).
        loss: f64,
        /// Validation score: velocity RMSE, m/s (beam residual RMSE for one missing beam).
        val: f64,
        /// The adaptive hold's score on the same rows.
        hold: f64,
        /// The score is a beam residual RMSE (one missing beam).
        beam_residual: bool,
    },
    /// One network was not fitted: its target is zero on every training window.
    Exact {
        /// The pattern.
        pattern: Pattern,
        /// The calibration twin rather than the shipped network.
        twin: bool,
        /// Epochs per network (skipped).
        epochs: usize,
    },
    /// A remark (fine-tuning start, ...).
    Note(String),
}

impl std::fmt::Display for TrainEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainEvent::Epoch { pattern, twin, epoch, epochs, loss, val, hold, beam_residual } => write!(
                f,
                "{pattern}{}: epoch {epoch:>3}/{epochs} loss {loss:.4} val {} {val:.5} (hold {hold:.5})",
                if *twin { " (calibration twin)" } else { "" },
                if *beam_residual { "beam residual rmse" } else { "velocity rmse" }
            ),
            TrainEvent::Exact { pattern, twin, .. } => write!(
                f,
                "{pattern}{}: target below {EXACT_TARGET_RMS_MPS:e} m/s RMS on every training window (the missing beam is a linear \
                 function of the other three, as in synthesized beams): no gradient steps, output head set to zero",
                if *twin { " (calibration twin)" } else { "" }
            ),
            TrainEvent::Note(s) => f.write_str(s),
        }
    }
}

/// Where the training data came from, and where training starts.
#[derive(Debug, Clone, Copy)]
pub struct TrainContext<'a> {
    /// SHA-256 of the training rows ([`data::fingerprint`]).
    pub fingerprint: &'a str,
    /// What the validation rows are (for the model's `heldout.split`).
    pub split: &'a str,
    /// Names of the recordings or files trained on (metadata `training.sources`).
    pub sources: &'a [String],
    /// Fine-tune from this bank ([`init`]); `None` = random initialization.
    pub init: Option<&'a ModelBank>,
}

impl<'a> TrainContext<'a> {
    /// Random initialization, no source names.
    pub fn new(fingerprint: &'a str, split: &'a str) -> Self {
        TrainContext { fingerprint, split, sources: &[], init: None }
    }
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

/// The model's metadata before fitting: features and their normalization over
/// `rows` (widened by `--amplitude`), geometry, period, provenance.
fn initial_meta(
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

/// Single-sample examples (no outage roll-out) of every row of `segs` that has a full window.
fn examples(segs: &[&[Record]], p: Pattern, g: &BeamGeometry, meta: &ModelMeta, open: &DMatrix<f64>, o: &TrainOptions) -> Vec<Example> {
    let mut out = Vec::new();
    for seg in segs {
        for kk in o.window..seg.len() {
            out.push(example(seg, kk, p, 0, &[], g, meta, open, o.period));
        }
    }
    out
}

/// The ridge anchor on `train_ex`, λ chosen by velocity RMSE on `val_ex`
/// (targets normalized by the model's target scale, as the LSTM sees them).
fn fit_ridge(train_ex: &[Example], val_ex: &[Example], open: &DMatrix<f64>, meta: &ModelMeta) -> Option<Ridge> {
    let (x, ys) = ridge_rows(train_ex, &meta.target_scale);
    let y: Vec<&[f64]> = ys.iter().map(Vec::as_slice).collect();
    Ridge::select(&x, &y, |r| {
        let pred: Vec<Vec<f64>> = val_ex.iter().map(|e| ridge_predict(r, e, &meta.target_scale)).collect();
        velocity_rmse(val_ex, &pred, open, meta.target)
    })
}

/// The ridge on `ex` at a given λ (targets normalized by the target scale), for
/// the calibration twin; `None` when there are no rows or the fit is singular.
fn fit_ridge_at(ex: &[Example], lambda: f64, meta: &ModelMeta) -> Option<Ridge> {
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
fn ridge_predict(r: &Ridge, e: &Example, scale: &[f64]) -> Vec<f64> {
    r.predict(&e.seq).iter().zip(scale).map(|(y, s)| y * s).collect()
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

/// Target scale: RMS of the target per output (floored so a zero target stays finite).
fn target_scale(ex: &[Example], k: usize) -> Vec<f64> {
    let mut ms = vec![0.0; k];
    for e in ex {
        for (m, t) in ms.iter_mut().zip(&e.target) {
            *m += t * t;
        }
    }
    ms.iter().map(|m| (m / ex.len().max(1) as f64).sqrt().max(1e-4)).collect()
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

/// `seg` mirrored port↔starboard: velocity (x, −y, z), beams recomputed from it.
fn mirror_rows(seg: &[Record], g: &BeamGeometry) -> Vec<Record> {
    seg.iter()
        .map(|r| {
            let v = Vector3::new(r.velocity.x, -r.velocity.y, r.velocity.z);
            Record { beams: g.beams_from_velocity(&v), altitude: r.altitude, velocity: v }
        })
        .collect()
}

/// One fitted network.
struct Fitted {
    best_val: f64,
    weights: LstmWeights,
    loss_history: Vec<f64>,
    val_history: Vec<f64>,
    windows: usize,
    /// Epochs actually run (0 for an exact target).
    epochs_run: usize,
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

/// The training windows of `train`: single samples, or with probability
/// `--augment` a hold roll-out of 1..MAX_ROLLOUT samples, scaled by a random
/// amplitude when `--amplitude` > 1 (the features are linear then).
fn training_examples(
    train: &[&[Record]],
    p: Pattern,
    g: &BeamGeometry,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    o: &TrainOptions,
    rng: &mut rand::rngs::StdRng,
) -> Vec<Example> {
    let mut train_ex = Vec::new();
    // roll-outs need MAX_ROLLOUT rows of history before the window; single samples only the window
    let first = if o.augment > 0.0 { MAX_ROLLOUT + 1 } else { o.window };
    for seg in train {
        for kk in first..seg.len() {
            let filled = if rng.gen_bool(o.augment.clamp(0.0, 1.0)) { rng.gen_range(1..=MAX_ROLLOUT) } else { 0 };
            let holes = history_holes(o, filled, rng);
            let mut ex = example(seg, kk, p, filled, &holes, g, meta, open, o.period);
            if o.amplitude > 1.0 {
                // linear features (checked in train_pattern): scaling the track scales input and target
                let f = rng.gen_range(-o.amplitude.ln()..o.amplitude.ln()).exp();
                ex.seq.iter_mut().for_each(|x| *x *= f as f32);
                ex.target.iter_mut().for_each(|t| *t *= f);
            }
            train_ex.push(ex);
        }
    }
    train_ex
}

/// The history slots (not in a roll-out) hidden by history dropout, each with
/// a random pattern of one to three missing beams; none when it is off (then
/// no random numbers are drawn, so older trainings reproduce).
fn history_holes(o: &TrainOptions, filled: usize, rng: &mut rand::rngs::StdRng) -> Vec<(usize, Pattern)> {
    if o.history_dropout <= 0.0 {
        return Vec::new();
    }
    let partial = Pattern::partial();
    let mut holes = Vec::new();
    for j in 0..o.window.saturating_sub(filled) {
        if rng.gen_bool(o.history_dropout.clamp(0.0, 1.0)) {
            holes.push((j, partial[rng.gen_range(0..partial.len())]));
        }
    }
    holes
}

/// Why the optimizer could not be built.
enum OptimizerError {
    Lock,
    Candle(candle_core::Error),
}

/// AdamW without weight decay over the VarMap's variables, sorted by name
/// (the VarMap's own order is a HashMap's).
fn optimizer(vm: &VarMap, lr: f64) -> Result<candle_nn::AdamW, OptimizerError> {
    let mut vars: Vec<(String, Var)> =
        vm.data().lock().map_err(|_| OptimizerError::Lock)?.iter().map(|(n, v)| (n.clone(), v.clone())).collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    candle_nn::AdamW::new(
        vars.into_iter().map(|(_, v)| v).collect(),
        candle_nn::ParamsAdamW { lr, weight_decay: 0.0, ..Default::default() },
    )
    .map_err(OptimizerError::Candle)
}

/// The validation score of predictions: velocity RMSE for open-velocity
/// targets, the beam residual's RMSE for one missing beam.
fn validation_rmse(val_ex: &[Example], pred: &[Vec<f64>], open: &DMatrix<f64>, kind: TargetKind) -> f64 {
    match kind {
        TargetKind::OpenVelocity => velocity_rmse(val_ex, pred, open, kind),
        TargetKind::BeamResidual => {
            (val_ex.iter().zip(pred).map(|(e, d)| (e.target[0] - d[0]).powi(2)).sum::<f64>() / val_ex.len() as f64).sqrt()
        }
    }
}

/// Trains one network for pattern `p` on `train` segments, selecting the epoch on `val_ex`.
#[allow(clippy::too_many_arguments)]
fn fit(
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

/// Train rows split honestly: segments for training and for validation.
#[derive(Debug, Clone)]
pub struct Split {
    /// Training segments (row ranges).
    pub train: Vec<(usize, usize)>,
    /// Validation segments (model selection).
    pub val: Vec<(usize, usize)>,
    /// Calibration segments (error covariance, outage growth).
    pub calib: Vec<(usize, usize)>,
    /// Rows found in the test file.
    pub overlap: usize,
    /// Description.
    pub describe: String,
}

/// Rows per calibration block (see [`split`]).
pub const CALIB_BLOCK: usize = 400;

/// Excludes the test rows (found by content); keeps the last `val_fraction` of
/// the remaining rows as validation (model selection); of the rest, every
/// `round(1/calib_fraction)`-th block of [`CALIB_BLOCK`] rows is held out for
/// calibration (error covariance and outage growth), so calibration samples every
/// dive: the last rows of the public file are much calmer than the rest, and a
/// covariance calibrated on them alone is far too small elsewhere.
pub fn split(train: &[Record], test: &[Record], val_fraction: f64, calib_fraction: f64, min_len: usize) -> Split {
    let ov = data::overlap(train, test);
    let segs = data::clean_segments(train.len(), &ov, min_len);
    let (tr, va, ca, every) = assign(&segs, val_fraction, calib_fraction, min_len);
    let describe = format!(
        "{} train rows; {} also in test (excluded); training rows {:?}; validation rows {:?}; calibration rows (every {every}th block of {CALIB_BLOCK}) {:?}",
        train.len(),
        ov.len(),
        tr,
        va,
        ca
    );
    Split { train: tr, val: va, calib: ca, overlap: ov.len(), describe }
}

/// [`split`] with whole missions held out: the rows of the missions numbered
/// `holdout` (0-based indices into `missions`, see [`data::missions`]) are
/// excluded from training, validation and calibration like the test rows, and
/// no segment crosses a mission boundary (a window never spans two missions).
/// The remaining rows are split as in [`split`].
pub fn split_missions(
    train: &[Record],
    test: &[Record],
    missions: &[std::ops::Range<usize>],
    holdout: &[usize],
    fractions: (f64, f64),
    min_len: usize,
) -> Split {
    let ov = data::overlap(train, test);
    let held: Vec<std::ops::Range<usize>> = holdout.iter().filter_map(|&i| missions.get(i).cloned()).collect();
    let mut excluded = ov.clone();
    excluded.extend(held.iter().cloned().flatten());
    let segs: Vec<(usize, usize)> = data::clean_segments(train.len(), &excluded, 1)
        .into_iter()
        .flat_map(|(a, b)| missions.iter().map(move |m| (a.max(m.start), b.min(m.end))))
        .filter(|&(a, b)| b >= a + min_len)
        .collect();
    let (tr, va, ca, every) = assign(&segs, fractions.0, fractions.1, min_len);
    let describe = format!(
        "{} train rows; {} also in test (excluded); {} missions, held out (excluded) {:?}; training rows {:?}; validation rows {:?}; calibration rows (every {every}th block of {CALIB_BLOCK}) {:?}",
        train.len(),
        ov.len(),
        missions.len(),
        held,
        tr,
        va,
        ca
    );
    Split { train: tr, val: va, calib: ca, overlap: ov.len(), describe }
}

type Segments = Vec<(usize, usize)>;

/// The last `val_fraction` of the rows of `segs` for validation, every
/// `round(1/calib_fraction)`-th block of the rest for calibration (see [`split`]);
/// returns training, validation and calibration segments and the block stride.
fn assign(segs: &[(usize, usize)], val_fraction: f64, calib_fraction: f64, min_len: usize) -> (Segments, Segments, Segments, usize) {
    let total: usize = segs.iter().map(|(a, b)| b - a).sum();
    let n_val = ((total as f64) * val_fraction).round() as usize;
    let mut rest = Vec::new();
    let mut va = Vec::new();
    let mut left = n_val;
    for &(a, b) in segs.iter().rev() {
        let len = b - a;
        if left == 0 {
            rest.push((a, b));
        } else if len <= left {
            va.push((a, b));
            left -= len;
        } else {
            va.push((b - left, b));
            rest.push((a, b - left));
            left = 0;
        }
    }
    rest.reverse();
    va.reverse();
    let every = (1.0 / calib_fraction.clamp(0.01, 0.5)).round().max(2.0) as usize;
    let mut tr: Vec<(usize, usize)> = Vec::new();
    let mut ca: Vec<(usize, usize)> = Vec::new();
    let mut block = 0usize;
    for &(a, b) in &rest {
        let mut start = a;
        while start < b {
            let end = (start + CALIB_BLOCK).min(b);
            let list = if block % every == every / 2 { &mut ca } else { &mut tr };
            match list.last_mut() {
                Some((_, e)) if *e == start => *e = end,
                _ => list.push((start, end)),
            }
            block += 1;
            start = end;
        }
    }
    for l in [&mut tr, &mut va, &mut ca] {
        l.retain(|(a, b)| b - a >= min_len);
    }
    (tr, va, ca, every)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrored_rows_negate_y_and_swap_beams_port_and_starboard() {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).expect("geometry");
        let v = Vector3::new(1.7, 0.3, -0.1);
        let r = Record { beams: g.beams_from_velocity(&v), altitude: 20.0, velocity: v };
        let m = mirror_rows(&[r], &g);
        assert_eq!(m[0].velocity, Vector3::new(1.7, -0.3, -0.1));
        assert_eq!(m[0].altitude, 20.0);
        // azimuths 45°, 135°, 225°, 315°: mirroring y maps beam 1 ↔ 4 and 2 ↔ 3
        for (i, j) in [(0, 3), (1, 2), (2, 1), (3, 0)] {
            assert!((m[0].beams[i] - r.beams[j]).abs() < 1e-12, "beam {i}: {} vs {}", m[0].beams[i], r.beams[j]);
        }
    }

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

    fn rows(n: usize) -> Vec<Record> {
        (0..n).map(|i| Record { beams: [i as f64; BEAMS], altitude: 20.0, velocity: Vector3::new(i as f64, 0.0, 0.0) }).collect()
    }

    #[test]
    fn held_out_missions_are_in_no_segment_and_no_segment_crosses_a_mission() {
        let r = rows(3000);
        let test = r[0..100].to_vec();
        let missions = [0..1000, 1000..1500, 1500..2600, 2600..3000];
        let sp = split_missions(&r, &test, &missions, &[1, 3], (0.15, 1.0 / 7.0), 14);
        let all: Vec<(usize, usize)> = sp.train.iter().chain(&sp.val).chain(&sp.calib).copied().collect();
        assert_eq!(sp.overlap, 100);
        for &(a, b) in &all {
            assert!(a >= 100 && !(a < 1500 && b > 1000) && b <= 2600, "segment {a}..{b} touches test or held-out rows");
            assert!(missions.iter().any(|m| m.start <= a && b <= m.end), "segment {a}..{b} crosses a mission boundary");
        }
        // every other row is used: 900 + 1100 rows
        assert_eq!(all.iter().map(|(a, b)| b - a).sum::<usize>(), 2000);
        assert!(sp.describe.contains("held out (excluded) [1000..1500, 2600..3000]"), "{}", sp.describe);
    }

    #[test]
    fn split_missions_without_holdout_matches_split_on_one_mission() {
        let r = rows(5000);
        let test = r[300..700].to_vec();
        let a = split(&r, &test, 0.15, 1.0 / 7.0, 14);
        let whole = 0..5000;
        let b = split_missions(&r, &test, std::slice::from_ref(&whole), &[], (0.15, 1.0 / 7.0), 14);
        assert_eq!((a.train, a.val, a.calib), (b.train, b.val, b.calib));
    }
}
