//! The honest split of CSV rows: test rows (and held-out missions) excluded,
//! the last rows for validation, every n-th block for calibration.

use crate::data::{self, Record};

/// Train rows split honestly: segments for training and for validation.
#[derive(Debug, Clone)]
pub struct Split {
    /// Training segments (row ranges).
    pub train: Vec<(usize, usize)>,
    /// Validation segments (model selection).
    pub val: Vec<(usize, usize)>,
    /// Calibration segments (error covariance, outage growth).
    pub calib: Vec<(usize, usize)>,
    /// Rows found in the test file.
    pub overlap: usize,
    /// Description.
    pub describe: String,
}

/// Rows per calibration block (see [`split`]).
pub const CALIB_BLOCK: usize = 400;

/// Excludes the test rows (found by content); keeps the last `val_fraction` of
/// the remaining rows as validation (model selection); of the rest, every
/// `round(1/calib_fraction)`-th block of [`CALIB_BLOCK`] rows is held out for
/// calibration (error covariance and outage growth), so calibration samples every
/// dive: the last rows of the public file are much calmer than the rest, and a
/// covariance calibrated on them alone is far too small elsewhere.
pub fn split(train: &[Record], test: &[Record], val_fraction: f64, calib_fraction: f64, min_len: usize) -> Split {
    let ov = data::overlap(train, test);
    let segs = data::clean_segments(train.len(), &ov, min_len);
    let (tr, va, ca, every) = assign(&segs, val_fraction, calib_fraction, min_len);
    let describe = format!(
        "{} train rows; {} also in test (excluded); training rows {:?}; validation rows {:?}; calibration rows (every {every}th block of {CALIB_BLOCK}) {:?}",
        train.len(),
        ov.len(),
        tr,
        va,
        ca
    );
    Split { train: tr, val: va, calib: ca, overlap: ov.len(), describe }
}

/// [`split`] with whole missions held out: the rows of the missions numbered
/// `holdout` (0-based indices into `missions`, see [`data::missions`]) are
/// excluded from training, validation and calibration like the test rows, and
/// no segment crosses a mission boundary (a window never spans two missions).
/// The remaining rows are split as in [`split`].
pub fn split_missions(
    train: &[Record],
    test: &[Record],
    missions: &[std::ops::Range<usize>],
    holdout: &[usize],
    fractions: (f64, f64),
    min_len: usize,
) -> Split {
    let ov = data::overlap(train, test);
    let held: Vec<std::ops::Range<usize>> = holdout.iter().filter_map(|&i| missions.get(i).cloned()).collect();
    let mut excluded = ov.clone();
    excluded.extend(held.iter().cloned().flatten());
    let segs: Vec<(usize, usize)> = data::clean_segments(train.len(), &excluded, 1)
        .into_iter()
        .flat_map(|(a, b)| missions.iter().map(move |m| (a.max(m.start), b.min(m.end))))
        .filter(|&(a, b)| b >= a + min_len)
        .collect();
    let (tr, va, ca, every) = assign(&segs, fractions.0, fractions.1, min_len);
    let describe = format!(
        "{} train rows; {} also in test (excluded); {} missions, held out (excluded) {:?}; training rows {:?}; validation rows {:?}; calibration rows (every {every}th block of {CALIB_BLOCK}) {:?}",
        train.len(),
        ov.len(),
        missions.len(),
        held,
        tr,
        va,
        ca
    );
    Split { train: tr, val: va, calib: ca, overlap: ov.len(), describe }
}

type Segments = Vec<(usize, usize)>;

/// The last `val_fraction` of the rows of `segs` for validation, every
/// `round(1/calib_fraction)`-th block of the rest for calibration (see [`split`]);
/// returns training, validation and calibration segments and the block stride.
fn assign(segs: &[(usize, usize)], val_fraction: f64, calib_fraction: f64, min_len: usize) -> (Segments, Segments, Segments, usize) {
    let total: usize = segs.iter().map(|(a, b)| b - a).sum();
    let n_val = ((total as f64) * val_fraction).round() as usize;
    let mut rest = Vec::new();
    let mut va = Vec::new();
    let mut left = n_val;
    for &(a, b) in segs.iter().rev() {
        let len = b - a;
        if left == 0 {
            rest.push((a, b));
        } else if len <= left {
            va.push((a, b));
            left -= len;
        } else {
            va.push((b - left, b));
            rest.push((a, b - left));
            left = 0;
        }
    }
    rest.reverse();
    va.reverse();
    let every = (1.0 / calib_fraction.clamp(0.01, 0.5)).round().max(2.0) as usize;
    let mut tr: Vec<(usize, usize)> = Vec::new();
    let mut ca: Vec<(usize, usize)> = Vec::new();
    let mut block = 0usize;
    for &(a, b) in &rest {
        let mut start = a;
        while start < b {
            let end = (start + CALIB_BLOCK).min(b);
            let list = if block % every == every / 2 { &mut ca } else { &mut tr };
            match list.last_mut() {
                Some((_, e)) if *e == start => *e = end,
                _ => list.push((start, end)),
            }
            block += 1;
            start = end;
        }
    }
    for l in [&mut tr, &mut va, &mut ca] {
        l.retain(|(a, b)| b - a >= min_len);
    }
    (tr, va, ca, every)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::geometry::BEAMS;
    use nalgebra::Vector3;

    fn rows(n: usize) -> Vec<Record> {
        (0..n).map(|i| Record { beams: [i as f64; BEAMS], altitude: 20.0, velocity: Vector3::new(i as f64, 0.0, 0.0) }).collect()
    }

    #[test]
    fn held_out_missions_are_in_no_segment_and_no_segment_crosses_a_mission() {
        let r = rows(3000);
        let test = r[0..100].to_vec();
        let missions = [0..1000, 1000..1500, 1500..2600, 2600..3000];
        let sp = split_missions(&r, &test, &missions, &[1, 3], (0.15, 1.0 / 7.0), 14);
        let all: Vec<(usize, usize)> = sp.train.iter().chain(&sp.val).chain(&sp.calib).copied().collect();
        assert_eq!(sp.overlap, 100);
        for &(a, b) in &all {
            assert!(a >= 100 && !(a < 1500 && b > 1000) && b <= 2600, "segment {a}..{b} touches test or held-out rows");
            assert!(missions.iter().any(|m| m.start <= a && b <= m.end), "segment {a}..{b} crosses a mission boundary");
        }
        // every other row is used: 900 + 1100 rows
        assert_eq!(all.iter().map(|(a, b)| b - a).sum::<usize>(), 2000);
        assert!(sp.describe.contains("held out (excluded) [1000..1500, 2600..3000]"), "{}", sp.describe);
    }

    #[test]
    fn split_missions_without_holdout_matches_split_on_one_mission() {
        let r = rows(5000);
        let test = r[300..700].to_vec();
        let a = split(&r, &test, 0.15, 1.0 / 7.0, 14);
        let whole = 0..5000;
        let b = split_missions(&r, &test, std::slice::from_ref(&whole), &[], (0.15, 1.0 / 7.0), 14);
        assert_eq!((a.train, a.val, a.calib), (b.train, b.val, b.calib));
    }
}
