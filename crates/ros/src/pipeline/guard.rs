//! The node's last check before publishing: what it adds to an engine answer
//! that the engine's own guard ([`dvl_gapfill_core::output_guard`], applied to
//! every answer) has not seen, the angular variance of the 6 × 6 twist
//! covariance and the completed beams' float32 variances, is valid, or the
//! answer is withheld (`withheld: invalid_covariance`) before any message is
//! made from it, so the twist, the status and the completed beams agree. The
//! twist covariance is block-diagonal (the checked 3 × 3 velocity block, or
//! the angular variance, beside the angular variance), so it is finite and
//! positive semi-definite exactly when the angular variance is finite and not
//! negative: no second eigen-decomposition per ping.

use dvl_gapfill_core::engine::StepOutput;
use dvl_gapfill_core::output_guard::{self, CovarianceProblem};

/// What is wrong with what the node would publish from `out`, an answer the
/// engine's guard passed (the twist's angular variance, the beam variances as
/// float32), if anything.
pub(super) fn publish_problem(out: &StepOutput, angular_variance: f64) -> Option<CovarianceProblem> {
    out.velocity?; // without a velocity nothing but the status is published
    if !angular_variance.is_finite() {
        return Some(CovarianceProblem::NotFinite);
    }
    if angular_variance < 0.0 {
        return Some(CovarianceProblem::Indefinite);
    }
    let fits_f32 = out.beam_covariance.as_ref().is_none_or(|c| c.diagonal().iter().all(|&v| (v as f32).is_finite()));
    (!fits_f32).then_some(CovarianceProblem::NotFinite)
}

/// `out` as the node may publish it: itself, or withheld for an invalid
/// covariance when [`publish_problem`] finds one.
pub(super) fn publishable(out: StepOutput, angular_variance: f64) -> StepOutput {
    match publish_problem(&out, angular_variance) {
        Some(_) => output_guard::withhold(out),
        None => out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Withheld};
    use dvl_gapfill_core::model::ModelBank;
    use nalgebra::{Matrix3, Vector3};

    fn four_beam_answer() -> StepOutput {
        let mut e = Engine::new(EngineConfig::default(), ModelBank::empty()).unwrap();
        let beams = e.geometry().beams_from_velocity(&Vector3::new(1.0, 0.2, 0.05));
        e.step(&DvlSample::new(1.0, beams.map(Some))).unwrap()
    }

    #[test]
    fn a_valid_answer_is_published_as_it_is() {
        let out = four_beam_answer();
        assert_eq!(publish_problem(&out, 1e6), None);
        assert_eq!(publishable(out.clone(), 1e6), out);
    }

    #[test]
    fn a_beam_variance_beyond_float32_or_a_bad_angular_variance_is_withheld() {
        let mut huge = four_beam_answer();
        huge.covariance = Some(Matrix3::identity() * 1e300);
        let mut b = huge.beam_covariance.unwrap();
        b[(0, 0)] = 1e300;
        huge.beam_covariance = Some(b);
        assert_eq!(output_guard::step_problem(&huge), None, "finite and PSD in f64");
        assert_eq!(publish_problem(&huge, 1e6), Some(CovarianceProblem::NotFinite), "but not in the message's float32");
        assert_eq!(publishable(huge, 1e6).withheld, Some(Withheld::InvalidCovariance));
        let out = four_beam_answer();
        assert_eq!(publish_problem(&out, f64::NAN), Some(CovarianceProblem::NotFinite));
        assert_eq!(publish_problem(&out, -1.0), Some(CovarianceProblem::Indefinite));
    }
}
