//! Covariance consistency: the NEES of an error in the open directions of a
//! pattern, and the χ² quantiles it is judged against. Used by evaluation,
//! training's calibration and replay, so all three judge a covariance alike.

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3};

/// NEES of `err` in the subspace spanned by the orthonormal columns of `open`
/// under `cov`, and that subspace's dimension (`(0, 0)` when nothing is open;
/// infinite when the projected covariance is singular).
pub fn open_nees(open: &DMatrix<f64>, err: &Vector3<f64>, cov: &Matrix3<f64>) -> (f64, usize) {
    let k = open.ncols();
    if k == 0 {
        return (0.0, 0);
    }
    let e = DMatrix::from_fn(3, 1, |r, _| err[r]);
    let c = DMatrix::from_fn(3, 3, |r, cc| cov[(r, cc)]);
    let eo = open.transpose() * e;
    let so = open.transpose() * c * open;
    match so.try_inverse() {
        Some(si) => ((eo.transpose() * si * &eo)[(0, 0)], k),
        None => (f64::INFINITY, k),
    }
}

/// [`open_nees`] of `err = v̂ − v_ref` with the reference's own noise taken
/// out: `eₒᵀ Sₒ⁻¹ eₒ − tr(Sₒ⁻¹ Rₒ)`, with `Sₒ`, `Rₒ` the fill's and the
/// reference's covariances projected on `open`. When `v_ref` (e.g. a four-beam
/// solution) is itself noisy with covariance `ref_cov`, independent of the fill
/// in the open directions, its mean is the dimension for a consistent `cov`
/// (single values may be negative). `(0, 0)` when nothing is open, infinite
/// when `Sₒ` is singular. Runs on every shadow fill of every full ping, so it
/// works on fixed-size matrices (no allocation; the same arithmetic as the
/// dynamic form, pinned bit for bit by a unit test).
pub(crate) fn open_nees_debiased(open: &DMatrix<f64>, err: &Vector3<f64>, cov: &Matrix3<f64>, ref_cov: &Matrix3<f64>) -> (f64, usize) {
    let parts = open_nees_parts(open, err, cov, ref_cov);
    (parts.raw - parts.reference, parts.dim)
}

/// The two terms of [`open_nees_debiased`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NeesParts {
    /// `eₒᵀ Sₒ⁻¹ eₒ` (infinite when `Sₒ` is singular).
    pub(crate) raw: f64,
    /// `tr(Sₒ⁻¹ Rₒ)`: what the reference's own noise adds to `raw` on average
    /// (0 when `Sₒ` is singular); over `dim`, how noisy the reference is
    /// against the fill.
    pub(crate) reference: f64,
    /// The open dimension.
    pub(crate) dim: usize,
}

/// [`NeesParts`] of `err` under `cov` against a reference of covariance `ref_cov` in `open`'s directions.
pub(crate) fn open_nees_parts(open: &DMatrix<f64>, err: &Vector3<f64>, cov: &Matrix3<f64>, ref_cov: &Matrix3<f64>) -> NeesParts {
    macro_rules! fixed {
        ($k:literal) => {{
            let o = SMatrix::<f64, 3, $k>::from_fn(|r, c| open[(r, c)]);
            let ot = o.transpose();
            let (eo, so, ro) = (ot * err, ot * cov * o, ot * ref_cov * o);
            match so.try_inverse() {
                Some(si) => NeesParts { raw: (eo.transpose() * si * eo)[(0, 0)], reference: (si * ro).trace(), dim: $k },
                None => NeesParts { raw: f64::INFINITY, reference: 0.0, dim: $k },
            }
        }};
    }
    match open.ncols() {
        0 => NeesParts { raw: 0.0, reference: 0.0, dim: 0 },
        1 => fixed!(1),
        2 => fixed!(2),
        _ => fixed!(3),
    }
}

/// 95 % quantile of χ² with `k` degrees of freedom (k = 1..3; 3 for larger k).
pub fn chi2_95(k: usize) -> f64 {
    match k {
        1 => 3.841_458_820_694_124,
        2 => 5.991_464_547_107_979,
        _ => 7.814_727_903_251_178,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dynamic-size form `open_nees_debiased` had before it went fixed-size.
    fn debiased_dynamic(open: &DMatrix<f64>, err: &Vector3<f64>, cov: &Matrix3<f64>, ref_cov: &Matrix3<f64>) -> (f64, usize) {
        let k = open.ncols();
        if k == 0 {
            return (0.0, 0);
        }
        let e = DMatrix::from_fn(3, 1, |r, _| err[r]);
        let c = DMatrix::from_fn(3, 3, |r, cc| cov[(r, cc)]);
        let rc = DMatrix::from_fn(3, 3, |r, cc| ref_cov[(r, cc)]);
        let eo = open.transpose() * e;
        let so = open.transpose() * c * open;
        let ro = open.transpose() * rc * open;
        match so.try_inverse() {
            Some(si) => ((eo.transpose() * &si * &eo)[(0, 0)] - (si * ro).trace(), k),
            None => (f64::INFINITY, k),
        }
    }

    #[test]
    fn the_fixed_size_debiased_nees_equals_the_dynamic_one_bit_for_bit() {
        use rand::{rngs::StdRng, Rng, SeedableRng};
        let mut rng = StdRng::seed_from_u64(5);
        let spd = |rng: &mut StdRng| {
            let a = Matrix3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
            a * a.transpose() + Matrix3::identity() * 1e-3
        };
        for case in 0..3000 {
            let k = case % 4;
            let open = DMatrix::from_fn(3, k, |_, _| rng.gen_range(-1.0..1.0));
            let err = Vector3::from_fn(|_, _| rng.gen_range(-0.3..0.3));
            let (cov, ref_cov) = (spd(&mut rng), spd(&mut rng) * 0.01);
            let fixed = open_nees_debiased(&open, &err, &cov, &ref_cov);
            let dynamic = debiased_dynamic(&open, &err, &cov, &ref_cov);
            assert_eq!((fixed.0.to_bits(), fixed.1), (dynamic.0.to_bits(), dynamic.1), "k {k}: {fixed:?} vs {dynamic:?}");
        }
    }

    #[test]
    fn nees_of_a_one_sigma_error_along_an_open_axis_is_one() {
        let open = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, 1.0]);
        let cov = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.04));
        let (nees, k) = open_nees(&open, &Vector3::new(5.0, -3.0, 0.2), &cov);
        assert_eq!(k, 1);
        assert!((nees - 1.0).abs() < 1e-12, "{nees}");
        assert_eq!(open_nees(&DMatrix::zeros(3, 0), &Vector3::zeros(), &cov), (0.0, 0));
    }
}
