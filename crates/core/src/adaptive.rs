//! The jitter-adaptive reference velocity the adaptive hold starts from.
//!
//! The physics hold starts from the previous velocity `v_{k−1}`. When the
//! window's sample-to-sample changes are dominated by measurement noise (a
//! slowly varying velocity seen through white noise), the previous sample
//! carries its own noise and the window mean is the better reference; when the
//! changes are real motion (accelerations persist from one sample to the next),
//! the previous sample is. The lag-1 autocorrelation ρ of the window's velocity
//! changes tells which: white noise on a constant velocity gives ρ = −½, a
//! smooth manoeuvre ρ ≥ 0. The reference is
//!
//! `v_ref = (1 − α) v_last + α · mean(window)`, `α = clamp(−2ρ, 0, 1)`,
//!
//! with ρ = Σ_j Δv_j·Δv_{j−1} / Σ_j |Δv_j|² over the window's changes (all three
//! components pooled). The hold then applies the smallest correction that
//! reproduces the beams still measured, so measured beams stay exact. Nothing
//! is fitted: the constant 2 is the white-noise value, not a tuned number.

use nalgebra::Vector3;

use crate::geometry::{BeamGeometry, BEAMS};
use crate::pattern::Pattern;

/// Fewest window samples for which ρ is computed (two lag pairs); with fewer
/// the reference is the last sample (α = 0).
pub(crate) const MIN_SAMPLES: usize = 4;

/// The reference velocity and its blend weight α for a window track (oldest
/// first) and the last velocity the hold would start from (`last` itself, α = 0,
/// when the track is too short or shows no noise).
pub(crate) fn reference(track: &[Vector3<f64>], last: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let alpha = blend_weight(track);
    if alpha <= 0.0 {
        // also every track shorter than MIN_SAMPLES, the empty one included
        return (*last, 0.0);
    }
    let mean = track.iter().fold(Vector3::zeros(), |s, v| s + v) / track.len() as f64;
    ((1.0 - alpha) * last + alpha * mean, alpha)
}

/// One adaptive-hold step: the hold started from the jitter-adaptive
/// [`reference`] over `track` (the window's velocities, oldest first) and
/// `last`, minimally corrected so that pattern `p`'s measured `beams` stay
/// exact. The engine and training both step the hold through this.
pub fn hold(g: &BeamGeometry, p: Pattern, beams: &[f64; BEAMS], track: &[Vector3<f64>], last: &Vector3<f64>) -> Vector3<f64> {
    g.minimal_correction(p, beams, &reference(track, last).0)
}

/// α = clamp(−2ρ, 0, 1) for the track's velocity changes (0 when the track is
/// shorter than [`MIN_SAMPLES`], constant, or not finite).
pub(crate) fn blend_weight(track: &[Vector3<f64>]) -> f64 {
    if track.len() < MIN_SAMPLES {
        return 0.0;
    }
    let (mut num, mut den) = (0.0f64, 0.0f64);
    let mut prev: Option<Vector3<f64>> = None;
    for w in track.windows(2) {
        let d = w[1] - w[0];
        den += d.norm_squared();
        if let Some(p) = prev {
            num += d.dot(&p);
        }
        prev = Some(d);
    }
    let rho = num / den;
    // a constant track (den = 0) or a non-finite value gives a non-finite ρ
    if !rho.is_finite() {
        return 0.0;
    }
    (-2.0 * rho).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternating_noise_gives_the_window_mean() {
        let base = Vector3::new(1.5, 0.1, -0.05);
        let track: Vec<Vector3<f64>> =
            (0..6).map(|j| base + Vector3::new(0.1, -0.08, 0.05) * if j % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let last = track[5];
        let (r, a) = reference(&track, &last);
        assert_eq!(a, 1.0);
        assert!((r - base).norm() < 1e-12, "{r:?}");
    }

    #[test]
    fn a_steady_acceleration_keeps_the_last_sample() {
        let track: Vec<Vector3<f64>> = (0..6).map(|j| Vector3::new(0.2 * j as f64, 0.0, 0.01 * j as f64)).collect();
        let (r, a) = reference(&track, &track[5]);
        assert_eq!(a, 0.0);
        assert_eq!(r, track[5]);
    }

    #[test]
    fn constant_short_or_non_finite_tracks_keep_the_last_sample() {
        let v = Vector3::new(1.0, 0.0, 0.0);
        assert_eq!(blend_weight(&[v; 6]), 0.0);
        assert_eq!(blend_weight(&[v, -v, v]), 0.0);
        assert_eq!(blend_weight(&[v, Vector3::new(f64::NAN, 0.0, 0.0), v, v, v]), 0.0);
        assert_eq!(reference(&[], &v), (v, 0.0));
    }

    #[test]
    fn partly_anticorrelated_changes_blend_in_between() {
        // changes +1, −0.5, +1, −0.5: ρ = Σ d_j d_{j−1} / Σ d_j² = −1.5 / 2.5 = −0.6 → clamp(1.2) = 1;
        // changes +1, 0, +1, 0: ρ = 0 → 0; changes +1, −0.2, +1, −0.2: ρ = −0.6/2.08
        let mk = |ds: &[f64]| {
            let mut v = vec![Vector3::zeros()];
            for d in ds {
                let n = v[v.len() - 1] + Vector3::new(*d, 0.0, 0.0);
                v.push(n);
            }
            v
        };
        assert_eq!(blend_weight(&mk(&[1.0, -0.5, 1.0, -0.5])), 1.0);
        assert_eq!(blend_weight(&mk(&[1.0, 0.0, 1.0, 0.0])), 0.0);
        let a = blend_weight(&mk(&[1.0, -0.2, 1.0, -0.2]));
        assert!((a - 2.0 * 0.6 / 2.08).abs() < 1e-12, "{a}");
    }
}
