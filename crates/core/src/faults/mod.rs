//! Faulty-beam screening: a measured beam that disagrees with the others or
//! with the prediction is excluded (treated as missing and filled), before the
//! estimator sees the sample.
//!
//! Real DVL pings are not Gaussian: on a few percent of four-beam pings one
//! beam is off by centimetres per second for one ping (issue #26). One
//! [`Screener`] owns the rules' parameters and what they learn online; the rules,
//! in order (`rules::screen`):
//! 1. **Four beams.** The least-squares residual χ² (one degree of freedom,
//!    with the sample's beam weights) above `residual_gate_sigma²` says the
//!    ping is inconsistent. The beam to exclude is the one whose removal gives
//!    the three-beam solve closest to the prediction (the window's last
//!    velocity): a Janus residual has the same size on every beam, so only a
//!    prediction can say which beam is off. Without a prediction (start-up,
//!    after a reset) nothing is excluded. Where the message carries the DVL's
//!    own velocity solution it is a second prediction (`DevicePrediction`):
//!    a DVL that weighs its beams by their signal often lands near the right
//!    three-beam solve when its beams disagree.
//! 2. **Three or two beams** (as measured; not after rule 1): no redundancy, so each
//!    beam's innovation against the prediction is gated with its variance
//!    (the learnt `InnovationScale` plus the beam's own); the worst beam
//!    beyond `innovation_gate_sigma` is excluded, and the fill runs on the
//!    others (a lone beam is never excluded: nothing would be left to fill from).
//! 3. **With the next ping in hand** ([`crate::defer`]; a driver defers a
//!    four-beam ping above `lookahead_gate_sigma` for at most
//!    `lookahead_max_s`): the prediction is the interpolation between the
//!    window's last velocity and the next ping's four-beam solve
//!    ([`crate::defer::two_sided`]), the gate is `lookahead_gate_sigma`, and the
//!    four-beam solve itself is a fifth candidate, so a deferred ping whose four
//!    beams agree with both neighbours best is published as measured.
//! 4. **The DVL's own flag** ([`DeviceFlag`]): `evidence` (default) gates a
//!    four-beam ping the DVL marked invalid at `flagged_residual_gate_sigma`
//!    instead; `trust` also excludes a beam on a flagged four-beam ping whose
//!    residual passed; `ignore` does neither.
//!
//! What cannot be seen: a slow drift on one beam of a three-beam ping (it
//! moves the prediction with it), and a fault smaller than the gate.
//!
//! The room: `config` (the parameters, validated in one place), `rules` (one
//! ping's verdict and the four-beam statistic the calibrator shares),
//! `learners` (the online scales) and the [`Screener`] here that holds them.

mod config;
mod learners;
mod rules;
#[cfg(test)]
mod tests;

pub use config::{DeviceFlag, FaultConfig, UnknownDeviceFlag};
pub use learners::ResidualScale;
pub(crate) use rules::ResidualContext;
pub use rules::{flag_distrusts, Exclusion};
pub(crate) use rules::{residual_chi2, Prediction, Screened};

use nalgebra::Vector3;

use crate::geometry::BeamGeometry;
use crate::pattern::Pattern;
use crate::sample::{CleanSample, DvlSample};
use crate::window::WindowSample;
use learners::{DeviceAgreement, InnovationScale};
#[cfg(test)]
use rules::{four_beam_chi2, identification_ambiguity, is_inconsistent, screen, DevicePrediction};

/// The faulty-beam screening of one DVL: its parameters and the three scales
/// it learns from the DVL's own pings (how much noisier the beams are than
/// configured, how far clean beams stray from the prediction, how the DVL's
/// own velocity agrees with the four-beam solve).
#[derive(Debug, Clone)]
pub(crate) struct Screener {
    config: FaultConfig,
    /// How far clean beams stray from the prediction (the three-beam gate).
    innovation: InnovationScale,
    /// How the DVL's own velocity agrees with the four-beam solve (the second prediction).
    device_agreement: DeviceAgreement,
    /// How much noisier the beams are than configured (the four-beam gate).
    residual: ResidualScale,
}

impl Screener {
    /// A screener that has learnt nothing yet.
    pub(crate) fn new(config: FaultConfig) -> Self {
        Screener {
            config,
            innovation: InnovationScale::default(),
            device_agreement: DeviceAgreement::default(),
            residual: ResidualScale::default(),
        }
    }

    /// What the residual of a ping with the DVL's flag `device_valid` is
    /// judged with: the larger of the calibrator's beam-noise ratio
    /// `beam_noise_ratio` (ρ) and the running residual median.
    pub(crate) fn context(&self, device_valid: Option<bool>, beam_noise_ratio: f64) -> ResidualContext {
        ResidualContext { device_valid, noise_ratio: beam_noise_ratio.max(self.residual.ratio()) }
    }

    /// True when `c` is a four-beam ping a driver should defer to the next one
    /// ([`crate::defer`]): over the two-sided gate, or flagged and trusted.
    pub(crate) fn is_suspect(&self, geometry: &BeamGeometry, c: &CleanSample, ctx: ResidualContext) -> bool {
        rules::is_suspect(&self.config, geometry, c, ctx)
    }

    /// True when `c` is a four-beam ping over the one-sided gate.
    pub(crate) fn is_inconsistent(&self, geometry: &BeamGeometry, c: &CleanSample, ctx: ResidualContext) -> bool {
        rules::is_inconsistent(&self.config, geometry, c, ctx)
    }

    /// The beam prediction variance per DVL period, m²/s²: learnt, or
    /// `stand_in_mps2` (the hold's) until then.
    pub(crate) fn var_per_period(&self, stand_in_mps2: f64) -> f64 {
        self.innovation.var_per_period(stand_in_mps2)
    }

    /// The one-sided prediction for the ping `c` from the window's `last`
    /// entry: its velocity, the one-period variance `per_period_mps2` times the
    /// periods of `period_s` since (at least one), and the DVL's own velocity
    /// (as validated: [`CleanSample::device_velocity_mps`]) once it has agreed.
    pub(crate) fn one_sided(&self, last: &WindowSample, c: &CleanSample, per_period_mps2: f64, period_s: f64) -> Prediction {
        let device = if self.config.device_velocity { self.device_agreement.prediction(c.device_velocity_mps) } else { None };
        let periods = ((c.stamp - last.stamp) / period_s).max(1.0);
        Prediction { velocity: last.velocity, beam_var_mps2: per_period_mps2 * periods, periods, device, two_sided: false }
    }

    /// Screens `c` against `prediction` ([`rules::screen`]).
    pub(crate) fn screen(
        &self,
        geometry: &BeamGeometry,
        c: CleanSample,
        ctx: ResidualContext,
        prediction: Option<&Prediction>,
    ) -> Screened {
        rules::screen(&self.config, geometry, c, ctx, prediction)
    }

    /// Learns from a screened ping: its residual, and (only where the
    /// two-/three-beam gate is on) its one-sided innovations.
    pub(crate) fn learn(&mut self, geometry: &BeamGeometry, screened: &Screened, prediction: Option<&Prediction>) {
        if let Some(x) = screened.chi2 {
            self.residual.observe(x);
        }
        let gate_on = self.config.innovation_gate_sigma > 0.0;
        if let Some(p) = prediction.filter(|p| gate_on && !p.two_sided) {
            self.innovation.observe(geometry, screened, p);
        }
    }

    /// Learns how the DVL's own velocity (as validated,
    /// [`CleanSample::device_velocity_mps`]) agrees with the four-beam solve
    /// `published_mps` on a consistent four-beam ping the DVL (flag in `s`) did not flag.
    pub(crate) fn learn_device_agreement(&mut self, screened: &Screened, published_mps: Option<&Vector3<f64>>, s: &DvlSample) {
        let four_beam = screened.sample.pattern == Pattern::ALL_MEASURED && screened.why.is_none();
        let usable = self.config.device_velocity && s.device_valid != Some(false);
        if let (true, true, Some(d), Some(v)) = (four_beam, usable, screened.sample.device_velocity_mps, published_mps) {
            self.device_agreement.observe(&Vector3::from(d), v);
        }
    }
}
