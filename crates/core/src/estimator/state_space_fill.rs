//! The `state_space` method's fill of one or two measured beams, and what the
//! estimator teaches the state-space base ([`crate::state_space`]) from each
//! recorded ping.

use nalgebra::Vector3;

use super::{CompletedBeams, Estimator, FillPlan};
use crate::geometry::BEAMS;
use crate::outcome::{Estimate, Fill, Withheld};
use crate::pattern::Pattern;
use crate::sample::CleanSample;
use crate::state_space::{self, BeamPing, ShadowBeliefs, StandIns, VelocityBelief};
use crate::window::BeamSource;

impl Estimator {
    /// The stand-ins of the base's learnt noises: the hold's σ and the period.
    fn stand_ins(&self) -> StandIns {
        StandIns { hold_sigma_mps: self.config.hold_sigma_mps, period_s: self.config.sample_period_s }
    }

    /// Each measured beam's variance with the covariance factor `beam_var_scale` (ρ), m²/s².
    fn beam_variances(c: &CleanSample, beam_var_scale: f64) -> [f64; BEAMS] {
        c.weights.map(|w| if w > 0.0 { beam_var_scale / w } else { 0.0 })
    }

    /// `c` as the base reads it, its beams of variance `var`.
    fn beam_ping<'a>(c: &'a CleanSample, var: &'a [f64; BEAMS]) -> BeamPing<'a> {
        BeamPing { stamp: c.stamp, pattern: c.pattern, beams: &c.beams, beam_var_mps2: var }
    }

    /// One or two measured beams with the `state_space` method: the belief
    /// (`plan.belief`, a roll-out's own, else the base's) carried to the ping
    /// and conditioned on its beams, its open directions' covariance times
    /// `plan.open_cov_scale` (κ); the measured beams stay as measured, the
    /// missing ones are the velocity's projection.
    pub(super) fn state_space_fill(&self, c: &CleanSample, age: f64, mut measured: CompletedBeams, plan: &FillPlan) -> Estimate {
        if age > self.config.max_outage_s {
            return super::withheld(Withheld::OutageTooLong, measured);
        }
        let Some((belief, beam_var)) = self.carry_belief_with_variances(plan.belief, c, plan.beam_var_scale) else {
            return super::withheld(Withheld::NoHistory, measured);
        };
        let belief = belief.scale_open(self.open_basis(c.pattern), plan.open_cov_scale);
        for i in c.pattern.missing_beams() {
            measured.beams_mps[i] = self.geometry.row(i).dot(&belief.velocity);
            measured.source[i] = BeamSource::Filled;
        }
        let mut est = self.finish(belief.velocity, Some(belief.covariance), measured, Some(Fill::StateSpace));
        est.measured_beam_var_mps2 = Some(beam_var);
        est
    }

    /// `from` (the base's belief when `None`) carried to `c`'s stamp and
    /// conditioned on its beams (variance × `beam_var_scale`): what a fill of
    /// `c` starts from, and what a roll-out keeps as its belief after it.
    /// `None` before the base's first solved ping.
    pub(crate) fn carry_belief(&self, from: Option<VelocityBelief>, c: &CleanSample, beam_var_scale: f64) -> Option<VelocityBelief> {
        self.carry_belief_with_variances(from, c, beam_var_scale).map(|(b, _)| b)
    }

    /// [`Estimator::carry_belief`] and the variance it gave each beam (the
    /// larger of the learnt one and the beam's own, [`state_space::beam_variances`]).
    fn carry_belief_with_variances(
        &self,
        from: Option<VelocityBelief>,
        c: &CleanSample,
        beam_var_scale: f64,
    ) -> Option<(VelocityBelief, [f64; BEAMS])> {
        let var = Self::beam_variances(c, beam_var_scale);
        let ping = Self::beam_ping(c, &var);
        let noise = self.base.noise_in_use(&self.geometry, self.stand_ins());
        let belief = self.base.fill(from, &self.geometry, &ping, &noise)?;
        Some((belief, state_space::beam_variances(&noise, &ping)))
    }

    /// The base's belief after the last ping it learnt (a roll-out's start).
    pub(crate) fn base_belief(&self) -> Option<VelocityBelief> {
        self.base.belief()
    }

    /// The base's shadow fills of the four-beam ping `c` for every pattern
    /// with one or two measured beams, by pattern bits, at the static
    /// calibration (ρ = κ = 1, as the other shadow fills);
    /// `None` before the base's first solved ping or past the outage limit at `age`.
    pub(crate) fn state_space_shadows(&self, c: &CleanSample, age: f64) -> Option<ShadowBeliefs> {
        if age > self.config.max_outage_s {
            return None;
        }
        let var = Self::beam_variances(c, 1.0);
        let ping = Self::beam_ping(c, &var);
        let noise = self.base.noise_in_use(&self.geometry, self.stand_ins());
        self.base.shadow_fills(&self.geometry, &ping, &noise)
    }

    /// Teaches the base a recorded ping `c` published as `published` (the
    /// engine calls it only where the base is read: the `state_space` method,
    /// and the default one, whose self-scoring has it as a candidate). A clean four-beam ping's solve is the published velocity.
    pub(crate) fn learn_base(&mut self, c: &CleanSample, published: Option<&Vector3<f64>>, beam_var_scale: f64) {
        if c.pattern.measured_count() == 0 {
            return;
        }
        let var = Self::beam_variances(c, beam_var_scale);
        let ping = Self::beam_ping(c, &var);
        let solve = published.filter(|_| c.pattern == Pattern::ALL_MEASURED);
        let stand_ins = self.stand_ins();
        self.base.record(&self.geometry, &ping, solve, stand_ins);
    }

    /// Forgets the base's belief (a gap or a time reset) and, going backwards
    /// in time, what it learnt of the noises.
    pub(crate) fn reset_base(&mut self, noises_too: bool) {
        self.base.reset(noises_too);
    }
}
