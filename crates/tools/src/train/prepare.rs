//! Data preparation for `dvl_gapfill train`: the training, validation and
//! calibration rows of a run, from MissBeamNet CSV files (split honestly,
//! test rows and held-out missions kept out) or from recordings (full pings
//! in time blocks), with the lines that describe them for the report. The
//! binary parses the arguments and prints; the choices live here.

use std::path::{Path, PathBuf};

use super::from_bags::{load_bags, BagData};
use super::{split, split_missions, BlockSplit, Split, TrainError, TrainOptions};
use crate::data::{self, MissionRule, Record};
use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_ros::params::NodeConfig;

/// Why the rows of a run could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// A flag value that cannot be used (the message names the flag).
    #[error("{0}")]
    Usage(String),
    /// A data file could not be read.
    #[error(transparent)]
    Data(#[from] data::DataError),
    /// The recordings could not be loaded as training data.
    #[error(transparent)]
    Train(#[from] TrainError),
}

/// The rows of one run and how to describe them.
pub struct Prepared {
    /// The beam geometry of the rows.
    pub geometry: GeometryConfig,
    /// Training segments.
    pub train: Vec<Vec<Record>>,
    /// Validation segments (model selection).
    pub val: Vec<Vec<Record>>,
    /// Calibration segments (error covariance, outage growth).
    pub calib: Vec<Vec<Record>>,
    /// Report lines describing the data.
    pub lines: Vec<String>,
    /// The split, for the model metadata.
    pub split: String,
    /// The data sources, for the model metadata.
    pub sources: Vec<String>,
    /// Bag mode: the recordings and the configuration they were read with.
    pub bags: Option<(BagData, NodeConfig)>,
}

/// The CSV inputs of a run.
#[derive(Debug, Clone, Copy)]
pub struct CsvSources<'a> {
    /// The training files.
    pub files: &'a [PathBuf],
    /// The files are the default training file (none was given): warn when it holds no test rows.
    pub default_file: bool,
    /// The test file: its rows are excluded from training and validation.
    pub test: &'a Path,
    /// The `--holdout-missions` specifications (`[STEM:]I,J`).
    pub holdout_missions: &'a [String],
}

/// The recording inputs of a run.
#[derive(Debug, Clone, Copy)]
pub struct BagSources<'a> {
    /// The recordings.
    pub bags: &'a [PathBuf],
    /// Recordings (by name) kept out of training and scored.
    pub holdout: &'a [String],
    /// Length of the time blocks, s.
    pub block_s: f64,
}

fn owned(segs: &[&[Record]]) -> Vec<Vec<Record>> {
    segs.iter().map(|s| s.to_vec()).collect()
}

/// CSV mode: every file split honestly (test rows excluded), segments
/// concatenated. Progress lines go to `note`.
pub fn prepare_csv(src: &CsvSources<'_>, opts: &TrainOptions, note: &mut dyn FnMut(String)) -> Result<Prepared, PrepareError> {
    let files = src.files;
    let test = data::load_csv(src.test)?;
    let mut p = Prepared {
        geometry: GeometryConfig::missbeamnet(),
        train: Vec::new(),
        val: Vec::new(),
        calib: Vec::new(),
        lines: Vec::new(),
        split: String::new(),
        sources: Vec::new(),
        bags: None,
    };
    let holdouts = mission_holdouts(src.holdout_missions, files)?;
    for (f, held) in files.iter().zip(&holdouts) {
        let rows = data::load_csv(f)?;
        let sp = csv_split(opts, f, &rows, &test, held.as_deref(), &mut p.lines, note)?;
        note(format!("{}: {}", f.display(), sp.describe));
        if sp.overlap == 0 && src.default_file {
            note("warning: no test rows found inside the training file".into());
        }
        let seg = |r: &[(usize, usize)]| -> Vec<Vec<Record>> { r.iter().map(|&(s, e)| rows[s..e].to_vec()).collect() };
        let suspect = seg(&sp.train).iter().chain(&seg(&sp.val)).flatten().filter(|r| data::is_suspect(r)).count();
        p.train.extend(seg(&sp.train));
        p.val.extend(seg(&sp.val));
        p.calib.extend(seg(&sp.calib));
        p.lines.push(format!("data: `{}`; {}; suspect-block rows in training/validation: {suspect}", f.display(), sp.describe));
        p.split.push_str(&format!("validation rows {:?} of {}; ", sp.val, f.display()));
        p.sources.push(f.display().to_string());
    }
    opts.period.is_finite().then_some(()).ok_or_else(|| PrepareError::Usage("--period: not a number".into()))?;
    Ok(p)
}

/// The `--holdout-missions` list of each file (by position), `None` where it holds none.
fn mission_holdouts(specs: &[String], files: &[PathBuf]) -> Result<Vec<Option<String>>, PrepareError> {
    let stem = |f: &PathBuf| f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut out = vec![None; files.len()];
    for spec in specs {
        let (name, list) = match spec.rsplit_once(':') {
            Some((name, list)) => (Some(name), list),
            None => (None, spec.as_str()),
        };
        let i = match name {
            Some(n) => files.iter().position(|f| stem(f) == n),
            None if files.len() == 1 => Some(0),
            None => {
                return Err(PrepareError::Usage(format!(
                    "--holdout-missions {spec}: with several --train files say which one, as STEM:{list} (STEM one of {})",
                    files.iter().map(stem).collect::<Vec<_>>().join(", ")
                )))
            }
        };
        let i = i.ok_or_else(|| {
            PrepareError::Usage(format!(
                "--holdout-missions {spec}: no --train file is named `{}` (without extension; the files are {})",
                name.unwrap_or_default(),
                files.iter().map(stem).collect::<Vec<_>>().join(", ")
            ))
        })?;
        let joined = out[i].take().map_or(list.to_string(), |l: String| format!("{l},{list}"));
        out[i] = Some(joined);
    }
    Ok(out)
}

/// The honest split of one CSV, with the missions in `held` (1-based list) kept out.
fn csv_split(
    opts: &TrainOptions,
    f: &Path,
    rows: &[Record],
    test: &[Record],
    held: Option<&str>,
    lines: &mut Vec<String>,
    note: &mut dyn FnMut(String),
) -> Result<Split, PrepareError> {
    let (val, calib, min_len) = (opts.val_fraction, opts.calib_fraction, opts.window + 8);
    let Some(list) = held else {
        return Ok(split(rows, test, val, calib, min_len));
    };
    let missions = data::missions(rows, &MissionRule::default());
    let chosen = data::mission_numbers(list, missions.len(), f).map_err(|e| PrepareError::Usage(format!("--holdout-missions: {e}")))?;
    let numbers: Vec<String> = chosen.iter().map(|i| (i + 1).to_string()).collect();
    let line = format!("missions of `{}` (found from the data): {}", f.display(), data::describe_missions(&missions).replace('\n', "; "));
    note(format!("{line}; held out: {}", numbers.join(",")));
    lines.push(format!("{line}; held out (--holdout-missions): missions {}", numbers.join(",")));
    Ok(split_missions(rows, test, &missions, &chosen, (val, calib), min_len))
}

/// Bag mode: the recordings' full pings, split in time blocks; sets
/// `opts.period` to the measured DVL period. Progress lines go to `note`.
pub fn prepare_bags(
    src: &BagSources<'_>,
    config: NodeConfig,
    opts: &mut TrainOptions,
    note: &mut dyn FnMut(String),
) -> Result<Prepared, PrepareError> {
    let d = load_bags(src.bags, src.holdout, &config, src.block_s, opts)?;
    opts.period = d.period_s;
    let mut lines = Vec::new();
    for r in d.train.iter().chain(d.holdout.iter().map(|(r, _)| r)) {
        let role = if d.holdout.iter().any(|(h, _)| h.name == r.name) { "held out" } else { "training" };
        let line = format!("recording `{}` ({role}): period {:.4} s; {}", r.path.display(), r.period_s, r.counts);
        note(line.clone());
        lines.push(line);
    }
    let train = owned(&BlockSplit::rows(&d.train, &d.split.train));
    let val = owned(&BlockSplit::rows(&d.train, &d.split.val));
    let calib = owned(&BlockSplit::rows(&d.train, &d.split.calib));
    let split = format!(
        "time blocks of {:.1} s: {} training blocks ({} pings), {} validation ({} pings), {} calibration ({} pings)",
        src.block_s,
        d.split.train.len(),
        BlockSplit::count(&d.split.train),
        d.split.val.len(),
        BlockSplit::count(&d.split.val),
        d.split.calib.len(),
        BlockSplit::count(&d.split.calib)
    );
    note(split.clone());
    lines.push(format!(
        "geometry: tilt {} deg, azimuths {:?} deg (from the configuration); DVL period {:.4} s (measured)",
        config.engine.geometry.tilt_deg, config.engine.geometry.azimuths_deg, d.period_s
    ));
    lines.push(split);
    Ok(Prepared {
        geometry: config.engine.geometry.clone(),
        train,
        val,
        calib,
        lines,
        split: format!("validation blocks of {}", d.train.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(", ")),
        sources: d.train.iter().map(|r| r.name.clone()).collect(),
        bags: Some((d, config)),
    })
}
