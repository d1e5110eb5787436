//! Training data from a vehicle's own recordings: the full (four-beam) pings
//! of a rosbag2 recording, read through the node's own decoder
//! ([`decode_input`]), cut into gap-free segments at the DVL's own rate.
//!
//! Each full ping is a labelled example for every missing-beam pattern: the
//! label is the ping's own four-beam least-squares velocity in the configured
//! geometry, the beams are the measured ones (real noise kept). Pings that are
//! not usable are counted by reason ([`PingCounts`]), never dropped silently:
//! partial pings (fewer than four valid beams), non-finite values, inconsistent
//! pings (a faulty beam: the engine's own four-beam test,
//! [`dvl_gapfill_core::faults::is_inconsistent`]; a consistent ping the DVL
//! flagged invalid stays a target: skipping those too broke the A50's segments
//! so often that the outage calibration went overconfident, docs/journal.md
//! 2026-12-22), speeds above
//! [`MAX_SPEED_MPS`], and time jumps (a stamp that goes back, repeats, or skips
//! more than [`MAX_GAP_PERIODS`] periods), each of which ends a segment.

use std::path::{Path, PathBuf};

use dvl_gapfill_core::engine::{CleanSample, DvlSample};
use dvl_gapfill_core::faults;
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryError};
use dvl_gapfill_ros::params::NodeConfig;
use dvl_gapfill_ros::pipeline::decode_input;

use crate::bag::{Bag, BagError};
use crate::data::Record;
use crate::replay::{input_topic, InputTopicError};

/// Largest plausible DVL speed, m/s: a full ping faster than this is rejected.
pub const MAX_SPEED_MPS: f64 = 20.0;

/// A gap between consecutive full pings longer than this many DVL periods
/// ends a segment (the window would span the gap otherwise).
pub const MAX_GAP_PERIODS: f64 = 1.5;

/// Why a recording could not be read as training data.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The bag could not be read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The configured input topic is not in the recording, or has another type.
    #[error("{recording}: {source}")]
    Input {
        /// The recording.
        recording: String,
        /// What is wrong with the input topic.
        #[source]
        source: InputTopicError,
    },
    /// The configured geometry is invalid.
    #[error("geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// Too few consecutive full pings to measure the DVL period.
    #[error("{recording}: only {found} pairs of consecutive full pings on `{topic}`; need at least {needed} to measure the DVL's period ({counts})")]
    NoRate {
        /// The recording.
        recording: String,
        /// The topic.
        topic: String,
        /// Intervals found.
        found: usize,
        /// Intervals needed.
        needed: usize,
        /// What the pings were.
        counts: Box<PingCounts>,
    },
}

/// How the input messages of a recording were used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PingCounts {
    /// Messages on the input topic.
    pub messages: usize,
    /// Messages that did not decode or gave no sample.
    pub undecodable: usize,
    /// Pings with fewer than four valid beams (not labelled; they end a segment).
    pub partial: usize,
    /// Full pings with a non-finite beam or stamp.
    pub non_finite: usize,
    /// Full pings whose four beams are inconsistent (a faulty beam, the
    /// engine's `fault.*` test): no target; they end a segment.
    pub inconsistent: usize,
    /// Full pings whose four-beam speed exceeds [`MAX_SPEED_MPS`].
    pub too_fast: usize,
    /// Stamps that went back, repeated or skipped more than [`MAX_GAP_PERIODS`] periods.
    pub time_jumps: usize,
    /// Full pings kept (in segments).
    pub kept: usize,
}

impl std::fmt::Display for PingCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} messages: {} full pings kept, {} partial, {} undecodable, {} non-finite, {} inconsistent (a faulty beam), {} faster than {MAX_SPEED_MPS} m/s, {} time jumps",
            self.messages,
            self.kept,
            self.partial,
            self.undecodable,
            self.non_finite,
            self.inconsistent,
            self.too_fast,
            self.time_jumps
        )
    }
}

/// One recording as training data.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Name used by `--holdout` (the file or folder name without extension).
    pub name: String,
    /// Where it was read from.
    pub path: PathBuf,
    /// The DVL period measured from the stamps (median interval of consecutive full pings), s.
    pub period_s: f64,
    /// Gap-free runs of full pings, in time order.
    pub segments: Vec<Vec<Record>>,
    /// How the messages were used.
    pub counts: PingCounts,
}

impl Recording {
    /// Full pings kept.
    pub fn pings(&self) -> usize {
        self.segments.iter().map(Vec::len).sum()
    }
}

/// The `--holdout` name of a recording path: the file or folder name without extension.
pub fn recording_name(path: &Path) -> String {
    let p = path.components().next_back().map(|c| PathBuf::from(c.as_os_str())).unwrap_or_else(|| path.to_path_buf());
    p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

/// A recording (a bag in memory, read from `path`) as training data: the
/// configured input topic and type, its full pings labelled in the configured
/// geometry and cut into gap-free segments.
pub fn recording_from_bag(bag: &Bag, path: &Path, config: &NodeConfig) -> Result<Recording, RecordingError> {
    let name = recording_name(path);
    let (idx, topic) = input_topic(bag, config).map_err(|source| RecordingError::Input { recording: name.clone(), source })?;
    let mut counts = PingCounts::default();
    let mut pings: Vec<Option<(f64, DvlSample)>> = Vec::new();
    for m in bag.messages.iter().filter(|m| m.topic == idx) {
        counts.messages += 1;
        match decode_input(config.input_type, &m.data).ok().and_then(|d| d.sample.ok()) {
            Some(s) => pings.push(Some((s.stamp, s))),
            None => {
                counts.undecodable += 1;
                pings.push(None);
            }
        }
    }
    let period_s = measured_period(&pings).ok_or_else(|| RecordingError::NoRate {
        recording: name.clone(),
        topic: topic.clone(),
        found: full_intervals(&pings).len(),
        needed: MIN_INTERVALS,
        counts: Box::new(counts),
    })?;
    let g = BeamGeometry::new(config.engine.geometry.clone())?;
    let segments = segments(&pings, &g, config, period_s, &mut counts);
    Ok(Recording { name, path: path.to_path_buf(), period_s, segments, counts })
}

/// Fewest intervals between consecutive full pings for a period estimate.
pub const MIN_INTERVALS: usize = 5;

fn full_intervals(pings: &[Option<(f64, DvlSample)>]) -> Vec<f64> {
    pings
        .windows(2)
        .filter_map(|w| match (&w[0], &w[1]) {
            (Some((a, s0)), Some((b, s1))) if s0.full_beams().is_some() && s1.full_beams().is_some() => Some(b - a),
            _ => None,
        })
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect()
}

/// Median interval between consecutive full pings, s (`None` with fewer than [`MIN_INTERVALS`]).
fn measured_period(pings: &[Option<(f64, DvlSample)>]) -> Option<f64> {
    let mut d = full_intervals(pings);
    if d.len() < MIN_INTERVALS {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

/// Cuts the pings into runs of labelled full pings (solved with geometry `g`,
/// screened as `config` says), counting every ping not kept.
fn segments(
    pings: &[Option<(f64, DvlSample)>],
    g: &BeamGeometry,
    config: &NodeConfig,
    period_s: f64,
    counts: &mut PingCounts,
) -> Vec<Vec<Record>> {
    let e = &config.engine;
    let mut residual = faults::ResidualScale::default();
    let mut out: Vec<Vec<Record>> = Vec::new();
    let mut run: Vec<Record> = Vec::new();
    let mut last_stamp: Option<f64> = None;
    let close = |run: &mut Vec<Record>, out: &mut Vec<Vec<Record>>| {
        if !run.is_empty() {
            out.push(std::mem::take(run));
        }
    };
    for ping in pings {
        let Some((stamp, s)) = ping else {
            close(&mut run, &mut out);
            continue;
        };
        let Some(beams) = s.full_beams() else {
            counts.partial += 1;
            close(&mut run, &mut out);
            continue;
        };
        if !stamp.is_finite() || beams.iter().any(|b| !b.is_finite()) {
            counts.non_finite += 1;
            close(&mut run, &mut out);
            continue;
        }
        let clean = CleanSample::from_sample(s, e.max_beam_mps, e.beam_sigma_mps);
        if clean.is_ok_and(|c| residual.observe_and_judge(&e.fault, g, &c, s.device_valid)) {
            counts.inconsistent += 1;
            close(&mut run, &mut out);
            continue;
        }
        let velocity = g.solve_all(&beams);
        if velocity.norm() > MAX_SPEED_MPS {
            counts.too_fast += 1;
            close(&mut run, &mut out);
            continue;
        }
        if let Some(prev) = last_stamp {
            let gap = stamp - prev;
            if !(gap > 0.0 && gap <= MAX_GAP_PERIODS * period_s) {
                // a jump back, a repeat, or a skip: partial pings already closed the run
                if !run.is_empty() {
                    counts.time_jumps += 1;
                }
                close(&mut run, &mut out);
            }
        }
        last_stamp = Some(*stamp);
        run.push(Record { beams, altitude: s.altitude.unwrap_or(f64::NAN), velocity });
    }
    close(&mut run, &mut out);
    counts.kept = out.iter().map(Vec::len).sum();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::geometry::{GeometryConfig, BEAMS};
    use nalgebra::Vector3;

    fn ping(stamp: f64, beams: [Option<f64>; BEAMS]) -> Option<(f64, DvlSample)> {
        Some((stamp, DvlSample::new(stamp, beams)))
    }

    #[test]
    fn segments_break_at_partial_inconsistent_and_implausible_pings_and_time_jumps_and_count_them() {
        let g = BeamGeometry::new(GeometryConfig::janus(22.5)).expect("geometry");
        let full = |v: f64| g.beams_from_velocity(&Vector3::new(v, 0.0, 0.1)).map(Some);
        let mut pings: Vec<_> = (0..10).map(|k| ping(k as f64 * 0.1, full(1.0))).collect();
        pings[3] = ping(0.3, [Some(0.1), None, Some(0.1), Some(0.1)]);
        pings[6] = ping(0.6, full(30.0));
        pings.push(ping(5.0, full(1.0))); // a 4 s skip
        pings.push(ping(5.1, full(1.0)));
        pings.push(ping(5.1, full(1.0))); // repeated stamp
        pings.push(ping(5.2, [Some(f64::NAN), Some(0.0), Some(0.0), Some(0.0)]));
        pings.push(None);
        let mut spiked = full(1.0);
        spiked[2] = spiked[2].map(|b| b + 0.2); // one faulty beam: residual 0.1 m/s = 10 σ
        pings[8] = ping(0.8, spiked);
        let mut config = NodeConfig::defaults(&dvl_gapfill_ros::params::RosEnv::default()).expect("defaults");
        config.engine.geometry = GeometryConfig::janus(22.5);
        let mut counts = PingCounts::default();
        let segs = segments(&pings, &g, &config, 0.1, &mut counts);
        let lens: Vec<usize> = segs.iter().map(Vec::len).collect();
        assert_eq!(lens, vec![3, 2, 1, 1, 2, 1]);
        assert_eq!((counts.partial, counts.too_fast, counts.time_jumps, counts.non_finite, counts.kept), (1, 1, 2, 1, 10));
        assert_eq!(counts.inconsistent, 1);
        config.engine.fault.enabled = false;
        let mut counts = PingCounts::default();
        assert_eq!(segments(&pings, &g, &config, 0.1, &mut counts).iter().map(Vec::len).sum::<usize>(), 11);
        assert!((segs[0][0].velocity - Vector3::new(1.0, 0.0, 0.1)).norm() < 1e-9);
        assert_eq!(measured_period(&pings).map(|p| (p * 1e6).round()), Some(1e5));
    }

    #[test]
    fn recording_name_is_the_file_or_folder_stem() {
        assert_eq!(recording_name(Path::new("../data/wl_dvl_circle")), "wl_dvl_circle");
        assert_eq!(recording_name(Path::new("a/b/run1.mcap")), "run1");
        assert_eq!(recording_name(Path::new("a/b/run2/")), "run2");
    }
}
