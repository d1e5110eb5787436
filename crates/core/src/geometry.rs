//! Beam geometry: the Janus beam matrix, least-squares solves over any subset of
//! beams, and the physics that keeps measured beams exact.
//!
//! A DVL beam `i` measures the projection of the vehicle velocity `v` (in the DVL
//! frame) onto its unit vector `b_i = s·[cos ψ_i sin θ, sin ψ_i sin θ, cos θ]`,
//! where `θ` is the beam tilt from the DVL's z axis, `ψ_i` the beam azimuth and
//! `s = ±1` the maker's sign convention. Stacking the rows gives `y = A·v`.

use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::pattern::Pattern;
pub use crate::pattern::BEAMS;

/// Errors of the geometry layer.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum GeometryError {
    /// The tilt angle is outside (0°, 90°).
    #[error("beam tilt {0}° is outside (0, 90): set `beam_tilt_deg` to the DVL's beam angle (e.g. 30 for a Workhorse, 22.5 for a Water Linked A50)")]
    BadTilt(f64),
    /// An azimuth or sign is not finite / not ±1.
    #[error("beam {beam}: {what}")]
    BadBeam {
        /// 1-based beam number.
        beam: usize,
        /// What is wrong.
        what: String,
    },
    /// The four beam vectors do not span 3-D space.
    #[error("the four beam vectors do not span 3-D space; check the azimuths")]
    Degenerate,
}

/// Configuration of a four-beam DVL head (angles in degrees).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryConfig {
    /// Tilt of every beam from the DVL z axis, degrees.
    pub tilt_deg: f64,
    /// Azimuth of beam 1..4 in the DVL x-y plane, degrees from +x towards +y.
    pub azimuths_deg: [f64; BEAMS],
    /// Sign of each beam (+1: positive beam velocity = motion along the beam vector).
    pub signs: [f64; BEAMS],
}

impl GeometryConfig {
    /// The MissBeamNet / Teledyne RDI Workhorse geometry: 30° tilt, beam `i` at
    /// azimuth 45° + 90°·(i−1), all signs positive.
    pub fn missbeamnet() -> Self {
        Self::janus(30.0)
    }

    /// A Janus "X" head with the given tilt and the MissBeamNet azimuth order.
    pub fn janus(tilt_deg: f64) -> Self {
        GeometryConfig { tilt_deg, azimuths_deg: [45.0, 135.0, 225.0, 315.0], signs: [1.0; BEAMS] }
    }
}

impl Default for GeometryConfig {
    fn default() -> Self {
        Self::missbeamnet()
    }
}

/// A validated beam matrix `A` (4×3) with helpers to solve for velocity.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamGeometry {
    config: GeometryConfig,
    rows: [Vector3<f64>; BEAMS],
    /// Pseudo-inverse of each pattern's measured rows, by pattern bits
    /// (`None`: no beam measured, or the SVD failed); computed once here, used
    /// by [`BeamGeometry::minimal_correction`] on every fill.
    measured_pinv: Vec<Option<DMatrix<f64>>>,
    /// The left null vector of `A` ([`BeamGeometry::left_null_vector`]),
    /// computed once here: [`BeamGeometry::error_velocity`] runs on every fill.
    null_vector: [f64; BEAMS],
}

impl BeamGeometry {
    /// Builds and validates the geometry.
    pub fn new(config: GeometryConfig) -> Result<Self, GeometryError> {
        let t = config.tilt_deg;
        if !(t.is_finite() && t > 0.0 && t < 90.0) {
            return Err(GeometryError::BadTilt(t));
        }
        let th = t.to_radians();
        let mut rows = [Vector3::zeros(); BEAMS];
        for (i, row) in rows.iter_mut().enumerate() {
            let psi = config.azimuths_deg[i];
            let s = config.signs[i];
            if !psi.is_finite() {
                return Err(GeometryError::BadBeam { beam: i + 1, what: format!("azimuth {psi} is not finite") });
            }
            if s != 1.0 && s != -1.0 {
                return Err(GeometryError::BadBeam { beam: i + 1, what: format!("sign {s} must be +1 or -1") });
            }
            let p = psi.to_radians();
            *row = s * Vector3::new(p.cos() * th.sin(), p.sin() * th.sin(), th.cos());
        }
        let mut g = BeamGeometry { config, rows, measured_pinv: Vec::new(), null_vector: [0.0; BEAMS] };
        let ata: Matrix3<f64> = g.normal_matrix(Pattern::ALL_MEASURED, &[1.0; BEAMS]);
        if ata.determinant().abs() < 1e-9 {
            return Err(GeometryError::Degenerate);
        }
        g.null_vector = g.left_null_vector();
        g.measured_pinv = (0u8..16).map(|bits| Pattern::from_bits(bits).and_then(|p| g.measured_pseudo_inverse(p))).collect();
        Ok(g)
    }

    /// The configuration this geometry was built from.
    pub fn config(&self) -> &GeometryConfig {
        &self.config
    }

    /// Unit vector of beam `i` (0-based).
    pub fn row(&self, i: usize) -> Vector3<f64> {
        self.rows[i]
    }

    /// All four beam values `A·v` for a velocity.
    pub fn beams_from_velocity(&self, v: &Vector3<f64>) -> [f64; BEAMS] {
        let mut y = [0.0; BEAMS];
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = self.rows[i].dot(v);
        }
        y
    }

    /// `Σ w_i b_i b_iᵀ` over the measured beams of `pattern`.
    pub fn normal_matrix(&self, pattern: Pattern, weights: &[f64; BEAMS]) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for i in pattern.measured_beams() {
            m += weights[i] * self.rows[i] * self.rows[i].transpose();
        }
        m
    }

    /// Weighted least-squares velocity from the measured beams of `pattern`
    /// (needs ≥ 3 measured beams). Returns `None` when under-determined.
    pub fn solve(&self, pattern: Pattern, beams: &[f64; BEAMS], weights: &[f64; BEAMS]) -> Option<Vector3<f64>> {
        if pattern.measured_count() < 3 {
            return None;
        }
        let n = self.normal_matrix(pattern, weights);
        let mut rhs = Vector3::zeros();
        for i in pattern.measured_beams() {
            rhs += weights[i] * beams[i] * self.rows[i];
        }
        n.try_inverse().map(|inv| inv * rhs)
    }

    /// Plain least squares over all four (measured or filled) beams.
    pub fn solve_all(&self, beams: &[f64; BEAMS]) -> Vector3<f64> {
        self.solve(Pattern::ALL_MEASURED, beams, &[1.0; BEAMS]).unwrap_or_else(Vector3::zeros)
    }

    /// The DVL "error velocity": the four-beam residual along the redundant
    /// direction, `(y1 − y2 + y3 − y4) / (4 sin θ)` scaled so a consistent set
    /// of beams gives 0 (for the Janus X head this is RDI's definition up to sign).
    /// Computed generically as the residual of the four-beam fit, signed by the
    /// left null vector of `A`.
    pub fn error_velocity(&self, beams: &[f64; BEAMS]) -> f64 {
        let v = self.solve_all(beams);
        let fit = self.beams_from_velocity(&v);
        let r: [f64; BEAMS] = std::array::from_fn(|i| beams[i] - fit[i]);
        let nvec = self.null_vector;
        let dot: f64 = (0..BEAMS).map(|i| r[i] * nvec[i]).sum();
        dot / (2.0 * self.config.tilt_deg.to_radians().sin())
    }

    /// Unit vector `n` with `nᵀA = 0` (the one redundancy of four beams).
    fn left_null_vector(&self) -> [f64; BEAMS] {
        let a = self.matrix();
        let aat = &a * a.transpose();
        let eig = aat.symmetric_eigen();
        let (mut best, mut val) = (0, f64::INFINITY);
        for (j, e) in eig.eigenvalues.iter().enumerate() {
            if *e < val {
                val = *e;
                best = j;
            }
        }
        let mut n = [0.0; BEAMS];
        for (i, x) in n.iter_mut().enumerate() {
            *x = eig.eigenvectors[(i, best)];
        }
        // sign: make beam 1's coefficient positive for a stable convention
        if n[0] < 0.0 {
            for x in n.iter_mut() {
                *x = -*x;
            }
        }
        n
    }

    /// `A` as a dynamic 4×3 matrix.
    pub(crate) fn matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(BEAMS, 3, |i, j| self.rows[i][j])
    }

    /// Orthonormal basis (3×k, columns) of the directions the measured beams of
    /// `pattern` leave open (the null space of `A_m`); k = 3 − rank(A_m).
    pub fn open_basis(&self, pattern: Pattern) -> DMatrix<f64> {
        let m: Vec<usize> = pattern.measured_beams().collect();
        if m.is_empty() {
            return DMatrix::identity(3, 3);
        }
        let am = DMatrix::from_fn(m.len(), 3, |r, c| self.rows[m[r]][c]);
        let svd = am.clone().svd(false, true);
        let vt = match svd.v_t {
            Some(vt) => vt,
            None => return DMatrix::zeros(3, 0),
        };
        let rank = svd.singular_values.iter().filter(|s| **s > 1e-9).count();
        let k = 3 - rank.min(3);
        // rows of vt beyond the rank span the null space; when m < 3, vt is m×3
        // (thin) so complete it with a full SVD of AᵀA instead.
        if vt.nrows() == 3 {
            let mut basis = DMatrix::zeros(3, k);
            for j in 0..k {
                for r in 0..3 {
                    basis[(r, j)] = vt[(rank + j, r)];
                }
            }
            return basis;
        }
        let ata = am.transpose() * am;
        let eig = ata.symmetric_eigen();
        let mut idx: Vec<usize> = (0..3).collect();
        idx.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
        let mut basis = DMatrix::zeros(3, k);
        for j in 0..k {
            for r in 0..3 {
                basis[(r, j)] = eig.eigenvectors[(r, idx[j])];
            }
        }
        basis
    }

    /// The "physics hold" correction: the smallest change to `prior` that makes it
    /// reproduce the measured beams of `pattern` exactly:
    /// `v = prior + A_mᵀ (A_m A_mᵀ)⁻¹ (y_m − A_m prior)`.
    /// With three or four measured beams this is the (unweighted) least-squares
    /// projection; with none it returns `prior`.
    pub fn minimal_correction(&self, pattern: Pattern, beams: &[f64; BEAMS], prior: &Vector3<f64>) -> Vector3<f64> {
        let Some(Some(pinv)) = self.measured_pinv.get(usize::from(pattern.bits())) else {
            return *prior;
        };
        // pinv · residual, summed over the measured beams in order (as the
        // matrix-vector product sums its columns), without a heap vector
        let mut dv = [0.0; 3];
        for (j, i) in pattern.measured_beams().enumerate() {
            let r = beams[i] - self.rows[i].dot(prior);
            for (k, d) in dv.iter_mut().enumerate() {
                *d = if j == 0 { pinv[(k, j)] * r } else { *d + pinv[(k, j)] * r };
            }
        }
        prior + Vector3::new(dv[0], dv[1], dv[2])
    }

    /// Pseudo-inverse (3 × m) of the pattern's measured rows; `None` when no
    /// beam is measured or the SVD fails. It handles the over-determined
    /// 4-beam case too.
    fn measured_pseudo_inverse(&self, pattern: Pattern) -> Option<DMatrix<f64>> {
        let m: Vec<usize> = pattern.measured_beams().collect();
        if m.is_empty() {
            return None;
        }
        DMatrix::from_fn(m.len(), 3, |r, c| self.rows[m[r]][c]).pseudo_inverse(1e-12).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometries() -> Vec<GeometryConfig> {
        vec![
            GeometryConfig::janus(30.0),
            GeometryConfig::janus(20.0),
            GeometryConfig::janus(22.5),
            GeometryConfig::janus(25.0),
            GeometryConfig { tilt_deg: 25.0, azimuths_deg: [0.0, 90.0, 180.0, 270.0], signs: [-1.0; 4] },
        ]
    }

    #[test]
    fn round_trip_velocity_to_beams_and_back_for_several_geometries() {
        for cfg in geometries() {
            let g = BeamGeometry::new(cfg).unwrap();
            let v = Vector3::new(1.7, -0.4, 0.12);
            let y = g.beams_from_velocity(&v);
            let back = g.solve_all(&y);
            assert!((back - v).norm() < 1e-12, "{back:?}");
            assert!(g.error_velocity(&y).abs() < 1e-12);
        }
    }

    #[test]
    fn three_beam_solution_is_exact_for_every_single_missing_beam() {
        for cfg in geometries() {
            let g = BeamGeometry::new(cfg).unwrap();
            let v = Vector3::new(-0.9, 2.1, -0.3);
            let y = g.beams_from_velocity(&v);
            for miss in 0..4 {
                let p = Pattern::from_missing(&[miss]);
                let s = g.solve(p, &y, &[1.0; 4]).unwrap();
                assert!((s - v).norm() < 1e-12);
                let h = g.minimal_correction(p, &y, &Vector3::zeros());
                assert!((h - v).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn open_basis_is_orthonormal_and_orthogonal_to_measured_beams() {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
        for p in Pattern::all() {
            let n = g.open_basis(p);
            let k = 3usize.saturating_sub(p.measured_count());
            assert_eq!(n.ncols(), k, "{p}");
            let ntn = n.transpose() * &n;
            assert!((ntn - DMatrix::identity(k, k)).norm() < 1e-12);
            for i in p.measured_beams() {
                for j in 0..k {
                    let d: f64 = (0..3).map(|r| g.row(i)[r] * n[(r, j)]).sum();
                    assert!(d.abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn minimal_correction_reproduces_measured_beams() {
        let g = BeamGeometry::new(GeometryConfig::janus(22.5)).unwrap();
        let v = Vector3::new(1.0, 0.5, -0.2);
        let y = g.beams_from_velocity(&v);
        let prior = Vector3::new(0.3, 0.1, 0.0);
        for p in Pattern::all() {
            let h = g.minimal_correction(p, &y, &prior);
            let fit = g.beams_from_velocity(&h);
            for i in p.measured_beams() {
                assert!((fit[i] - y[i]).abs() < 1e-12, "{p} beam {i}");
            }
        }
    }

    #[test]
    fn error_velocity_detects_an_inconsistent_beam() {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
        let mut y = g.beams_from_velocity(&Vector3::new(1.0, 0.0, 0.0));
        y[2] += 0.1;
        assert!(g.error_velocity(&y).abs() > 0.01);
    }

    #[test]
    fn bad_tilt_and_degenerate_azimuths_are_rejected() {
        assert!(matches!(BeamGeometry::new(GeometryConfig::janus(0.0)), Err(GeometryError::BadTilt(_))));
        assert!(matches!(BeamGeometry::new(GeometryConfig::janus(f64::NAN)), Err(GeometryError::BadTilt(_))));
        let cfg = GeometryConfig { tilt_deg: 30.0, azimuths_deg: [0.0; 4], signs: [1.0; 4] };
        assert_eq!(BeamGeometry::new(cfg), Err(GeometryError::Degenerate));
        let cfg = GeometryConfig { tilt_deg: 30.0, azimuths_deg: [45.0, 135.0, 225.0, 315.0], signs: [1.0, 0.5, 1.0, 1.0] };
        assert!(matches!(BeamGeometry::new(cfg), Err(GeometryError::BadBeam { beam: 2, .. })));
    }
}
