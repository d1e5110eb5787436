//! The state-space base of the fills: a local-level (random-walk) Kalman
//! filter of the velocity, updated with every ping's accepted beams, whose two
//! noises are learnt online from the DVL's own clean four-beam pings.
//!
//! # The model
//! `v_k = v_{k−1} + w_k` with `Cov(w_k) = q·Δt·I` (a random walk, `q` in
//! m²/s³, the same on every axis), and each measured beam `y_i = b_i·v + ε_i`. A fill is the
//! filter's prediction at the ping conditioned on the beams the ping has: in
//! the limits it is the hold (precise beams, lively vehicle: the prediction
//! counts little) and a long average (noisy beams, steady vehicle: the
//! prediction carries the past). Its covariance is the honest growth of σ
//! through an outage, with the correlations between directions.
//!
//! # What is learnt, and how fast ([`LevelNoise`])
//! Over clean four-beam solves `u_k`, the one-period differences
//! `Δu_k = u_k − u_{k−1}` give, per axis, `E[Δu_k·Δu_{k−1}] = −r`, `r` the
//! solve's own noise variance, and the differences over about a second
//! ([`PROCESS_HORIZON_S`], `L` periods) give `E[(u_k − u_{k−L})²] = q·L·Δt + 2r`:
//! over one period the walk hides in the noise of a fast, noisy DVL, over a
//! second it shows. `q` is pooled over the axes and taken at its estimate's
//! upper one-σ limit, so that where the walk cannot be told from the noise the
//! filter leans to the present (towards the hold) instead of freezing. The
//! moments are exponentially forgetting means over [`LevelNoise::MEMORY_PAIRS`]
//! pairs, their samples clipped at 9× the scale once [`LevelNoise::MIN_PAIRS`]
//! are in (heavy tails are the screener's job), and both noises have floors.
//! A four-beam residual sees only the beam error
//! orthogonal to the velocity; the time series also sees the part common to
//! all beams, which goes into the velocity unseen: that is why `r` is learnt
//! from it and not from the residual. Until it is learnt the configured beam
//! σ (scaled by ρ) and the hold's σ stand in.
//!
//! # Limits
//! A DVL whose noise changes within seconds is followed only as fast as the
//! memory; a vehicle whose acceleration is not a random walk (a sharp turn)
//! makes the prediction lag, which `q` learnt over the last minute prices in
//! on average, not per manoeuvre.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::geometry::{BeamGeometry, BEAMS};
use crate::pattern::Pattern;

/// The smallest noise variance either moment may give, m²/s² (per axis): a
/// solve is never taken as exact.
const R_FLOOR_MPS2: f64 = 1e-10;
/// The smallest process noise, m²/s³ per axis: the velocity is never taken as constant.
const Q_FLOOR_MPS2_PER_S: f64 = 1e-8;

/// How far apart, s, the solves are whose difference measures the process
/// noise: over a second the walk's share of the difference is large enough
/// to be told from the solves' noise even on a noisy 10 Hz DVL, where the
/// one-period difference is nearly all noise.
const PROCESS_HORIZON_S: f64 = 1.0;

/// How far apart, s, the solves are whose difference measures how the
/// velocity drifts over an outage: a vehicle whose acceleration persists
/// drifts faster than a walk over seconds (the drift grows as the time
/// squared, not linearly), so a walk learnt over [`PROCESS_HORIZON_S`] would be
/// overconfident in outages longer than that. Past that age the prediction
/// grows at the larger of the two rates.
const OUTAGE_HORIZON_S: f64 = 4.0;

/// The two noises of the local-level model, learnt from clean four-beam
/// solves (module docs): the solve noise from the lag-one covariance of
/// one-period differences, the process noise from the differences over
/// [`PROCESS_HORIZON_S`] (`E[(u_k − u_{k−L})²] = q·L·Δt + 2r`).
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct LevelNoise {
    /// Recent clean four-beam solves (stamp, s; velocity, m/s), oldest first,
    /// at most [`PROCESS_HORIZON_S`] back (plus a period).
    recent: std::collections::VecDeque<(f64, Vector3<f64>)>,
    /// The last difference of two solves one period apart, m/s.
    last_delta: Option<Vector3<f64>>,
    /// Running mean of the one-period `Δu_k²` per axis, m²/s² (the scale the
    /// lag-one products are clipped at).
    mean_near_sq_mps2: Vector3<f64>,
    /// Running mean of the one-period `Δu_k·Δu_{k−1}` per axis, m²/s².
    mean_lag1_mps2: Vector3<f64>,
    /// Running mean of the horizon difference squared per axis, m²/s², and its time span, s.
    mean_far_sq_mps2: Vector3<f64>,
    /// Running mean of the squared horizon difference's square (pooled over
    /// the axes), m⁴/s⁴: the spread of the walk's estimate.
    mean_far_fourth_mps4: f64,
    mean_far_dt_s: f64,
    /// The lag, in periods, the horizon differences are taken at.
    far_lag: f64,
    /// Running mean of the [`OUTAGE_HORIZON_S`] difference squared (pooled over the axes), m²/s², and its time span, s.
    mean_outage_sq_mps2: f64,
    mean_outage_dt_s: f64,
    outage_pairs: f64,
    /// Pairs seen for each moment (memory and warm-up).
    near_pairs: f64,
    far_pairs: f64,
}

/// What [`LevelNoise`] has learnt: the solve's noise and the process noise, per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LearntNoise {
    /// Noise variance of a four-beam solve per axis, m²/s².
    pub(crate) solve_var_mps2: Vector3<f64>,
    /// Process noise per axis, m²/s³ (variance growth per second).
    pub(crate) process_mps2_per_s: Vector3<f64>,
    /// The growth per second past [`PROCESS_HORIZON_S`] since the last solve,
    /// m²/s³: at least `process_mps2_per_s`, more where the drift over
    /// [`OUTAGE_HORIZON_S`] says so.
    pub(crate) outage_process_mps2_per_s: Vector3<f64>,
}

/// One step of an exponentially forgetting mean with `n` samples seen so
/// far (memory [`LevelNoise::MEMORY_PAIRS`]); `x` clipped to `±limit` once
/// warm (a few wild solves do not carry the moments away).
fn forget(mean: &mut f64, x: f64, n: f64, limit: f64) {
    let warm = n > LevelNoise::MIN_PAIRS;
    let x = if warm { x.clamp(-limit, limit) } else { x };
    *mean += (x - *mean) / n.min(LevelNoise::MEMORY_PAIRS);
}

impl LevelNoise {
    /// Pairs before the noises count as learnt.
    pub(crate) const MIN_PAIRS: f64 = 30.0;
    /// Memory of the running means, pairs.
    pub(crate) const MEMORY_PAIRS: f64 = 600.0;

    /// Learns from a clean four-beam solve `u_mps` at `stamp` of a DVL pinging
    /// every `period_s`.
    pub(crate) fn observe(&mut self, stamp: f64, u_mps: &Vector3<f64>, period_s: f64) {
        if !u_mps.iter().all(|x| x.is_finite()) || self.recent.back().is_some_and(|(t, _)| stamp <= *t) {
            return;
        }
        let one_period = |dt: f64| dt > 0.5 * period_s && dt < 1.5 * period_s;
        match self.recent.back() {
            Some(&(t0, u0)) if one_period(stamp - t0) => {
                let delta = u_mps - u0;
                if let Some(d0) = self.last_delta {
                    self.near_pairs += 1.0;
                    for a in 0..3 {
                        let scale = 9.0 * self.mean_near_sq_mps2[a];
                        forget(&mut self.mean_lag1_mps2[a], delta[a] * d0[a], self.near_pairs, scale);
                        forget(&mut self.mean_near_sq_mps2[a], delta[a] * delta[a], self.near_pairs, scale);
                    }
                }
                self.last_delta = Some(delta);
            }
            _ => self.last_delta = None,
        }
        let lag = (PROCESS_HORIZON_S / period_s).round().max(1.0);
        let far = self.recent.iter().find(|(t, _)| ((stamp - t) / period_s - lag).abs() < 0.5).copied();
        if let Some((t_far, u_far)) = far {
            self.far_pairs += 1.0;
            let d = u_mps - u_far;
            for a in 0..3 {
                let scale = 9.0 * self.mean_far_sq_mps2[a];
                forget(&mut self.mean_far_sq_mps2[a], d[a] * d[a], self.far_pairs, scale);
            }
            let fourth = (d.map(|x| x * x)).mean().powi(2);
            forget(&mut self.mean_far_fourth_mps4, fourth, self.far_pairs, f64::INFINITY);
            forget(&mut self.mean_far_dt_s, stamp - t_far, self.far_pairs, f64::INFINITY);
            self.far_lag = lag;
        }
        let outage_lag = (OUTAGE_HORIZON_S / period_s).round().max(lag + 1.0);
        self.observe_outage_drift(stamp, u_mps, outage_lag * period_s, period_s);
        self.recent.push_back((stamp, *u_mps));
        while self.recent.front().is_some_and(|(t, _)| stamp - t > (outage_lag + 1.0) * period_s) {
            self.recent.pop_front();
        }
    }

    /// Learns the drift over `horizon_s` from `u_mps` at `stamp` and the recent solve that far back.
    fn observe_outage_drift(&mut self, stamp: f64, u_mps: &Vector3<f64>, horizon_s: f64, period_s: f64) {
        let Some(&(t_far, u_far)) = self.recent.iter().find(|(t, _)| ((stamp - t - horizon_s) / period_s).abs() < 0.5) else {
            return;
        };
        self.outage_pairs += 1.0;
        let sq = (u_mps - u_far).map(|x| x * x).mean();
        let scale = 9.0 * self.mean_outage_sq_mps2;
        forget(&mut self.mean_outage_sq_mps2, sq, self.outage_pairs, scale);
        forget(&mut self.mean_outage_dt_s, stamp - t_far, self.outage_pairs, f64::INFINITY);
    }

    /// The noises once [`LevelNoise::MIN_PAIRS`] pairs of each kind are in, with their floors.
    pub(crate) fn learnt(&self) -> Option<LearntNoise> {
        if self.near_pairs < Self::MIN_PAIRS || self.far_pairs < Self::MIN_PAIRS || self.mean_far_dt_s <= 0.0 {
            return None;
        }
        let solve_var_mps2 = (-self.mean_lag1_mps2).map(|r| r.max(R_FLOOR_MPS2));
        // pooled over the axes: one axis's difference of two noisy moments can come out at zero,
        // and a walk taken as frozen on one axis makes the prediction lag there with a tiny σ
        // its estimate's upper one-σ limit: where the walk cannot be told from the solves' noise
        // (a noisy, fast-pinging DVL) the filter leans to the present, nearer the hold, instead of
        // freezing on a walk estimated at zero. Overlapping differences share their samples: the
        // effective count is the pairs over the lag.
        let far_sq = self.mean_far_sq_mps2.mean();
        let spread = (self.mean_far_fourth_mps4 - far_sq * far_sq).max(0.0);
        let n_eff = (self.far_pairs.min(2.0 * Self::MEMORY_PAIRS) / self.far_lag.max(1.0)).max(1.0);
        let walk_mps2 = (self.mean_far_sq_mps2 - 2.0 * solve_var_mps2).mean() + (spread / n_eff).sqrt();
        let q = (walk_mps2 / self.mean_far_dt_s).max(Q_FLOOR_MPS2_PER_S);
        let drift_q = if self.outage_pairs >= Self::MIN_PAIRS && self.mean_outage_dt_s > 0.0 {
            (self.mean_outage_sq_mps2 - 2.0 * solve_var_mps2.mean()) / self.mean_outage_dt_s
        } else {
            q
        };
        Some(LearntNoise {
            solve_var_mps2,
            process_mps2_per_s: Vector3::repeat(q),
            outage_process_mps2_per_s: Vector3::repeat(q.max(drift_q)),
        })
    }

    /// Forgets everything (after a backwards jump in time).
    pub(crate) fn reset(&mut self) {
        *self = LevelNoise::default();
    }
}

/// The filter's estimate at a stamp: the velocity and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct VelocityBelief {
    /// Stamp, s.
    pub(crate) stamp: f64,
    /// Stamp of the last ping that saw every direction (three or four beams), s:
    /// the prediction's age for the outage growth.
    pub(crate) solved_stamp: f64,
    /// Velocity, m/s.
    pub(crate) velocity: Vector3<f64>,
    /// Its covariance, m²/s².
    pub(crate) covariance: Matrix3<f64>,
}

impl VelocityBelief {
    /// The belief carried to `stamp` by the random walk: its variance grows at
    /// `noise.process_mps2_per_s` up to [`PROCESS_HORIZON_S`] since the last
    /// solve, at `noise.outage_process_mps2_per_s` beyond; never back in time.
    pub(crate) fn predict(&self, stamp: f64, noise: &NoiseInUse) -> VelocityBelief {
        let (from, to) = (self.stamp - self.solved_stamp, stamp.max(self.stamp) - self.solved_stamp);
        let near_s = (to.min(PROCESS_HORIZON_S) - from).max(0.0);
        let far_s = (to - from.max(PROCESS_HORIZON_S)).max(0.0);
        let growth = noise.process_mps2_per_s * near_s + noise.outage_process_mps2_per_s * far_s;
        VelocityBelief { stamp: stamp.max(self.stamp), covariance: self.covariance + Matrix3::from_diagonal(&growth), ..*self }
    }

    /// The belief conditioned on the measured beams of `pattern` (each of
    /// variance `beam_var_mps2[i]`, independent), one beam at a time (exact
    /// for independent noises), in Joseph form (stays symmetric and positive
    /// semi-definite); itself when nothing is measured.
    pub(crate) fn condition_on_beams(
        &self,
        geometry: &BeamGeometry,
        pattern: Pattern,
        beams: &[f64; BEAMS],
        beam_var_mps2: &[f64; BEAMS],
    ) -> VelocityBelief {
        let mut b = *self;
        for i in pattern.measured_beams() {
            b = b.condition_on_row(&geometry.row(i), beams[i], beam_var_mps2[i]);
        }
        if pattern.measured_count() >= 3 {
            b.solved_stamp = b.stamp;
        }
        b
    }

    /// The belief conditioned on a velocity measurement `u_mps` with per-axis
    /// noise variance `var_mps2` (a four-beam solve), one axis at a time.
    pub(crate) fn condition_on_velocity(&self, u_mps: &Vector3<f64>, var_mps2: &Vector3<f64>) -> VelocityBelief {
        let mut b = *self;
        for a in 0..3 {
            b = b.condition_on_row(&Vector3::ith(a, 1.0), u_mps[a], var_mps2[a]);
        }
        b.solved_stamp = b.stamp;
        b
    }

    /// The Kalman update with one row `h`, its measurement `y` and noise
    /// variance `noise`, in Joseph form; itself when the innovation's variance
    /// is not positive and finite (fixed-size: it runs for every shadow fill).
    fn condition_on_row(&self, h: &Vector3<f64>, y: f64, noise: f64) -> VelocityBelief {
        let ph = self.covariance * h;
        let prior_var = h.dot(&ph);
        let innovation = y - h.dot(&self.velocity);
        let s = prior_var + noise;
        if !(s > 0.0 && s.is_finite()) {
            return *self;
        }
        let k = ph / s;
        let velocity = self.velocity + k * innovation;
        let i_kh = Matrix3::identity() - k * h.transpose();
        let p = i_kh * self.covariance * i_kh.transpose() + k * k.transpose() * noise;
        VelocityBelief { velocity, covariance: 0.5 * (p + p.transpose()), ..*self }
    }

    /// The open-direction covariance scaled by `kappa` (`open` an orthonormal
    /// basis of the open directions): `(I + (√κ − 1)Π) P (I + (√κ − 1)Π)`,
    /// `Π = open·openᵀ`, so the open block is `κ` times, the measured block
    /// unchanged, and the result stays positive semi-definite.
    pub(crate) fn scale_open(&self, open: &DMatrix<f64>, kappa: f64) -> VelocityBelief {
        if kappa == 1.0 || open.ncols() == 0 || !(kappa > 0.0 && kappa.is_finite()) {
            return *self;
        }
        let mut proj = Matrix3::zeros();
        for c in 0..open.ncols() {
            let u = Vector3::new(open[(0, c)], open[(1, c)], open[(2, c)]);
            proj += u * u.transpose();
        }
        let t = Matrix3::identity() + proj * (kappa.sqrt() - 1.0);
        let p = t * self.covariance * t;
        VelocityBelief { covariance: 0.5 * (p + p.transpose()), ..*self }
    }
}

/// The state-space base one engine keeps: the belief about the velocity after
/// the last ping, and the noises learnt so far. The engine updates it with
/// every ping it records ([`StateSpaceBase::record`]) and asks it for a fill
/// ([`StateSpaceBase::fill`]) without changing it.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct StateSpaceBase {
    belief: Option<VelocityBelief>,
    noise: LevelNoise,
}

/// The noises a fill or an update uses: learnt, or the configured stand-ins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NoiseInUse {
    /// Process noise per axis, m²/s³.
    pub(crate) process_mps2_per_s: Vector3<f64>,
    /// Process noise past [`PROCESS_HORIZON_S`] since the last solve, m²/s³ ([`LearntNoise`]).
    pub(crate) outage_process_mps2_per_s: Vector3<f64>,
    /// A four-beam solve's noise per axis, m²/s²; `None` until learnt (the
    /// beams' own variances stand in).
    pub(crate) solve_var_mps2: Option<Vector3<f64>>,
    /// Variance of one beam, m²/s², when learnt from the solve's noise.
    pub(crate) beam_var_mps2: Option<f64>,
}

/// The configured stand-ins of the learnt noises: the hold's σ per DVL period
/// for the process, and the period itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StandIns {
    /// The hold's σ per open direction after one period, m/s.
    pub(crate) hold_sigma_mps: f64,
    /// The DVL's ping period, s.
    pub(crate) period_s: f64,
}

impl StateSpaceBase {
    /// The noises in use: learnt once [`LevelNoise::MIN_PAIRS`] pairs are in,
    /// else the stand-ins; a learnt solve noise becomes a beam variance
    /// through the geometry (`3·mean(r) / tr((AᵀA)⁻¹)`, the equal beam noise
    /// that gives the solve that much noise).
    pub(crate) fn noise_in_use(&self, geometry: &BeamGeometry, stand_ins: StandIns) -> NoiseInUse {
        let stand_in_q = stand_ins.hold_sigma_mps * stand_ins.hold_sigma_mps / stand_ins.period_s;
        match self.noise.learnt() {
            None => NoiseInUse {
                process_mps2_per_s: Vector3::repeat(stand_in_q),
                outage_process_mps2_per_s: Vector3::repeat(stand_in_q),
                solve_var_mps2: None,
                beam_var_mps2: None,
            },
            Some(l) => {
                let trace = geometry.normal_matrix(Pattern::ALL_MEASURED, &[1.0; BEAMS]).try_inverse().map_or(f64::NAN, |m| m.trace());
                let beam_var = (3.0 * l.solve_var_mps2.mean() / trace).max(R_FLOOR_MPS2);
                NoiseInUse {
                    process_mps2_per_s: l.process_mps2_per_s,
                    outage_process_mps2_per_s: l.outage_process_mps2_per_s,
                    solve_var_mps2: Some(l.solve_var_mps2),
                    beam_var_mps2: beam_var.is_finite().then_some(beam_var),
                }
            }
        }
    }

    /// The fill for `ping`: the belief `from` (a roll-out's own; the base's
    /// when `None`) carried to its stamp and conditioned on its beams (each
    /// beam's variance the larger of the learnt one and its own); `None`
    /// before the first solved ping.
    pub(crate) fn fill(
        &self,
        from: Option<VelocityBelief>,
        geometry: &BeamGeometry,
        ping: &BeamPing<'_>,
        noise: &NoiseInUse,
    ) -> Option<VelocityBelief> {
        let prior = from.or(self.belief)?.predict(ping.stamp, noise);
        Some(prior.condition_on_beams(geometry, ping.pattern, ping.beams, &beam_variances(noise, ping)))
    }

    /// The shadow fills of the four-beam `ping` (had only one or two of its
    /// beams been measured): for each such pattern, by pattern bits, the
    /// belief carried to the ping's stamp and conditioned on its measured
    /// beams, as [`StateSpaceBase::fill`] would give. The prediction is made
    /// once and each one-beam posterior is reused for the pairs: ten scalar
    /// updates for the ten patterns. `None` before the first solved ping.
    pub(crate) fn shadow_fills(&self, geometry: &BeamGeometry, ping: &BeamPing<'_>, noise: &NoiseInUse) -> Option<ShadowBeliefs> {
        let prior = self.belief?.predict(ping.stamp, noise);
        let var = beam_variances(noise, ping);
        let rows: [Vector3<f64>; BEAMS] = std::array::from_fn(|i| geometry.row(i));
        let single: [VelocityBelief; BEAMS] = std::array::from_fn(|i| prior.condition_on_row(&rows[i], ping.beams[i], var[i]));
        let mut out = [None; 16];
        for i in 0..BEAMS {
            out[15 & !(1usize << i)] = Some(single[i]);
            for j in i + 1..BEAMS {
                out[15 & !((1usize << i) | (1 << j))] = Some(single[i].condition_on_row(&rows[j], ping.beams[j], var[j]));
            }
        }
        Some(ShadowBeliefs { prior, by_pattern: out })
    }

    /// Records a ping: a clean four-beam ping (`solve` its least-squares
    /// velocity) teaches the noises and updates the belief as a velocity
    /// measurement; a ping with fewer beams updates it with its beams; the
    /// first solved ping starts it.
    pub(crate) fn record(&mut self, geometry: &BeamGeometry, ping: &BeamPing<'_>, solve: Option<&Vector3<f64>>, stand_ins: StandIns) {
        if let Some(u) = solve {
            self.noise.observe(ping.stamp, u, stand_ins.period_s);
        }
        let noise = self.noise_in_use(geometry, stand_ins);
        let Some(belief) = self.belief else {
            self.belief = solve.map(|u| VelocityBelief {
                stamp: ping.stamp,
                solved_stamp: ping.stamp,
                velocity: *u,
                covariance: solve_covariance(geometry, ping),
            });
            return;
        };
        let prior = belief.predict(ping.stamp, &noise);
        self.belief = Some(match (solve, noise.solve_var_mps2) {
            (Some(u), Some(r)) => {
                // the residual sees part of the beam noise: it floors what the time series says
                let configured = solve_covariance(geometry, ping).diagonal();
                prior.condition_on_velocity(u, &r.zip_map(&configured, f64::max))
            }
            _ => prior.condition_on_beams(geometry, ping.pattern, ping.beams, &beam_variances(&noise, ping)),
        });
    }

    /// The belief after the last ping recorded (`None` before the first solved one).
    pub(crate) fn belief(&self) -> Option<VelocityBelief> {
        self.belief
    }

    /// Forgets the belief (a gap or a time reset), keeping what it learnt of
    /// the noises unless `noises_too` (a backwards jump: another recording).
    pub(crate) fn reset(&mut self, noises_too: bool) {
        self.belief = None;
        if noises_too {
            self.noise.reset();
        }
    }
}

/// The base's shadow fills of one four-beam ping ([`StateSpaceBase::shadow_fills`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShadowBeliefs {
    /// The prediction at the ping's stamp, before any beam.
    pub(crate) prior: VelocityBelief,
    /// By pattern bits: the prediction conditioned on the pattern's measured beams (one or two).
    pub(crate) by_pattern: [Option<VelocityBelief>; 16],
}

impl ShadowBeliefs {
    /// The covariance of a shadow fill's error with the error of a reference
    /// of covariance `ref_cov` made from the same ping's beams (all four, of the
    /// noise that covariance says): the fill took `K·H` of the measured beams'
    /// noise, so `C = K·H·R` with `K·H = (P⁻ − P⁺)·P⁻⁻¹`. Zero when the prior
    /// is singular.
    pub(crate) fn error_cross_covariance(&self, post: &VelocityBelief, ref_cov: &Matrix3<f64>) -> Matrix3<f64> {
        match self.prior.covariance.try_inverse() {
            Some(prior_inv) => (self.prior.covariance - post.covariance) * prior_inv * ref_cov,
            None => Matrix3::zeros(),
        }
    }
}

/// One ping's beams as the base reads them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BeamPing<'a> {
    /// Stamp, s.
    pub(crate) stamp: f64,
    /// Which beams are measured (excluded beams are not).
    pub(crate) pattern: Pattern,
    /// Beam values, m/s (only the measured ones are read).
    pub(crate) beams: &'a [f64; BEAMS],
    /// Each beam's variance, m²/s² (the message's σ or the configured one, times ρ).
    pub(crate) beam_var_mps2: &'a [f64; BEAMS],
}

/// Each beam's variance for an update: the learnt one, floored by the ping's
/// own (the configured σ times ρ: the residual sees part of the beam noise).
pub(crate) fn beam_variances(noise: &NoiseInUse, ping: &BeamPing<'_>) -> [f64; BEAMS] {
    ping.beam_var_mps2.map(|own| noise.beam_var_mps2.map_or(own, |learnt| learnt.max(own)))
}

/// The covariance of the least-squares solve of `ping`'s beams (the base's start).
fn solve_covariance(geometry: &BeamGeometry, ping: &BeamPing<'_>) -> Matrix3<f64> {
    let weights = ping.beam_var_mps2.map(|v| if v > 0.0 { 1.0 / v } else { 0.0 });
    geometry.normal_matrix(ping.pattern, &weights).try_inverse().unwrap_or_else(Matrix3::identity)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::GeometryConfig;
    use nalgebra::DVector;
    use rand::{rngs::StdRng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// Solves of a random-walk velocity (`q` per axis) seen with white noise of variance `r` per axis.
    fn walk(q: f64, r: f64, period_s: f64, n: usize, seed: u64) -> Vec<Vector3<f64>> {
        let mut rng = StdRng::seed_from_u64(seed);
        let (step, noise) = (Normal::new(0.0, (q * period_s).sqrt()).unwrap(), Normal::new(0.0, r.sqrt()).unwrap());
        let mut v = Vector3::new(1.0, 0.0, 0.0);
        (0..n)
            .map(|_| {
                v += Vector3::from_fn(|_, _| step.sample(&mut rng));
                v + Vector3::from_fn(|_, _| noise.sample(&mut rng))
            })
            .collect()
    }

    #[test]
    fn the_level_noise_finds_the_solve_noise_and_the_process_noise_of_a_random_walk() {
        // both noises show in the moments: a lively vehicle with a noisy solve, a steady one with a precise one
        for (q, r) in [(1e-2, 1e-4), (1e-4, 1e-6)] {
            let mut noise = LevelNoise::default();
            for (k, u) in walk(q, r, 0.1, 6000, 7).iter().enumerate() {
                noise.observe(k as f64 * 0.1, u, 0.1);
            }
            let learnt = noise.learnt().expect("learnt");
            let (r_hat, q_hat) = (learnt.solve_var_mps2.mean(), learnt.process_mps2_per_s.mean());
            assert!((r_hat / r - 1.0).abs() < 0.3, "r {r_hat} vs {r}");
            assert!((q_hat / q - 1.0).abs() < 0.3, "q {q_hat} vs {q}");
        }
        // noisy beams on a steady vehicle: the solve noise is found, the walk is known to be small
        let mut noise = LevelNoise::default();
        for (k, u) in walk(1e-5, 9e-4, 0.1, 6000, 3).iter().enumerate() {
            noise.observe(k as f64 * 0.1, u, 0.1);
        }
        let learnt = noise.learnt().expect("learnt");
        assert!((learnt.solve_var_mps2.mean() / 9e-4 - 1.0).abs() < 0.3, "{learnt:?}");
        assert!(learnt.process_mps2_per_s.mean() * 0.1 < 0.1 * 9e-4, "{learnt:?}");
    }

    #[test]
    fn the_level_noise_is_not_learnt_from_pings_that_are_not_one_period_apart() {
        let mut noise = LevelNoise::default();
        for k in 0..100 {
            noise.observe(k as f64 * 0.35, &Vector3::new(1.0, 0.0, 0.0), 0.1);
        }
        assert!(noise.learnt().is_none());
    }

    #[test]
    fn conditioning_on_precise_beams_keeps_the_open_directions_of_the_prediction() {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
        let truth = Vector3::new(1.0, 0.2, 0.1);
        let prior = VelocityBelief {
            stamp: 0.0,
            solved_stamp: 0.0,
            velocity: Vector3::new(0.9, 0.25, 0.1),
            covariance: Matrix3::identity() * 0.01,
        };
        let p = Pattern::from_missing(&[0, 1]);
        let post = prior.condition_on_beams(&g, p, &g.beams_from_velocity(&truth), &[1e-12; BEAMS]);
        for i in p.measured_beams() {
            assert!((g.row(i).dot(&post.velocity) - g.row(i).dot(&truth)).abs() < 1e-6, "measured beam {i}");
        }
        let open = g.open_basis(p);
        let (e_post, e_prior) = (
            open.transpose() * DVector::from_column_slice((post.velocity - truth).as_slice()),
            open.transpose() * DVector::from_column_slice((prior.velocity - truth).as_slice()),
        );
        assert!((e_post.norm() - e_prior.norm()).abs() < 1e-6, "the open direction comes from the prediction");
        let eig = post.covariance.symmetric_eigen().eigenvalues;
        assert!(eig.iter().all(|&l| l > -1e-15) && eig.max() > 0.009, "{eig}");
    }

    #[test]
    fn a_prediction_grows_by_the_process_noise_times_the_time_and_faster_past_the_horizon() {
        let noise = |q: Vector3<f64>, outage: Vector3<f64>| NoiseInUse {
            process_mps2_per_s: q,
            outage_process_mps2_per_s: outage,
            solve_var_mps2: None,
            beam_var_mps2: None,
        };
        let b = VelocityBelief { stamp: 1.0, solved_stamp: 1.0, velocity: Vector3::zeros(), covariance: Matrix3::zeros() };
        let n = noise(Vector3::new(1.0, 2.0, 3.0), Vector3::new(10.0, 20.0, 30.0));
        // within the horizon: the walk's rate
        assert_eq!(b.predict(1.5, &n).covariance, Matrix3::from_diagonal(&Vector3::new(0.5, 1.0, 1.5)));
        // 2 s after the solve: 1 s at the walk's rate, 1 s at the outage rate
        assert_eq!(b.predict(3.0, &n).covariance, Matrix3::from_diagonal(&Vector3::new(11.0, 22.0, 33.0)));
        // stepping through an outage adds up to the same
        let stepped = b.predict(1.5, &n).predict(2.5, &n).predict(3.0, &n);
        assert!((stepped.covariance - b.predict(3.0, &n).covariance).norm() < 1e-12);
        assert_eq!(b.predict(0.5, &n).covariance, Matrix3::zeros(), "never back in time");
    }

    /// A base whose belief has correlations between directions, as after a few pings.
    fn correlated_base() -> StateSpaceBase {
        let cov = Matrix3::new(4e-4, 1e-4, -5e-5, 1e-4, 2e-4, 3e-5, -5e-5, 3e-5, 1e-4);
        StateSpaceBase {
            belief: Some(VelocityBelief { stamp: 0.0, solved_stamp: 0.0, velocity: Vector3::new(1.0, 0.1, 0.0), covariance: cov }),
            noise: LevelNoise::default(),
        }
    }

    #[test]
    fn the_shadow_fills_are_the_fills_of_each_masked_pattern() {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
        let base = correlated_base();
        let beams = g.beams_from_velocity(&Vector3::new(1.02, 0.08, 0.01));
        let var = [1e-4; BEAMS];
        let full = BeamPing { stamp: 1.0, pattern: Pattern::ALL_MEASURED, beams: &beams, beam_var_mps2: &var };
        let noise = NoiseInUse {
            process_mps2_per_s: Vector3::repeat(1e-4),
            outage_process_mps2_per_s: Vector3::repeat(1e-4),
            solve_var_mps2: None,
            beam_var_mps2: None,
        };
        let shadows = base.shadow_fills(&g, &full, &noise).expect("a belief");
        for p in Pattern::partial() {
            let got = shadows.by_pattern[p.bits() as usize];
            if p.measured_count() == 3 {
                assert!(got.is_none(), "{p}");
                continue;
            }
            let want = base.fill(None, &g, &BeamPing { pattern: p, ..full }, &noise).unwrap();
            let got = got.expect("1-2 beams");
            assert!((got.velocity - want.velocity).norm() < 1e-12 && (got.covariance - want.covariance).norm() < 1e-15, "{p}");
        }
    }

    #[test]
    fn with_the_cross_covariance_taken_out_the_shadow_nees_of_a_consistent_filter_is_its_dimension() {
        // a consistent belief and beams as noisy as the reference's covariance says: the shadow
        // fill's NEES against the same ping's four-beam solve, with only R taken out, is off
        // (the fill took part of the measured beams' noise); with R − C − Cᵀ it is the dimension
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
        let p = Pattern::from_missing(&[0, 1]);
        let open = g.open_basis(p);
        // the prior's uncertainty mostly along one direction half open, half seen by beam 3
        let u = Vector3::new(open[(0, 0)], open[(1, 0)], open[(2, 0)]);
        let d = (u + g.row(2).normalize()).normalize();
        let cov = (Matrix3::identity() * 0.05 + d * d.transpose()) * 4e-4;
        let prior = VelocityBelief { stamp: 0.0, solved_stamp: 0.0, velocity: Vector3::new(1.0, 0.1, 0.0), covariance: cov };
        let base = StateSpaceBase { belief: Some(prior), noise: LevelNoise::default() };
        let sigma = 0.01;
        let var = [sigma * sigma; BEAMS];
        let ref_cov = g.normal_matrix(Pattern::ALL_MEASURED, &[1.0 / (sigma * sigma); BEAMS]).try_inverse().unwrap();
        let noise = NoiseInUse {
            process_mps2_per_s: Vector3::zeros(),
            outage_process_mps2_per_s: Vector3::zeros(),
            solve_var_mps2: None,
            beam_var_mps2: None,
        };
        let chol = prior.covariance.cholesky().unwrap().l();
        let mut rng = StdRng::seed_from_u64(11);
        let n01 = Normal::new(0.0, 1.0).unwrap();
        let (mut with_c, mut without_c, n) = (0.0, 0.0, 10_000);
        for _ in 0..n {
            let truth = prior.velocity + chol * Vector3::from_fn(|_, _| n01.sample(&mut rng));
            let mut beams = g.beams_from_velocity(&truth);
            for b in beams.iter_mut() {
                *b += sigma * n01.sample(&mut rng);
            }
            let ping = BeamPing { stamp: 0.0, pattern: Pattern::ALL_MEASURED, beams: &beams, beam_var_mps2: &var };
            let shadows = base.shadow_fills(&g, &ping, &noise).unwrap();
            let post = shadows.by_pattern[p.bits() as usize].unwrap();
            let err = post.velocity - g.solve_all(&beams);
            let c = shadows.error_cross_covariance(&post, &ref_cov);
            with_c += crate::consistency::open_nees_debiased(&open, &err, &post.covariance, &(ref_cov - c - c.transpose())).0;
            without_c += crate::consistency::open_nees_debiased(&open, &err, &post.covariance, &ref_cov).0;
        }
        let (with_c, without_c) = (with_c / n as f64, without_c / n as f64);
        assert!((with_c - 1.0).abs() < 0.1, "with C: {with_c}");
        assert!((without_c - 1.0).abs() > 0.5, "without C: {without_c} (the correlation is what this pins)");
    }
}
