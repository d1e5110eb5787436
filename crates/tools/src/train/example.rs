//! One training example: the window of past samples (optionally filled by a
//! hold roll-out or history dropout) turned into the model's input sequence,
//! with its target and the hold velocities it is scored against. Kept apart
//! so that the engine parity of the features can be tested in one place.

use nalgebra::{DMatrix, Vector3};

use crate::data::Record;
use dvl_gapfill_core::adaptive;
use dvl_gapfill_core::model::features::{build_features, CurrentStep};
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::model::{ModelMeta, TargetKind};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_core::window::{BeamSource, WindowSample};

#[cfg(doc)]
use super::TrainOptions;

/// One training/validation example.
pub(super) struct Example {
    pub(super) seq: Vec<f32>,
    pub(super) target: Vec<f64>,
    /// The model's base hold ([`ModelMeta::hold_base`]): the output corrects it.
    pub(super) v_hold: Vector3<f64>,
    /// The plain hold's velocity (from the previous velocity, measured beams exact).
    pub(super) v_plain: Vector3<f64>,
    /// The adaptive hold's velocity (the three-beam solution for one missing beam).
    pub(super) v_adaptive: Vector3<f64>,
    pub(super) v_true: Vector3<f64>,
}

/// Builds the example for row `k` of `seg` (needs `k ≥ window`), with the last
/// `filled` history samples replaced by a hold roll-out of pattern `p`, and
/// the history slots in `holes` (index, pattern) filled by a one-ping adaptive
/// hold of that pattern (history dropout, [`TrainOptions::history_dropout`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn example(
    seg: &[Record],
    k: usize,
    p: Pattern,
    filled: usize,
    holes: &[(usize, Pattern)],
    g: &BeamGeometry,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    period: f64,
) -> Example {
    let w = meta.window_len;
    let mut hist: Vec<WindowSample> = (k - w..k).map(|t| seg[t].window_sample(t as f64 * period)).collect();
    let mut prev = seg[k - 1].velocity;
    if filled > 0 {
        // the hold track of an outage that started `filled` samples before row k,
        // each step started from the adaptive reference over the track, as in the engine
        prev = seg[k - filled - 1].velocity;
        let mut track: Vec<Vector3<f64>> = seg[(k - filled).saturating_sub(w)..k - filled].iter().map(|r| r.velocity).collect();
        for t in k - filled..k {
            let v = meta.hold_base.hold(g, p, &seg[t].beams, &track, &prev);
            if track.len() >= w {
                track.remove(0);
            }
            track.push(v);
            if t + w >= k {
                let slot = &mut hist[t + w - k];
                for i in p.missing_beams() {
                    slot.beams[i] = g.row(i).dot(&v);
                    slot.source[i] = BeamSource::Filled;
                }
                slot.velocity = v;
                slot.hold_track = v;
                slot.outage_age_s = (t + filled + 1 - k) as f64 * period;
            }
            prev = v;
        }
    }
    for &(j, q) in holes {
        let t = k - w + j;
        // the first row of a segment has no predecessor: its hold starts from itself
        let last = if j > 0 { hist[j - 1].velocity } else { seg[t.saturating_sub(1)].velocity };
        let track: Vec<Vector3<f64>> = hist[..j].iter().map(|e| e.hold_track).collect();
        let v = adaptive::hold(g, q, &seg[t].beams, &track, &last);
        let slot = &mut hist[j];
        for i in q.missing_beams() {
            slot.beams[i] = g.row(i).dot(&v);
            slot.source[i] = BeamSource::Filled;
        }
        slot.velocity = v;
        slot.hold_track = v;
        if j + 1 == w {
            prev = v;
        }
    }
    let cur = &seg[k];
    let (v_now, v_adaptive, target) = match meta.target {
        TargetKind::OpenVelocity => {
            // the engine's model track: the model's base hold over the window's hold track
            let track: Vec<Vector3<f64>> = hist.iter().map(|e| e.hold_track).collect();
            let vh = meta.hold_base.hold(g, p, &cur.beams, &track, &prev);
            let va = adaptive::hold(g, p, &cur.beams, &track, &prev);
            let d = open.transpose() * (cur.velocity - vh);
            (vh, va, d.iter().copied().collect())
        }
        TargetKind::BeamResidual => {
            let vx = g.solve(p, &cur.beams, &[1.0; BEAMS]).unwrap_or(prev);
            let i = p.missing_beams().next().unwrap_or(0);
            (vx, vx, vec![cur.beams[i] - g.row(i).dot(&vx)])
        }
    };
    let mut seq = Vec::new();
    build_features(
        meta,
        hist.iter(),
        &CurrentStep {
            velocity: v_now,
            altitude: Some(cur.altitude),
            depth: None,
            filled_fraction: p.missing_count() as f64 / BEAMS as f64,
            outage_age_s: (filled + 1) as f64 * period,
        },
        &mut seq,
    );
    let v_plain = g.minimal_correction(p, &cur.beams, &prev);
    Example { seq, target, v_hold: v_now, v_plain, v_adaptive, v_true: cur.velocity }
}
