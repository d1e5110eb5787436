//! The model pass of a fill: the model's input, the pass memo, and the
//! pairing of two passes of one model in one weight sweep.

use std::sync::Arc;

use nalgebra::Vector3;

use super::{rate_matches, Estimator};
use crate::geometry::BEAMS;
use crate::model::features::{build_features, CurrentStep};
use crate::model::GapModel;
use crate::outcome::Fallback;
use crate::sample::CleanSample;
use crate::window::{Window, WindowSample};

/// What a model pass of a fill starts from besides the window and the sample.
#[derive(Debug, Clone, Copy)]
pub(super) struct PassStart {
    /// The velocity the model corrects (the solve or the hold track), m/s.
    pub(super) velocity_mps: Vector3<f64>,
    /// Outage age of the sample, s (0 with ≥ 3 beams; not finite counts as 0).
    pub(super) age_s: f64,
    /// Clamp an input outside the training envelope into it (else refuse it).
    pub(super) clamp: bool,
}

/// One of the two fills [`Estimator::pair_passes`] pairs: the window it fills
/// against and its outage age.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairedFill<'a> {
    /// The window the fill reads.
    pub(crate) window: &'a Window,
    /// Outage age of the fill, s.
    pub(crate) age_s: f64,
}

impl Estimator {
    /// Builds the model input and runs it: `Ok(clamped)` when it ran (with
    /// `start.clamp`, an input outside the training envelope is clamped into it and
    /// `clamped` says so); `Err(OutOfEnvelope)` for such an input without
    /// `clamp`, `Err(ModelFailed)` when the pass failed or gave a non-finite output.
    pub(super) fn run_model(
        &mut self,
        model: &GapModel,
        w: &Window,
        c: &CleanSample,
        start: PassStart,
        out: &mut [f64; 3],
    ) -> Result<bool, Fallback> {
        let clamped = self.model_input(model, w, c, start)?;
        let ok = match self.memo.get(c.pattern, &self.seq) {
            Some((ok, kept)) => {
                *out = kept;
                ok
            }
            None => {
                let ok = model.predict(&self.seq, &mut self.scratch, out).is_ok() && out.iter().all(|x| x.is_finite());
                self.memo.put(c.pattern, &self.seq, ok, out);
                ok
            }
        };
        if ok {
            Ok(clamped)
        } else {
            Err(Fallback::ModelFailed)
        }
    }

    /// The model input of [`Estimator::run_model`] into `self.seq`:
    /// `Ok(clamped)`, or `Err(OutOfEnvelope)` for an input outside the
    /// envelope without `start.clamp`.
    fn model_input(&mut self, model: &GapModel, w: &Window, c: &CleanSample, start: PassStart) -> Result<bool, Fallback> {
        let age = start.age_s;
        let current = CurrentStep {
            velocity: start.velocity_mps,
            altitude: c.altitude.or_else(|| w.last().and_then(|l| l.altitude)),
            depth: c.depth.or_else(|| w.last().and_then(|l| l.depth)),
            filled_fraction: c.pattern.missing_count() as f64 / BEAMS as f64,
            outage_age_s: if age.is_finite() { age } else { 0.0 },
        };
        build_features(&model.meta, w.entries(), &current, &mut self.seq);
        let clamped = !model.in_envelope(&self.seq);
        if clamped {
            if !start.clamp {
                return Err(Fallback::OutOfEnvelope);
            }
            model.clamp_to_envelope(&mut self.seq);
        }
        Ok(clamped)
    }

    /// Where an open fill's model pass starts: `model` (the bank's for `c`'s
    /// pattern) when it can run against `w`, and the hold track it corrects
    /// (the hold over the window's hold track from `last`, plain or adaptive as
    /// the model's `hold_base` says); else why not (`NoModel`, `Warmup`,
    /// `RateMismatch`).
    pub(super) fn model_start(
        &mut self,
        c: &CleanSample,
        w: &Window,
        last: &WindowSample,
        model: Option<Arc<GapModel>>,
    ) -> Result<(Arc<GapModel>, Vector3<f64>), Fallback> {
        let model = match model {
            None => return Err(Fallback::NoModel),
            Some(_) if !w.is_full() => return Err(Fallback::Warmup),
            Some(model) if !rate_matches(w, model.meta.sample_period_s) => return Err(Fallback::RateMismatch),
            Some(model) => model,
        };
        let v_track = self.held(c, w, |e| e.hold_track, last.hold_track, model.meta.hold_base);
        Ok((model, v_track))
    }

    /// The model pass the default method's open fill (1–2 beams) of `c` at
    /// outage age `age` against `w` would ask for: its model, input in
    /// `self.seq`; `None` where that fill runs no pass (the path of
    /// [`Estimator::fill`] → `open_fill` → `model_fill`: withheld, no model,
    /// warm-up, rate mismatch).
    fn open_model_input(&mut self, c: &CleanSample, age: f64, w: &Window) -> Option<Arc<GapModel>> {
        if !(1..=2).contains(&c.pattern.measured_count()) || age > self.config.max_outage_s {
            return None;
        }
        let last = w.last()?;
        let (model, v_track) = self.model_start(c, w, last, self.bank.get(c.pattern)).ok()?;
        self.model_input(&model, w, c, PassStart { velocity_mps: v_track, age_s: age, clamp: true }).ok()?;
        Some(model)
    }

    /// Runs, in one sweep over the weights ([`GapModel::predict_pair`]), the
    /// model passes of two default-method fills of `c` (`first` and `second`,
    /// each against its window at its age) and keeps both in the pass memo,
    /// so the two fills that follow find their outputs there (the same bits as
    /// their own passes). Nothing when either fill would run no pass or
    /// either input is kept already, and where pairs do not pay off on this
    /// CPU ([`crate::model::Isa::pairs_pay_off`]). The calibration pairs a pattern's shadow
    /// fill with its roll-out's step on a full ping.
    pub(crate) fn pair_passes(&mut self, c: &CleanSample, first: PairedFill<'_>, second: PairedFill<'_>) {
        if !(self.pairing && self.memo.reuses()) {
            return;
        }
        let Some(model) = self.open_model_input(c, first.age_s, first.window) else { return };
        std::mem::swap(&mut self.seq, &mut self.pair_seq);
        let second_model = self.open_model_input(c, second.age_s, second.window);
        let (a, b) = (&self.pair_seq, &self.seq);
        if second_model.is_none() || self.memo.holds(c.pattern, a) || self.memo.holds(c.pattern, b) || a == b {
            return;
        }
        let (mut out_a, mut out_b) = ([0.0; 3], [0.0; 3]);
        let ran = model.predict_pair([a, b], &mut self.pair_scratch, [&mut out_a, &mut out_b]).is_ok();
        let finite = |o: &[f64; 3]| o.iter().all(|x| x.is_finite());
        self.memo.put_paired(c.pattern, a, ran && finite(&out_a), &out_a);
        self.memo.put_paired(c.pattern, b, ran && finite(&out_b), &out_b);
    }
}
