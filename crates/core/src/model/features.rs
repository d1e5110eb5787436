//! The model input: the window's hold track and the current sample, as the
//! normalized feature sequence a model reads. Shared by the engine and by
//! training, so both build the same input.

use nalgebra::Vector3;

use crate::geometry::BEAMS;
use crate::window::{BeamSource, WindowSample};

/// The last step of a model input: the current sample as the hold sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentStep {
    /// Hold (or exact) velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Altitude, m.
    pub altitude: Option<f64>,
    /// Depth, m.
    pub depth: Option<f64>,
    /// Fraction of beams missing now.
    pub filled_fraction: f64,
    /// Outage age now, s.
    pub outage_age_s: f64,
}

/// Writes the normalized model input (`window entries + current`, each with the
/// model's features; history velocities are the hold track [`WindowSample::hold_track`])
/// into `seq`. Unknown values (no altitude, no depth) become the
/// feature mean. Shared by training and inference so both see the same input.
pub fn build_features<'a>(
    meta: &crate::model::ModelMeta,
    entries: impl Iterator<Item = &'a WindowSample>,
    current: &CurrentStep,
    seq: &mut Vec<f32>,
) {
    seq.clear();
    let mut prev: Option<Vector3<f64>> = None;
    let mut push = |seq: &mut Vec<f32>, v: &Vector3<f64>, alt: Option<f64>, depth: Option<f64>, filled: f64, age: f64| {
        // change since the previous step (0 on the first step)
        let dv = prev.map(|p| v - p).unwrap_or_else(Vector3::zeros);
        prev = Some(*v);
        for (j, f) in meta.features.iter().enumerate() {
            let raw = match f.as_str() {
                "vx" => Some(v.x),
                "vy" => Some(v.y),
                "vz" => Some(v.z),
                "altitude" => alt,
                "depth" => depth,
                "filled_fraction" => Some(filled),
                "outage_age" => Some(age),
                "dvx" => Some(dv.x),
                "dvy" => Some(dv.y),
                "dvz" => Some(dv.z),
                _ => None,
            };
            let x = raw.map(|r| (r - meta.feature_mean[j]) / meta.feature_std[j]).unwrap_or(0.0);
            seq.push(x as f32);
        }
    };
    for e in entries {
        let filled = e.source.iter().filter(|s| **s != BeamSource::Measured).count() as f64 / BEAMS as f64;
        push(seq, &e.hold_track, e.altitude, e.depth, filled, e.outage_age_s);
    }
    push(seq, &current.velocity, current.altitude, current.depth, current.filled_fraction, current.outage_age_s);
}
