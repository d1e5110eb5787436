//! `dvl_gapfill train`: arguments and the run (load the data, split, train
//! every pattern, score the held-out data, install the bank and REPORT.md).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{self, write_atomic, Backend, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_tools::data::{self, Record};
use dvl_gapfill_tools::outputs::check_apart;
use dvl_gapfill_tools::replay::pooled::{score_recording, Pool};
use dvl_gapfill_tools::train::from_bags::BagData;
use dvl_gapfill_tools::train::prepare::{self, BagSources, CsvSources, PrepareError, Prepared};
use dvl_gapfill_tools::train::report::{report_markdown, ReportInput};
use dvl_gapfill_tools::train::{compare_on, stage, train_bank, Rows, TrainContext, TrainEvent, TrainOptions};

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
    /// With --bag: the node configuration giving the recordings' geometry, input topic and type
    /// (`--config FILE` and `--ros-args`, as the node resolves them; checked on every run).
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

impl From<PrepareError> for CliError {
    fn from(e: PrepareError) -> Self {
        match e {
            PrepareError::Usage(m) => CliError::Usage(m),
            PrepareError::Data(e) => CliError::Data(e),
            PrepareError::Train(e) => CliError::Train(e),
        }
    }
}

/// CSV mode: the `--train` files (or the default one), split honestly.
fn prepare_csv(a: &TrainArgs) -> Result<Prepared, CliError> {
    let files = if a.train.is_empty() { vec![PathBuf::from(DEFAULT_TRAIN_CSV)] } else { a.train.clone() };
    let src = CsvSources { files: &files, default_file: a.train.is_empty(), test: &a.test, holdout_missions: &a.holdout_missions };
    prepare::prepare_csv(&src, &a.opts, &mut |line| eprintln!("{line}")).map_err(CliError::from)
}

/// Bag mode: the `--bag` recordings' full pings, split in time blocks.
fn prepare_bags(a: &TrainArgs, config: NodeConfig, opts: &mut TrainOptions) -> Result<Prepared, CliError> {
    let src = BagSources { bags: &a.bags, holdout: &a.holdout, block_s: a.block_s };
    prepare::prepare_bags(&src, config, opts, &mut |line| eprintln!("{line}")).map_err(CliError::from)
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
/// Refuses a `--out` folder or `--scores` file that is a data input or lies inside one
/// (the recordings and CSVs are never written to).
fn check_outputs(a: &TrainArgs) -> Result<(), CliError> {
    let mut inputs: Vec<&Path> = a.train.iter().chain(&a.bags).map(PathBuf::as_path).collect();
    inputs.push(&a.test);
    for out in [Some(&a.out), a.scores.as_ref()].into_iter().flatten() {
        check_apart(out, &inputs).map_err(|e| CliError::Usage(e.to_string()))?;
    }
    Ok(())
}

pub fn run(a: &TrainArgs) -> Result<(), CliError> {
    let t0 = Instant::now();
    check_outputs(a)?;
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // one thread: faster for these sizes and deterministic
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let mut opts = a.opts.clone();
    // a bad parameter is refused (exit 2) whether or not --bag uses it
    let config = a.input.resolve()?;
    let prep = match (a.bags.is_empty(), a.train.is_empty()) {
        (false, false) => {
            return Err(CliError::Usage(
                "--bag and --train in one run: a bank serves one DVL rate and geometry; train the recordings and the CSV files in separate runs".into(),
            ))
        }
        (false, true) if !a.holdout_missions.is_empty() => {
            return Err(CliError::Usage("--holdout-missions works on --train CSV files; for recordings use --holdout NAME".into()))
        }
        (false, true) => prepare_bags(a, config, &mut opts)?,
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
        write_atomic(f, json.as_bytes()).map_err(CliError::io(f))?;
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
