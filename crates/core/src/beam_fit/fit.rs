//! Fitting the beam directions from full pings ([`fit_beam_directions`]):
//! least squares of each beam on the device velocity, the fitted vectors as
//! tilt, azimuth and sign ([`BeamFit`]), and the rounded preset fragment.

use nalgebra::{Matrix3, Vector3};

use super::{
    usable, wrap360, FitError, PingPair, AZIMUTH_SNAP_DEG, COMMON_TILTS_DEG, MIN_EXCITATION_RMS_MPS, MIN_FIT_PINGS, TILT_SNAP_DEG,
    TILT_SNAP_SIGMAS,
};
use crate::geometry::{GeometryConfig, BEAMS};

#[cfg(doc)]
use super::MAX_PLAUSIBLE_SPEED_MPS;

/// Result of [`fit_beam_directions`]: the measured beam geometry.
///
/// Angles follow the project convention `b = s·[cos ψ sin θ, sin ψ sin θ, cos θ]`
/// with the sign chosen so that `s·b` has a positive z component.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamFit {
    /// Least-squares beam vectors as fitted (beam velocity per device velocity, unitless).
    pub(crate) beam_vectors: [Vector3<f64>; BEAMS],
    /// Length of each fitted vector; a consistent DVL gives ≈ 1.
    pub(crate) vector_norms: [f64; BEAMS],
    /// Tilt of each beam from the z axis, degrees.
    pub tilt_deg: [f64; BEAMS],
    /// Mean of [`BeamFit::tilt_deg`], degrees.
    pub(crate) mean_tilt_deg: f64,
    /// Standard error of [`BeamFit::mean_tilt_deg`], degrees: the mean of the
    /// beams' tilt standard errors (each by the delta method from the beam's
    /// sandwich covariance), which bounds the standard error of the mean
    /// however the beams' errors correlate (they share the device velocity).
    pub(crate) mean_tilt_se_deg: f64,
    /// Azimuth of each beam, degrees in [0, 360), from +x towards +y.
    pub azimuth_deg: [f64; BEAMS],
    /// Sign of each beam, ±1 (sign of the fitted vector's z component).
    pub signs: [f64; BEAMS],
    /// RMS of (beam − fitted vector · device velocity) per beam, m/s (the beam noise
    /// as seen by this fit).
    pub residual_rms_mps: [f64; BEAMS],
    /// Standard error of each beam's fitted direction, degrees: the largest
    /// standard deviation of the fitted vector (heteroscedasticity-robust sandwich
    /// estimate `M⁻¹ (Σ r² v vᵀ) M⁻¹`, `M = Σ v vᵀ`) over its length. Small = well
    /// determined; the azimuth alone is uncertain by about this over sin(tilt).
    pub(crate) direction_se_deg: [f64; BEAMS],
    /// RMS device velocity along the least-excited direction, m/s.
    pub(crate) weakest_axis_rms_mps: f64,
    /// Number of pings used.
    pub count: usize,
}

/// Fits each beam's direction from pings by least squares of the beam velocity
/// on the device velocity (3 parameters per beam, no intercept).
///
/// `pairs` are (beam velocities m/s, device velocity m/s) of *full* pings; pairs
/// with a non-finite or implausible (> [`MAX_PLAUSIBLE_SPEED_MPS`]) value are
/// skipped. Needs at least [`MIN_FIT_PINGS`] usable pings and a device velocity
/// that varies along all three axes by at least [`MIN_EXCITATION_RMS_MPS`] RMS.
pub fn fit_beam_directions(pairs: &[PingPair]) -> Result<BeamFit, FitError> {
    let mut n = 0usize;
    let mut m = Matrix3::<f64>::zeros();
    let mut xy = [Vector3::<f64>::zeros(); BEAMS];
    for (y, v) in pairs.iter().filter(|p| usable(p)) {
        n += 1;
        m += v * v.transpose();
        for i in 0..BEAMS {
            xy[i] += y[i] * v;
        }
    }
    if n < MIN_FIT_PINGS {
        return Err(FitError::TooFewPings { needed: MIN_FIT_PINGS, found: n });
    }
    let eig = m.symmetric_eigen();
    let lmax = eig.eigenvalues.max();
    let lmin = eig.eigenvalues.min().max(0.0);
    let weakest = (lmin / n as f64).sqrt();
    let degenerate = || FitError::DegenerateMotion { weakest_axis_rms_mps: weakest, needed_rms_mps: MIN_EXCITATION_RMS_MPS };
    if !(weakest.is_finite() && lmax.is_finite() && weakest >= MIN_EXCITATION_RMS_MPS && lmin > lmax * 1e-10) {
        return Err(degenerate());
    }
    let minv = m.try_inverse().ok_or_else(degenerate)?;
    let mut b = [Vector3::<f64>::zeros(); BEAMS];
    for i in 0..BEAMS {
        b[i] = minv * xy[i];
    }
    // residual sums and the heteroscedasticity-robust "meat" Σ r² v vᵀ (the beam
    // noise of a real DVL grows with speed, so σ²·M⁻¹ would be too optimistic)
    let mut ss = [0.0; BEAMS];
    let mut tilt_se_deg = [0.0; BEAMS];
    let mut meat = [Matrix3::<f64>::zeros(); BEAMS];
    for (y, v) in pairs.iter().filter(|p| usable(p)) {
        let vvt = v * v.transpose();
        for i in 0..BEAMS {
            let r = y[i] - b[i].dot(v);
            ss[i] += r * r;
            meat[i] += r * r * vvt;
        }
    }
    let mut fit = BeamFit {
        beam_vectors: b,
        vector_norms: [0.0; BEAMS],
        tilt_deg: [0.0; BEAMS],
        mean_tilt_deg: 0.0,
        mean_tilt_se_deg: 0.0,
        azimuth_deg: [0.0; BEAMS],
        signs: [1.0; BEAMS],
        residual_rms_mps: [0.0; BEAMS],
        direction_se_deg: [0.0; BEAMS],
        weakest_axis_rms_mps: weakest,
        count: n,
    };
    for i in 0..BEAMS {
        let norm = b[i].norm();
        if !(norm.is_finite() && norm > 0.2) {
            return Err(FitError::DeadBeam { beam: i + 1, norm });
        }
        let s = if b[i].z < 0.0 { -1.0 } else { 1.0 };
        let u = s * b[i] / norm;
        fit.vector_norms[i] = norm;
        fit.signs[i] = s;
        fit.tilt_deg[i] = u.z.clamp(-1.0, 1.0).acos().to_degrees();
        fit.azimuth_deg[i] = wrap360(u.y.atan2(u.x).to_degrees());
        fit.residual_rms_mps[i] = (ss[i] / n as f64).sqrt();
        let cov = minv * meat[i] * minv * (n as f64 / (n - 3) as f64);
        let var_max = cov.symmetric_eigen().eigenvalues.max().max(0.0);
        fit.direction_se_deg[i] = (var_max.sqrt() / norm).to_degrees();
        tilt_se_deg[i] = tilt_standard_error_deg(&(s * b[i]), &cov);
    }
    fit.mean_tilt_deg = fit.tilt_deg.iter().sum::<f64>() / BEAMS as f64;
    fit.mean_tilt_se_deg = tilt_se_deg.iter().sum::<f64>() / BEAMS as f64;
    Ok(fit)
}

/// The standard error of the tilt `θ = atan2(√(c_x² + c_y²), c_z)` of the
/// fitted beam vector `c` (sign applied) with covariance `cov`, degrees: the
/// delta method, `√(gᵀ cov g)` with `g = ∂θ/∂c = [c_z c_x / ρ, c_z c_y / ρ, −ρ] / |c|²`.
/// A vertical vector (ρ = 0) has no tilt direction: its error is the largest
/// standard deviation over the length.
fn tilt_standard_error_deg(c: &Vector3<f64>, cov: &Matrix3<f64>) -> f64 {
    let rho = c.x.hypot(c.y);
    let n2 = c.norm_squared();
    let var = if rho > 0.0 {
        let g = Vector3::new(c.z * c.x / rho, c.z * c.y / rho, -rho) / n2;
        g.dot(&(cov * g))
    } else {
        cov.symmetric_eigen().eigenvalues.max() / n2
    };
    var.max(0.0).sqrt().to_degrees()
}

impl BeamFit {
    /// The geometry to configure: the mean tilt snapped to the nearest of
    /// [`COMMON_TILTS_DEG`] only when the fit's uncertainty covers it (within
    /// [`TILT_SNAP_SIGMAS`] standard errors, [`BeamFit::mean_tilt_se_deg`], and
    /// at most [`TILT_SNAP_DEG`]; else the fitted tilt rounded to 0.1°), each
    /// azimuth snapped to the nearest multiple of 45° if within
    /// [`AZIMUTH_SNAP_DEG`] (else rounded to 0.1°), and the fitted signs.
    pub(crate) fn to_config(&self) -> GeometryConfig {
        let fitted = GeometryConfig { tilt_deg: self.mean_tilt_deg, azimuths_deg: self.azimuth_deg, signs: self.signs };
        snap_config(&fitted, self.mean_tilt_se_deg)
    }

    /// The `geometry:` block to paste into a preset (indented for the
    /// `/**: ros__parameters:` level of the project's presets), values from
    /// [`BeamFit::to_config`], with a comment line giving the raw fit and its quality.
    pub fn preset_fragment(&self) -> String {
        let list = |a: &[f64; BEAMS], prec: usize| a.iter().map(|x| format!("{x:.prec$}")).collect::<Vec<_>>().join(", ");
        let se_max = self.direction_se_deg.iter().copied().fold(0.0, f64::max);
        let comment = format!(
            "fitted from {n} full pings: tilt {mt:.2} +/- {tse:.2} deg (1 s.e.; per beam {tilts}), azimuths [{az}] deg, \
             beam residual RMS [{res}] m/s, direction s.e. <= {se_max:.1} deg",
            n = self.count,
            mt = self.mean_tilt_deg,
            tse = self.mean_tilt_se_deg,
            tilts = self.tilt_deg.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join("/"),
            az = list(&self.azimuth_deg, 2),
            res = list(&self.residual_rms_mps, 4),
        );
        geometry_fragment(&self.to_config(), &comment)
    }
}

/// A preset `geometry:` block (indented for `/**: ros__parameters:`) with a comment line.
pub(super) fn geometry_fragment(c: &GeometryConfig, comment: &str) -> String {
    let list = |a: &[f64; BEAMS]| a.iter().map(|x| format!("{x:.1}")).collect::<Vec<_>>().join(", ");
    format!(
        "    geometry:\n      # {comment}\n      tilt_deg: {:.1}\n      azimuths_deg: [{}]\n      signs: [{}]\n",
        c.tilt_deg,
        list(&c.azimuths_deg),
        list(&c.signs)
    )
}

/// Rounds a geometry for a preset: tilt (standard error `tilt_se_deg`, 0 for
/// a tilt known exactly) to the nearest of [`COMMON_TILTS_DEG`] when within
/// [`TILT_SNAP_SIGMAS`] × `tilt_se_deg` and [`TILT_SNAP_DEG`] of it (else to
/// 0.1°), each azimuth to the nearest multiple of 45° if within
/// [`AZIMUTH_SNAP_DEG`] (else to 0.1°), signs unchanged.
pub(super) fn snap_config(g: &GeometryConfig, tilt_se_deg: f64) -> GeometryConfig {
    let mut azimuths_deg = [0.0; BEAMS];
    for (a, &fitted) in azimuths_deg.iter_mut().zip(&g.azimuths_deg) {
        let fitted = wrap360(fitted);
        let snapped = (fitted / 45.0).round() * 45.0;
        *a = wrap360(if (fitted - snapped).abs() <= AZIMUTH_SNAP_DEG { snapped } else { round1(fitted) });
    }
    let t = g.tilt_deg;
    let nearest = COMMON_TILTS_DEG.iter().copied().min_by(|a, b| (a - t).abs().total_cmp(&(b - t).abs()));
    let covered_deg = (TILT_SNAP_SIGMAS * tilt_se_deg).min(TILT_SNAP_DEG);
    let tilt_deg = match nearest {
        Some(c) if (c - t).abs() <= covered_deg => c,
        _ => round1(t),
    };
    GeometryConfig { tilt_deg, azimuths_deg, signs: g.signs }
}

fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}
