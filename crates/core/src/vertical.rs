//! The depth rate as a fifth beam: with the attitude, the rate of change of
//! depth measures the world-vertical velocity, `ḋ = d·v` where `d` is the
//! world's down direction in the DVL frame (`d = Rᵀ·e_z`, `R` the rotation from
//! the DVL frame to north-east-down). That is one more linear equation on the
//! velocity, a beam pointing straight down in the world.
//!
//! # Where it enters
//! After a fill ([`crate::estimator`]) of a ping with missing beams, and only
//! in the directions the measured beams leave open: the fill's correction is
//! `G·(ḋ − d·v)` with `G = N·Nᵀ·Σ·d / (dᵀ·Σ·d + r)` (`N` the open directions'
//! orthonormal basis, `Σ` the fill's covariance, `r` the depth rate's noise
//! variance), the gain that minimises the covariance's trace among those that
//! move only the open directions, so measured beams stay as measured; the
//! covariance is the Joseph form for that gain, honest for any `r`. A ping with
//! three or four beams is left as it is: its velocity is the DVL's.
//!
//! # What is learnt ([`DepthRateNoise`])
//! `r` from clean four-beam pings: the running mean of `(ḋ − d·u)² − dᵀ·Σ_u·d`
//! (`u` the four-beam solve, `Σ_u` its covariance), clipped at 9× its scale
//! once warm, with a floor ([`DepthRowConfig::sigma_floor_mps`]). It holds
//! everything that makes a depth rate disagree with the DVL: the pressure
//! sensor's noise, the attitude's error times the speed, a timing offset left
//! between the depth, the attitude and the DVL, a lever arm. Until
//! [`DepthRateNoise::MIN_PINGS`] such pings are in the row is not used.
//!
//! # When it is not used ([`DepthRowUse`])
//! No depth rate or no attitude on the ping; the noise not learnt yet; the row
//! would shrink the open directions' variance by less than
//! [`DepthRowConfig::min_variance_reduction`] (an open direction that is
//! horizontal, like the ones patterns 13 and 24 leave on a level vehicle); or
//! its innovation is beyond [`DepthRowConfig::gate_sigma`] σ.

use nalgebra::{DMatrix, Matrix3, UnitQuaternion, Vector3};

use crate::sample::CleanSample;
use serde::{Deserialize, Serialize};

/// Parameters of the depth-rate row (`depth.rate_*` in `config/params.yaml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthRowConfig {
    /// Use the depth rate in fills where depth and attitude come (default true;
    /// nothing changes on pings without them).
    pub enabled: bool,
    /// Floor on the learnt depth-rate σ, m/s (default 0.005).
    pub sigma_floor_mps: f64,
    /// The row is used only where it shrinks the trace of the open directions'
    /// covariance by at least this fraction (default 0.02).
    pub min_variance_reduction: f64,
    /// A depth rate whose innovation is beyond this many σ is not used
    /// (default 5).
    pub gate_sigma: f64,
}

impl Default for DepthRowConfig {
    fn default() -> Self {
        DepthRowConfig { enabled: true, sigma_floor_mps: 0.005, min_variance_reduction: 0.02, gate_sigma: 5.0 }
    }
}

/// Whether a ping's fill used the depth-rate row, and why not
/// ([`crate::engine::StepOutput::depth_row`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DepthRowUse {
    /// Used: the fill was conditioned on the depth rate.
    Used,
    /// Not needed: three or four beams measured (or the velocity withheld).
    #[default]
    NotNeeded,
    /// Turned off (`depth.rate_row: false`).
    Off,
    /// No depth rate on the ping (no depth source, or depth stale).
    NoDepth,
    /// No attitude on the ping (no attitude source, or attitude stale).
    NoAttitude,
    /// The depth rate's noise is not learnt yet (fewer than
    /// [`DepthRateNoise::MIN_PINGS`] clean four-beam pings with depth and attitude).
    NotLearnt,
    /// The row would barely inform the open directions.
    Uninformative,
    /// The innovation was beyond `gate_sigma`.
    Gated,
    /// The self-scoring found the row no better on this pattern's shadow fills.
    NotBetter,
}

impl DepthRowUse {
    /// The name in the status message and the JSON form.
    pub fn name(self) -> &'static str {
        match self {
            DepthRowUse::Used => "used",
            DepthRowUse::NotNeeded => "not_needed",
            DepthRowUse::Off => "off",
            DepthRowUse::NoDepth => "no_depth",
            DepthRowUse::NoAttitude => "no_attitude",
            DepthRowUse::NotLearnt => "not_learnt",
            DepthRowUse::Uninformative => "uninformative",
            DepthRowUse::Gated => "gated",
            DepthRowUse::NotBetter => "not_better",
        }
    }
}

/// The world's down direction in the DVL frame for the attitude `dvl_to_ned`
/// (the rotation from the DVL frame to north-east-down): the depth-rate row.
pub fn down_in_dvl(dvl_to_ned: &UnitQuaternion<f64>) -> Vector3<f64> {
    dvl_to_ned.inverse_transform_vector(&Vector3::z())
}

/// The depth rate's noise, learnt from clean four-beam pings (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct DepthRateNoise {
    /// Running mean of the excess squared disagreement, m²/s².
    mean_excess_mps2: f64,
    /// Pings seen.
    pings: f64,
}

impl DepthRateNoise {
    /// Pings before the noise counts as learnt.
    pub(crate) const MIN_PINGS: f64 = 30.0;
    /// Memory of the running means, pings.
    pub(crate) const MEMORY_PINGS: f64 = 300.0;

    /// Learns from a clean four-beam ping: its solve `u_mps` with covariance
    /// `solve_cov`, and the ping's depth rate and attitude (nothing without them).
    pub(crate) fn observe(&mut self, clean: &CleanSample, u_mps: &Vector3<f64>, solve_cov: &Matrix3<f64>) {
        let (Some(rate), Some(q)) = (clean.depth_rate_mps, clean.dvl_to_ned) else {
            return;
        };
        let d = down_in_dvl(&q);
        let e = rate - d.dot(u_mps);
        if !e.is_finite() {
            return;
        }
        self.pings += 1.0;
        let n = self.pings.min(Self::MEMORY_PINGS);
        // no clipping: the heavy tail of a depth rate (a pitch change, a
        // timing offset times the vertical acceleration) is part of its noise
        let excess = e * e - (d.transpose() * solve_cov * d)[0];
        self.mean_excess_mps2 += (excess - self.mean_excess_mps2) / n;
    }

    /// The learnt noise variance of the depth rate, m²/s² (at least the floor
    /// `sigma_floor_mps`²), once [`DepthRateNoise::MIN_PINGS`] pings are in.
    pub(crate) fn variance_mps2(&self, sigma_floor_mps: f64) -> Option<f64> {
        (self.pings >= Self::MIN_PINGS).then(|| self.mean_excess_mps2.max(sigma_floor_mps * sigma_floor_mps))
    }
}

/// A fill conditioned on the depth rate: the velocity, m/s, and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AidedFill {
    /// The velocity, m/s.
    pub(crate) velocity: Vector3<f64>,
    /// Its covariance, m²/s².
    pub(crate) covariance: Matrix3<f64>,
}

/// Conditions the fill (`v_mps`, `cov`) of `clean` on its depth rate, in the
/// open directions `open` only; with `scored` (the self-scoring runs), only
/// where it has found the row better on the pattern (module docs): the fill,
/// or why the row was not used.
pub(crate) fn condition(
    config: &DepthRowConfig,
    aid: &DepthAid,
    scored: bool,
    fill: (&CleanSample, &DMatrix<f64>),
    v_mps: &Vector3<f64>,
    cov: &Matrix3<f64>,
) -> Result<AidedFill, DepthRowUse> {
    let (clean, open) = fill;
    let aided = condition_unscored(config, &aid.noise, clean, open, v_mps, cov)?;
    if !scored {
        return Ok(aided);
    }
    match aid.better_on(clean.pattern) {
        Some(true) => Ok(aided),
        Some(false) => Err(DepthRowUse::NotBetter),
        None => Err(DepthRowUse::NotLearnt),
    }
}

/// [`condition`] without the self-scoring's verdict.
fn condition_unscored(
    config: &DepthRowConfig,
    noise: &DepthRateNoise,
    clean: &CleanSample,
    open: &DMatrix<f64>,
    v_mps: &Vector3<f64>,
    cov: &Matrix3<f64>,
) -> Result<AidedFill, DepthRowUse> {
    if !config.enabled {
        return Err(DepthRowUse::Off);
    }
    let rate = clean.depth_rate_mps.ok_or(DepthRowUse::NoDepth)?;
    let q = clean.dvl_to_ned.ok_or(DepthRowUse::NoAttitude)?;
    let r = noise.variance_mps2(config.sigma_floor_mps).ok_or(DepthRowUse::NotLearnt)?;
    let d = down_in_dvl(&q);
    let projector = open_projector(open);
    // the fill error's covariance with the innovation, negated, and the innovation's variance
    let m = cov * d;
    let s = d.dot(&m) + r;
    let innovation = rate - d.dot(v_mps);
    if !(s > 0.0 && innovation.is_finite()) {
        return Err(DepthRowUse::Uninformative);
    }
    if innovation * innovation > config.gate_sigma * config.gate_sigma * s {
        return Err(DepthRowUse::Gated);
    }
    let gain = projector * m / s;
    let aided = cov + gain * gain.transpose() * s - gain * m.transpose() - m * gain.transpose();
    let aided = (aided + aided.transpose()) * 0.5;
    let before = (projector * cov * projector).trace();
    let after = (projector * aided * projector).trace();
    if before.is_nan()
        || before <= 0.0
        || before - after < config.min_variance_reduction * before
        || aided.symmetric_eigenvalues().min() < 0.0
    {
        return Err(DepthRowUse::Uninformative);
    }
    Ok(AidedFill { velocity: v_mps + gain * innovation, covariance: aided })
}

/// What the depth-rate row has learnt: the depth rate's noise, and per
/// pattern whether the row makes the self-scoring's shadow fills better
/// (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct DepthAid {
    /// The depth rate's noise, from clean four-beam pings.
    pub(crate) noise: DepthRateNoise,
    /// Per pattern (by its bits): running means of the squared open-direction
    /// error of the chosen method's shadow fills without and with the row,
    /// m²/s², and the pings behind them.
    trials: [RowTrial; 16],
}

/// The paired score of one pattern's shadow fills without and with the row.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct RowTrial {
    without_m2ps2: f64,
    with_m2ps2: f64,
    pings: f64,
}

/// The row must make a pattern's shadow fills at least this much better (as
/// a ratio of mean squared errors) before it is used on that pattern.
const BETTER_RATIO: f64 = 0.98;

impl DepthAid {
    /// Scores the row on the shadow fill (`fill_mps`, `cov`) of pattern `p`
    /// on the clean four-beam ping `clean` whose solve is `truth_mps`.
    pub(crate) fn observe_shadow(&mut self, config: &DepthRowConfig, shadow: ShadowTrial<'_>, fill_mps: &Vector3<f64>, cov: &Matrix3<f64>) {
        let ShadowTrial { pattern: p, clean, open, truth_mps } = shadow;
        let Ok(aided) = condition_unscored(config, &self.noise, clean, open, fill_mps, cov) else {
            return;
        };
        let open_sq = |v: &Vector3<f64>| {
            let e = v - truth_mps;
            (0..open.ncols()).map(|c| (open[(0, c)] * e[0] + open[(1, c)] * e[1] + open[(2, c)] * e[2]).powi(2)).sum::<f64>()
        };
        let t = &mut self.trials[p.bits() as usize];
        t.pings += 1.0;
        let n = t.pings.min(DepthRateNoise::MEMORY_PINGS);
        t.without_m2ps2 += (open_sq(fill_mps) - t.without_m2ps2) / n;
        t.with_m2ps2 += (open_sq(&aided.velocity) - t.with_m2ps2) / n;
    }

    /// Whether the self-scoring has found the row better on pattern `p`
    /// (`None` while too few shadow fills are scored).
    fn better_on(&self, p: crate::pattern::Pattern) -> Option<bool> {
        let t = self.trials[p.bits() as usize];
        (t.pings >= DepthRateNoise::MIN_PINGS).then_some(t.with_m2ps2 < BETTER_RATIO * t.without_m2ps2)
    }

    /// Forgets what was learnt.
    pub(crate) fn reset(&mut self) {
        *self = DepthAid::default();
    }
}

/// A shadow fill's context for [`DepthAid::observe_shadow`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShadowTrial<'a> {
    /// The hidden pattern.
    pub(crate) pattern: crate::pattern::Pattern,
    /// The ping with the pattern's beams hidden.
    pub(crate) clean: &'a CleanSample,
    /// The pattern's open directions.
    pub(crate) open: &'a DMatrix<f64>,
    /// The four-beam solve, m/s.
    pub(crate) truth_mps: &'a Vector3<f64>,
}

/// `N·Nᵀ` for an orthonormal basis `N` (3 × k) of the open directions.
fn open_projector(open: &DMatrix<f64>) -> Matrix3<f64> {
    let mut p = Matrix3::zeros();
    for c in 0..open.ncols() {
        let col = Vector3::new(open[(0, c)], open[(1, c)], open[(2, c)]);
        p += col * col.transpose();
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{BeamGeometry, GeometryConfig, BEAMS};
    use crate::pattern::Pattern;
    use crate::sample::DvlSample;

    fn clean_with(p: Pattern, v: &Vector3<f64>, rate: f64, q: UnitQuaternion<f64>) -> (CleanSample, BeamGeometry) {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
        let beams: [Option<f64>; BEAMS] = std::array::from_fn(|i| Some(g.row(i).dot(v)));
        let s = DvlSample { dvl_to_ned: Some(q), depth_rate_mps: Some(rate), ..DvlSample::new(1.0, beams) }.masked(p);
        (CleanSample::from_sample(&s, 20.0, 0.01).unwrap(), g)
    }

    fn learnt(var_mps2: f64) -> DepthRateNoise {
        DepthRateNoise { mean_excess_mps2: var_mps2, pings: DepthRateNoise::MIN_PINGS }
    }

    #[test]
    fn the_down_direction_in_the_dvl_frame_is_the_third_row_of_the_attitude() {
        let (roll, pitch, yaw) = (0.1f64, -0.3f64, 2.0f64);
        let d = down_in_dvl(&UnitQuaternion::from_euler_angles(roll, pitch, yaw));
        let expected = Vector3::new(-pitch.sin(), roll.sin() * pitch.cos(), roll.cos() * pitch.cos());
        assert!((d - expected).norm() < 1e-12, "{d:?}");
    }

    #[test]
    fn the_row_moves_only_the_open_directions_and_shrinks_their_variance_honestly() {
        let truth = Vector3::new(1.5, 0.2, 0.3);
        let q = UnitQuaternion::from_euler_angles(0.05, -0.2, 0.7);
        let rate = down_in_dvl(&q).dot(&truth) + 0.01;
        let p = Pattern::from_bits(0b0011).unwrap();
        let (c, g) = clean_with(p, &truth, rate, q);
        let open = g.open_basis(c.pattern);
        let fill = truth + open.column(0).into_owned() * 0.08;
        let cov = Matrix3::identity() * 1e-4 + (open.column(0) * open.column(0).transpose()) * 0.0064;
        let noise = learnt(0.02f64.powi(2));
        let aided = condition_unscored(&DepthRowConfig::default(), &noise, &c, &open, &fill, &cov).unwrap();
        for i in c.pattern.measured_beams() {
            assert!(g.row(i).dot(&(aided.velocity - fill)).abs() < 1e-12, "beam {i} moved");
        }
        assert!((aided.velocity - truth).norm() < (fill - truth).norm(), "closer to the truth");
        let (before, after) = ((open.transpose() * cov * &open).trace(), (open.transpose() * aided.covariance * &open).trace());
        assert!(after < 0.9 * before, "{before} → {after}");
        assert!(aided.covariance.symmetric_eigenvalues().min() >= 0.0);
    }

    #[test]
    fn without_depth_attitude_or_learnt_noise_or_information_the_row_says_why() {
        let v = Vector3::new(1.0, 0.0, 0.0);
        let level = UnitQuaternion::identity();
        let p = Pattern::from_bits(0b0011).unwrap();
        let (mut c, g) = clean_with(p, &v, 0.0, level);
        let open = g.open_basis(c.pattern);
        let cov = Matrix3::identity() * 1e-3;
        let cfg = DepthRowConfig::default();
        let noise = learnt(1e-4);
        assert_eq!(condition_unscored(&cfg, &DepthRateNoise::default(), &c, &open, &v, &cov), Err(DepthRowUse::NotLearnt));
        assert_eq!(condition_unscored(&DepthRowConfig { enabled: false, ..cfg }, &noise, &c, &open, &v, &cov), Err(DepthRowUse::Off));
        assert_eq!(condition_unscored(&cfg, &noise, &c, &open, &(v + Vector3::z()), &cov), Err(DepthRowUse::Gated));
        // a horizontal open direction: the depth rate says nothing about it
        let horizontal = Pattern::from_bits(0b0101).unwrap();
        let (ch, _) = clean_with(horizontal, &v, 0.0, level);
        let open_h = g.open_basis(ch.pattern);
        assert_eq!(condition_unscored(&cfg, &noise, &ch, &open_h, &v, &cov), Err(DepthRowUse::Uninformative));
        c.dvl_to_ned = None;
        assert_eq!(condition_unscored(&cfg, &noise, &c, &open, &v, &cov), Err(DepthRowUse::NoAttitude));
        c.depth_rate_mps = None;
        assert_eq!(condition_unscored(&cfg, &noise, &c, &open, &v, &cov), Err(DepthRowUse::NoDepth));
    }

    #[test]
    fn the_depth_rate_noise_is_its_disagreement_with_the_solve_less_the_solve_noise() {
        let mut noise = DepthRateNoise::default();
        let v = Vector3::new(1.0, 0.1, 0.2);
        let solve_cov = Matrix3::identity() * 1e-6;
        for k in 0..200 {
            let e = if k % 2 == 0 { 0.02 } else { -0.02 };
            let (c, _) = clean_with(Pattern::ALL_MEASURED, &v, v.z + e, UnitQuaternion::identity());
            noise.observe(&c, &v, &solve_cov);
            if k + 2 < DepthRateNoise::MIN_PINGS as usize {
                assert_eq!(noise.variance_mps2(0.005), None);
            }
        }
        let r = noise.variance_mps2(0.005).unwrap();
        assert!((r - (4e-4 - 1e-6)).abs() < 1e-9, "{r}");
        assert!((noise.variance_mps2(0.05).unwrap() - 0.0025).abs() < 1e-15, "the floor");
    }
}
