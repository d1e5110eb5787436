//! The honest split of a vehicle's recordings: time blocks of each recording
//! go to training, validation (model selection) or calibration (error
//! covariance, outage growth), round-robin over all recordings, so every
//! recording and every part of a mission is sampled by all three.

use crate::data::Record;
use crate::recording::Recording;

/// Which rows of which recording went where, as `(recording, segment, start, end)` row ranges.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BlockSplit {
    /// Training blocks.
    pub train: Vec<(usize, usize, usize, usize)>,
    /// Validation blocks.
    pub val: Vec<(usize, usize, usize, usize)>,
    /// Calibration blocks.
    pub calib: Vec<(usize, usize, usize, usize)>,
}

impl BlockSplit {
    /// The row slices of `ranges` in `recs`.
    pub fn rows<'a>(recs: &'a [Recording], ranges: &[(usize, usize, usize, usize)]) -> Vec<&'a [Record]> {
        ranges.iter().map(|&(r, s, a, b)| &recs[r].segments[s][a..b]).collect()
    }

    /// Rows in a list of ranges.
    pub fn count(ranges: &[(usize, usize, usize, usize)]) -> usize {
        ranges.iter().map(|(_, _, a, b)| b - a).sum()
    }
}

/// Cuts every segment of every recording into blocks of `block_len` rows (the
/// last block of a segment takes the remainder when it is at least `min_len`
/// long, else it joins the block before it) and deals them out round-robin in
/// time order: of every `round(1/fraction)` blocks one goes to validation and
/// one to calibration (offset so the two never coincide); blocks shorter than
/// `min_len` are dropped (too short for a window).
pub fn split_blocks(recs: &[Recording], block_len: usize, val_fraction: f64, calib_fraction: f64, min_len: usize) -> BlockSplit {
    let every = |f: f64| if f <= 0.0 { usize::MAX } else { (1.0 / f.clamp(0.01, 0.5)).round().max(2.0) as usize };
    let (val_every, calib_every) = (every(val_fraction), every(calib_fraction));
    let mut out = BlockSplit::default();
    let mut block = 0usize;
    for (r, rec) in recs.iter().enumerate() {
        for (s, seg) in rec.segments.iter().enumerate() {
            for (a, b) in blocks_of(seg.len(), block_len.max(1), min_len) {
                let list = if val_every != usize::MAX && block % val_every == val_every / 2 {
                    &mut out.val
                } else if calib_every != usize::MAX && block % calib_every == calib_every - 1 {
                    &mut out.calib
                } else {
                    &mut out.train
                };
                list.push((r, s, a, b));
                block += 1;
            }
        }
    }
    out
}

/// `[start, end)` blocks of a segment of `n` rows.
fn blocks_of(n: usize, len: usize, min_len: usize) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    let mut a = 0;
    while a < n {
        let b = (a + len).min(n);
        if b - a < min_len {
            if let Some(last) = out.last_mut() {
                last.1 = b;
            }
            break;
        }
        out.push((a, b));
        a = b;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use std::path::PathBuf;

    fn rec(lens: &[usize]) -> Recording {
        let row = Record { beams: [0.0; 4], altitude: 1.0, velocity: Vector3::zeros() };
        Recording {
            name: "r".into(),
            path: PathBuf::from("r"),
            period_s: 0.1,
            segments: lens.iter().map(|&n| vec![row; n]).collect(),
            counts: Default::default(),
        }
    }

    #[test]
    fn blocks_cover_each_row_once_and_short_tails_join_the_block_before() {
        assert_eq!(blocks_of(25, 10, 8), vec![(0, 10), (10, 25)]);
        assert_eq!(blocks_of(28, 10, 8), vec![(0, 10), (10, 20), (20, 28)]);
        assert_eq!(blocks_of(5, 10, 8), vec![]);
    }

    #[test]
    fn every_recording_gives_training_validation_and_calibration_blocks_without_overlap() {
        let recs = vec![rec(&[70, 5]), rec(&[40, 33])];
        let s = split_blocks(&recs, 10, 0.15, 0.15, 8);
        assert!(!s.val.is_empty() && !s.calib.is_empty() && !s.train.is_empty());
        // the 5-row segment is too short for any block; every other row is used exactly once
        assert_eq!(BlockSplit::count(&s.train) + BlockSplit::count(&s.val) + BlockSplit::count(&s.calib), 70 + 40 + 33);
        let mut all: Vec<_> = s.train.iter().chain(&s.val).chain(&s.calib).copied().collect();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), s.train.len() + s.val.len() + s.calib.len());
        // no validation fraction: no validation blocks
        assert!(split_blocks(&recs, 10, 0.0, 0.15, 8).val.is_empty());
    }
}
