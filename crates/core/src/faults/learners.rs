//! What the screening learns online: how much noisier the beams are than
//! configured ([`ResidualScale`]), how far clean beams stray from the
//! prediction ([`InnovationScale`]) and how the DVL's own velocity agrees with
//! the four-beam solve ([`DeviceAgreement`]).

use nalgebra::Vector3;

use super::config::FaultConfig;
use super::rules::{four_beam_chi2, four_beam_verdict, DevicePrediction, Prediction, ResidualContext, Screened};
use crate::geometry::{BeamGeometry, BEAMS};
use crate::pattern::Pattern;
use crate::sample::CleanSample;

/// A running mean of squared deviations whose samples are clipped at 9× the
/// current mean (3σ) once [`ClippedMeanSquare::MIN_SAMPLES`] are in, so the
/// heavy tail of real pings does not inflate it; memory
/// [`ClippedMeanSquare::MEMORY`] samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ClippedMeanSquare {
    mean: f64,
    n: f64,
}

impl ClippedMeanSquare {
    /// Samples before the mean counts as learnt.
    pub(crate) const MIN_SAMPLES: f64 = 30.0;
    /// Memory of the running mean, samples.
    pub(crate) const MEMORY: f64 = 600.0;

    /// The mean once learnt ([`Self::MIN_SAMPLES`]), else `None`.
    pub(crate) fn learnt(&self) -> Option<f64> {
        (self.n >= Self::MIN_SAMPLES).then_some(self.mean)
    }

    /// Learns one squared deviation (ignored unless finite).
    pub(crate) fn observe(&mut self, square: f64) {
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
pub(crate) struct DeviceAgreement {
    per_axis: ClippedMeanSquare,
}

impl DeviceAgreement {
    /// Learns from one clean four-beam ping: the device's and the node's solve.
    pub(crate) fn observe(&mut self, device_mps: &Vector3<f64>, four_beam_mps: &Vector3<f64>) {
        self.per_axis.observe((device_mps - four_beam_mps).norm_squared() / 3.0);
    }

    /// The device velocity of a ping as a prediction, once the agreement is learnt.
    pub(crate) fn prediction(&self, device_mps: Option<[f64; 3]>) -> Option<DevicePrediction> {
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
    pub(crate) const CHI2_1_MEDIAN: f64 = 0.454_936_423_119_572_7;
    /// Relative step of the running median per four-beam ping.
    pub(crate) const STEP: f64 = 0.05;

    /// Learns from one four-beam ping's residual χ².
    pub(crate) fn observe(&mut self, chi2: f64) {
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
    /// is inconsistent (as [`super::rules::is_inconsistent`] judges) at the updated ratio; the χ² is
    /// computed once.
    pub fn observe_and_judge(&mut self, cfg: &FaultConfig, geometry: &BeamGeometry, c: &CleanSample, device_valid: Option<bool>) -> bool {
        let chi2 = four_beam_chi2(geometry, c);
        if let Some(x) = chi2 {
            self.observe(x);
        }
        cfg.enabled && four_beam_verdict(cfg, chi2, false, ResidualContext { device_valid, noise_ratio: self.ratio() }).is_some()
    }
}

/// The running scale of beam innovations against the prediction (`bᵢ −
/// bᵢ·v_last`, per period), learnt on consistent four-beam pings: how far a
/// clean beam strays from the prediction on this vehicle at this rate, a
/// [`ClippedMeanSquare`] of each ping's mean squared innovation. Until it is
/// learnt the hold's σ stands in.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct InnovationScale {
    per_period: ClippedMeanSquare,
}

impl InnovationScale {
    /// The beam prediction variance per period, m²/s²: learnt, or `stand_in`
    /// before [`ClippedMeanSquare::MIN_SAMPLES`] pings.
    pub(crate) fn var_per_period(&self, stand_in_mps2: f64) -> f64 {
        self.per_period.learnt().unwrap_or(stand_in_mps2)
    }

    /// Learns from a screened ping: only a four-beam ping nothing was excluded from.
    pub(crate) fn observe(&mut self, geometry: &BeamGeometry, screened: &Screened, pred: &Prediction) {
        let c = &screened.sample;
        if c.pattern != Pattern::ALL_MEASURED || screened.why.is_some() {
            return;
        }
        let z2 = (0..BEAMS).map(|i| (c.beams[i] - geometry.row(i).dot(&pred.velocity)).powi(2)).sum::<f64>() / BEAMS as f64;
        self.per_period.observe(z2 / pred.periods.max(1.0));
    }
}
