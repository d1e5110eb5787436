//! The fill maths: one validated sample plus a window and a [`FillPlan`] in,
//! one [`Estimate`] out. No history of its own: it reads the window and never
//! changes it (its mutable parts are the model pass's buffers and pass memo).
//!
//! * **4 beams**: weighted least squares, `Σ = ρ·(AᵀWA)⁻¹`, `W = diag(1/σ²)`.
//! * **3 beams**: the exact three-beam solution; the missing beam is its
//!   projection, plus the 1-missing model's residual when one runs.
//! * **1–2 beams**: the physics hold `v_h = v_ref + A_m⁺(y_m − A_m v_ref)` (the
//!   measured beams exact), corrected by the model along the open directions
//!   `N`; `Σ = (A_mᵀ W_m A_m / ρ + N (κ·C)⁻¹ Nᵀ)⁻¹`, `C` the model's
//!   calibrated error covariance times its outage growth (or, for the hold,
//!   `hold_sigma² · age/period · I`).
//! * **0 beams**, an outage older than `max_outage_s`, no history for a hold,
//!   a velocity over `max_speed_mps`: withheld, with the reason.
//!
//! `κ` (open directions) and `ρ` (measured beams) come from the plan: the
//! calibrator's ([`crate::calibration`]) for published fills, 1 for shadow fills.

use std::sync::Arc;

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::config::EngineConfig;
use crate::geometry::{BeamGeometry, BEAMS};
use crate::model::{GapModel, HoldBase, Isa, ModelBank, PassCounts, PassMemo, Scratch};
use crate::outcome::{Estimate, Fallback, Fill, Method, Withheld};
use crate::pattern::Pattern;
use crate::sample::CleanSample;
use crate::state_space::{StateSpaceBase, VelocityBelief};
use crate::vertical::DepthAid;
use crate::window::{BeamSource, Window, WindowSample};

mod model_pass;
mod state_space_fill;

pub(crate) use model_pass::PairedFill;
use model_pass::PassStart;

/// Tolerated relative mismatch between a model's sample period and the DVL's
/// (configured at load, measured at run time): ±50 %.
pub const PERIOD_TOLERANCE: f64 = 0.5;

/// Where a 1–2-beam hold starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum HoldStart {
    /// The last published velocity (the plain and adaptive holds).
    LastVelocity,
    /// The window's hold track: the outage guard, so a guarded outage does not
    /// inherit the drift of the method it replaces mid-outage.
    HoldTrack,
}

/// How to fill one sample: the method and the covariance factors. The
/// calibrator plans published fills; shadow fills use [`FillPlan::fixed`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FillPlan {
    /// The fill method.
    pub(crate) method: Method,
    /// κ: factor on the open directions' covariance (1 = the trained calibration).
    pub(crate) open_cov_scale: f64,
    /// ρ: factor on the measured beams' variance (1 = the configured σ).
    pub(crate) beam_var_scale: f64,
    /// Where a 1–2-beam hold starts.
    pub(crate) hold_start: HoldStart,
    /// The belief a `state_space` fill starts from: a roll-out's own (its
    /// outage replayed on pings the base has seen whole); `None` = the base's.
    pub(crate) belief: Option<VelocityBelief>,
}

impl FillPlan {
    /// `method` with the static calibration (κ = ρ = 1), held from the last velocity.
    pub(crate) fn fixed(method: Method) -> Self {
        FillPlan { method, open_cov_scale: 1.0, beam_var_scale: 1.0, hold_start: HoldStart::LastVelocity, belief: None }
    }

    /// `method` with the open directions' covariance scaled by `kappa`.
    pub(crate) fn scaled(method: Method, kappa: f64) -> Self {
        FillPlan { open_cov_scale: kappa, ..FillPlan::fixed(method) }
    }
}

/// The open-direction fill of a 1–2-beam sample while it is being built.
struct OpenFill {
    v: Vector3<f64>,
    c_open: DMatrix<f64>,
    fill: Fill,
    fallback: Option<Fallback>,
    model_id: Option<String>,
    /// The hold track the model read, when it ran.
    track: Option<Vector3<f64>>,
    /// The model ran on its input clamped into the envelope.
    clamped: bool,
}

/// The four beams of an estimate as the fill completes them, each with where
/// it came from.
#[derive(Debug, Clone, Copy)]
struct CompletedBeams {
    /// Along-beam velocity of each beam, m/s (NaN while lost).
    beams_mps: [f64; BEAMS],
    /// Where each beam's value came from: measured, filled, or lost.
    source: [BeamSource; BEAMS],
}

/// The measured beams of `c` (the others NaN and lost): where every estimate starts.
fn measured_only(c: &CleanSample) -> CompletedBeams {
    let mut beams_mps = [f64::NAN; BEAMS];
    let mut source = [BeamSource::Lost; BEAMS];
    for i in c.pattern.measured_beams() {
        beams_mps[i] = c.beams[i];
        source[i] = BeamSource::Measured;
    }
    CompletedBeams { beams_mps, source }
}

/// An estimate without a velocity.
fn withheld(why: Withheld, completed: CompletedBeams) -> Estimate {
    Estimate {
        velocity: Err(why),
        covariance: None,
        beams: completed.beams_mps,
        source: completed.source,
        fill: None,
        fallback: None,
        model_id: None,
        envelope_clamped: false,
        hold_track: None,
        measured_beam_var_mps2: None,
    }
}

/// `N C⁻¹ Nᵀ`: the information `c_open` (k × k, in the open directions `open`,
/// 3 × k) puts on the velocity; `None` when `c_open` is singular. Fixed-size
/// for k ≤ 3 (it runs on every fill), the same arithmetic as the dynamic form.
fn open_information(open: &DMatrix<f64>, c_open: &DMatrix<f64>) -> Option<Matrix3<f64>> {
    macro_rules! fixed {
        ($k:literal) => {{
            let o = nalgebra::SMatrix::<f64, 3, $k>::from_fn(|r, cc| open[(r, cc)]);
            let co = nalgebra::SMatrix::<f64, $k, $k>::from_fn(|r, cc| c_open[(r, cc)]);
            co.try_inverse().map(|ci| o * ci * o.transpose())
        }};
    }
    match (open.ncols(), c_open.shape()) {
        (1, (1, 1)) => fixed!(1),
        (2, (2, 2)) => fixed!(2),
        (3, (3, 3)) => fixed!(3),
        _ => c_open.clone().try_inverse().map(|ci| {
            let n = open * ci * open.transpose();
            Matrix3::from_fn(|r, cc| n[(r, cc)])
        }),
    }
}

/// True when the period measured from `w`'s stamps (or, before two pings,
/// nothing yet) is within [`PERIOD_TOLERANCE`] of `model_period_s`.
fn rate_matches(w: &Window, model_period_s: f64) -> bool {
    w.median_interval().is_none_or(|dt| (dt / model_period_s - 1.0).abs() <= PERIOD_TOLERANCE)
}

/// What window `w` records next of a sample `c` estimated as `est`
/// (velocity `v`) at outage age `age`; altitude and depth carry over from
/// `w`'s last sample when `c` has none.
pub(crate) fn window_entry(c: &CleanSample, est: &Estimate, v: Vector3<f64>, age: f64, w: &Window) -> WindowSample {
    let last = w.last();
    WindowSample {
        stamp: c.stamp,
        beams: est.beams,
        source: est.source,
        altitude: c.altitude.or_else(|| last.and_then(|l| l.altitude)),
        depth: c.depth.or_else(|| last.and_then(|l| l.depth)),
        velocity: v,
        hold_track: est.hold_track.unwrap_or(v),
        outage_age_s: if age.is_finite() { age } else { 0.0 },
    }
}

/// The fill maths with what it needs at hand: configuration, geometry, the
/// model bank, the open-direction bases per pattern, and the model pass's
/// buffers and [`PassMemo`]. No history but the `state_space` method's base:
/// [`Estimator::fill`] reads a window and never changes it.
#[derive(Debug, Clone)]
pub(crate) struct Estimator {
    config: EngineConfig,
    geometry: BeamGeometry,
    bank: ModelBank,
    /// Orthonormal basis of each pattern's open directions, by pattern bits.
    open_bases: Vec<DMatrix<f64>>,
    scratch: Scratch,
    seq: Vec<f32>,
    /// The second input and buffers of a paired pass ([`Estimator::pair_passes`]).
    pair_seq: Vec<f32>,
    pair_scratch: [Scratch; 2],
    /// Whether [`Estimator::pair_passes`] pairs (default: where it pays off, [`Isa::pairs_pay_off`]).
    pairing: bool,
    /// The last pass of each pattern's model with its input: a repeated pass
    /// (a roll-out's first step, a mirror of the engine's own fill) is answered
    /// from it with the same bits.
    memo: PassMemo,
    /// Reused buffer for the window track of the adaptive reference.
    track: Vec<Vector3<f64>>,
    /// The `state_space` method's belief and learnt noises: the one history
    /// the estimator keeps (read and taught only with that method).
    base: StateSpaceBase,
    /// What the depth-rate row has learnt ([`crate::vertical`]).
    depth_aid: DepthAid,
}

impl Estimator {
    /// An estimator for a checked `config` and its `geometry`.
    pub(crate) fn new(config: EngineConfig, geometry: BeamGeometry, bank: ModelBank) -> Self {
        let open_bases = (0u8..16).map(|b| geometry.open_basis(Pattern::from_bits(b).unwrap_or(Pattern::ALL_MEASURED))).collect();
        Estimator {
            config,
            geometry,
            bank,
            open_bases,
            scratch: Scratch::default(),
            seq: Vec::with_capacity(64),
            pair_seq: Vec::with_capacity(64),
            pair_scratch: Default::default(),
            pairing: Isa::best().pairs_pay_off(),
            memo: PassMemo::default(),
            track: Vec::with_capacity(16),
            base: StateSpaceBase::default(),
            depth_aid: DepthAid::default(),
        }
    }

    /// What the depth-rate row has learnt.
    pub(crate) fn depth_aid(&self) -> &DepthAid {
        &self.depth_aid
    }

    /// What the depth-rate row has learnt, to teach it.
    pub(crate) fn depth_aid_mut(&mut self) -> &mut DepthAid {
        &mut self.depth_aid
    }

    /// The configuration in force.
    pub(crate) fn config(&self) -> &EngineConfig {
        &self.config
    }

    /// The beam geometry.
    pub(crate) fn geometry(&self) -> &BeamGeometry {
        &self.geometry
    }

    /// The model bank.
    pub(crate) fn bank(&self) -> &ModelBank {
        &self.bank
    }

    /// Model passes run and answered from the memo.
    pub(crate) fn pass_counts(&self) -> PassCounts {
        self.memo.counts()
    }

    /// Turns the pairing of passes on or off ([`Estimator::pair_passes`]).
    pub(crate) fn set_pass_pairing(&mut self, on: bool) {
        self.pairing = on;
    }

    /// Turns the reuse of repeated model passes on or off.
    pub(crate) fn set_pass_reuse(&mut self, on: bool) {
        self.memo.set_reuse(on);
    }

    /// Orthonormal basis of the open directions of a pattern.
    pub(crate) fn open_basis(&self, p: Pattern) -> &DMatrix<f64> {
        &self.open_bases[p.bits() as usize]
    }

    /// Validates a raw sample with the configured limits ([`CleanSample::from_sample`]).
    pub(crate) fn clean(&self, s: &crate::sample::DvlSample) -> Result<CleanSample, crate::error::EngineError> {
        CleanSample::from_sample(s, self.config.max_beam_mps, self.config.beam_sigma_mps)
    }

    /// Fills `c` at outage age `age` (s, 0 with ≥ 3 beams) against window `w`
    /// as `plan` says.
    pub(crate) fn fill(&mut self, c: &CleanSample, age: f64, w: &Window, plan: &FillPlan) -> Estimate {
        let m = c.pattern.measured_count();
        let measured = measured_only(c);
        if m == 0 {
            return withheld(Withheld::NoBeams, measured);
        }
        // Baselines fill beams and solve all four with plain least squares.
        if matches!(plan.method, Method::Average | Method::VirtualBeam) && m < 4 {
            return self.baseline_fill(c, age, w, measured, plan);
        }
        if m >= 3 {
            return self.solved_fill(c, w, measured, plan);
        }
        if plan.method == Method::StateSpace {
            return self.state_space_fill(c, age, measured, plan);
        }
        // 1–2 measured beams: physics hold, optionally corrected by the model.
        let Some(last) = w.last() else {
            return withheld(Withheld::NoHistory, measured);
        };
        if age > self.config.max_outage_s {
            return withheld(Withheld::OutageTooLong, measured);
        }
        if plan.hold_start == HoldStart::HoldTrack {
            let held = WindowSample { velocity: last.hold_track, ..last.clone() };
            return self.open_fill(c, age, w, &held, measured, plan);
        }
        self.open_fill(c, age, w, last, measured, plan)
    }

    /// `average` / `virtual_beam`: missing beams from the window (mean, or the
    /// previous velocity's projection), then the plain four-beam solve.
    fn baseline_fill(&self, c: &CleanSample, age: f64, w: &Window, measured: CompletedBeams, plan: &FillPlan) -> Estimate {
        let p = c.pattern;
        let Some(last) = w.last() else {
            if p.measured_count() >= 3 {
                return self.solved(c, measured, plan.beam_var_scale);
            }
            return withheld(Withheld::NoHistory, measured);
        };
        if p.measured_count() < 3 && age > self.config.max_outage_s {
            return withheld(Withheld::OutageTooLong, measured);
        }
        let mut source = measured.source;
        let mut filled = c.beams;
        for i in p.missing_beams() {
            filled[i] = match plan.method {
                Method::Average => {
                    let (s, n) = w.entries().fold((0.0, 0usize), |(s, n), e| (s + e.beams[i], n + 1));
                    if n > 0 {
                        s / n as f64
                    } else {
                        last.beams[i]
                    }
                }
                _ => self.geometry.row(i).dot(&last.velocity),
            };
            source[i] = BeamSource::Filled;
        }
        let v = self.geometry.solve_all(&filled);
        let fill = if plan.method == Method::Average { Fill::Average } else { Fill::VirtualBeam };
        self.finish(v, None, CompletedBeams { beams_mps: filled, source }, Some(fill))
    }

    /// Three or four beams: the least-squares solve; with one beam missing the
    /// model (when there is one and the window is full) adds its
    /// error-velocity residual to the completed beam.
    fn solved_fill(&mut self, c: &CleanSample, w: &Window, measured: CompletedBeams, plan: &FillPlan) -> Estimate {
        let p = c.pattern;
        let mut est = self.solved(c, measured, plan.beam_var_scale);
        if p.measured_count() == 3 && plan.method == Method::Model && w.is_full() {
            if let (Ok(v), Some(model)) = (est.velocity, self.bank.get(p)) {
                if !rate_matches(w, model.meta.sample_period_s) {
                    est.fallback = Some(Fallback::RateMismatch);
                    return est;
                }
                let mut out = [0.0; 3];
                match self.run_model(&model, w, c, PassStart { velocity_mps: v, age_s: 0.0, clamp: false }, &mut out) {
                    Ok(_) => {
                        if let Some(i) = p.missing_beams().next() {
                            est.beams[i] += out[0];
                        }
                        est.model_id = Some(model.id());
                    }
                    // the three-beam solution stands; the completed beam is its projection
                    Err(why) => est.fallback = Some(why),
                }
            }
        }
        est
    }

    /// One or two beams: the (adaptive) hold from `last` minimally corrected
    /// to the measured beams, corrected by the model where it runs; covariance
    /// from the measured beams plus the open directions' uncertainty.
    fn open_fill(
        &mut self,
        c: &CleanSample,
        age: f64,
        w: &Window,
        last: &WindowSample,
        measured: CompletedBeams,
        plan: &FillPlan,
    ) -> Estimate {
        let p = c.pattern;
        // the hold (and the model's fallback): adaptive for `adaptive_hold`, and for
        // `model` the base its model corrects (the adaptive hold without a model)
        let model = if plan.method == Method::Model { self.bank.get(p) } else { None };
        let base = match plan.method {
            Method::AdaptiveHold => HoldBase::AdaptiveHold,
            Method::Model => model.as_ref().map_or(HoldBase::AdaptiveHold, |m| m.meta.hold_base),
            _ => HoldBase::Hold,
        };
        let v_hold = self.held(c, w, |e| e.velocity, last.velocity, base);
        let k = 3 - p.measured_count();
        let age_periods = (age / self.config.sample_period_s).max(1.0);
        let hold_open = DMatrix::identity(k, k) * (self.config.hold_sigma_mps.powi(2) * age_periods);
        let mut fill =
            OpenFill { v: v_hold, c_open: hold_open, fill: Fill::Hold, fallback: None, model_id: None, track: None, clamped: false };
        if plan.method == Method::Model {
            self.model_fill(c, age, w, last, model, &mut fill);
        }
        let mut completed = measured;
        for i in p.missing_beams() {
            completed.beams_mps[i] = self.geometry.row(i).dot(&fill.v);
            completed.source[i] = BeamSource::Filled;
        }
        let cov = self.open_covariance(c, &(fill.c_open * plan.open_cov_scale), plan.beam_var_scale);
        let mut est = self.finish(fill.v, cov, completed, Some(fill.fill));
        est.fallback = fill.fallback;
        est.model_id = fill.model_id;
        est.hold_track = Some(fill.track.unwrap_or(fill.v));
        est.envelope_clamped = fill.clamped;
        est
    }

    /// Replaces the hold in `fill` by the model's correction of the hold track
    /// (the hold over the window's hold track, never fed by model outputs; plain
    /// or adaptive as the model's `hold_base` says), or records why the hold
    /// stays; `model` is the bank's model for `c`'s pattern.
    fn model_fill(
        &mut self,
        c: &CleanSample,
        age: f64,
        w: &Window,
        last: &WindowSample,
        model: Option<Arc<GapModel>>,
        fill: &mut OpenFill,
    ) {
        let (model, v_track) = match self.model_start(c, w, last, model) {
            Ok(start) => start,
            Err(why) => return fill.fallback = Some(why),
        };
        let mut out = [0.0; 3];
        // outside the envelope the input is clamped into it (the correction saturates)
        let clamped = match self.run_model(&model, w, c, PassStart { velocity_mps: v_track, age_s: age, clamp: true }, &mut out) {
            Ok(clamped) => clamped,
            Err(why) => return fill.fallback = Some(why),
        };
        let open = &self.open_bases[c.pattern.bits() as usize];
        let mut v = v_track;
        for j in 0..open.ncols() {
            for r in 0..3 {
                v[r] += open[(r, j)] * out[j];
            }
        }
        fill.v = v;
        // the model's calibration holds inside its envelope; on a clamped input the hold's covariance stays
        if !clamped {
            fill.c_open = &model.error_covariance * model.meta.outage_scale_at(age.max(self.config.sample_period_s));
        }
        fill.fill = Fill::Model;
        fill.model_id = Some(model.id());
        fill.track = Some(v_track);
        fill.clamped = clamped;
    }

    /// Σ = (A_mᵀ W_m A_m / ρ + N C⁻¹ Nᵀ)⁻¹: the measured beams' information
    /// (variance scaled by `beam_var_scale` = ρ) plus the open directions `N`
    /// with covariance `c_open`.
    fn open_covariance(&self, c: &CleanSample, c_open: &DMatrix<f64>, beam_var_scale: f64) -> Option<Matrix3<f64>> {
        let open = &self.open_bases[c.pattern.bits() as usize];
        let info_m = self.geometry.normal_matrix(c.pattern, &c.weights) / beam_var_scale;
        open_information(open, c_open).and_then(|n_ci_nt| {
            let mut info = info_m;
            for r in 0..3 {
                for cc in 0..3 {
                    info[(r, cc)] += n_ci_nt[(r, cc)];
                }
            }
            info.try_inverse()
        })
    }

    /// An estimate of velocity `v` (withheld as implausible when not finite or
    /// faster than `max_speed_mps`).
    fn finish(&self, v: Vector3<f64>, covariance: Option<Matrix3<f64>>, completed: CompletedBeams, fill: Option<Fill>) -> Estimate {
        let ok = v.iter().all(|x| x.is_finite()) && v.norm() <= self.config.max_speed_mps;
        Estimate {
            velocity: if ok { Ok(v) } else { Err(Withheld::Implausible) },
            covariance,
            beams: completed.beams_mps,
            source: completed.source,
            fill,
            fallback: None,
            model_id: None,
            envelope_clamped: false,
            hold_track: None,
            measured_beam_var_mps2: None,
        }
    }

    /// The least-squares solve of the measured beams (≥ 3), the missing beam
    /// completed as its projection; covariance with the beam variance × `beam_var_scale`.
    fn solved(&self, c: &CleanSample, measured: CompletedBeams, beam_var_scale: f64) -> Estimate {
        let p = c.pattern;
        let v = self.geometry.solve(p, &c.beams, &c.weights).unwrap_or_else(Vector3::zeros);
        let cov = self.geometry.normal_matrix(p, &c.weights).try_inverse().map(|m| m * beam_var_scale);
        let mut completed = measured;
        for i in p.missing_beams() {
            completed.beams_mps[i] = self.geometry.row(i).dot(&v);
            completed.source[i] = BeamSource::Filled;
        }
        self.finish(v, cov, completed, Some(Fill::Measured))
    }

    /// The hold `base` for `c` ([`HoldBase::hold`]) from `last_v`, the adaptive
    /// one over the window's `pick` values, minimally corrected to the measured beams.
    fn held(
        &mut self,
        c: &CleanSample,
        w: &Window,
        pick: fn(&WindowSample) -> Vector3<f64>,
        last_v: Vector3<f64>,
        base: HoldBase,
    ) -> Vector3<f64> {
        self.track.clear();
        if base.is_adaptive() {
            // the plain hold reads no track
            self.track.extend(w.entries().map(pick));
        }
        base.hold(&self.geometry, c.pattern, &c.beams, &self.track, &last_v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::StdRng, Rng, SeedableRng};

    #[test]
    fn the_fixed_size_open_information_equals_the_dynamic_product_bit_for_bit() {
        let mut rng = StdRng::seed_from_u64(9);
        for case in 0..3000 {
            let k = 1 + case % 3;
            let open = DMatrix::from_fn(3, k, |_, _| rng.gen_range(-1.0..1.0));
            let a = DMatrix::from_fn(k, k, |_, _| rng.gen_range(-1.0..1.0));
            let c_open = &a * a.transpose() + DMatrix::identity(k, k) * 1e-3;
            let fixed = open_information(&open, &c_open).expect("positive definite");
            let dynamic = &open * c_open.clone().try_inverse().expect("positive definite") * open.transpose();
            let bits = |m: &[f64]| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(fixed.as_slice()), bits(dynamic.as_slice()), "k {k}");
        }
        assert!(open_information(&DMatrix::from_element(3, 1, 1.0), &DMatrix::zeros(1, 1)).is_none());
    }
}
