//! Fine-tuning start (`train --init DIR`): the weights of an existing bank's
//! model, carried over to a pattern of another geometry.
//!
//! The inputs (velocity changes in the vehicle frame, normalized by this
//! data's own spread) mean the same on any DVL; the output does not: it lives
//! in the open directions of the pattern, which depend on the geometry (and a
//! pattern named `m12` is another pair of physical beams on a DVL with another
//! azimuth order). So the source model is the one whose open directions line
//! up best with the target pattern's in the vehicle frame, and its head is
//! mapped into the target's open coordinates: with `B` the open bases (3×k),
//! `M = B_newᵀ B_src` and target scales `s`, the new head is
//! `diag(1/s_new) · M · diag(s_src) · head_src` (bias alike). One missing beam
//! (a beam-residual target) maps by the cosine between the two missing beams.

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::model::{LstmWeights, ModelBank, ModelMeta, TargetKind};
use dvl_gapfill_core::pattern::Pattern;
use nalgebra::DMatrix;

/// Least alignment (|det M|, or |cos| for one beam) for a source model to be used.
pub const MIN_ALIGNMENT: f64 = 0.5;

/// A source model's weights carried over to a pattern.
#[derive(Debug, Clone)]
pub struct Transferred {
    /// The source model's pattern.
    pub from: Pattern,
    /// Its alignment with the target pattern (1 = the same open directions).
    pub alignment: f64,
    /// The weights, head mapped into the target's output coordinates.
    pub weights: LstmWeights,
}

/// The output map `M` (k×k) from the source model's output coordinates to
/// `meta`'s, or `None` when the two are not comparable.
fn output_map(src: &ModelMeta, meta: &ModelMeta, p: Pattern, g: &BeamGeometry) -> Option<DMatrix<f64>> {
    let q = src.pattern()?;
    if src.target != meta.target || src.output_size() != meta.output_size() || q.missing_count() != p.missing_count() {
        return None;
    }
    let gs = BeamGeometry::new(src.geometry.clone()).ok()?;
    match meta.target {
        TargetKind::OpenVelocity => Some(g.open_basis(p).transpose() * gs.open_basis(q)),
        TargetKind::BeamResidual => {
            let (i, j) = (p.missing_beams().next()?, q.missing_beams().next()?);
            Some(DMatrix::from_element(1, 1, g.row(i).dot(&gs.row(j))))
        }
    }
}

/// The best-aligned model of `bank` for pattern `p` (same target kind, features,
/// hidden size and output size), with its head mapped; `None` when no model
/// aligns to at least [`MIN_ALIGNMENT`].
pub fn transferred(bank: &ModelBank, p: Pattern, g: &BeamGeometry, meta: &ModelMeta) -> Option<Transferred> {
    let mut best: Option<(f64, Pattern, DMatrix<f64>, &LstmWeights, &ModelMeta)> = None;
    for (q, m) in bank.iter() {
        if m.meta.features != meta.features || m.meta.hidden_size != meta.hidden_size {
            continue;
        }
        let Some(map) = output_map(&m.meta, meta, p, g) else { continue };
        let alignment = map.determinant().abs();
        if alignment >= MIN_ALIGNMENT && best.as_ref().is_none_or(|b| alignment > b.0) {
            best = Some((alignment, *q, map, &m.weights, &m.meta));
        }
    }
    let (alignment, from, map, w, src) = best?;
    let (k, h) = (meta.output_size(), w.hidden);
    let gain = DMatrix::from_fn(k, k, |a, b| map[(a, b)] * src.target_scale[b] / meta.target_scale[a]);
    let mut weights = w.clone();
    for a in 0..k {
        weights.head_b[a] = (0..k).map(|b| gain[(a, b)] * w.head_b[b] as f64).sum::<f64>() as f32;
        for c in 0..h {
            weights.head_w[a * h + c] = (0..k).map(|b| gain[(a, b)] * w.head_w[b * h + c] as f64).sum::<f64>() as f32;
        }
    }
    Some(Transferred { from, alignment, weights })
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::geometry::GeometryConfig;

    #[test]
    fn a_pattern_maps_to_the_source_pattern_with_the_same_physical_beams() {
        // MissBeamNet azimuths [45,135,225,315]; the A50 preset's [135,225,315,45]:
        // A50 beam i is MissBeamNet beam i+1, so A50 m12 = MissBeamNet m23
        let mbn = BeamGeometry::new(GeometryConfig::missbeamnet()).expect("geometry");
        let mut a50 = GeometryConfig::janus(22.5);
        a50.azimuths_deg = [135.0, 225.0, 315.0, 45.0];
        let a50 = BeamGeometry::new(a50).expect("geometry");
        let p = Pattern::from_missing(&[0, 1]);
        let best = Pattern::partial()
            .into_iter()
            .filter(|q| q.missing_count() == 2)
            .max_by(|a, b| {
                let d = |q: Pattern| (a50.open_basis(p).transpose() * mbn.open_basis(q)).determinant().abs();
                d(*a).total_cmp(&d(*b))
            })
            .expect("patterns");
        assert_eq!(best, Pattern::from_missing(&[1, 2]));
    }
}
