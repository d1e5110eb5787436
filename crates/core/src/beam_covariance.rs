//! The covariance of the completed beams: the four along-beam velocities the
//! engine publishes (measured as measured, the others the velocity's
//! projection `b_i·v`), as one 4 × 4 matrix, m²/s².
//!
//! With `R` the measured beams' variance (the configured or per-beam σ² times
//! ρ, as the velocity covariance uses it) and `Σ` the velocity covariance:
//!
//! * measured × measured: `R` on the diagonal, 0 off it (independent pings);
//! * filled × filled: `b_iᵀ Σ b_j`;
//! * measured × filled: `b_iᵀ Σ₀ b_j`, `Σ₀` the covariance before the σ floor.
//!
//! The cross terms are `cov(y_m, v) = A_m Σ₀`: every fill combines the
//! measured beams' information `A_mᵀ R⁻¹ A_m` with a prior independent of this
//! ping's noise, so its velocity moves with the measured beams by exactly that
//! much. The matrix is then positive semi-definite (its Schur complement is
//! `A_f Σ₀ P Σ₀ A_fᵀ ≥ 0`, `P` the prior's information, plus what the floor
//! added), and on a three-beam solve the filled beam is fully determined by
//! the measured ones (rank 3), as it is.

use nalgebra::{Matrix3, Matrix4};

use crate::geometry::{BeamGeometry, BEAMS};
use crate::pattern::Pattern;

/// The completed beams' covariance, m²/s² (see the module docs): `measured`
/// the beams measured (the others filled or excluded), `measured_var_mps2`
/// their variance (read only where measured), `unfloored` and `published`
/// the velocity covariance before and after the σ floor.
pub(crate) fn completed_beam_covariance(
    geometry: &BeamGeometry,
    measured: Pattern,
    measured_var_mps2: &[f64; BEAMS],
    unfloored: &Matrix3<f64>,
    published: &Matrix3<f64>,
) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| match (!measured.is_missing(i), !measured.is_missing(j)) {
        (true, true) if i == j => measured_var_mps2[i],
        (true, true) => 0.0,
        (false, false) => geometry.row(i).dot(&(published * geometry.row(j))),
        _ => geometry.row(i).dot(&(unfloored * geometry.row(j))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::GeometryConfig;

    fn geometry() -> BeamGeometry {
        BeamGeometry::new(GeometryConfig::janus(22.5)).unwrap()
    }

    fn min_eigenvalue(m: &Matrix4<f64>) -> f64 {
        m.symmetric_eigen().eigenvalues.min()
    }

    #[test]
    fn a_three_beam_solve_gives_a_rank_three_covariance_whose_filled_beam_follows_the_measured() {
        let g = geometry();
        let p = Pattern::from_missing(&[2]);
        let var = [4e-6; BEAMS];
        let w = var.map(|v| 1.0 / v);
        let sigma = g.normal_matrix(p, &w).try_inverse().unwrap();
        let c = completed_beam_covariance(&g, p, &var, &sigma, &sigma);
        assert!((c - c.transpose()).abs().max() < 1e-18);
        let eig = c.symmetric_eigen().eigenvalues;
        let mut sorted: Vec<f64> = eig.iter().copied().collect();
        sorted.sort_by(f64::total_cmp);
        assert!(sorted[0].abs() < 1e-15, "{sorted:?}");
        assert!(sorted[1] > 1e-7, "{sorted:?}");
        // the filled beam's variance is the projection of the velocity covariance
        let b = g.row(2);
        assert!((c[(2, 2)] - b.dot(&(sigma * b))).abs() < 1e-18);
        for i in [0, 1, 3] {
            assert_eq!(c[(i, i)], 4e-6);
        }
    }

    #[test]
    fn an_open_fill_with_a_prior_and_a_floor_stays_positive_semi_definite() {
        let g = geometry();
        let p = Pattern::from_missing(&[0, 1]);
        let var = [1e-5; BEAMS];
        let info_m = g.normal_matrix(p, &var.map(|v| 1.0 / v));
        // a prior of 5 cm/s in every direction
        let unfloored = (info_m + Matrix3::identity() / 0.05f64.powi(2)).try_inverse().unwrap();
        let floored = unfloored + Matrix3::identity() * 1e-4;
        for published in [unfloored, floored] {
            let c = completed_beam_covariance(&g, p, &var, &unfloored, &published);
            assert!(min_eigenvalue(&c) > -1e-15, "{c}");
            assert_eq!(c[(2, 3)], 0.0);
        }
    }

    #[test]
    fn a_four_beam_ping_is_the_measured_variance_alone() {
        let g = geometry();
        let var = [1e-6, 2e-6, 3e-6, 4e-6];
        let s = Matrix3::identity();
        let c = completed_beam_covariance(&g, Pattern::ALL_MEASURED, &var, &s, &s);
        assert_eq!(c, Matrix4::from_diagonal(&nalgebra::Vector4::from(var)));
    }
}
