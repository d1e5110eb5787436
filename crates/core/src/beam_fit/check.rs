//! The live geometry check ([`GeometryCheck`]): the configured geometry
//! tested against a bounded window of full pings, and a [`GeometryVerdict`]
//! that names what is wrong ([`MismatchKind`]) and suggests a fix.

use std::fmt;

use nalgebra::{Matrix3, Vector3};

use super::fit::{fit_beam_directions, geometry_fragment, snap_config, BeamFit};
use super::{
    usable, wrap360, FitError, PingPair, CHECK_MIN_PINGS, CHECK_WINDOW_PINGS, MAX_DIRECTION_SE_DEG, MISMATCH_CHI2, MISMATCH_NOISE_FACTOR,
    NOISE_FLOOR_MPS,
};
use crate::geometry::{GeometryConfig, BEAMS};

/// What is wrong with the configured geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MismatchKind {
    /// The azimuths are wrong (beams rotated or in the wrong order) while tilt and
    /// signs fit: the published velocity is rotated or mirrored.
    Rotation,
    /// One or more beam signs are wrong (azimuths and tilt fit).
    SignFlip,
    /// The tilt is wrong (azimuths and signs fit).
    Tilt,
    /// No single one of the above explains the data.
    Other,
}

impl fmt::Display for MismatchKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MismatchKind::Rotation => "azimuths wrong (beams rotated or reordered: the published velocity is rotated or mirrored)",
            MismatchKind::SignFlip => "beam sign(s) wrong",
            MismatchKind::Tilt => "tilt wrong",
            MismatchKind::Other => "geometry wrong in more than one way (azimuth, tilt and/or sign)",
        })
    }
}

/// Verdict of [`GeometryCheck`].
// `Mismatch` carries the whole fit (a few hundred bytes) by design: verdicts are
// produced once per ping and read by a human, boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum GeometryVerdict {
    /// Not enough information yet: too few full pings, or the vehicle has not
    /// moved enough along all three axes within the window.
    Pending {
        /// Usable full pings pushed so far.
        seen: usize,
        /// Usable full pings needed in the window (with motion) before deciding.
        needed: usize,
    },
    /// The configured geometry explains the data to within the noise.
    Consistent {
        /// RMS beam residual of the configured geometry over the window, m/s.
        rms_mps: f64,
    },
    /// The configured geometry does not explain the data.
    Mismatch {
        /// Which single change explains the data, if any.
        kind: MismatchKind,
        /// The geometry fitted on the window (free fit, 3 parameters per beam).
        fitted: BeamFit,
        /// What to configure: the configured geometry with only the mismatched
        /// group (signs, azimuths or tilt) replaced by its re-fitted value, rounded as
        /// in [`BeamFit::to_config`] (a re-fitted tilt snapped to a common value only
        /// within two standard errors of it, a configured one only when it is one);
        /// for [`MismatchKind::Other`], `fitted.to_config()`.
        /// The constrained re-fit is much steadier than the free fit on short or
        /// lopsided motion.
        suggested: GeometryConfig,
        /// RMS beam residual of the configured geometry over the window, m/s.
        rms_mps: f64,
    },
}

impl fmt::Display for GeometryVerdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GeometryVerdict::Pending { seen, needed } => {
                write!(f, "geometry check pending: {seen} full pings seen, {needed} needed")?;
                if seen >= needed {
                    write!(f, " while the vehicle moves along all three axes (not enough motion in the last {CHECK_WINDOW_PINGS} pings)")?;
                }
                Ok(())
            }
            GeometryVerdict::Consistent { rms_mps } => {
                write!(f, "geometry consistent with the data: beam residual {rms_mps:.4} m/s RMS")
            }
            GeometryVerdict::Mismatch { kind, fitted, suggested, rms_mps } => {
                let noise = (fitted.residual_rms_mps.iter().map(|r| r * r).sum::<f64>() / BEAMS as f64).sqrt();
                let az = fitted.azimuth_deg.iter().map(|a| format!("{a:.1}")).collect::<Vec<_>>().join(", ");
                let tilts = fitted.tilt_deg.iter().map(|a| format!("{a:.1}")).collect::<Vec<_>>().join("/");
                let signs = fitted.signs.iter().map(|s| format!("{s:+.0}")).collect::<Vec<_>>().join(", ");
                write!(
                    f,
                    "geometry MISMATCH: {kind}. Configured geometry leaves {rms_mps:.4} m/s RMS beam residual vs {noise:.4} m/s noise. \
                     Fitted on {n} full pings: tilt {mt:.1} deg (beams {tilts}), azimuths [{az}] deg, signs [{signs}]. \
                     Put in the preset:\n{frag}",
                    n = fitted.count,
                    mt = fitted.mean_tilt_deg,
                    frag = geometry_fragment(
                        suggested,
                        &format!(
                            "checked on {} full pings: fitted tilt {:.2} deg, azimuths [{az}] deg",
                            fitted.count, fitted.mean_tilt_deg
                        )
                    )
                )
            }
        }
    }
}

/// Live check of a configured geometry against full pings.
///
/// Keeps only the last [`CHECK_WINDOW_PINGS`] usable pings (fixed-size buffer).
/// On every push it fits the window ([`fit_beam_directions`]); it decides only
/// when the window has at least [`CHECK_MIN_PINGS`] pings and pins each beam
/// direction to [`MAX_DIRECTION_SE_DEG`] (noise relative to excitation), so a
/// stationary vehicle stays `Pending`. A beam is mismatched when the configured
/// geometry's extra residual over the free fit is both statistically significant
/// ([`MISMATCH_CHI2`]) and larger than [`MISMATCH_NOISE_FACTOR`] × the beam's
/// measured noise (floored at [`NOISE_FLOOR_MPS`]). The kind is the single
/// change that passes the same test: the fitted signs (`SignFlip`), or with the
/// configured signs, azimuths re-fitted at the configured tilt (`Rotation`) or one
/// common tilt re-fitted at the configured azimuths (`Tilt`); none → `Other`.
/// A decision is kept while later windows are not informative (vehicle stopped).
#[derive(Debug, Clone)]
pub struct GeometryCheck {
    config: GeometryConfig,
    config_vectors: [Vector3<f64>; BEAMS],
    window: [PingPair; CHECK_WINDOW_PINGS],
    len: usize,
    next: usize,
    seen: usize,
    rejected: usize,
    decided: Option<GeometryVerdict>,
}

impl GeometryCheck {
    /// A checker for the configured geometry; fails if the geometry is invalid
    /// (tilt outside (0°, 90°), non-finite azimuth, sign not ±1).
    pub fn new(config: GeometryConfig) -> Result<Self, FitError> {
        let config_vectors = config_vectors(&config)?;
        Ok(GeometryCheck {
            config,
            config_vectors,
            window: [([0.0; BEAMS], Vector3::zeros()); CHECK_WINDOW_PINGS],
            len: 0,
            next: 0,
            seen: 0,
            rejected: 0,
            decided: None,
        })
    }

    /// The configured geometry being checked.
    pub fn config(&self) -> &GeometryConfig {
        &self.config
    }

    /// Feeds one full ping (four beam velocities m/s, device velocity m/s) and
    /// returns the current verdict. Non-finite or implausible pings are ignored.
    pub fn push(&mut self, beams_mps: [f64; BEAMS], device_velocity_mps: Vector3<f64>) -> GeometryVerdict {
        let p = (beams_mps, device_velocity_mps);
        if !usable(&p) {
            self.rejected += 1;
            return self.verdict();
        }
        self.seen += 1;
        self.window[self.next] = p;
        self.next = (self.next + 1) % CHECK_WINDOW_PINGS;
        self.len = (self.len + 1).min(CHECK_WINDOW_PINGS);
        if let Some(v) = self.evaluate() {
            self.decided = Some(v);
        }
        self.verdict()
    }

    /// The current verdict (the last decision, or `Pending`).
    pub fn verdict(&self) -> GeometryVerdict {
        self.decided.clone().unwrap_or(GeometryVerdict::Pending { seen: self.seen, needed: CHECK_MIN_PINGS })
    }

    /// Usable full pings pushed so far.
    pub fn seen(&self) -> usize {
        self.seen
    }

    /// Pings ignored because a value was non-finite or implausible.
    pub fn rejected(&self) -> usize {
        self.rejected
    }

    /// Pings currently held (at most [`CHECK_WINDOW_PINGS`]).
    pub fn window_len(&self) -> usize {
        self.len
    }

    /// A decision on the current window, or `None` if it is not informative.
    fn evaluate(&self) -> Option<GeometryVerdict> {
        let pings = &self.window[..self.len];
        if pings.len() < CHECK_MIN_PINGS {
            return None;
        }
        let fit = fit_beam_directions(pings).ok()?;
        let n = fit.count as f64;
        let sqrt_lmin = fit.weakest_axis_rms_mps * n.sqrt();
        let mut noise_var = [0.0; BEAMS];
        let floor_se_deg = (NOISE_FLOOR_MPS / sqrt_lmin).to_degrees();
        if fit.direction_se_deg.iter().any(|se| se.max(floor_se_deg) > MAX_DIRECTION_SE_DEG) {
            return None;
        }
        for (var, rms) in noise_var.iter_mut().zip(&fit.residual_rms_mps) {
            // per-beam noise σ (dof-corrected), floored
            let sigma_eff = (rms * (n / (n - 3.0)).sqrt()).max(NOISE_FLOOR_MPS);
            *var = sigma_eff * sigma_eff;
        }
        let sums = Sums::new(pings);
        let fit_ss: [f64; BEAMS] = std::array::from_fn(|i| fit.residual_rms_mps[i].powi(2) * n);
        // (any beam fails, RMS residual m/s, total extra residual in noise units)
        let test = |vectors: &[Vector3<f64>; BEAMS]| -> (bool, f64, f64) {
            let mut fails = false;
            let (mut ss_total, mut extra_total) = (0.0, 0.0);
            for i in 0..BEAMS {
                let ss = sums.ss(i, &vectors[i]);
                ss_total += ss;
                let extra = (ss - fit_ss[i]).max(0.0);
                let chi2 = extra / noise_var[i];
                extra_total += chi2;
                let misfit_mps = (extra / n).sqrt();
                if chi2 > MISMATCH_CHI2 && misfit_mps > MISMATCH_NOISE_FACTOR * noise_var[i].sqrt() {
                    fails = true;
                }
            }
            (fails, (ss_total / (n * BEAMS as f64)).sqrt(), extra_total)
        };
        let (fails, rms_mps, _) = test(&self.config_vectors);
        if !fails {
            return Some(GeometryVerdict::Consistent { rms_mps });
        }
        let mut best: Option<(MismatchKind, f64, GeometryConfig, f64)> = None;
        for (kind, cand, tilt_se_deg) in self.candidates(&fit, &sums, &noise_var) {
            let Ok(vectors) = config_vectors(&cand) else { continue };
            let (cand_fails, _, extra) = test(&vectors);
            if !cand_fails && best.as_ref().is_none_or(|(_, e, _, _)| extra < *e) {
                best = Some((kind, extra, cand, tilt_se_deg));
            }
        }
        let (kind, suggested) = match best {
            Some((kind, _, cand, tilt_se_deg)) => (kind, snap_config(&cand, tilt_se_deg)),
            None => (MismatchKind::Other, fit.to_config()),
        };
        Some(GeometryVerdict::Mismatch { kind, fitted: fit, suggested, rms_mps })
    }
}

impl GeometryCheck {
    /// Candidate explanations of a mismatch, each with the standard error of
    /// its tilt (degrees; 0 where the tilt is the configured one): change one
    /// group of parameters, re-fit only that group (so its estimation error
    /// does not count against it). Wrong signs → the fitted signs; else the
    /// azimuths re-fitted at the configured tilt, and one common tilt re-fitted
    /// at the configured azimuths (its error from the curvature of the residual
    /// χ² in noise units `noise_var`, [`tilt_standard_error_deg`]).
    fn candidates(&self, fit: &BeamFit, sums: &Sums, noise_var: &[f64; BEAMS]) -> Vec<(MismatchKind, GeometryConfig, f64)> {
        let cfg = &self.config;
        let signs_agree = (0..BEAMS).all(|i| (fit.signs[i] > 0.0) == (cfg.signs[i] > 0.0));
        if !signs_agree {
            return vec![(MismatchKind::SignFlip, GeometryConfig { signs: fit.signs, ..cfg.clone() }, 0.0)];
        }
        let th = cfg.tilt_deg.to_radians();
        let azimuths_deg: [f64; BEAMS] = std::array::from_fn(|i| {
            let ss = |psi_deg: f64| sums.ss(i, &beam_vector(th, psi_deg.to_radians(), cfg.signs[i]));
            wrap360(argmin_scan(ss, 0.0, 360.0, 720))
        });
        let total = |tilt_deg: f64| -> f64 {
            (0..BEAMS)
                .map(|i| {
                    let b = beam_vector(tilt_deg.to_radians(), cfg.azimuths_deg[i].to_radians(), cfg.signs[i]);
                    sums.ss(i, &b) / noise_var[i]
                })
                .sum()
        };
        let tilt_deg = argmin_scan(total, 0.5, 89.5, 178);
        vec![
            (MismatchKind::Rotation, GeometryConfig { azimuths_deg, ..cfg.clone() }, 0.0),
            (MismatchKind::Tilt, GeometryConfig { tilt_deg, ..cfg.clone() }, tilt_standard_error_deg(total, tilt_deg)),
        ]
    }
}

/// The standard error of the minimiser `t_deg` of a χ² `chi2(t)` (in noise
/// units, degrees): `√(2 / χ²'')`, the half-width where χ² grows by 1, from a
/// central second difference; ∞ where the curvature is not positive.
fn tilt_standard_error_deg(chi2: impl Fn(f64) -> f64, t_deg: f64) -> f64 {
    const H_DEG: f64 = 0.01;
    let curvature = (chi2(t_deg + H_DEG) - 2.0 * chi2(t_deg) + chi2(t_deg - H_DEG)) / (H_DEG * H_DEG);
    if curvature.is_finite() && curvature > 0.0 {
        (2.0 / curvature).sqrt()
    } else {
        f64::INFINITY
    }
}

/// Second moments of a set of pings: `SS_i(b) = Σ (y_i − b·v)²` in closed form.
struct Sums {
    m: Matrix3<f64>,
    xy: [Vector3<f64>; BEAMS],
    yy: [f64; BEAMS],
}

impl Sums {
    fn new(pings: &[PingPair]) -> Self {
        let mut s = Sums { m: Matrix3::zeros(), xy: [Vector3::zeros(); BEAMS], yy: [0.0; BEAMS] };
        for (y, v) in pings.iter().filter(|p| usable(p)) {
            s.m += v * v.transpose();
            for (i, &yi) in y.iter().enumerate() {
                s.xy[i] += yi * v;
                s.yy[i] += yi * yi;
            }
        }
        s
    }

    /// Residual sum of squares of beam `i` for beam vector `b`, m²/s².
    fn ss(&self, i: usize, b: &Vector3<f64>) -> f64 {
        (self.yy[i] - 2.0 * b.dot(&self.xy[i]) + b.dot(&(self.m * b))).max(0.0)
    }
}

/// `s·[cos ψ sin θ, sin ψ sin θ, cos θ]` (angles in radians).
fn beam_vector(tilt_rad: f64, azimuth_rad: f64, sign: f64) -> Vector3<f64> {
    sign * Vector3::new(azimuth_rad.cos() * tilt_rad.sin(), azimuth_rad.sin() * tilt_rad.sin(), tilt_rad.cos())
}

/// Minimiser of a smooth 1-D function on [lo, hi]: grid scan with `steps`
/// intervals, then golden-section refinement around the best grid point.
fn argmin_scan(f: impl Fn(f64) -> f64, lo: f64, hi: f64, steps: usize) -> f64 {
    let h = (hi - lo) / steps as f64;
    let mut best = (lo, f(lo));
    for k in 1..=steps {
        let x = lo + h * k as f64;
        let fx = f(x);
        if fx < best.1 {
            best = (x, fx);
        }
    }
    let (mut a, mut b) = (best.0 - h, best.0 + h);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    let x = (a + b) / 2.0;
    if f(x) <= best.1 {
        x
    } else {
        best.0
    }
}

/// Beam vectors of a configured geometry, validated.
pub(super) fn config_vectors(cfg: &GeometryConfig) -> Result<[Vector3<f64>; BEAMS], FitError> {
    let t = cfg.tilt_deg;
    if !(t.is_finite() && t > 0.0 && t < 90.0) {
        return Err(FitError::InvalidConfig(format!("tilt_deg {t} is outside (0, 90)")));
    }
    let th = t.to_radians();
    let mut rows = [Vector3::zeros(); BEAMS];
    for (i, row) in rows.iter_mut().enumerate() {
        let (psi, s) = (cfg.azimuths_deg[i], cfg.signs[i]);
        if !psi.is_finite() {
            return Err(FitError::InvalidConfig(format!("beam {}: azimuth {psi} is not finite", i + 1)));
        }
        if s != 1.0 && s != -1.0 {
            return Err(FitError::InvalidConfig(format!("beam {}: sign {s} must be +1 or -1", i + 1)));
        }
        *row = beam_vector(th, psi.to_radians(), s);
    }
    Ok(rows)
}
