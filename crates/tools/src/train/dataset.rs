//! Example sets: the single-sample examples of every row with a full window,
//! the augmented training windows (hold roll-outs, history dropout, random
//! amplitude), and the port↔starboard mirror of the rows.

use nalgebra::{DMatrix, Vector3};
use rand::Rng;

use super::example::{example, Example};
use super::TrainOptions;
use crate::data::Record;
use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::model::ModelMeta;
use dvl_gapfill_core::pattern::Pattern;

/// Longest outage (samples) simulated by the training augmentation.
pub const MAX_ROLLOUT: usize = 30;

/// Single-sample examples (no outage roll-out) of every row of `segs` that has a full window.
pub(super) fn examples(
    segs: &[&[Record]],
    p: Pattern,
    g: &BeamGeometry,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    o: &TrainOptions,
) -> Vec<Example> {
    let mut out = Vec::new();
    for seg in segs {
        for kk in o.window..seg.len() {
            out.push(example(seg, kk, p, 0, &[], g, meta, open, o.period));
        }
    }
    out
}

/// The training windows of `train`: single samples, or with probability
/// `--augment` a hold roll-out of 1..MAX_ROLLOUT samples, scaled by a random
/// amplitude when `--amplitude` > 1 (the features are linear then).
pub(super) fn training_examples(
    train: &[&[Record]],
    p: Pattern,
    g: &BeamGeometry,
    meta: &ModelMeta,
    open: &DMatrix<f64>,
    o: &TrainOptions,
    rng: &mut rand::rngs::StdRng,
) -> Vec<Example> {
    let mut train_ex = Vec::new();
    // roll-outs need MAX_ROLLOUT rows of history before the window; single samples only the window
    let first = if o.augment > 0.0 { MAX_ROLLOUT + 1 } else { o.window };
    for seg in train {
        for kk in first..seg.len() {
            let filled = if rng.gen_bool(o.augment.clamp(0.0, 1.0)) { rng.gen_range(1..=MAX_ROLLOUT) } else { 0 };
            let holes = history_holes(o, filled, rng);
            let mut ex = example(seg, kk, p, filled, &holes, g, meta, open, o.period);
            if o.amplitude > 1.0 {
                // linear features (checked in train_pattern): scaling the track scales input and target
                let f = rng.gen_range(-o.amplitude.ln()..o.amplitude.ln()).exp();
                ex.seq.iter_mut().for_each(|x| *x *= f as f32);
                ex.target.iter_mut().for_each(|t| *t *= f);
            }
            train_ex.push(ex);
        }
    }
    train_ex
}

/// The history slots (not in a roll-out) hidden by history dropout, each with
/// a random pattern of one to three missing beams; none when it is off (then
/// no random numbers are drawn, so older trainings reproduce).
fn history_holes(o: &TrainOptions, filled: usize, rng: &mut rand::rngs::StdRng) -> Vec<(usize, Pattern)> {
    if o.history_dropout <= 0.0 {
        return Vec::new();
    }
    let partial = Pattern::partial();
    let mut holes = Vec::new();
    for j in 0..o.window.saturating_sub(filled) {
        if rng.gen_bool(o.history_dropout.clamp(0.0, 1.0)) {
            holes.push((j, partial[rng.gen_range(0..partial.len())]));
        }
    }
    holes
}

/// `seg` mirrored port↔starboard: velocity (x, −y, z), beams recomputed from it.
pub(super) fn mirror_rows(seg: &[Record], g: &BeamGeometry) -> Vec<Record> {
    seg.iter()
        .map(|r| {
            let v = Vector3::new(r.velocity.x, -r.velocity.y, r.velocity.z);
            Record { beams: g.beams_from_velocity(&v), altitude: r.altitude, velocity: v }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::geometry::GeometryConfig;

    #[test]
    fn mirrored_rows_negate_y_and_swap_beams_port_and_starboard() {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).expect("geometry");
        let v = Vector3::new(1.7, 0.3, -0.1);
        let r = Record { beams: g.beams_from_velocity(&v), altitude: 20.0, velocity: v };
        let m = mirror_rows(&[r], &g);
        assert_eq!(m[0].velocity, Vector3::new(1.7, -0.3, -0.1));
        assert_eq!(m[0].altitude, 20.0);
        // azimuths 45°, 135°, 225°, 315°: mirroring y maps beam 1 ↔ 4 and 2 ↔ 3
        for (i, j) in [(0, 3), (1, 2), (2, 1), (3, 0)] {
            assert!((m[0].beams[i] - r.beams[j]).abs() < 1e-12, "beam {i}: {} vs {}", m[0].beams[i], r.beams[j]);
        }
    }
}
