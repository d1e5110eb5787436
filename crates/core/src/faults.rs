//! Faulty-beam screening: a measured beam that disagrees with the others or
//! with the prediction is excluded (treated as missing and filled), before the
//! estimator sees the sample.
//!
//! Real DVL pings are not Gaussian: on a few percent of four-beam pings one
//! beam is off by centimetres per second for one ping (issue #26). The rules,
//! in order ([`screen`]):
//! 1. **Four beams.** The least-squares residual χ² (one degree of freedom,
//!    with the sample's beam weights) above `residual_gate_sigma²` says the
//!    ping is inconsistent. The beam to exclude is the one whose removal gives
//!    the three-beam solve closest to the prediction (the window's last
//!    velocity): a Janus residual has the same size on every beam, so only a
//!    prediction can say which beam is off. Without a prediction (start-up,
//!    after a reset) nothing is excluded. Where the message carries the DVL's
//!    own velocity solution it is a second prediction ([`DevicePrediction`]):
//!    a DVL that weighs its beams by their signal often lands near the right
//!    three-beam solve when its beams disagree.
//! 2. **Three or two beams** (as measured; not after rule 1): no redundancy, so each
//!    beam's innovation against the prediction is gated with its variance
//!    (the learnt [`InnovationScale`] plus the beam's own); the worst beam
//!    beyond `innovation_gate_sigma` is excluded, and the fill runs on the
//!    others (a lone beam is never excluded: nothing would be left to fill from).
//! 3. **With the next ping in hand** ([`crate::lookahead`]; a driver holds a
//!    four-beam ping above `lookahead_gate_sigma` for at most
//!    `lookahead_max_s`): the prediction is the interpolation between the
//!    window's last velocity and the next ping's four-beam solve
//!    ([`Prediction::two_sided`]), the gate is `lookahead_gate_sigma`, and the
//!    four-beam solve itself is a fifth candidate, so a held ping whose four
//!    beams agree with both neighbours best is published as measured.
//! 4. **The DVL's own flag** ([`DeviceFlag`]): `evidence` (default) gates a
//!    four-beam ping the DVL marked invalid at `flagged_residual_gate_sigma`
//!    instead; `trust` also excludes a beam on a flagged four-beam ping whose
//!    residual passed; `ignore` does neither.
//!
//! What cannot be seen: a slow drift on one beam of a three-beam ping (it
//! moves the prediction with it), and a fault smaller than the gate.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{BeamGeometry, BEAMS};
use crate::pattern::Pattern;
use crate::sample::CleanSample;

/// How the DVL's own validity flag for a ping counts ([`FaultConfig::device_flag`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DeviceFlag {
    /// Not used.
    Ignore,
    /// A flagged four-beam ping is gated at `flagged_residual_gate_sigma` (default).
    #[default]
    Evidence,
    /// As `evidence`, and a flagged four-beam ping is treated as inconsistent
    /// whatever its residual.
    Trust,
}

impl DeviceFlag {
    /// Every choice, in the order of the `fault.device_flag` parameter's choices.
    pub const NAMES: [&'static str; 3] = ["ignore", "evidence", "trust"];
}

/// An unknown `fault.device_flag` name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown device flag rule `{0}`: expected one of ignore, evidence, trust")]
pub struct UnknownDeviceFlag(pub String);

impl std::str::FromStr for DeviceFlag {
    type Err = UnknownDeviceFlag;
    fn from_str(s: &str) -> Result<Self, UnknownDeviceFlag> {
        match s {
            "ignore" => Ok(DeviceFlag::Ignore),
            "evidence" => Ok(DeviceFlag::Evidence),
            "trust" => Ok(DeviceFlag::Trust),
            _ => Err(UnknownDeviceFlag(s.to_string())),
        }
    }
}

/// The screening's parameters (units and defaults also in `config/params.yaml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    /// Screening on (default) or off (every valid beam is used as measured).
    pub enabled: bool,
    /// Four-beam gate on the residual, in beam σ (the message's σ, else
    /// `beam_sigma_mps`): χ² above its square is inconsistent. Default 3
    /// (0.27 % false alarms on Gaussian noise of that σ).
    pub residual_gate_sigma: f64,
    /// The residual gate for a four-beam ping the DVL flagged invalid (with
    /// `device_flag` `evidence` or `trust`), in beam σ; at most
    /// `residual_gate_sigma`. Default 2.
    pub flagged_residual_gate_sigma: f64,
    /// Two- and three-beam gate on a beam's innovation against the
    /// prediction, in the innovation's σ; 0 = off (the default: on real
    /// motion at 1 Hz a 6σ gate excluded good beams of manoeuvres, see
    /// `docs/estimator.md`). 5 catches 5–30 cm/s spikes at 10 Hz in the simulator.
    pub innovation_gate_sigma: f64,
    /// How the DVL's own validity flag counts.
    pub device_flag: DeviceFlag,
    /// Use the DVL's own velocity solution, where the message has one, as a
    /// second prediction when naming the faulty beam of an inconsistent
    /// four-beam ping ([`DevicePrediction`]). Default true; it counts only
    /// after [`DeviceAgreement`] has learnt how it agrees with the four-beam
    /// solve, so a driver that fills it otherwise is not used.
    pub device_velocity: bool,
    /// How long a driver may hold a suspect four-beam ping for the next one, s
    /// ([`crate::lookahead`]); the hold is on only when the DVL's period
    /// (`engine.sample_period_s`) is at most this, and 0 turns it off.
    /// Default 0.25: a 10 Hz DVL's suspect pings are published one period late
    /// (with their own stamp), a 1 Hz DVL's never wait.
    pub lookahead_max_s: f64,
    /// The residual gate, in beam σ, above which a four-beam ping is held for
    /// the next one and then decided from both sides; at most
    /// `residual_gate_sigma`. Default 3, the one-sided gate: a held ping keeps
    /// its four-beam solve among the candidates, but with the configured σ at
    /// the DVL's real noise a 2σ hold still lost 0.96 % of clean pings' beams
    /// in the simulator; lower it only where σ is conservative (A50 preset: 2).
    pub lookahead_gate_sigma: f64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            enabled: true,
            residual_gate_sigma: 3.0,
            flagged_residual_gate_sigma: 2.0,
            innovation_gate_sigma: 0.0,
            device_flag: DeviceFlag::Evidence,
            device_velocity: true,
            lookahead_max_s: 0.25,
            lookahead_gate_sigma: 3.0,
        }
    }
}

impl FaultConfig {
    /// The four-beam residual gate, in beam σ, for a ping with the DVL's flag
    /// `device_valid`, decided from one side or (`two_sided`) from both.
    fn residual_gate(&self, device_valid: Option<bool>, two_sided: bool) -> f64 {
        let one_sided = match (self.device_flag, device_valid) {
            (DeviceFlag::Evidence | DeviceFlag::Trust, Some(false)) => self.flagged_residual_gate_sigma,
            _ => self.residual_gate_sigma,
        };
        if two_sided {
            one_sided.min(self.lookahead_gate_sigma)
        } else {
            one_sided
        }
    }

    /// True when a driver should hold a ping for the next one at this DVL
    /// period (`sample_period_s`): screening and the hold on, the next ping
    /// expected within `lookahead_max_s`.
    pub fn looks_ahead(&self, sample_period_s: f64) -> bool {
        self.enabled && self.lookahead_max_s > 0.0 && sample_period_s <= self.lookahead_max_s
    }

    /// Checks the numbers: gates finite and positive, the flagged gate at
    /// most the plain one.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("residual_gate_sigma", self.residual_gate_sigma),
            ("flagged_residual_gate_sigma", self.flagged_residual_gate_sigma),
            ("lookahead_gate_sigma", self.lookahead_gate_sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("`fault.{name}` must be a finite positive number, got {v}"));
            }
        }
        let g = self.innovation_gate_sigma;
        if !(g.is_finite() && g >= 0.0) {
            return Err(format!("`fault.innovation_gate_sigma` must be 0 (off) or a finite positive number, got {g}"));
        }
        let l = self.lookahead_max_s;
        if !(l.is_finite() && l >= 0.0) {
            return Err(format!("`fault.lookahead_max_s` must be 0 (off) or a finite positive number of seconds, got {l}"));
        }
        if self.lookahead_gate_sigma > self.residual_gate_sigma {
            return Err(format!(
                "`fault.lookahead_gate_sigma` ({}) must not exceed `fault.residual_gate_sigma` ({}): a ping decided from both sides is held at a lower gate, not a higher one",
                self.lookahead_gate_sigma, self.residual_gate_sigma
            ));
        }
        if self.flagged_residual_gate_sigma > self.residual_gate_sigma {
            return Err(format!(
                "`fault.flagged_residual_gate_sigma` ({}) must not exceed `fault.residual_gate_sigma` ({}): the DVL's flag is evidence for a fault, not against one",
                self.flagged_residual_gate_sigma, self.residual_gate_sigma
            ));
        }
        Ok(())
    }
}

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
/// a beam predicted from it, m²/s² ([`InnovationScale`] × the periods since
/// the last entry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Predicted velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Variance of `bᵢ · velocity` as a prediction of beam i, m²/s².
    pub beam_var_mps2: f64,
    /// DVL periods since the entry the prediction comes from (at least 1).
    pub periods: f64,
    /// The DVL's own velocity for this ping, when it may count ([`FaultConfig::device_velocity`]).
    pub device: Option<DevicePrediction>,
    /// Interpolated between the window's last velocity and the next ping's
    /// four-beam solve ([`crate::lookahead`]): the residual gate is then
    /// `lookahead_gate_sigma` and the four-beam solve is a candidate too.
    pub two_sided: bool,
}

/// The DVL's own velocity solution of a ping as a second prediction for
/// naming its faulty beam. It counts as much as the window's prediction (the
/// same beam variance), less by how far it strays from the node's four-beam
/// solve on clean pings ([`DeviceAgreement`]): a device solution in another
/// frame, or zeros, strays by the velocity itself and so hardly counts. How
/// far it is off at a faulty ping is not known beforehand; equal weight is the
/// choice that assumes nothing (`docs/estimator.md`, "Faulty beams").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DevicePrediction {
    /// The DVL's own velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Its learnt disagreement with the four-beam solve on clean pings, per axis, m²/s².
    pub disagreement_var_mps2: f64,
}

/// A running mean of squared deviations whose samples are clipped at 9× the
/// current mean (3σ) once [`ClippedMeanSquare::MIN_SAMPLES`] are in, so the
/// heavy tail of real pings does not inflate it; memory
/// [`ClippedMeanSquare::MEMORY`] samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClippedMeanSquare {
    mean: f64,
    n: f64,
}

impl ClippedMeanSquare {
    /// Samples before the mean counts as learnt.
    pub const MIN_SAMPLES: f64 = 30.0;
    /// Memory of the running mean, samples.
    pub const MEMORY: f64 = 600.0;

    /// The mean once learnt ([`Self::MIN_SAMPLES`]), else `None`.
    pub fn learnt(&self) -> Option<f64> {
        (self.n >= Self::MIN_SAMPLES).then_some(self.mean)
    }

    /// Learns one squared deviation (ignored unless finite).
    pub fn observe(&mut self, square: f64) {
        if !square.is_finite() {
            return;
        }
        let clipped = if self.n >= Self::MIN_SAMPLES { square.min(9.0 * self.mean) } else { square };
        self.n += 1.0;
        self.mean += (clipped - self.mean) / self.n.min(Self::MEMORY);
    }
}

/// How far the DVL's own velocity solution strays from the node's four-beam
/// solve on consistent four-beam pings the DVL did not flag, per axis
/// (`|v_device − v_4|² / 3`, a [`ClippedMeanSquare`]); the device velocity
/// counts only once this is learnt.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceAgreement {
    per_axis: ClippedMeanSquare,
}

impl DeviceAgreement {
    /// Learns from one clean four-beam ping: the device's and the node's solve.
    pub fn observe(&mut self, device_mps: &Vector3<f64>, four_beam_mps: &Vector3<f64>) {
        self.per_axis.observe((device_mps - four_beam_mps).norm_squared() / 3.0);
    }

    /// The device velocity of a ping as a prediction, once the agreement is learnt.
    pub fn prediction(&self, device_mps: Option<[f64; 3]>) -> Option<DevicePrediction> {
        let disagreement_var_mps2 = self.per_axis.learnt()?;
        device_mps.map(|v| DevicePrediction { velocity: Vector3::from(v), disagreement_var_mps2 })
    }
}

/// A running median of the four-beam residual χ² (a multiplicative
/// stochastic-approximation quantile, step [`ResidualScale::STEP`]), as a
/// ratio to the Gaussian median of χ²(1), [`ResidualScale::CHI2_1_MEDIAN`]:
/// how much noisier the beams are than the σ the node uses. The median does
/// not see the few percent of faulty pings; the screening widens its gate by
/// this ratio when it is above 1, so a σ configured too small does not turn
/// every ping into a fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualScale {
    median_chi2: f64,
}

impl Default for ResidualScale {
    fn default() -> Self {
        ResidualScale { median_chi2: Self::CHI2_1_MEDIAN }
    }
}

impl ResidualScale {
    /// Median of χ² with one degree of freedom.
    pub const CHI2_1_MEDIAN: f64 = 0.454_936_423_119_572_7;
    /// Relative step of the running median per four-beam ping.
    pub const STEP: f64 = 0.05;

    /// Learns from one four-beam ping's residual χ².
    pub fn observe(&mut self, chi2: f64) {
        if !chi2.is_finite() {
            return;
        }
        if chi2 > self.median_chi2 {
            self.median_chi2 *= 1.0 + Self::STEP;
        } else {
            self.median_chi2 /= 1.0 + Self::STEP;
        }
    }

    /// The running median over the Gaussian one (1 = the configured σ is right).
    pub fn ratio(&self) -> f64 {
        self.median_chi2 / Self::CHI2_1_MEDIAN
    }

    /// One sample of a recording as replay scoring and training judge it:
    /// learns its four-beam χ² (when it has four beams), then says whether it
    /// is inconsistent ([`is_inconsistent`]) at the updated ratio; the χ² is
    /// computed once.
    pub fn observe_and_judge(&mut self, cfg: &FaultConfig, geometry: &BeamGeometry, c: &CleanSample, device_valid: Option<bool>) -> bool {
        let chi2 = four_beam_chi2(geometry, c);
        if let Some(x) = chi2 {
            self.observe(x);
        }
        cfg.enabled && four_beam_verdict(cfg, chi2, false, (device_valid, self.ratio())).is_some()
    }
}

/// The running scale of beam innovations against the prediction (`bᵢ −
/// bᵢ·v_last`, per period), learnt on consistent four-beam pings: how far a
/// clean beam strays from the prediction on this vehicle at this rate, a
/// [`ClippedMeanSquare`] of each ping's mean squared innovation. Until it is
/// learnt the hold's σ stands in.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InnovationScale {
    per_period: ClippedMeanSquare,
}

impl InnovationScale {
    /// The beam prediction variance per period, m²/s²: learnt, or `stand_in`
    /// before [`ClippedMeanSquare::MIN_SAMPLES`] pings.
    pub fn var_per_period(&self, stand_in_mps2: f64) -> f64 {
        self.per_period.learnt().unwrap_or(stand_in_mps2)
    }

    /// Learns from a screened ping: only a four-beam ping nothing was excluded from.
    pub fn observe(&mut self, geometry: &BeamGeometry, screened: &Screened, pred: &Prediction) {
        let c = &screened.sample;
        if c.pattern != Pattern::ALL_MEASURED || screened.why.is_some() {
            return;
        }
        let z2 = (0..BEAMS).map(|i| (c.beams[i] - geometry.row(i).dot(&pred.velocity)).powi(2)).sum::<f64>() / BEAMS as f64;
        self.per_period.observe(z2 / pred.periods.max(1.0));
    }
}

/// A screened sample: the sample the estimator gets (excluded beams removed)
/// and what was excluded.
#[derive(Debug, Clone, PartialEq)]
pub struct Screened {
    /// The sample with excluded beams removed (value and weight 0, pattern updated).
    pub sample: CleanSample,
    /// Beams excluded as faulty.
    pub excluded: [bool; BEAMS],
    /// Why the first beam was excluded; `None` when none was.
    pub why: Option<Exclusion>,
    /// The four-beam residual χ² of the sample as it came (before any
    /// exclusion); `None` without four beams.
    pub chi2: Option<f64>,
    /// After a four-beam exclusion: how unsure the choice of the faulty beam
    /// is, as the covariance of the other three-beam solves about the chosen
    /// one, each weighted by how well it agrees with the prediction
    /// ([`identification_ambiguity`]), m²/s²; added to the published
    /// covariance. `None` when nothing was excluded for the residual.
    pub ambiguity: Option<Matrix3<f64>>,
}

/// χ² of the four-beam least-squares residual with the sample's weights (one
/// degree of freedom); `None` unless all four beams are measured.
pub fn four_beam_chi2(geometry: &BeamGeometry, c: &CleanSample) -> Option<f64> {
    if c.pattern != Pattern::ALL_MEASURED {
        return None;
    }
    let v = geometry.solve(c.pattern, &c.beams, &c.weights)?;
    Some((0..BEAMS).map(|i| c.weights[i] * (c.beams[i] - geometry.row(i).dot(&v)).powi(2)).sum())
}

/// True when a four-beam sample fails the residual gate (its χ² divided by
/// `noise_ratio`, at least 1; the DVL's flag counted as `cfg` says): an
/// inconsistent ping, which training does not learn from and scoring does not
/// use as a reference. Always false with screening off. Drivers that see a
/// stream pass a [`ResidualScale::ratio`] kept over it.
pub fn is_inconsistent(
    cfg: &FaultConfig,
    geometry: &BeamGeometry,
    c: &CleanSample,
    (device_valid, noise_ratio): (Option<bool>, f64),
) -> bool {
    cfg.enabled && four_beam_verdict(cfg, four_beam_chi2(geometry, c), false, (device_valid, noise_ratio)).is_some()
}

/// True when a four-beam sample is over the gate a ping decided from both
/// sides has (`lookahead_gate_sigma`; χ² over `noise_ratio`, at least 1), or
/// the DVL's trusted flag says invalid: the ping a driver holds for the next
/// one ([`crate::lookahead`]). Always false with screening off.
pub fn is_suspect(cfg: &FaultConfig, geometry: &BeamGeometry, c: &CleanSample, (device_valid, noise_ratio): (Option<bool>, f64)) -> bool {
    cfg.enabled && four_beam_verdict(cfg, four_beam_chi2(geometry, c), true, (device_valid, noise_ratio)).is_some()
}

/// The four-beam rule on a sample's residual `chi2` (`None`: not four beams):
/// `Residual` when `chi2 / max(noise_ratio, 1)` is over the gate for the
/// DVL's flag (decided from one side or from both, `two_sided`), else
/// `DeviceFlag` when the flag is trusted and says invalid, else nothing.
fn four_beam_verdict(
    cfg: &FaultConfig,
    chi2: Option<f64>,
    two_sided: bool,
    (device_valid, noise_ratio): (Option<bool>, f64),
) -> Option<Exclusion> {
    let chi2 = chi2?;
    let gate = cfg.residual_gate(device_valid, two_sided);
    if chi2 / noise_ratio.max(1.0) > gate * gate {
        Some(Exclusion::Residual)
    } else if cfg.device_flag == DeviceFlag::Trust && device_valid == Some(false) {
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

/// Screens `c` (the rules in the module docs) against `prediction`; the
/// residual χ² is divided by `noise_ratio` (the larger of the engine's
/// beam-noise ratio ρ and [`ResidualScale::ratio`], at least 1: a DVL noisier
/// than configured widens the gate, a quieter one does not tighten it).
pub fn screen(
    cfg: &FaultConfig,
    geometry: &BeamGeometry,
    c: CleanSample,
    (device_valid, noise_ratio): (Option<bool>, f64),
    prediction: Option<&Prediction>,
) -> Screened {
    let chi2 = four_beam_chi2(geometry, &c);
    let mut out = Screened { sample: c, excluded: [false; BEAMS], why: None, chi2, ambiguity: None };
    let Some(pred) = prediction.filter(|_| cfg.enabled) else {
        return out;
    };
    if let Some(why) = four_beam_verdict(cfg, chi2, pred.two_sided, (device_valid, noise_ratio)) {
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
fn three_beam_solves(geometry: &BeamGeometry, c: &CleanSample) -> [Option<Vector3<f64>>; BEAMS] {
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
fn candidate_distances(solves: &[Option<Vector3<f64>>], pred: &Prediction, c: &CleanSample) -> Vec<f64> {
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
pub fn identification_ambiguity(solves: &[Option<Vector3<f64>>; BEAMS], j: usize, pred: &Prediction, c: &CleanSample) -> Matrix3<f64> {
    ambiguity_of(solves, j, &candidate_distances(solves, pred, c))
}

/// [`identification_ambiguity`] from the distances.
fn ambiguity_of(solves: &[Option<Vector3<f64>>], j: usize, d2: &[f64]) -> Matrix3<f64> {
    let Some(vj) = solves[j] else { return Matrix3::zeros() };
    // the chosen solve is the closest one, so its weight is the largest: exp(0)
    let weights: Vec<f64> = d2.iter().map(|d| (-0.5 * (d - d2[j])).exp()).collect();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::GeometryConfig;

    #[test]
    fn the_residual_median_finds_a_noise_nine_times_the_configured_variance_and_ignores_rare_spikes() {
        let mut r = ResidualScale::default();
        // χ²(1) × 9 draws by inverse CDF on a grid, shuffled by a stride; every 30th a huge spike
        let xs: Vec<f64> = (1..1000).map(|k| k as f64 / 1000.0).collect();
        for round in 0..20 {
            for k in 0..xs.len() {
                let u = xs[(k * 617 + round) % xs.len()];
                let z = statrs_like_probit((1.0 + u) / 2.0);
                r.observe(if k % 30 == 0 { 1e6 } else { 9.0 * z * z });
            }
        }
        assert!((r.ratio() / 9.0 - 1.0).abs() < 0.25, "{}", r.ratio());
    }

    /// The standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
    fn statrs_like_probit(p: f64) -> f64 {
        let a = [
            -39.696_830_286_653_76,
            220.946_098_424_520_5,
            -275.928_510_446_968_7,
            138.357_751_867_269,
            -30.664_798_066_147_16,
            2.506_628_277_459_239,
        ];
        let b = [-54.476_098_798_224_06, 161.585_836_858_040_9, -155.698_979_859_886_6, 66.801_311_887_719_72, -13.280_681_552_885_72];
        let c = [
            -0.007_784_894_002_430_293,
            -0.322_396_458_041_136_5,
            -2.400_758_277_161_838,
            -2.549_732_539_343_734,
            4.374_664_141_464_968,
            2.938_163_982_698_783,
        ];
        let d = [0.007_784_695_709_041_462, 0.322_467_129_070_039_8, 2.445_134_137_142_996, 3.754_408_661_907_416];
        if p > 0.97575 {
            let q = (-2.0 * (1.0 - p).ln()).sqrt();
            return -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
                / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
        }
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    }
    use crate::sample::DvlSample;

    fn geometry() -> BeamGeometry {
        BeamGeometry::new(GeometryConfig::janus(22.5)).unwrap()
    }

    fn clean(beams: [f64; BEAMS]) -> CleanSample {
        CleanSample::from_sample(&DvlSample::new(1.0, beams.map(Some)), 20.0, 0.01).unwrap()
    }

    fn pred(v: Vector3<f64>) -> Prediction {
        Prediction { velocity: v, beam_var_mps2: 0.06 * 0.06, periods: 1.0, device: None, two_sided: false }
    }

    #[test]
    fn the_ambiguity_of_an_exclusion_is_small_when_the_prediction_decides_and_the_spread_when_it_cannot() {
        let g = geometry();
        let v = Vector3::new(0.8, -0.1, 0.05);
        let mut b = g.beams_from_velocity(&v);
        b[1] += 0.12;
        let c = clean(b);
        let solves = three_beam_solves(&g, &c);
        let sure = Prediction { velocity: v, beam_var_mps2: 0.005 * 0.005, periods: 1.0, device: None, two_sided: false };
        let sure_cov = identification_ambiguity(&solves, 1, &sure, &c);
        assert!(sure_cov.trace() < 1e-8, "a prediction 5 mm/s sure: {sure_cov}");
        // a prediction as unsure as the spike: the other solves weigh in, by about their spread
        let unsure = Prediction { velocity: v, beam_var_mps2: 1.0, periods: 1.0, device: None, two_sided: false };
        let unsure_cov = identification_ambiguity(&solves, 1, &unsure, &c);
        let spread: f64 =
            (0..BEAMS).filter(|&k| k != 1).map(|k| (solves[k].unwrap() - solves[1].unwrap()).norm_squared()).sum::<f64>() / 4.0;
        assert!((unsure_cov.trace() - spread).abs() < 0.05 * spread, "{} vs {spread}", unsure_cov.trace());
        assert!(unsure_cov.symmetric_eigen().eigenvalues.min() > -1e-15);
        // and screen() carries it
        let s = screen(&FaultConfig::default(), &g, c, (Some(true), 1.0), Some(&unsure));
        assert_eq!(s.ambiguity, Some(unsure_cov));
    }

    #[test]
    fn a_spike_on_one_beam_of_a_four_beam_ping_excludes_that_beam() {
        let g = geometry();
        let v = Vector3::new(0.8, -0.1, 0.05);
        for j in 0..BEAMS {
            let mut b = g.beams_from_velocity(&v);
            b[j] += 0.12;
            let s = screen(&FaultConfig::default(), &g, clean(b), (Some(true), 1.0), Some(&pred(v + Vector3::new(0.01, 0.0, 0.0))));
            assert_eq!(s.why, Some(Exclusion::Residual), "beam {j}");
            assert_eq!(s.excluded.iter().filter(|e| **e).count(), 1);
            assert!(s.excluded[j], "beam {j}: {:?}", s.excluded);
            assert_eq!(s.sample.pattern, Pattern::from_missing(&[j]));
        }
    }

    #[test]
    fn the_dvls_own_velocity_names_the_faulty_beam_once_it_has_agreed_and_not_when_it_strays() {
        let g = geometry();
        let v = Vector3::new(0.8, -0.1, 0.05);
        let mut b = g.beams_from_velocity(&v);
        b[1] += 0.12;
        let solves = three_beam_solves(&g, &clean(b));
        // a window prediction misled towards the solve that keeps the spike (it excludes beam 0)
        let misled = solves[0].unwrap() * 0.7 + v * 0.3;
        let excluded = |device: Option<DevicePrediction>| {
            let p = Prediction { device, ..pred(misled) };
            let s = screen(&FaultConfig::default(), &g, clean(b), (Some(false), 1.0), Some(&p));
            (0..BEAMS).find(|&j| s.excluded[j])
        };
        assert_eq!(excluded(None), Some(0), "the window alone is misled");
        let mut agreeing = DeviceAgreement::default();
        let mut straying = DeviceAgreement::default();
        for n in 0..30 {
            assert_eq!(agreeing.prediction(Some([0.8, -0.1, 0.05])), None, "not before 30 clean pings ({n})");
            agreeing.observe(&(v + Vector3::new(0.002, 0.0, -0.001)), &v);
            straying.observe(&Vector3::zeros(), &v);
        }
        // the DVL's own solution, near the truth, moves the choice to the faulty beam
        assert_eq!(excluded(agreeing.prediction(Some([0.8, -0.1, 0.05]))), Some(1));
        // a device velocity of zeros while moving strayed by the velocity on clean pings: it hardly counts
        let zeros = straying.prediction(Some([0.0; 3]));
        assert!(zeros.is_some_and(|d| d.disagreement_var_mps2 > 0.2), "{zeros:?}");
        assert_eq!(excluded(zeros), Some(0));
        // the ambiguity is no sharper with the device than the window's own would be at the same distance
        let with = Prediction { device: agreeing.prediction(Some([0.8, -0.1, 0.05])), ..pred(misled) };
        let d2 = candidate_distances(&solves, &with, &clean(b));
        let s2 = 0.06f64.powi(2) + 0.01f64.powi(2);
        assert!((d2[1] - (solves[1].unwrap() - (misled + v) / 2.0).norm_squared() / s2).abs() < 0.05 * d2[1].max(1e-3), "{d2:?}");
    }

    #[test]
    fn a_device_velocity_that_is_the_four_beam_solve_itself_changes_no_choice_on_a_janus_head() {
        // a driver reporting the plain least-squares solve: every three-beam solve lies equally far
        // from it on a Janus head, so the choice is the window's own (the weights only get softer)
        let g = geometry();
        let v = Vector3::new(0.6, 0.25, -0.05);
        let mut agree = DeviceAgreement::default();
        for _ in 0..30 {
            agree.observe(&v, &v);
        }
        for (j, spike, offset) in
            [(0, 0.1, [0.03, -0.02, 0.0]), (1, -0.2, [-0.05, 0.04, 0.01]), (2, 0.07, [0.0, 0.06, 0.0]), (3, 0.3, [0.08, 0.0, -0.02])]
        {
            let mut b = g.beams_from_velocity(&v);
            b[j] += spike;
            let c = clean(b);
            let four_beam = g.solve(Pattern::ALL_MEASURED, &c.beams, &c.weights).unwrap();
            let window = pred(v + Vector3::from(offset));
            let with = Prediction { device: agree.prediction(Some(four_beam.into())), ..window };
            let excluded = |p: &Prediction| screen(&FaultConfig::default(), &g, clean(b), (None, 1.0), Some(p)).excluded;
            assert_eq!(excluded(&with), excluded(&window), "beam {j}");
            let solves = three_beam_solves(&g, &c);
            let k = (0..BEAMS).find(|&k| excluded(&window)[k]).unwrap();
            assert!(
                identification_ambiguity(&solves, k, &with, &c).trace()
                    >= identification_ambiguity(&solves, k, &window, &c).trace() - 1e-15
            );
        }
    }

    #[test]
    fn a_consistent_ping_and_a_ping_without_prediction_are_untouched() {
        let g = geometry();
        let v = Vector3::new(0.8, -0.1, 0.05);
        let b = g.beams_from_velocity(&v);
        let s = screen(&FaultConfig::default(), &g, clean(b), (Some(false), 1.0), Some(&pred(v)));
        assert_eq!(s.why, None);
        assert_eq!(s.sample, clean(b));
        let mut spiked = b;
        spiked[1] += 0.2;
        let s = screen(&FaultConfig::default(), &g, clean(spiked), (None, 1.0), None);
        assert_eq!(s.why, None);
        let off = FaultConfig { enabled: false, ..FaultConfig::default() };
        assert_eq!(screen(&off, &g, clean(spiked), (None, 1.0), Some(&pred(v))).why, None);
        assert!(!is_inconsistent(&off, &g, &clean(spiked), (None, 1.0)));
    }

    #[test]
    fn the_device_flag_lowers_the_gate_or_is_trusted_as_configured() {
        let g = geometry();
        let v = Vector3::new(0.5, 0.2, 0.0);
        let mut b = g.beams_from_velocity(&v);
        // residual χ² of a spike d on a Janus ping: (d/2)² / σ² → d = 0.039 gives 1.95σ
        b[2] += 0.039;
        let c = clean(b);
        let chi2 = four_beam_chi2(&g, &c).unwrap();
        assert!((chi2 - 1.95f64.powi(2)).abs() < 1e-6, "{chi2}");
        let cfg = FaultConfig::default();
        assert!(!is_inconsistent(&cfg, &g, &c, (Some(true), 1.0)));
        assert!(!is_inconsistent(&cfg, &g, &c, (Some(false), 1.0)), "1.95σ is within the flagged gate 2σ");
        b[2] += 0.002;
        let c = clean(b);
        assert!(!is_inconsistent(&cfg, &g, &c, (Some(true), 1.0)));
        assert!(is_inconsistent(&cfg, &g, &c, (Some(false), 1.0)), "above 2σ, flagged");
        let ignore = FaultConfig { device_flag: DeviceFlag::Ignore, ..cfg };
        assert!(!is_inconsistent(&ignore, &g, &c, (Some(false), 1.0)));
        assert!(flag_distrusts(&cfg, Some(false)) && !flag_distrusts(&cfg, Some(true)) && !flag_distrusts(&cfg, None));
        assert!(!flag_distrusts(&ignore, Some(false)));
        let trust = FaultConfig { device_flag: DeviceFlag::Trust, ..cfg };
        let consistent = clean(g.beams_from_velocity(&v));
        assert!(is_inconsistent(&trust, &g, &consistent, (Some(false), 1.0)));
        let s = screen(&trust, &g, consistent, (Some(false), 1.0), Some(&pred(v)));
        assert_eq!(s.why, Some(Exclusion::DeviceFlag));
    }

    #[test]
    fn a_three_beam_ping_loses_a_beam_far_outside_the_prediction_only() {
        let g = geometry();
        let gated = FaultConfig { innovation_gate_sigma: 5.0, ..FaultConfig::default() };
        assert_eq!(FaultConfig::default().innovation_gate_sigma, 0.0, "off by default");
        let v = Vector3::new(0.5, 0.2, 0.0);
        let mut b = g.beams_from_velocity(&v);
        let mut c = clean(b).masked(Pattern::from_missing(&[3]));
        let s = screen(&gated, &g, c.clone(), (None, 1.0), Some(&pred(v)));
        assert_eq!(s.why, None, "consistent with the prediction");
        b[0] += 0.5; // 0.5 / √(0.06² + 0.01²) ≈ 8 σ
        c = clean(b).masked(Pattern::from_missing(&[3]));
        let s = screen(&gated, &g, c, (None, 1.0), Some(&pred(v)));
        assert_eq!(s.why, Some(Exclusion::Innovation));
        assert_eq!(s.excluded, [true, false, false, false]);
        assert_eq!(s.sample.pattern, Pattern::from_missing(&[0, 3]));
        let c = clean(b).masked(Pattern::from_missing(&[3]));
        assert_eq!(screen(&FaultConfig::default(), &g, c, (None, 1.0), Some(&pred(v))).why, None, "gate off");
    }

    #[test]
    fn bad_numbers_are_refused_by_name() {
        let bad = FaultConfig { flagged_residual_gate_sigma: 4.0, ..FaultConfig::default() };
        assert!(bad.check().unwrap_err().contains("must not exceed"));
        let bad = FaultConfig { residual_gate_sigma: f64::NAN, ..FaultConfig::default() };
        assert!(bad.check().unwrap_err().contains("residual_gate_sigma"));
        assert!(FaultConfig::default().check().is_ok());
        assert_eq!("trust".parse::<DeviceFlag>(), Ok(DeviceFlag::Trust));
        assert!("blind".parse::<DeviceFlag>().is_err());
    }
}
