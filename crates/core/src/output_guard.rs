//! The last check before an answer leaves: a covariance that is not finite,
//! not symmetric or not positive semi-definite is never published. A
//! driver that sends garbage (a device velocity of 1e300, a beam variance of
//! 1e-320) can drive the arithmetic behind a covariance into overflow or
//! cancellation; the refusals upstream catch the causes known, this catches
//! what is left: the answer is withheld ([`Withheld::InvalidCovariance`]) and
//! counted instead of poisoning a filter downstream (a NaN covariance
//! silently poisons robot_localization).
//!
//! [`covariance_problem`] is the pure check (any size, a slice), [`guarded`]
//! applies it to the engine's answer, [`withhold`] is what a driver applies
//! when what it would publish from the answer fails the same check.

use nalgebra::DMatrix;

use crate::outcome::{StepOutput, Withheld};

/// Relative tolerance of the check: the smallest eigenvalue may be down to
/// −this × the largest eigenvalue's magnitude (rounding), and an entry may
/// differ from its transpose by this × the largest entry's magnitude.
pub const RELATIVE_TOLERANCE: f64 = 1e-9;

/// Why a covariance cannot be published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CovarianceProblem {
    /// An entry is NaN or infinite.
    #[error("covariance not finite")]
    NotFinite,
    /// An entry differs from its transpose beyond [`RELATIVE_TOLERANCE`].
    #[error("covariance not symmetric")]
    NotSymmetric,
    /// An eigenvalue is below −[`RELATIVE_TOLERANCE`] × the largest magnitude.
    #[error("covariance not positive semi-definite")]
    Indefinite,
    /// The slice does not hold `n × n` entries.
    #[error("covariance has {found} entries, not {n} x {n}")]
    WrongSize {
        /// Rows (and columns) expected.
        n: usize,
        /// Entries found.
        found: usize,
    },
}

/// `Ok` when the `n × n` matrix `entries` (row- or column-major: the check
/// does not depend on which) is finite, symmetric and positive semi-definite,
/// each within [`RELATIVE_TOLERANCE`]; else what is wrong.
pub fn covariance_problem(n: usize, entries: &[f64]) -> Result<(), CovarianceProblem> {
    if entries.len() != n * n {
        return Err(CovarianceProblem::WrongSize { n, found: entries.len() });
    }
    if entries.iter().any(|x| !x.is_finite()) {
        return Err(CovarianceProblem::NotFinite);
    }
    let a = DMatrix::from_column_slice(n, n, entries);
    let largest_entry = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if (&a - a.transpose()).iter().any(|d| d.abs() > RELATIVE_TOLERANCE * largest_entry) {
        return Err(CovarianceProblem::NotSymmetric);
    }
    let eig = a.symmetric_eigenvalues();
    if !eig.iter().all(|l| l.is_finite()) {
        return Err(CovarianceProblem::NotFinite);
    }
    let largest = eig.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    if eig.iter().any(|&l| l < -RELATIVE_TOLERANCE * largest) {
        return Err(CovarianceProblem::Indefinite);
    }
    Ok(())
}

/// The first problem of the covariances `out` carries (the velocity's 3 × 3
/// and the completed beams' 4 × 4), if any.
pub fn step_problem(out: &StepOutput) -> Option<CovarianceProblem> {
    let velocity = out.covariance.as_ref().and_then(|c| covariance_problem(3, c.as_slice()).err());
    velocity.or_else(|| out.beam_covariance.as_ref().and_then(|c| covariance_problem(4, c.as_slice()).err()))
}

/// `out` withheld for an invalid covariance: no velocity, no covariances, no
/// fill, no live choice; the beams and their sources as they were (as a
/// velocity withheld as implausible keeps them).
pub fn withhold(out: StepOutput) -> StepOutput {
    StepOutput {
        velocity: None,
        covariance: None,
        beam_covariance: None,
        fill: None,
        withheld: Some(Withheld::InvalidCovariance),
        envelope_clamped: false,
        live: None,
        ..out
    }
}

/// The engine's answer as it may leave: `out` itself when its covariances
/// pass [`covariance_problem`] (or it has none), else [`withhold`]`(out)`.
pub fn guarded(out: StepOutput) -> StepOutput {
    match step_problem(&out) {
        Some(_) => withhold(out),
        None => out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Matrix4, Vector3};

    #[test]
    fn a_covariance_that_is_finite_symmetric_and_psd_passes_rank_deficient_included() {
        let c = Matrix3::new(4e-4, 1e-5, 0.0, 1e-5, 3e-4, 0.0, 0.0, 0.0, 1e-4);
        assert_eq!(covariance_problem(3, c.as_slice()), Ok(()));
        // the completed beams' 4 × 4 is rank 3: a zero eigenvalue (up to rounding) passes
        let b = nalgebra::Matrix4x3::new(0.5, 0.0, 0.866, -0.5, 0.0, 0.866, 0.0, 0.5, 0.866, 0.0, -0.5, 0.866);
        let rank3: Matrix4<f64> = b * c * b.transpose();
        assert_eq!(covariance_problem(4, rank3.as_slice()), Ok(()));
        assert_eq!(covariance_problem(2, &[0.0; 4]), Ok(()), "zero is PSD");
    }

    #[test]
    fn nan_inf_asymmetric_and_indefinite_covariances_are_refused_by_name() {
        let mut c = Matrix3::<f64>::identity();
        c[(1, 1)] = f64::NAN;
        assert_eq!(covariance_problem(3, c.as_slice()), Err(CovarianceProblem::NotFinite));
        c[(1, 1)] = f64::INFINITY;
        assert_eq!(covariance_problem(3, c.as_slice()), Err(CovarianceProblem::NotFinite));
        // finite entries whose eigenvalues overflow
        assert_eq!(covariance_problem(2, &[f64::MAX; 4]), Err(CovarianceProblem::NotFinite));
        let mut a = Matrix3::<f64>::identity();
        a[(0, 1)] = 0.5;
        assert_eq!(covariance_problem(3, a.as_slice()), Err(CovarianceProblem::NotSymmetric));
        // the case: all three eigenvalues negative
        let neg = Matrix3::from_diagonal(&Vector3::new(-1.3e13, -1.0, -2.0));
        assert_eq!(covariance_problem(3, neg.as_slice()), Err(CovarianceProblem::Indefinite));
        // one eigenvalue below −1e-9 of the largest
        let indefinite = Matrix3::from_diagonal(&Vector3::new(1.0, 1e-4, -1e-8));
        assert_eq!(covariance_problem(3, indefinite.as_slice()), Err(CovarianceProblem::Indefinite));
        assert_eq!(covariance_problem(3, &[1.0; 4]), Err(CovarianceProblem::WrongSize { n: 3, found: 4 }));
    }

    /// A four-beam answer of a fresh engine.
    fn four_beam_answer() -> StepOutput {
        let mut e = crate::engine::Engine::new(crate::engine::EngineConfig::default(), crate::model::ModelBank::empty()).unwrap();
        let beams = e.geometry().beams_from_velocity(&Vector3::new(1.0, 0.2, 0.05));
        e.step(&crate::engine::DvlSample::new(1.0, beams.map(Some))).unwrap()
    }

    #[test]
    fn an_answer_with_a_valid_covariance_leaves_unchanged() {
        let out = four_beam_answer();
        assert!(out.velocity.is_some() && out.covariance.is_some() && out.beam_covariance.is_some());
        assert_eq!(step_problem(&out), None);
        assert_eq!(guarded(out.clone()), out);
    }

    #[test]
    fn an_answer_with_a_nan_or_indefinite_covariance_is_withheld_with_the_reason() {
        let mut nan = four_beam_answer();
        nan.covariance = Some(Matrix3::from_element(f64::NAN));
        assert_eq!(step_problem(&nan), Some(CovarianceProblem::NotFinite));
        let mut indefinite = four_beam_answer();
        let mut b = indefinite.beam_covariance.unwrap();
        b[(2, 2)] = -1.0;
        indefinite.beam_covariance = Some(b);
        assert_eq!(step_problem(&indefinite), Some(CovarianceProblem::Indefinite));
        for bad in [nan, indefinite] {
            let (beams, source) = (bad.beams, bad.source);
            let out = guarded(bad);
            assert_eq!(out.withheld, Some(Withheld::InvalidCovariance));
            assert!(out.velocity.is_none() && out.covariance.is_none() && out.beam_covariance.is_none() && out.fill.is_none());
            assert_eq!((out.beams.map(f64::to_bits), out.source), (beams.map(f64::to_bits), source), "beams kept");
        }
    }

    #[test]
    fn rounding_below_the_tolerance_is_not_indefinite() {
        let tiny_negative = Matrix3::from_diagonal(&Vector3::new(1.0, 1e-4, -1e-12));
        assert_eq!(covariance_problem(3, tiny_negative.as_slice()), Ok(()));
    }
}
