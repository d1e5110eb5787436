//! `dvl_gapfill replay`: arguments, the node configuration they give, and the run.

use std::path::PathBuf;

use dvl_gapfill_core::model::write_atomic;
use dvl_gapfill_ros::params::{InputType, NodeConfig};
use dvl_gapfill_tools::bag::{read_bag, McapBagWriter};
use dvl_gapfill_tools::outputs::{check_apart, StagedFile};
use dvl_gapfill_tools::replay::{csv_bag, replay, resolve_topic, MaskSpec, ReplayOptions, ReplayOutput};
use dvl_gapfill_tools::report::write_report;

use super::params::ParamArgs;
use crate::error::CliError;

/// The input part of an offline run's node configuration: `--config` and `--ros-args`, then the input flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct InputConfigArgs {
    /// `--config FILE` and `--ros-args ...`, as the node resolves them.
    #[command(flatten)]
    pub params: ParamArgs,
    /// Input DVL topic (overrides input.topic).
    #[arg(long)]
    pub input_topic: Option<String>,
    /// Input type: dvl_gapfill_msgs/msg/DvlBeams, marine_acoustic_msgs/msg/Dvl or dvl_msgs/msg/DVL.
    #[arg(long)]
    pub input_type: Option<String>,
}

/// The node configuration of an offline run: `--config` and `--ros-args`, then flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct NodeConfigArgs {
    /// The params file and the input flags.
    #[command(flatten)]
    pub input: InputConfigArgs,
    /// Depth topic (overrides depth.topic).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// Model directory (overrides model_dir; empty = no models, physics hold only).
    #[arg(long, value_parser = path_or_empty)]
    pub model_dir: Option<PathBuf>,
}

/// `dvl_gapfill replay` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// Input: a `.mcap` or `.db3` file, a rosbag2 directory, or a MissBeamNet `.csv`;
    /// several inputs are replayed each with its own engine (see `--jobs`).
    #[arg(required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    /// Output MCAP file; with several inputs a directory that receives `<input stem>.mcap`
    /// (and `--json`, `--report` are directories too: `<stem>.json`, `<stem>/`).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Replay this many inputs at once, each on its own thread with its own engine
    /// (1..=64; outputs are the same as one at a time; summaries print in input order;
    /// with several inputs there is no progress line).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub jobs: u16,
    /// The node configuration.
    #[command(flatten)]
    pub node: NodeConfigArgs,
    /// Hide beams: pattern:m12 | random:0.1 | outage:10s:every=60s[:pattern=m12][:start=5s].
    #[arg(long)]
    pub mask: Option<String>,
    /// Seed of the mask.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the mask's score rows (eval --json schema, wrapped with the mask spec) here;
    /// with an attitude source also `dead_reckoning`: each masked stretch dead-reckoned
    /// per method against the unmasked run (end error, m and % of distance, and a summary).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a markdown + PNG report into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// No progress line.
    #[arg(long)]
    pub quiet: bool,
    /// Copy the node's own output topics (twist, status, completed beams, diagnostics) when the
    /// input bag already has them; by default they are dropped from the copy
    /// (and named on stderr), so the output holds one stream on each.
    #[arg(long)]
    pub keep_output_topics: bool,
    /// Exit 0 even when `--mask` leaves no sample to score (default: exit 1).
    #[arg(long)]
    pub allow_empty_score: bool,
}

impl InputConfigArgs {
    /// The node configuration: `--config` and `--ros-args` (as the node resolves them), then the input flags.
    pub fn resolve(&self) -> Result<NodeConfig, CliError> {
        let mut cfg = self.params.resolve()?;
        if let Some(t) = &self.input_topic {
            cfg.input_topic = t.clone();
        }
        if let Some(t) = &self.input_type {
            cfg.input_type = t.parse::<InputType>().map_err(|e| CliError::Usage(format!("--input-type: {e}")))?;
        }
        Ok(cfg)
    }
}

/// A path argument that may be empty (`--model-dir ''` = no models); clap's
/// own path parser refuses an empty value.
pub fn path_or_empty(s: &str) -> Result<PathBuf, std::convert::Infallible> {
    Ok(PathBuf::from(s))
}

impl NodeConfigArgs {
    /// The node configuration: `--config` and `--ros-args`, then the flags.
    pub fn resolve(&self) -> Result<NodeConfig, CliError> {
        let mut cfg = self.input.resolve()?;
        if let Some(t) = &self.depth_topic {
            cfg.depth.topic = t.clone();
        }
        if let Some(d) = &self.model_dir {
            // an empty value means no models, as `model_dir: ""` in a params file
            cfg.model_dir = (!d.as_os_str().is_empty()).then(|| d.clone());
        }
        Ok(cfg)
    }
}

/// Where one input's outputs go.
#[derive(Debug, Clone, PartialEq)]
struct Job {
    bag: PathBuf,
    output: PathBuf,
    json: Option<PathBuf>,
    report: Option<PathBuf>,
}

/// The jobs of `a`: one input writes to the paths as given; several inputs
/// write `<stem>.mcap` / `<stem>.json` / `<stem>/` into them (two inputs with
/// one stem are a usage error naming both).
fn jobs(a: &ReplayArgs) -> Result<Vec<Job>, CliError> {
    if let [bag] = a.bags.as_slice() {
        return Ok(vec![Job { bag: bag.clone(), output: a.output.clone(), json: a.json.clone(), report: a.report.clone() }]);
    }
    let mut seen: std::collections::BTreeMap<String, &PathBuf> = Default::default();
    let mut out = Vec::new();
    for bag in &a.bags {
        let stem = bag.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some(first) = seen.insert(stem.clone(), bag) {
            return Err(CliError::Usage(format!(
                "inputs {} and {} would both write {stem}.mcap into {}: replay them in separate runs",
                first.display(),
                bag.display(),
                a.output.display()
            )));
        }
        out.push(Job {
            bag: bag.clone(),
            output: a.output.join(format!("{stem}.mcap")),
            json: a.json.as_ref().map(|d| d.join(format!("{stem}.json"))),
            report: a.report.as_ref().map(|d| d.join(&stem)),
        });
    }
    Ok(out)
}

/// What every job shares: the node configuration and the mask, resolved once.
struct Shared<'a> {
    args: &'a ReplayArgs,
    config: NodeConfig,
    mask: Option<MaskSpec>,
}

/// Runs `dvl_gapfill replay`: every input, `--jobs` at a time. An input that
/// fails does not stop the others; the first failure (in input order) is the
/// exit status, every failure is printed naming its input, after what that
/// replay had already said.
pub fn run(a: &ReplayArgs) -> Result<(), CliError> {
    let jobs = jobs(a)?;
    // the recordings are never rewritten: no output may be one or lie inside one
    let bags: Vec<&std::path::Path> = a.bags.iter().map(PathBuf::as_path).collect();
    for j in &jobs {
        for out in [Some(&j.output), j.json.as_ref(), j.report.as_ref()].into_iter().flatten() {
            check_apart(out, &bags).map_err(|e| CliError::Usage(e.to_string()))?;
        }
    }
    let config = a.node.resolve()?;
    let mask = a.mask.as_deref().map(MaskSpec::parse).transpose().map_err(|e| CliError::Usage(e.to_string()))?;
    let shared = Shared { args: a, config, mask };
    if let [job] = jobs.as_slice() {
        let mut log = String::new();
        let result = run_one(&shared, job, !a.quiet, &mut log);
        eprint!("{log}");
        return result;
    }
    for dir in [Some(&a.output), a.json.as_ref(), a.report.as_ref()].into_iter().flatten() {
        std::fs::create_dir_all(dir).map_err(CliError::io(dir))?;
    }
    let mut first_err = None;
    for (j, (log, r)) in jobs.iter().zip(run_parallel(&shared, &jobs)) {
        eprint!("{log}");
        if let Err(e) = r {
            eprintln!("replay of {} failed: {e}", j.bag.display());
            first_err.get_or_insert(e);
        }
    }
    first_err.map_or(Ok(()), Err)
}

/// One job's log and result.
type JobResult = (String, Result<(), CliError>);

/// Runs `jobs` on `--jobs` threads (bounded by the number of jobs), started
/// in input order; the results in input order.
fn run_parallel(shared: &Shared, jobs: &[Job]) -> Vec<JobResult> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<std::sync::Mutex<Option<JobResult>>> = jobs.iter().map(|_| Default::default()).collect();
    std::thread::scope(|s| {
        for _ in 0..usize::from(shared.args.jobs).min(jobs.len()) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(job) = jobs.get(k) else { break };
                let mut log = String::new();
                let r = run_one(shared, job, false, &mut log);
                if let Ok(mut slot) = results[k].lock() {
                    *slot = Some((log, r));
                }
            });
        }
    });
    results
        .into_iter()
        .map(|m| {
            m.into_inner().ok().flatten().unwrap_or_else(|| (String::new(), Err(CliError::Runtime("a replay thread panicked".into()))))
        })
        .collect()
}

/// Replays one input; what it has to say (summary, files written) goes into `log`.
fn run_one(shared: &Shared, job: &Job, progress: bool, log: &mut String) -> Result<(), CliError> {
    let a = shared.args;
    let mut config = shared.config.clone();
    let is_csv = job.bag.extension().and_then(|e| e.to_str()) == Some("csv");
    let bag = if is_csv {
        config.input_type = InputType::DvlBeams;
        csv_bag(&job.bag, &resolve_topic(&config.input_topic, &config.namespace))?
    } else {
        read_bag(&job.bag).map_err(dvl_gapfill_tools::replay::ReplayError::from)?
    };
    let opts = ReplayOptions {
        config,
        mask: shared.mask.clone(),
        seed: a.seed,
        progress,
        keep_records: job.report.is_some(),
        bag_name: job.bag.display().to_string(),
        keep_output_topics: a.keep_output_topics,
    };
    let staged = StagedFile::new(&job.output);
    let mut writer = McapBagWriter::create(staged.path()).map_err(dvl_gapfill_tools::replay::ReplayError::from)?;
    let out = replay(&bag, Some(&mut writer), &opts)?;
    writer.finish().map_err(dvl_gapfill_tools::replay::ReplayError::from)?;
    staged.commit().map_err(CliError::io(&job.output))?;
    if !out.summary.dropped_topics.is_empty() {
        *log += &format!(
            "note: the input already has the node's output topics {}: not copied (--keep-output-topics copies them)\n",
            out.summary.dropped_topics.join(", ")
        );
    }
    *log += &format!("{}\n", out.summary.text());
    if let Some(dr) = &out.dead_reckoning {
        *log += &dr.text();
    }
    *log += &format!("wrote {}\n", job.output.display());
    write_extras(a, job, &out, &opts, log)?;
    check_scored(a, &out, log)
}

/// `--json` and `--report` of one input's replay `out` (run with `opts`);
/// what was written goes into `log`.
fn write_extras(a: &ReplayArgs, job: &Job, out: &ReplayOutput, opts: &ReplayOptions, log: &mut String) -> Result<(), CliError> {
    if let Some(j) = &job.json {
        let mut doc = serde_json::json!({
            "bag": job.bag.display().to_string(),
            "mask": opts.mask,
            "seed": a.seed,
            "reference": "four-beam solution of the same ping",
            "rows": out.rows.iter().map(score_row_json).collect::<Vec<_>>(),
        });
        // only with an attitude source: readers of the older schema see the same keys
        if let Some(dr) = &out.dead_reckoning {
            doc["dead_reckoning"] = serde_json::to_value(dr).map_err(|e| CliError::Runtime(e.to_string()))?;
        }
        let text = serde_json::to_string_pretty(&doc).map_err(|e| CliError::Runtime(e.to_string()))?;
        write_atomic(j, text.as_bytes()).map_err(CliError::io(j))?;
        *log += &format!("wrote {}\n", j.display());
    }
    if let Some(dir) = &job.report {
        let files = write_report(dir, out, opts)?;
        *log += &format!("wrote report {} ({} files)\n", dir.display(), files.len());
    }
    Ok(())
}

/// With `--mask`, a replay that scored nothing is an error unless
/// `--allow-empty-score` (then a warning line in `log`).
fn check_scored(a: &ReplayArgs, out: &ReplayOutput, log: &mut String) -> Result<(), CliError> {
    let scored: usize = out.rows.iter().map(|r| r.samples).sum();
    if a.mask.is_none() || scored > 0 {
        return Ok(());
    }
    let why = format!(
        "--mask {} left no sample to score: it hides beams only on pings that arrived with all four beams, and it must leave a partial pattern (not all four beams hidden)",
        a.mask.as_deref().unwrap_or_default()
    );
    if !a.allow_empty_score {
        return Err(CliError::Runtime(format!("{why} (--allow-empty-score exits 0 anyway)")));
    }
    *log += &format!("warning: {why}\n");
    Ok(())
}

/// A score row for `--json`: scores of a row with no samples are `null`, not 0.
fn score_row_json(r: &dvl_gapfill_tools::eval::Row) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap_or(serde_json::Value::Null);
    if r.samples == 0 {
        for k in ["beam_rmse", "velocity_rmse", "nees", "inside95"] {
            v[k] = serde_json::Value::Null;
        }
    }
    v
}
