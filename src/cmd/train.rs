//! `dvl_gapfill train`: arguments and the run (load the data, split, train
//! every pattern, score the held-out data, install the bank and REPORT.md).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{self, Backend, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_tools::data::{self, MissionRule, Record};
use dvl_gapfill_tools::replay::pooled::{score_recording, Pool};
use dvl_gapfill_tools::train::from_bags::{load_bags, BagData};
use dvl_gapfill_tools::train::report::{report_markdown, ReportInput};
use dvl_gapfill_tools::train::{
    compare_on, split, split_missions, stage, train_bank, BlockSplit, Rows, TrainContext, TrainEvent, TrainOptions,
};

use super::replay::InputConfigArgs;
use crate::error::CliError;
use dvl_gapfill_ros::params::NodeConfig;

/// The MissBeamNet training file, used when neither `--train` nor `--bag` is given.
const DEFAULT_TRAIN_CSV: &str = "../shared/data/missbeamnet/train_data.csv";

/// `dvl_gapfill train` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// MissBeamNet-format training CSV (repeatable: several data sets train one
    /// bank). Default, without --bag: ../shared/data/missbeamnet/train_data.csv
    /// (relative to the current folder).
    #[arg(long = "train")]
    pub train: Vec<PathBuf>,
    /// Test CSV: its rows are found inside the training files and excluded from training and validation.
    #[arg(long, default_value = "../shared/data/missbeamnet/test_data.csv")]
    pub test: PathBuf,
    /// A vehicle's recording (`.mcap`, `.db3` or a rosbag2 folder; repeatable):
    /// trains on its full four-beam pings at the DVL's own rate, in the geometry,
    /// input topic and type of --config. Cannot be mixed with --train.
    #[arg(long = "bag")]
    pub bags: Vec<PathBuf>,
    /// With --bag: the params file giving the recordings' geometry, input topic and type.
    #[command(flatten)]
    pub input: InputConfigArgs,
    /// Keep this recording (by file or folder name without extension) out of
    /// training entirely and score the bank on it (repeatable; with --bag).
    #[arg(long)]
    pub holdout: Vec<String>,
    /// Keep whole missions of a --train CSV out of training, validation and
    /// calibration: `STEM:I,J` (STEM = the file name without extension; `I,J`
    /// alone when there is one --train file), missions numbered from 1 as
    /// `dvl_gapfill eval --data FILE --list-missions` prints them (boundaries
    /// found from the data, see docs/evaluation.md). The other missions of that
    /// file are split as usual, never across a mission boundary. Repeatable.
    /// Score the held-out missions with `eval --data FILE --missions I,J`.
    #[arg(long = "holdout-missions", value_name = "[STEM:]I,J")]
    pub holdout_missions: Vec<String>,
    /// Fine-tune from the bank in this folder instead of a random start (each
    /// pattern starts from the model whose open directions line up best).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Length of the time blocks the recordings are split into for training,
    /// validation and calibration, s (with --bag).
    #[arg(long, default_value_t = 5.0)]
    pub block_s: f64,
    /// Output folder for `lstm_<pattern>.safetensors` and `REPORT.md` (the old
    /// files are replaced only after every pattern has trained).
    #[arg(long, default_value = "models")]
    pub out: PathBuf,
    /// Patterns to train (comma list of names like m12,m123); default all 14.
    #[arg(long)]
    pub patterns: Option<String>,
    /// Also write the held-out scores (validation blocks, held-out recordings) as JSON here.
    #[arg(long)]
    pub scores: Option<PathBuf>,
    /// Patterns trained at once, one CPU thread each (0 = one per CPU core).
    /// The models do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Training options.
    #[command(flatten)]
    pub opts: TrainOptions,
}

/// The rows of one run and how to describe them.
struct Prepared {
    geometry: GeometryConfig,
    train: Vec<Vec<Record>>,
    val: Vec<Vec<Record>>,
    calib: Vec<Vec<Record>>,
    lines: Vec<String>,
    split: String,
    sources: Vec<String>,
    /// Bag mode: the recordings and the configuration they were read with.
    bags: Option<(BagData, NodeConfig)>,
}

fn owned(segs: &[&[Record]]) -> Vec<Vec<Record>> {
    segs.iter().map(|s| s.to_vec()).collect()
}

/// CSV mode: every file split honestly (test rows excluded), segments concatenated.
fn prepare_csv(a: &TrainArgs) -> Result<Prepared, CliError> {
    let files = if a.train.is_empty() { vec![PathBuf::from(DEFAULT_TRAIN_CSV)] } else { a.train.clone() };
    let test = data::load_csv(&a.test)?;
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
    let holdouts = mission_holdouts(&a.holdout_missions, &files)?;
    for (f, held) in files.iter().zip(&holdouts) {
        let rows = data::load_csv(f)?;
        let sp = csv_split(a, f, &rows, &test, held.as_deref(), &mut p.lines)?;
        eprintln!("{}: {}", f.display(), sp.describe);
        if sp.overlap == 0 && a.train.is_empty() {
            eprintln!("warning: no test rows found inside the training file");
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
    a.opts.period.is_finite().then_some(()).ok_or_else(|| CliError::Usage("--period: not a number".into()))?;
    Ok(p)
}

/// The `--holdout-missions` list of each file (by position), `None` where it holds none.
fn mission_holdouts(specs: &[String], files: &[PathBuf]) -> Result<Vec<Option<String>>, CliError> {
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
                return Err(CliError::Usage(format!(
                    "--holdout-missions {spec}: with several --train files say which one, as STEM:{list} (STEM one of {})",
                    files.iter().map(stem).collect::<Vec<_>>().join(", ")
                )))
            }
        };
        let i = i.ok_or_else(|| {
            CliError::Usage(format!(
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
    a: &TrainArgs,
    f: &Path,
    rows: &[Record],
    test: &[Record],
    held: Option<&str>,
    lines: &mut Vec<String>,
) -> Result<dvl_gapfill_tools::train::Split, CliError> {
    let (val, calib, min_len) = (a.opts.val_fraction, a.opts.calib_fraction, a.opts.window + 8);
    let Some(list) = held else {
        return Ok(split(rows, test, val, calib, min_len));
    };
    let missions = data::missions(rows, &MissionRule::default());
    let chosen = data::mission_numbers(list, missions.len(), f).map_err(|e| CliError::Usage(format!("--holdout-missions: {e}")))?;
    let numbers: Vec<String> = chosen.iter().map(|i| (i + 1).to_string()).collect();
    let line = format!("missions of `{}` (found from the data): {}", f.display(), data::describe_missions(&missions).replace('\n', "; "));
    eprintln!("{line}; held out: {}", numbers.join(","));
    lines.push(format!("{line}; held out (--holdout-missions): missions {}", numbers.join(",")));
    Ok(split_missions(rows, test, &missions, &chosen, (val, calib), min_len))
}

/// Bag mode: the recordings' full pings, split in time blocks.
fn prepare_bags(a: &TrainArgs, config: NodeConfig, opts: &mut TrainOptions) -> Result<Prepared, CliError> {
    let d = load_bags(&a.bags, &a.holdout, &config, a.block_s, opts)?;
    opts.period = d.period_s;
    let mut lines = Vec::new();
    for r in d.train.iter().chain(d.holdout.iter().map(|(r, _)| r)) {
        let role = if d.holdout.iter().any(|(h, _)| h.name == r.name) { "held out" } else { "training" };
        let line = format!("recording `{}` ({role}): period {:.4} s; {}", r.path.display(), r.period_s, r.counts);
        eprintln!("{line}");
        lines.push(line);
    }
    let train = owned(&BlockSplit::rows(&d.train, &d.split.train));
    let val = owned(&BlockSplit::rows(&d.train, &d.split.val));
    let calib = owned(&BlockSplit::rows(&d.train, &d.split.calib));
    let split = format!(
        "time blocks of {:.1} s: {} training blocks ({} pings), {} validation ({} pings), {} calibration ({} pings)",
        a.block_s,
        d.split.train.len(),
        BlockSplit::count(&d.split.train),
        d.split.val.len(),
        BlockSplit::count(&d.split.val),
        d.split.calib.len(),
        BlockSplit::count(&d.split.calib)
    );
    eprintln!("{split}");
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

fn patterns(list: &Option<String>) -> Result<Vec<Pattern>, CliError> {
    match list {
        None => Ok(Pattern::partial().to_vec()),
        Some(list) => list
            .split(',')
            .map(|s| {
                Pattern::parse(s)
                    .filter(|p| p.is_partial())
                    .ok_or_else(|| CliError::Usage(format!("--patterns: `{s}` is not a partial pattern name (m1..m234)")))
            })
            .collect(),
    }
}

/// Progress on stderr: a bar with the ETA on a terminal, every epoch line otherwise.
struct Progress {
    total: usize,
    done: usize,
    /// Epochs counted done without running (exact targets): not in the ETA's rate.
    skipped: usize,
    start: Instant,
    tty: bool,
}

impl Progress {
    fn on(&mut self, e: &TrainEvent) {
        let (pattern, twin, epoch, epochs) = match e {
            TrainEvent::Epoch { pattern, twin, epoch, epochs, .. } => {
                self.done += 1;
                (pattern, twin, epoch, epochs)
            }
            TrainEvent::Exact { pattern, twin, epochs } => {
                // its epochs are skipped: count them done
                self.done += epochs;
                self.skipped += epochs;
                if self.tty {
                    self.clear();
                    eprintln!("{e}");
                }
                (pattern, twin, epochs, epochs)
            }
            TrainEvent::Note(_) => {
                self.clear();
                eprintln!("{e}");
                return;
            }
        };
        let frac = self.done as f64 / self.total.max(1) as f64;
        let elapsed = self.start.elapsed().as_secs_f64();
        let run = self.done.saturating_sub(self.skipped).max(1) as f64;
        let eta = elapsed / run * self.total.saturating_sub(self.done) as f64;
        let tag = format!("{pattern}{} epoch {epoch}/{epochs}", if *twin { " (twin)" } else { "" });
        if self.tty {
            let filled = (frac * 30.0).round() as usize;
            eprint!(
                "\r[{}{}] {:>5.1} % {tag:<24} ETA {}   ",
                "#".repeat(filled),
                ".".repeat(30 - filled.min(30)),
                100.0 * frac,
                clock(eta)
            );
        } else {
            eprintln!("{e}  [{:.0} %, ETA {}]", 100.0 * frac, clock(eta));
        }
    }

    fn clear(&self) {
        if self.tty && self.done > 0 {
            eprintln!();
        }
    }
}

fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}m{:02}s", s / 60, s % 60)
}

fn load_init(dir: &Path) -> Result<ModelBank, CliError> {
    let mut bank = ModelBank::default();
    let mut first_problem = None;
    for p in Pattern::partial() {
        let f = dir.join(format!("{}.safetensors", model::file_stem(p)));
        match model::load_as_trained(&f, Backend::Fused) {
            Ok(m) => bank.insert(m),
            Err(e) => {
                first_problem.get_or_insert(e.to_string());
            }
        }
    }
    if bank.is_empty() {
        return Err(CliError::Usage(format!(
            "--init {}: no usable model in the folder ({})",
            dir.display(),
            first_problem.unwrap_or_default()
        )));
    }
    Ok(bank)
}

/// `dvl_gapfill train`.
pub fn run(a: &TrainArgs) -> Result<(), CliError> {
    let t0 = Instant::now();
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // one thread: faster for these sizes and deterministic
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let mut opts = a.opts.clone();
    let prep = match (a.bags.is_empty(), a.train.is_empty()) {
        (false, false) => {
            return Err(CliError::Usage(
                "--bag and --train in one run: a bank serves one DVL rate and geometry; train the recordings and the CSV files in separate runs".into(),
            ))
        }
        (false, true) if !a.holdout_missions.is_empty() => {
            return Err(CliError::Usage("--holdout-missions works on --train CSV files; for recordings use --holdout NAME".into()))
        }
        (false, true) => prepare_bags(a, a.input.resolve()?, &mut opts)?,
        (true, _) => prepare_csv(a)?,
    };
    let pats = patterns(&a.patterns)?;
    let init = a.init.as_deref().map(load_init).transpose()?;
    let tr: Vec<&[Record]> = prep.train.iter().map(Vec::as_slice).collect();
    let va: Vec<&[Record]> = prep.val.iter().map(Vec::as_slice).collect();
    let ca: Vec<&[Record]> = prep.calib.iter().map(Vec::as_slice).collect();
    let fp = data::fingerprint(&prep.train.concat());
    let mut sources = prep.sources.clone();
    if let Some(d) = &a.init {
        sources.push(format!("init bank {}", d.display()));
    }
    let ctx = TrainContext { fingerprint: &fp, split: &prep.split, sources: &sources, init: init.as_ref() };
    let mut progress =
        Progress { total: pats.len() * 2 * opts.epochs, done: 0, skipped: 0, start: Instant::now(), tty: std::io::stderr().is_terminal() };
    let jobs = if a.jobs == 0 { std::thread::available_parallelism().map_or(1, usize::from) } else { a.jobs };
    let rows = Rows { train: &tr, val: &va, calib: &ca };
    let trained = train_bank(&pats, &prep.geometry, rows, &ctx, &opts, jobs, &mut |e| progress.on(e))?;
    progress.clear();
    let staged = stage(&a.out, &trained).map_err(dvl_gapfill_tools::train::TrainError::from)?;
    let mut report = ReportInput { trained: &trained, ..ReportInput::default() };
    for (p, t) in &trained {
        report.validation.push((*p, compare_on(*p, &prep.geometry, t, &va, &opts)?));
    }
    if let Some((d, config)) = &prep.bags {
        score_holdouts(config, d, &trained, &prep.geometry, &opts, &staged.dir, &mut report)?;
    }
    report.data_lines = prep.lines.clone();
    report.data_lines.push(format!("training data fingerprint (SHA-256): `{fp}`"));
    report.data_lines.push(format!("options: `{}`", serde_json::to_string(&opts).unwrap_or_default()));
    if let Some(d) = &a.init {
        report.data_lines.push(format!("fine-tuned from the bank in `{}` (--init)", d.display()));
    }
    report.seconds = t0.elapsed().as_secs_f64();
    let text = report_markdown(&report);
    if let Some(f) = &a.scores {
        let json = serde_json::to_string_pretty(&report.scores()).map_err(|e| CliError::Runtime(format!("scores JSON: {e}")))?;
        std::fs::write(f, json).map_err(CliError::io(f))?;
    }
    let installed = staged.install(&text).map_err(dvl_gapfill_tools::train::TrainError::from)?;
    eprintln!("wrote {} models and REPORT.md to {} ({:.0} s)", installed.len(), a.out.display(), report.seconds);
    Ok(())
}

/// Scores the staged bank on every held-out recording: single samples per
/// pattern, and masked replay through the node pipeline.
fn score_holdouts(
    config: &NodeConfig,
    d: &BagData,
    trained: &[(Pattern, dvl_gapfill_tools::train::Trained)],
    geometry: &GeometryConfig,
    opts: &TrainOptions,
    staged_dir: &Path,
    report: &mut ReportInput<'_>,
) -> Result<(), CliError> {
    let mut pool = Pool::default();
    for (rec, bag) in &d.holdout {
        let segs: Vec<&[Record]> = rec.segments.iter().map(Vec::as_slice).collect();
        for (p, t) in trained {
            report.holdout_single.push((rec.name.clone(), *p, compare_on(*p, geometry, t, &segs, opts)?));
        }
        eprintln!("scoring held-out recording {} by masked replay", rec.name);
        score_recording(bag, &rec.name, config, staged_dir, &mut pool).map_err(dvl_gapfill_tools::train::TrainError::from)?;
    }
    report.holdout_replay = pool.scores();
    Ok(())
}
