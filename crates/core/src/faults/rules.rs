//! The screening's rules on one ping ([`screen`]), the verdicts they give
//! ([`Exclusion`], [`Screened`]) and the four-beam consistency statistic
//! ([`residual_chi2`]) that the calibrator shares.

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use super::config::{DeviceFlag, FaultConfig};
use crate::geometry::{BeamGeometry, BEAMS};
use crate::pattern::Pattern;
use crate::sample::CleanSample;

/// Why a beam was excluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Exclusion {
    /// The four-beam solve was inconsistent; this beam disagreed most with the prediction.
    Residual,
    /// The beam was outside the prediction's bound on a three-beam ping.
    Innovation,
    /// The DVL flagged the ping invalid and `device_flag` is `trust`.
    DeviceFlag,
}

impl Exclusion {
    /// Name on the wire (`GapFillStatus.exclusion`) and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Exclusion::Residual => "residual",
            Exclusion::Innovation => "innovation",
            Exclusion::DeviceFlag => "device_flag",
        }
    }
}

/// What the screening predicts for a ping: the velocity, and the variance of
/// a beam predicted from it, m²/s² ([`super::learners::InnovationScale`] × the periods since
/// the last entry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Prediction {
    /// Predicted velocity, m/s.
    pub(crate) velocity: Vector3<f64>,
    /// Variance of `bᵢ · velocity` as a prediction of beam i, m²/s².
    pub(crate) beam_var_mps2: f64,
    /// DVL periods since the entry the prediction comes from (at least 1).
    pub(crate) periods: f64,
    /// The DVL's own velocity for this ping, when it may count ([`FaultConfig::device_velocity`]).
    pub(crate) device: Option<DevicePrediction>,
    /// Interpolated between the window's last velocity and the next ping's
    /// four-beam solve ([`crate::defer`]): the residual gate is then
    /// `lookahead_gate_sigma` and the four-beam solve is a candidate too.
    pub(crate) two_sided: bool,
}

/// The DVL's own velocity solution of a ping as a second prediction for
/// naming its faulty beam. It counts as much as the window's prediction (the
/// same beam variance), less by how far it strays from the node's four-beam
/// solve on clean pings ([`super::learners::DeviceAgreement`]): a device solution in another
/// frame, or zeros, strays by the velocity itself and so hardly counts. How
/// far it is off at a faulty ping is not known beforehand; equal weight is the
/// choice that assumes nothing (`docs/faults.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DevicePrediction {
    /// The DVL's own velocity, m/s.
    pub(crate) velocity: Vector3<f64>,
    /// Its learnt disagreement with the four-beam solve on clean pings, per axis, m²/s².
    pub(crate) disagreement_var_mps2: f64,
}

/// What a four-beam residual is judged with besides the ping's beams: the
/// DVL's own validity flag for the ping and how much noisier the beams are
/// than the σ the node uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ResidualContext {
    /// The DVL's own validity flag; `None` = no flag.
    pub(crate) device_valid: Option<bool>,
    /// The residual χ² is divided by this (at least 1): a DVL noisier than
    /// configured widens the gate, a quieter one does not tighten it.
    pub(crate) noise_ratio: f64,
}

/// A screened sample: the sample the estimator gets (excluded beams removed)
/// and what was excluded.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Screened {
    /// The sample with excluded beams removed (value and weight 0, pattern updated).
    pub(crate) sample: CleanSample,
    /// Beams excluded as faulty.
    pub(crate) excluded: [bool; BEAMS],
    /// Why the first beam was excluded; `None` when none was.
    pub(crate) why: Option<Exclusion>,
    /// The four-beam residual χ² of the sample as it came (before any
    /// exclusion); `None` without four beams.
    pub(crate) chi2: Option<f64>,
    /// After a four-beam exclusion: how unsure the choice of the faulty beam
    /// is, as the covariance of the other three-beam solves about the chosen
    /// one, each weighted by how well it agrees with the prediction
    /// ([`identification_ambiguity`]), m²/s²; added to the published
    /// covariance. `None` when nothing was excluded for the residual.
    pub(crate) ambiguity: Option<Matrix3<f64>>,
}

/// The four-beam consistency statistic: χ² of the residual of the beams of
/// `c` against the velocity `v` with the sample's weights, `Σ wᵢ (bᵢ − rowᵢ·v)²`
/// (one degree of freedom when `v` is their least-squares solve). The screening
/// judges it, the calibrator's beam-noise ratio ρ averages it.
pub(crate) fn residual_chi2(geometry: &BeamGeometry, c: &CleanSample, v: &Vector3<f64>) -> f64 {
    (0..BEAMS).map(|i| c.weights[i] * (c.beams[i] - geometry.row(i).dot(v)).powi(2)).sum()
}

/// [`residual_chi2`] against the four-beam least-squares solve; `None` unless
/// all four beams are measured.
pub(crate) fn four_beam_chi2(geometry: &BeamGeometry, c: &CleanSample) -> Option<f64> {
    if c.pattern != Pattern::ALL_MEASURED {
        return None;
    }
    let v = geometry.solve(c.pattern, &c.beams, &c.weights)?;
    Some(residual_chi2(geometry, c, &v))
}

/// True when a four-beam sample fails the residual gate (its χ² divided by
/// `noise_ratio`, at least 1; the DVL's flag counted as `cfg` says): an
/// inconsistent ping, which training does not learn from and scoring does not
/// use as a reference. Always false with screening off. Drivers that see a
/// stream pass a [`ResidualScale::ratio`] kept over it.
pub(crate) fn is_inconsistent(cfg: &FaultConfig, geometry: &BeamGeometry, c: &CleanSample, ctx: ResidualContext) -> bool {
    cfg.enabled && four_beam_verdict(cfg, four_beam_chi2(geometry, c), false, ctx).is_some()
}

/// True when a four-beam sample is over the gate a ping decided from both
/// sides has (`lookahead_gate_sigma`; χ² over `noise_ratio`, at least 1), or
/// the DVL's trusted flag says invalid: the ping a driver defers to the next
/// one ([`crate::defer`]). Always false with screening off.
pub(crate) fn is_suspect(cfg: &FaultConfig, geometry: &BeamGeometry, c: &CleanSample, ctx: ResidualContext) -> bool {
    cfg.enabled && four_beam_verdict(cfg, four_beam_chi2(geometry, c), true, ctx).is_some()
}

/// The four-beam rule on a sample's residual `chi2` (`None`: not four beams):
/// `Residual` when `chi2 / max(noise_ratio, 1)` is over the gate for the
/// DVL's flag (decided from one side or from both, `two_sided`), else
/// `DeviceFlag` when the flag is trusted and says invalid, else nothing.
pub(crate) fn four_beam_verdict(cfg: &FaultConfig, chi2: Option<f64>, two_sided: bool, ctx: ResidualContext) -> Option<Exclusion> {
    let chi2 = chi2?;
    let gate = cfg.residual_gate(ctx.device_valid, two_sided);
    if chi2 / ctx.noise_ratio.max(1.0) > gate * gate {
        Some(Exclusion::Residual)
    } else if cfg.device_flag == DeviceFlag::Trust && ctx.device_valid == Some(false) {
        Some(Exclusion::DeviceFlag)
    } else {
        None
    }
}

/// True when the DVL flagged the ping invalid and `cfg` counts the flag
/// (screening on, `device_flag` not `ignore`): such a ping is still used live
/// (unless inconsistent), but it is no reference for scoring and no training
/// target; a reference must be one the DVL itself stands behind (on the A50 a
/// flagged ping can carry two beams off together, which the residual cannot see).
pub fn flag_distrusts(cfg: &FaultConfig, device_valid: Option<bool>) -> bool {
    cfg.enabled && cfg.device_flag != DeviceFlag::Ignore && device_valid == Some(false)
}

/// Screens `c` (the rules in the module docs) against `prediction`, its
/// residual judged in `ctx` ([`super::Screener::context`]).
pub(crate) fn screen(
    cfg: &FaultConfig,
    geometry: &BeamGeometry,
    c: CleanSample,
    ctx: ResidualContext,
    prediction: Option<&Prediction>,
) -> Screened {
    let chi2 = four_beam_chi2(geometry, &c);
    let mut out = Screened { sample: c, excluded: [false; BEAMS], why: None, chi2, ambiguity: None };
    let Some(pred) = prediction.filter(|_| cfg.enabled) else {
        return out;
    };
    if let Some(why) = four_beam_verdict(cfg, chi2, pred.two_sided, ctx) {
        let mut solves = three_beam_solves(geometry, &out.sample).to_vec();
        // from both sides the four beams may well be right: their solve is the fifth candidate
        if pred.two_sided && why == Exclusion::Residual {
            solves.push(geometry.solve(Pattern::ALL_MEASURED, &out.sample.beams, &out.sample.weights));
        }
        let d2 = candidate_distances(&solves, pred, &out.sample);
        let j = closest(&d2);
        out.ambiguity = Some(ambiguity_of(&solves, j, &d2));
        if j < BEAMS {
            exclude(&mut out, j, why);
        }
    }
    // a ping that arrived with two or three beams (after a residual exclusion the three left agree exactly)
    if cfg.innovation_gate_sigma > 0.0 && out.why.is_none() && (2..=3).contains(&out.sample.pattern.measured_count()) {
        if let Some(j) = worst_innovation(geometry, &out.sample, pred, cfg.innovation_gate_sigma) {
            exclude(&mut out, j, Exclusion::Innovation);
        }
    }
    out
}

/// Removes beam `j` from the screened sample, recording why.
fn exclude(out: &mut Screened, j: usize, why: Exclusion) {
    out.sample = out.sample.masked(Pattern::from_missing(&[j]));
    out.excluded[j] = true;
    out.why.get_or_insert(why);
}

/// The three-beam solve of a four-beam sample without each beam (`None`
/// where the three rows are singular).
pub(super) fn three_beam_solves(geometry: &BeamGeometry, c: &CleanSample) -> [Option<Vector3<f64>>; BEAMS] {
    std::array::from_fn(|j| geometry.solve(Pattern::from_missing(&[j]), &c.beams, &c.weights))
}

/// How far each three-beam solve `v_k` lies from what the prediction says,
/// in its variance: `|v_k − m|² / s²`, `s²` the prediction's beam variance plus
/// the mean beam noise. `m` is the window's prediction `v̂`, or, when the DVL's
/// own velocity `v_d` counts ([`DevicePrediction`], `d²` its learnt
/// disagreement), the precision-weighted mean of `v̂` (variance `s²`) and `v_d`
/// (`s² + d²`). `s²` is not reduced by the second prediction: both miss the
/// same manoeuvre, so their errors need not be independent, and an
/// identification they agree on is not taken as surer than one prediction's.
/// `∞` where a solve is singular.
pub(super) fn candidate_distances(solves: &[Option<Vector3<f64>>], pred: &Prediction, c: &CleanSample) -> Vec<f64> {
    let noise_mps2 = c.weights.iter().filter(|w| **w > 0.0).map(|w| 1.0 / w).sum::<f64>() / BEAMS as f64;
    let s2 = (pred.beam_var_mps2 + noise_mps2).max(f64::MIN_POSITIVE);
    let predicted = match pred.device {
        None => pred.velocity,
        Some(d) => {
            let device_weight = s2 / (2.0 * s2 + d.disagreement_var_mps2);
            pred.velocity + (d.velocity - pred.velocity) * device_weight
        }
    };
    solves.iter().map(|s| s.map_or(f64::INFINITY, |v| (v - predicted).norm_squared() / s2)).collect()
}

/// The smallest of `d2` (ties: the lower index).
fn closest(d2: &[f64]) -> usize {
    let mut best = (0, f64::INFINITY);
    for (j, &d) in d2.iter().enumerate() {
        if d < best.1 {
            best = (j, d);
        }
    }
    best.0
}

/// `Σ_k p_k (v_k − v_j)(v_k − v_j)ᵀ` over the three-beam solves `v_k`, `j`
/// the chosen exclusion, `p_k ∝ exp(−½ d²_k)` the agreement of each with the
/// prediction (`d²_k = |v_k − m|² / s²`, `s²` the prediction's beam variance
/// plus the mean beam noise, `m` the prediction or its precision-weighted mean
/// with the DVL's own velocity, [`DevicePrediction`]): the mean squared error of publishing
/// `v_j` when the faulty beam is `k` with probability `p_k`. Near zero when one
/// solve agrees with the prediction far better than the others; the spread of
/// the candidates when the prediction cannot tell them apart.
#[cfg(test)]
pub(crate) fn identification_ambiguity(
    solves: &[Option<Vector3<f64>>; BEAMS],
    j: usize,
    pred: &Prediction,
    c: &CleanSample,
) -> Matrix3<f64> {
    ambiguity_of(solves, j, &candidate_distances(solves, pred, c))
}

/// [`identification_ambiguity`] from the distances.
fn ambiguity_of(solves: &[Option<Vector3<f64>>], j: usize, d2: &[f64]) -> Matrix3<f64> {
    let Some(vj) = solves[j] else { return Matrix3::zeros() };
    // the chosen solve is the closest one, so its weight is the largest: exp(0);
    // a distance that overflowed (∞ − ∞ when every candidate is infinitely far) weighs nothing
    let weights: Vec<f64> =
        d2.iter().enumerate().map(|(k, d)| if k == j { 1.0 } else { finite_or_zero((-0.5 * (d - d2[j])).exp()) }).collect();
    let total: f64 = weights.iter().sum();
    let mut cov = Matrix3::zeros();
    for (v, w) in solves.iter().zip(weights) {
        if let Some(v) = v {
            let dv = v - vj;
            cov += dv * dv.transpose() * (w / total);
        }
    }
    cov
}

/// `x` when finite, else 0.
fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// The measured beam with the largest normalized innovation against the
/// prediction, if that exceeds `gate` (in σ of the innovation).
fn worst_innovation(geometry: &BeamGeometry, c: &CleanSample, pred: &Prediction, gate: f64) -> Option<usize> {
    let mut worst: Option<(usize, f64)> = None;
    for i in c.pattern.measured_beams() {
        let innovation = c.beams[i] - geometry.row(i).dot(&pred.velocity);
        let var = pred.beam_var_mps2 + 1.0 / c.weights[i];
        let z2 = innovation * innovation / var;
        if z2 > gate * gate && worst.is_none_or(|(_, w)| z2 > w) {
            worst = Some((i, z2));
        }
    }
    worst.map(|(i, _)| i)
}
