//! The linear anchor every trained bank is compared with: a ridge regression
//! of the same target (the open-direction correction of the model's base hold, or
//! the missing beam's residual) on the same normalized inputs the LSTM reads
//! (the window's velocity changes and the current step's), fitted on the same
//! training rows, its regularization chosen on the validation rows.

use nalgebra::{DMatrix, DVector};

/// Regularization strengths tried, per row (the penalty is `λ·n` on inputs
/// normalized to unit spread, so λ = 1 weighs as much as the data).
pub const LAMBDAS: [f64; 7] = [1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0];

/// A fitted ridge regression `y = Wᵀ [x, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Ridge {
    /// The regularization used.
    pub lambda: f64,
    /// Coefficients, (inputs + 1) × outputs; the last row is the intercept (not penalized).
    pub coef: DMatrix<f64>,
}

impl Ridge {
    /// Fits `y ≈ Wᵀ [x, 1]` with penalty `lambda·|W|²` (intercept free).
    /// `None` when there are no rows or the normal equations are singular.
    pub fn fit(x: &[&[f32]], y: &[&[f64]], lambda: f64) -> Option<Ridge> {
        let (n, d, k) = (x.len(), x.first()?.len() + 1, y.first()?.len());
        let mut xtx = DMatrix::<f64>::zeros(d, d);
        let mut xty = DMatrix::<f64>::zeros(d, k);
        let mut row = DVector::<f64>::zeros(d);
        for (xi, yi) in x.iter().zip(y) {
            for (j, v) in xi.iter().enumerate() {
                row[j] = *v as f64;
            }
            row[d - 1] = 1.0;
            xtx += &row * row.transpose();
            for c in 0..k {
                for r in 0..d {
                    xty[(r, c)] += row[r] * yi[c];
                }
            }
        }
        for j in 0..d - 1 {
            xtx[(j, j)] += lambda * n as f64;
        }
        let coef = xtx.cholesky()?.solve(&xty);
        Some(Ridge { lambda, coef })
    }

    /// The prediction for one input row.
    pub fn predict(&self, x: &[f32]) -> Vec<f64> {
        let d = self.coef.nrows();
        (0..self.coef.ncols()).map(|c| (0..d - 1).map(|r| self.coef[(r, c)] * x[r] as f64).sum::<f64>() + self.coef[(d - 1, c)]).collect()
    }

    /// Fits every λ of [`LAMBDAS`] on the training rows and keeps the one with
    /// the smallest `score` on the validation rows (lower is better).
    pub fn select(x: &[&[f32]], y: &[&[f64]], mut score: impl FnMut(&Ridge) -> f64) -> Option<Ridge> {
        let mut best: Option<(f64, Ridge)> = None;
        for lambda in LAMBDAS {
            let Some(r) = Ridge::fit(x, y, lambda) else { continue };
            let s = score(&r);
            if s.is_finite() && best.as_ref().is_none_or(|b| s < b.0) {
                best = Some((s, r));
            }
        }
        best.map(|b| b.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ridge_recovers_a_linear_map_and_its_intercept() {
        let xs: Vec<Vec<f32>> = (0..200).map(|i| vec![(i % 7) as f32 - 3.0, ((i * 13) % 11) as f32 - 5.0]).collect();
        let ys: Vec<Vec<f64>> = xs.iter().map(|x| vec![2.0 * x[0] as f64 - 0.5 * x[1] as f64 + 0.25]).collect();
        let x: Vec<&[f32]> = xs.iter().map(|v| v.as_slice()).collect();
        let y: Vec<&[f64]> = ys.iter().map(|v| v.as_slice()).collect();
        let r = Ridge::fit(&x, &y, 1e-6).expect("fit");
        assert!((r.predict(&[1.0, 2.0])[0] - (2.0 - 1.0 + 0.25)).abs() < 1e-4, "{:?}", r.coef);
        // a huge penalty shrinks the slopes towards zero, not the intercept
        let big = Ridge::fit(&x, &y, 1e9).expect("fit");
        assert!(big.coef[(0, 0)].abs() < 1e-3);
    }
}
