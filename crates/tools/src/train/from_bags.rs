//! `train --bag`: a vehicle's recordings as a training run — load, check the
//! rate agrees, keep the held-out recordings apart, split the rest in time blocks.

use std::path::PathBuf;

use dvl_gapfill_ros::params::NodeConfig;

use super::blocks::{split_blocks, BlockSplit};
use super::{TrainError, TrainOptions};
use crate::bag::{read_bag, Bag};
use crate::recording::{recording_from_bag, Recording};

/// Fewest full pings the training recordings must hold together.
pub const MIN_FULL_PINGS: usize = 300;

/// Largest relative difference of a recording's DVL period from the bank's:
/// the engine's own tolerance ([`dvl_gapfill_core::engine::PERIOD_TOLERANCE`]),
/// beyond which it would not run the bank on that DVL.
pub const PERIOD_TOLERANCE: f64 = dvl_gapfill_core::engine::PERIOD_TOLERANCE;

/// The recordings of a `train --bag` run, split.
#[derive(Debug, Clone)]
pub struct BagData {
    /// Recordings trained on (their time blocks in `split`).
    pub train: Vec<Recording>,
    /// Recordings held out entirely (`--holdout`), with their bags for masked replay.
    pub holdout: Vec<(Recording, Bag)>,
    /// The bank's DVL period: the median of the training recordings' periods, s.
    pub period_s: f64,
    /// Time blocks of the training recordings.
    pub split: BlockSplit,
}

/// Loads every recording of `paths` with `config`'s input topic, type and
/// geometry, keeps those named in `holdout` apart, checks the rate and the
/// amount of data, and splits the rest into `block_s`-second blocks.
pub fn load_bags(
    paths: &[PathBuf],
    holdout: &[String],
    config: &NodeConfig,
    block_s: f64,
    o: &TrainOptions,
) -> Result<BagData, TrainError> {
    let mut train = Vec::new();
    let mut held = Vec::new();
    for path in paths {
        let bag = read_bag(path).map_err(|e| TrainError::Recording(e.into()))?;
        let rec = recording_from_bag(&bag, path, config)?;
        if holdout.contains(&rec.name) {
            held.push((rec, bag));
        } else {
            train.push(rec);
        }
    }
    let names: Vec<&str> = train.iter().chain(held.iter().map(|(r, _)| r)).map(|r| r.name.as_str()).collect();
    if let Some(h) = holdout.iter().find(|h| !names.contains(&h.as_str())) {
        return Err(TrainError::Option(format!("--holdout {h}: no recording of that name (recordings: {})", names.join(", "))));
    }
    if train.is_empty() {
        return Err(TrainError::Option("--holdout: every recording is held out; keep at least one to train on".into()));
    }
    let period_s = common_period(&train, held.iter().map(|(r, _)| r))?;
    let pings: usize = train.iter().map(Recording::pings).sum();
    if pings < MIN_FULL_PINGS {
        let each: Vec<String> = train.iter().map(|r| format!("{}: {} ({})", r.name, r.pings(), r.counts)).collect();
        return Err(TrainError::TooFewPings { found: pings, needed: MIN_FULL_PINGS, detail: each.join("; ") });
    }
    let block_len = ((block_s / period_s).round() as usize).max(o.window + 8);
    let split = split_blocks(&train, block_len, o.val_fraction, o.calib_fraction, o.window + 8);
    if split.val.is_empty() && o.val_fraction > 0.0 || split.calib.is_empty() {
        return Err(TrainError::TooFewPings {
            found: pings,
            needed: 3 * block_len,
            detail: format!(
                "{} blocks of {block_len} pings: too few for training, validation and calibration blocks (lower --block-s)",
                split.train.len() + split.val.len() + split.calib.len()
            ),
        });
    }
    Ok(BagData { train, holdout: held, period_s, split })
}

/// The median period of the training recordings, or an error naming a
/// recording (training or held out) whose period is beyond [`PERIOD_TOLERANCE`] of it.
fn common_period<'a>(train: &'a [Recording], held: impl Iterator<Item = &'a Recording>) -> Result<f64, TrainError> {
    let mut periods: Vec<f64> = train.iter().map(|r| r.period_s).collect();
    periods.sort_by(f64::total_cmp);
    let median = periods[periods.len() / 2];
    let all: Vec<&Recording> = train.iter().chain(held).collect();
    if let Some(r) = all.iter().find(|r| (r.period_s / median - 1.0).abs() > PERIOD_TOLERANCE) {
        let list: Vec<String> = all.iter().map(|r| format!("{} {:.4} s", r.name, r.period_s)).collect();
        return Err(TrainError::Option(format!(
            "{}: DVL period {:.4} s is more than {:.0} % off the training recordings' {median:.4} s ({}); the engine would not run such a bank on it: train separate banks per rate",
            r.name,
            r.period_s,
            100.0 * PERIOD_TOLERANCE,
            list.join(", ")
        )));
    }
    Ok(median)
}
