//! One training example: the window of past samples (optionally filled by a
//! hold roll-out or history dropout) turned into the model's input sequence,
//! with its target and the hold velocities it is scored against. Kept apart
//! so that the engine parity of the features can be tested in one place.

use nalgebra::{DMatrix, Vector3};

use crate::data::Record;
use dvl_gapfill_core::adaptive;
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::model::features::{build_features, CurrentStep};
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
    // consecutive 1–2-beam samples at the end of the history (the outage before row k)
    let mut unsolved = filled;
    for &(j, q) in holes {
        let t = k - w + j;
        // the first row of a segment has no predecessor: its hold starts from itself
        let last = if j > 0 { hist[j - 1].velocity } else { seg[t.saturating_sub(1)].velocity };
        // the engine's adaptive reference: its window before row t (clean rows before the history)
        let track: Vec<Vector3<f64>> =
            seg[t.saturating_sub(w)..k - w].iter().map(|r| r.velocity).chain(hist[..j].iter().map(|e| e.hold_track)).collect();
        let v = adaptive::hold(g, q, &seg[t].beams, &track, &last);
        // a one-ping dropout is an outage of one ping; three beams are solved (age 0)
        let solved = q.measured_count() >= 3;
        let before = if j > 0 && hist[j - 1].outage_age_s > 0.0 { hist[j - 1].outage_age_s / period } else { 0.0 };
        let slot = &mut hist[j];
        for i in q.missing_beams() {
            slot.beams[i] = g.row(i).dot(&v);
            slot.source[i] = BeamSource::Filled;
        }
        slot.velocity = v;
        slot.hold_track = v;
        slot.outage_age_s = if solved { 0.0 } else { (before.round() + 1.0) * period };
        if j + 1 == w {
            prev = v;
            unsolved = if solved { 0 } else { (before.round() as usize) + 1 };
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
            outage_age_s: (unsolved + 1) as f64 * period,
        },
        &mut seq,
    );
    let v_plain = g.minimal_correction(p, &cur.beams, &prev);
    Example { seq, target, v_hold: v_now, v_plain, v_adaptive, v_true: cur.velocity }
}

/// Velocity RMSE (pooled over x/y/z) of predictions `d` (target units) on examples.
pub(super) fn velocity_rmse(ex: &[Example], pred: &[Vec<f64>], open: &DMatrix<f64>, kind: TargetKind) -> f64 {
    let mut se = 0.0;
    for (e, d) in ex.iter().zip(pred) {
        let mut v = e.v_hold;
        if kind == TargetKind::OpenVelocity {
            for j in 0..d.len() {
                for r in 0..3 {
                    v[r] += open[(r, j)] * d[j];
                }
            }
        }
        se += (v - e.v_true).norm_squared();
    }
    (se / (3.0 * ex.len().max(1) as f64)).sqrt()
}

#[cfg(test)]
mod tests {
    //! Training inputs pinned to the engine's: the same rows stepped through a
    //! real [`Engine`] give the window and hold track [`example`] builds by hand.
    use super::*;
    use crate::train::features::initial_meta;
    use crate::train::TrainOptions;
    use dvl_gapfill_core::engine::CalibrationConfig;
    use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Method};
    use dvl_gapfill_core::geometry::GeometryConfig;
    use dvl_gapfill_core::model::{HoldBase, ModelBank};
    use dvl_gapfill_sim::{SimConfig, Simulator};

    const PERIOD_S: f64 = 1.0;

    /// Noisy simulated rows (velocity = the four-beam solve, as the engine sees them).
    fn rows(n: usize) -> (Vec<Record>, BeamGeometry) {
        let g = BeamGeometry::new(GeometryConfig::missbeamnet()).expect("geometry");
        let cfg = SimConfig { beam_noise_mps: 0.01, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() };
        let mut sim = Simulator::new(cfg, g.clone());
        let recs =
            sim.take_pings(n).iter().map(|p| Record { beams: p.beams, altitude: p.altitude, velocity: g.solve_all(&p.beams) }).collect();
        (recs, g)
    }

    /// An engine filling with `base` (no model: the hold track is the hold itself), no self-scoring.
    fn engine(base: HoldBase) -> Engine {
        let method = if base.is_adaptive() { Method::AdaptiveHold } else { Method::Hold };
        let config = EngineConfig {
            method,
            sample_period_s: PERIOD_S,
            self_score: CalibrationConfig { tau_s: 0.0, ..CalibrationConfig::default() },
            ..EngineConfig::default()
        };
        Engine::new(config, ModelBank::empty()).expect("engine")
    }

    /// The engine's model input at row `k` of `seg`, each row `t < k` stepped
    /// with the pattern `hidden(t)` hides, row `k` with `p` hidden; and its hold track there.
    fn engine_input(
        seg: &[Record],
        k: usize,
        p: Pattern,
        hidden: impl Fn(usize) -> Option<Pattern>,
        meta: &ModelMeta,
    ) -> (Vec<f32>, Vector3<f64>) {
        let mut e = engine(meta.hold_base);
        let sample = |t: usize, q: Option<Pattern>| {
            let s = DvlSample { altitude: Some(seg[t].altitude), ..DvlSample::new(t as f64 * PERIOD_S, seg[t].beams.map(Some)) };
            q.map_or(s.clone(), |q| s.masked(q))
        };
        for t in 0..k {
            e.step(&sample(t, hidden(t))).expect("step");
        }
        let before = e.window().clone();
        let out = e.step(&sample(k, Some(p))).expect("step");
        let v_now = e.window().last().expect("a fill").hold_track;
        let current = CurrentStep {
            velocity: v_now,
            altitude: Some(seg[k].altitude),
            depth: None,
            filled_fraction: p.missing_count() as f64 / BEAMS as f64,
            outage_age_s: out.outage_age_s,
        };
        let mut seq = Vec::new();
        build_features(meta, before.entries(), &current, &mut seq);
        (seq, v_now)
    }

    fn assert_same_input(case: &str, train: &Example, (seq, v_now): (Vec<f32>, Vector3<f64>)) {
        assert!((train.v_hold - v_now).norm() < 1e-12, "{case}: hold track {:?} vs engine {:?}", train.v_hold, v_now);
        assert_eq!(train.seq.len(), seq.len(), "{case}");
        for (i, (a, b)) in train.seq.iter().zip(&seq).enumerate() {
            assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{case}: feature {i}: training {a} vs engine {b}");
        }
    }

    fn meta_for(p: Pattern, base: HoldBase, seg: &[Record]) -> ModelMeta {
        let o = TrainOptions { features: "vx,vy,vz,altitude,filled_fraction,outage_age,dvx,dvy,dvz".into(), ..TrainOptions::default() };
        let mut meta = initial_meta(p, &GeometryConfig::missbeamnet(), &[seg], "test", &o).expect("meta");
        meta.hold_base = base;
        meta
    }

    #[test]
    fn training_outage_inputs_equal_the_engines_window_and_hold_track() {
        let (seg, g) = rows(60);
        let p = Pattern::from_missing(&[0, 1]);
        let open = g.open_basis(p);
        for base in [HoldBase::Hold, HoldBase::AdaptiveHold] {
            let meta = meta_for(p, base, &seg);
            for (k, filled) in [(20, 0), (20, 1), (25, 4), (40, 9)] {
                let train = example(&seg, k, p, filled, &[], &g, &meta, &open, PERIOD_S);
                let engine = engine_input(&seg, k, p, |t| (t + filled >= k).then_some(p), &meta);
                assert_same_input(&format!("{base:?} k {k} filled {filled}"), &train, engine);
            }
        }
    }

    #[test]
    fn training_history_dropout_inputs_equal_the_engines_window() {
        let (seg, g) = rows(60);
        let p = Pattern::from_missing(&[2, 3]);
        let open = g.open_basis(p);
        let meta = meta_for(p, HoldBase::AdaptiveHold, &seg);
        let k = 30;
        let w = meta.window_len;
        // one-, two- and three-missing holes, two of them back to back, one at the end of the window
        let holes = [
            (1, Pattern::from_missing(&[0])),
            (3, Pattern::from_missing(&[1, 2])),
            (4, Pattern::from_missing(&[0, 1, 3])),
            (5, Pattern::from_missing(&[3, 0])),
        ];
        let train = example(&seg, k, p, 0, &holes, &g, &meta, &open, PERIOD_S);
        let hidden = |t: usize| holes.iter().find(|(j, _)| k - w + j == t).map(|(_, q)| *q);
        assert_same_input("history dropout", &train, engine_input(&seg, k, p, hidden, &meta));
    }
}
