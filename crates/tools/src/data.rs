//! MissBeamNet-format CSV data: loading, the train/test overlap check, the
//! suspect block, and the honest split.
//!
//! The loader finds columns by name (`beam 1`..`beam 4`, `altitude`, `x speed`,
//! `y speed`, `z speed`), so both the train and the test file layouts load.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use sha2::{Digest, Sha256};

use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_core::geometry::BEAMS;

/// One row: four beams, altitude and the reference velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// Beam velocities, m/s.
    pub beams: [f64; BEAMS],
    /// Altitude, m.
    pub altitude: f64,
    /// Reference velocity, m/s.
    pub velocity: Vector3<f64>,
}

/// Errors reading data.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// File unreadable.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A required column is missing.
    #[error("{file}: no column named `{column}` in the header (need beam 1..4, altitude, x/y/z speed: the MissBeamNet CSV layout)")]
    MissingColumn {
        /// File.
        file: PathBuf,
        /// Column.
        column: String,
    },
    /// A cell is not a number.
    #[error("{file}:{line}: column `{column}`: {value:?} is not a number")]
    BadNumber {
        /// File.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column.
        column: String,
        /// Cell text.
        value: String,
    },
    /// A mission number that the file does not have.
    #[error("`{value}` is not a mission number of {} (it has {count} missions, numbered 1..{count}; list them with `dvl_gapfill eval --data {} --list-missions`)", .file.display(), .file.display())]
    BadMission {
        /// File.
        file: PathBuf,
        /// The number as given.
        value: String,
        /// Missions found in the file.
        count: usize,
    },
    /// No data rows.
    #[error("{file}: no data rows")]
    Empty {
        /// File.
        file: PathBuf,
    },
}

impl Record {
    /// The record as a four-beam DVL sample at `stamp` (altitude known, no σ, no depth).
    pub fn sample(&self, stamp: f64) -> DvlSample {
        DvlSample {
            stamp,
            beams: self.beams.map(Some),
            beam_sigma: [None; BEAMS],
            altitude: Some(self.altitude),
            depth: None,
            device_valid: None,
            device_velocity_mps: None,
            dvl_to_ned: None,
            depth_rate_mps: None,
        }
    }

    /// The record as a measured window entry at `stamp` (all four beams measured,
    /// prior = velocity, no outage).
    pub fn window_sample(&self, stamp: f64) -> dvl_gapfill_core::window::WindowSample {
        dvl_gapfill_core::window::WindowSample {
            stamp,
            beams: self.beams,
            source: [dvl_gapfill_core::window::BeamSource::Measured; BEAMS],
            altitude: Some(self.altitude),
            depth: None,
            velocity: self.velocity,
            hold_track: self.velocity,
            outage_age_s: 0.0,
        }
    }
}

const COLUMNS: [&str; 8] = ["beam 1", "beam 2", "beam 3", "beam 4", "altitude", "x speed", "y speed", "z speed"];

/// Loads a MissBeamNet-format CSV.
pub fn load_csv(path: &Path) -> Result<Vec<Record>, DataError> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::Io { file: path.to_path_buf(), source: e })?;
    parse_csv(path, &text)
}

/// Parses CSV text (see [`load_csv`]).
pub fn parse_csv(path: &Path, text: &str) -> Result<Vec<Record>, DataError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    let mut idx = [0usize; 8];
    for (k, col) in COLUMNS.iter().enumerate() {
        idx[k] = header
            .iter()
            .position(|h| h.eq_ignore_ascii_case(col))
            .ok_or_else(|| DataError::MissingColumn { file: path.to_path_buf(), column: col.to_string() })?;
    }
    let mut out = Vec::new();
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let mut v = [0.0; 8];
        for k in 0..8 {
            let cell = cells.get(idx[k]).copied().unwrap_or("").trim();
            v[k] = cell.parse().map_err(|_| DataError::BadNumber {
                file: path.to_path_buf(),
                line: n + 2,
                column: COLUMNS[k].to_string(),
                value: cell.to_string(),
            })?;
        }
        out.push(Record { beams: [v[0], v[1], v[2], v[3]], altitude: v[4], velocity: Vector3::new(v[5], v[6], v[7]) });
    }
    if out.is_empty() {
        return Err(DataError::Empty { file: path.to_path_buf() });
    }
    Ok(out)
}

fn key(r: &Record) -> [u64; 8] {
    // rounded to 1e-6 so the two files' different float printing still match
    let q = |x: f64| (x * 1e6).round() as i64 as u64;
    [q(r.beams[0]), q(r.beams[1]), q(r.beams[2]), q(r.beams[3]), q(r.altitude), q(r.velocity.x), q(r.velocity.y), q(r.velocity.z)]
}

/// Indices of `train` rows that also occur in `test` (matched on all columns to 1e-6).
pub fn overlap(train: &[Record], test: &[Record]) -> Vec<usize> {
    let keys: HashSet<[u64; 8]> = test.iter().map(key).collect();
    train.iter().enumerate().filter(|(_, r)| keys.contains(&key(r))).map(|(i, _)| i).collect()
}

/// Contiguous runs `[start, end)` of rows not in `excluded`, each at least `min_len` long.
pub fn clean_segments(n: usize, excluded: &[usize], min_len: usize) -> Vec<(usize, usize)> {
    let ex: HashSet<usize> = excluded.iter().copied().collect();
    let mut segs = Vec::new();
    let mut start = None;
    for i in 0..=n {
        let ok = i < n && !ex.contains(&i);
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if i - s >= min_len {
                    segs.push((s, i));
                }
                start = None;
            }
            _ => {}
        }
    }
    segs
}

/// True for a row of the suspect block: vertical speed above 1.5 m/s with almost no
/// horizontal speed (rows ~9,784–10,937 of both files; an A18D does not climb at
/// 1.8 m/s while hovering, so this is treated as a logging artefact).
pub fn is_suspect(r: &Record) -> bool {
    r.velocity.z.abs() > 1.5 && r.velocity.x.abs() < 0.1 && r.velocity.y.abs() < 0.1
}

/// Thresholds of [`missions`]; [`MissionRule::default`] is the documented rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionRule {
    /// A cut needs a velocity jump this many times the median |Δv| of the steps before it.
    pub jump_factor: f64,
    /// Steps before a candidate cut whose median |Δv| is the local spread.
    pub spread_steps: usize,
    /// A stop: running median speed below this share of the file's median speed.
    pub stop_fraction: f64,
    /// Rows in the running median of speed (odd).
    pub smooth_rows: usize,
    /// Shortest mission and shortest stop, rows.
    pub min_rows: usize,
}

impl Default for MissionRule {
    fn default() -> Self {
        MissionRule { jump_factor: 5.0, spread_steps: 30, stop_fraction: 0.25, smooth_rows: 31, min_rows: 60 }
    }
}

/// Splits rows recorded back to back into missions, from the velocities alone
/// (the files do not mark missions). Returns the row ranges, in order, covering
/// every row.
///
/// A boundary is placed
/// * **at a cut**, before row `k + 1`, when in one step the speed falls from at
///   least half the file's median speed to below a third of `|v_k|`, and
///   `|v_{k+1} − v_k|` exceeds `jump_factor` (5) times the median `|Δv|` of the
///   `spread_steps` (30) steps before it, and the next [`SETTLE_ROWS`] rows
///   average below half the median speed. No vehicle sheds two thirds of its
///   cruising speed in one sample, so this is a recording that ends under way
///   and the next one that starts at rest; the spread test keeps jittery
///   samples of noisy stretches (where |Δv| is large anyway) from counting,
///   and the settle test a one-sample dropout that snaps back;
/// * **in the middle of a stop**: a stretch of at least `min_rows` (60) rows
///   whose running median speed (`smooth_rows` = 31 rows) stays below
///   `stop_fraction` (¼) of the file's median speed (stretches less than
///   `smooth_rows` apart are merged). An AUV surfaces and drifts between
///   missions; a stop that touches the start or the end of the file is part of
///   the first or last mission.
///
/// Boundaries closer than `min_rows` to each other or to either end are dropped.
/// Every threshold is relative to the file's own speed and sample-to-sample
/// spread, not a number of m/s, so the rule carries over to another vehicle
/// or noise level; its limit is that a mission with a hover of a minute or
/// more (or a DVL dropout that ends in a near-zero reading) is split there.
pub fn missions(rows: &[Record], rule: &MissionRule) -> Vec<std::ops::Range<usize>> {
    let speed: Vec<f64> = rows.iter().map(|r| r.velocity.norm()).collect();
    let typical = median(&speed);
    let mut cuts = jump_cuts(rows, &speed, typical, rule);
    cuts.extend(stop_cuts(&speed, typical, rule));
    cuts.sort_unstable();
    let mut kept: Vec<usize> = Vec::new();
    for c in cuts {
        let last = kept.last().copied().unwrap_or(0);
        if c >= last + rule.min_rows && c + rule.min_rows <= rows.len() {
            kept.push(c);
        }
    }
    let mut out = Vec::new();
    let mut start = 0;
    for c in kept.into_iter().chain(std::iter::once(rows.len())) {
        out.push(start..c);
        start = c;
    }
    out
}

fn median(x: &[f64]) -> f64 {
    let mut v: Vec<f64> = x.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Rows after a cut whose mean speed must stay below half the median speed (see [`missions`]).
pub const SETTLE_ROWS: usize = 5;

/// Rows `k + 1` that start a new recording after a one-step fall to near rest.
fn jump_cuts(rows: &[Record], speed: &[f64], typical: f64, rule: &MissionRule) -> Vec<usize> {
    let steps: Vec<f64> = rows.windows(2).map(|w| (w[1].velocity - w[0].velocity).norm()).collect();
    let settled = |k: usize| {
        let after = &speed[k + 1..(k + 1 + SETTLE_ROWS).min(speed.len())];
        after.iter().sum::<f64>() / (after.len() as f64) < typical / 2.0
    };
    (5..steps.len())
        .filter(|&k| {
            let spread = median(&steps[k.saturating_sub(rule.spread_steps)..k]);
            speed[k] >= typical / 2.0 && speed[k + 1] < speed[k] / 3.0 && steps[k] > rule.jump_factor * spread && settled(k)
        })
        .map(|k| k + 1)
        .collect()
}

/// The middle rows of stops (long slow stretches) inside the file.
fn stop_cuts(speed: &[f64], typical: f64, rule: &MissionRule) -> Vec<usize> {
    let h = rule.smooth_rows / 2;
    let n = speed.len();
    let slow: Vec<bool> = (0..n).map(|i| median(&speed[i.saturating_sub(h)..(i + h + 1).min(n)]) < rule.stop_fraction * typical).collect();
    let mut stretches: Vec<(usize, usize)> = Vec::new();
    for (s, e) in clean_segments(n, &(0..n).filter(|&i| !slow[i]).collect::<Vec<_>>(), 1) {
        match stretches.last_mut() {
            Some((_, le)) if s - *le < rule.smooth_rows => *le = e,
            _ => stretches.push((s, e)),
        }
    }
    stretches.into_iter().filter(|&(s, e)| e - s >= rule.min_rows && s > 0 && e < n).map(|(s, e)| (s + e) / 2).collect()
}

/// Parses a comma list of 1-based mission numbers (`8,9`) of `file`, which has
/// `count` missions (see [`missions`]); returns 0-based indices, sorted, without repeats.
pub fn mission_numbers(list: &str, count: usize, file: &Path) -> Result<Vec<usize>, DataError> {
    let mut out = Vec::new();
    for s in list.split(',').map(str::trim) {
        let n: usize = s.parse().ok().filter(|&n| (1..=count).contains(&n)).ok_or_else(|| DataError::BadMission {
            file: file.to_path_buf(),
            value: s.to_string(),
            count,
        })?;
        out.push(n - 1);
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// One line per mission, numbered from 1: `mission 3: rows 2566..3028 (462 rows)`.
pub fn describe_missions(missions: &[std::ops::Range<usize>]) -> String {
    let lines: Vec<String> =
        missions.iter().enumerate().map(|(i, m)| format!("mission {}: rows {}..{} ({} rows)", i + 1, m.start, m.end, m.len())).collect();
    lines.join("\n")
}

/// SHA-256 (hex) of rows, over their values as little-endian f64.
pub fn fingerprint(rows: &[Record]) -> String {
    let mut h = Sha256::new();
    for r in rows {
        for x in r.beams.iter().chain([r.altitude, r.velocity.x, r.velocity.y, r.velocity.z].iter()) {
            h.update(x.to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loads_both_header_layouts_by_column_name() {
        let train = "idx,beam 1,beam 2,beam 3,beam 4,altitude,x speed,y speed,z speed\n0,1,2,3,4,5,6,7,8\n";
        let test =
            ",Time,Unnamed: 0,altitude,beam 1,beam 2,beam 3,beam 4,error,x speed,y speed,z speed\n0,35:20.6,100.0,5,1,2,3,4,0.0,6,7,8\n";
        let a = parse_csv(Path::new("a"), train).unwrap();
        let b = parse_csv(Path::new("b"), test).unwrap();
        assert_eq!(a, b);
        assert_eq!(overlap(&a, &b), vec![0]);
    }

    #[test]
    fn missing_column_and_bad_number_name_the_problem() {
        let e = parse_csv(Path::new("f.csv"), "beam 1,beam 2\n1,2\n").unwrap_err();
        assert!(e.to_string().contains("beam 3"), "{e}");
        let e =
            parse_csv(Path::new("f.csv"), "beam 1,beam 2,beam 3,beam 4,altitude,x speed,y speed,z speed\n1,2,3,x,5,6,7,8\n").unwrap_err();
        assert!(e.to_string().contains("f.csv:2") && e.to_string().contains("beam 4"), "{e}");
    }

    /// Rows at velocities `v(i)` plus a deterministic ±`noise` wiggle per axis.
    fn rows_from(n: usize, noise: f64, v: impl Fn(usize) -> [f64; 3]) -> Vec<Record> {
        (0..n)
            .map(|i| {
                let w = |k: usize| noise * (((i * 7919 + k * 104_729) % 1000) as f64 / 500.0 - 1.0);
                let [x, y, z] = v(i);
                Record { beams: [0.0; BEAMS], altitude: 20.0, velocity: Vector3::new(x + w(0), y + w(1), z + w(2)) }
            })
            .collect()
    }

    /// Cruise 0..500 (a one-row dropout at 200), cut at 500, ramp up, cruise,
    /// slow down into a 200-row stop 1000..1200, cruise, and slow down into a
    /// stop that lasts to the end.
    fn three_missions() -> Vec<Record> {
        let cruise = 2.0;
        let slowing = |i: usize, from: usize| [cruise - 0.03 * (i - from) as f64, 0.0, 0.0];
        rows_from(1700, 0.05, |i| match i {
            200 => [0.1, 0.0, 0.0],
            500..=539 => [0.05 * (i - 500) as f64, 0.0, 0.0],
            940..=999 => slowing(i, 940),
            1000..=1199 => [0.2, 0.1, 0.0],
            1540..=1599 => slowing(i, 1540),
            1600.. => [0.1, 0.2, 0.0],
            _ => [cruise, 0.0, 0.0],
        })
    }

    #[test]
    fn missions_split_at_cuts_and_stops_not_at_dropouts_or_a_final_stop() {
        let m = missions(&three_missions(), &MissionRule::default());
        assert_eq!(m.len(), 3, "{m:?}");
        assert_eq!((m[0].clone(), m[1].start, m[2].end), (0..500, 500, 1700), "{m:?}");
        assert!((1000..1200).contains(&m[2].start), "the boundary lies inside the stop: {m:?}");
    }

    #[test]
    fn missions_ignore_jitter_and_short_stops() {
        // cruise, then speeds jumping 1.2 <-> 0.9 and 1.2 <-> 0.3 every ping into a
        // stop 390..690, then cruise: the 1.2 -> 0.3 falls are jitter, not cuts
        let rows = rows_from(1000, 0.02, |i| match i {
            300..=329 => [if i % 2 == 0 { 1.2 } else { 0.9 }, 0.0, 0.0],
            330..=389 => [if i % 2 == 0 { 1.2 } else { 0.3 }, 0.0, 0.0],
            390..=689 => [0.2, 0.0, 0.0],
            _ => [2.0, 0.0, 0.0],
        });
        let m = missions(&rows, &MissionRule::default());
        assert_eq!(m.len(), 2, "{m:?}");
        assert!((390..690).contains(&m[1].start), "{m:?}");
        // without the spread test the jitter would cut
        let no_spread = MissionRule { jump_factor: 0.0, ..MissionRule::default() };
        assert!(missions(&rows, &no_spread).len() > 2);
        // slowing down for a stop shorter than min_rows is no boundary (stopping
        // dead in one ping would be a cut)
        let rows = rows_from(800, 0.02, |i| match i {
            370..=399 => [2.0 - 0.06 * (i - 370) as f64, 0.0, 0.0],
            400..=429 => [0.1, 0.0, 0.0],
            430..=459 => [0.2 + 0.06 * (i - 430) as f64, 0.0, 0.0],
            _ => [2.0, 0.0, 0.0],
        });
        assert_eq!(missions(&rows, &MissionRule::default()), vec![0..800]);
    }

    #[test]
    fn mission_numbers_are_one_based_and_checked() {
        let f = Path::new("f.csv");
        assert_eq!(mission_numbers("3, 1,3", 3, f).unwrap(), vec![0, 2]);
        for bad in ["0", "4", "x", ""] {
            let e = mission_numbers(bad, 3, f).unwrap_err().to_string();
            assert!(e.contains("numbered 1..3") && e.contains("--data f.csv --list-missions"), "{bad}: {e}");
        }
        assert_eq!(describe_missions(&[0..10, 10..30]), "mission 1: rows 0..10 (10 rows)\nmission 2: rows 10..30 (20 rows)");
    }

    #[test]
    fn clean_segments_skip_excluded_rows() {
        assert_eq!(clean_segments(10, &[3, 4], 2), vec![(0, 3), (5, 10)]);
        assert_eq!(clean_segments(10, &[1], 3), vec![(2, 10)]);
    }
}
