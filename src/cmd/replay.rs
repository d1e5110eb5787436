//! `dvl_gapfill replay`: arguments, the node configuration they give, and the run.

use std::path::PathBuf;

use dvl_gapfill_core::model::write_atomic;
use dvl_gapfill_ros::params::{InputType, NodeConfig, RosEnv};
use dvl_gapfill_rosargs::RosArgs;
use dvl_gapfill_tools::bag::{read_bag, McapBagWriter};
use dvl_gapfill_tools::outputs::{check_apart, StagedFile};
use dvl_gapfill_tools::replay::{csv_bag, replay, resolve_topic, MaskSpec, ReplayOptions};
use dvl_gapfill_tools::report::write_report;

use crate::error::CliError;

/// The input part of an offline run's node configuration: a ROS params file, then the input flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct InputConfigArgs {
    /// ROS params file, as the node reads it (e.g. config/params.yaml or a preset).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Input DVL topic (overrides input.topic).
    #[arg(long)]
    pub input_topic: Option<String>,
    /// Input type: dvl_gapfill_msgs/msg/DvlBeams, marine_acoustic_msgs/msg/Dvl or dvl_msgs/msg/DVL.
    #[arg(long)]
    pub input_type: Option<String>,
}

/// The node configuration of an offline run: a ROS params file, then flags.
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
    /// Input: a `.mcap` or `.db3` file, a rosbag2 directory, or a MissBeamNet `.csv`.
    pub bag: PathBuf,
    /// Output MCAP file.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// The node configuration.
    #[command(flatten)]
    pub node: NodeConfigArgs,
    /// Hide beams: pattern:m12 | random:0.1 | outage:10s:every=60s[:pattern=m12][:start=5s].
    #[arg(long)]
    pub mask: Option<String>,
    /// Seed of the mask.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the mask's score rows (eval --json schema, wrapped with the mask spec) here.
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
    /// The node configuration: `--config` (a ROS params file) then the input flags.
    pub fn resolve(&self) -> Result<NodeConfig, CliError> {
        let mut ros: Vec<String> = vec!["--ros-args".into()];
        if let Some(c) = &self.config {
            ros.push("--params-file".into());
            ros.push(c.display().to_string());
        }
        let args = RosArgs::parse(&ros).map_err(dvl_gapfill_ros::params::ConfigError::from)?;
        let mut cfg = NodeConfig::from_args(&args, &RosEnv::default())?;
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
    /// The node configuration: `--config` (a ROS params file) then the flags.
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

/// Runs `dvl_gapfill replay`.
pub fn run(a: &ReplayArgs) -> Result<(), CliError> {
    // the recording is never rewritten: no output may be it or lie inside it
    for out in [Some(&a.output), a.json.as_ref(), a.report.as_ref()].into_iter().flatten() {
        check_apart(out, &[&a.bag]).map_err(|e| CliError::Usage(e.to_string()))?;
    }
    let mut config = a.node.resolve()?;
    let mask = a.mask.as_deref().map(MaskSpec::parse).transpose().map_err(|e| CliError::Usage(e.to_string()))?;
    let is_csv = a.bag.extension().and_then(|e| e.to_str()) == Some("csv");
    let bag = if is_csv {
        config.input_type = InputType::DvlBeams;
        csv_bag(&a.bag, &resolve_topic(&config.input_topic, &config.namespace))?
    } else {
        read_bag(&a.bag).map_err(dvl_gapfill_tools::replay::ReplayError::from)?
    };
    let opts = ReplayOptions {
        config,
        mask,
        seed: a.seed,
        progress: !a.quiet,
        keep_records: a.report.is_some(),
        bag_name: a.bag.display().to_string(),
        keep_output_topics: a.keep_output_topics,
    };
    let staged = StagedFile::new(&a.output);
    let mut writer = McapBagWriter::create(staged.path()).map_err(dvl_gapfill_tools::replay::ReplayError::from)?;
    let out = replay(&bag, Some(&mut writer), &opts)?;
    writer.finish().map_err(dvl_gapfill_tools::replay::ReplayError::from)?;
    staged.commit().map_err(CliError::io(&a.output))?;
    if !out.summary.dropped_topics.is_empty() {
        eprintln!(
            "note: the input already has the node's output topics {}: not copied (--keep-output-topics copies them)",
            out.summary.dropped_topics.join(", ")
        );
    }
    eprintln!("{}", out.summary.text());
    eprintln!("wrote {}", a.output.display());
    let scored: usize = out.rows.iter().map(|r| r.samples).sum();
    if let Some(j) = &a.json {
        let doc = serde_json::json!({
            "bag": a.bag.display().to_string(),
            "mask": opts.mask,
            "seed": a.seed,
            "reference": "four-beam solution of the same ping",
            "rows": out.rows.iter().map(score_row_json).collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| CliError::Runtime(e.to_string()))?;
        write_atomic(j, text.as_bytes()).map_err(CliError::io(j))?;
        eprintln!("wrote {}", j.display());
    }
    if let Some(dir) = &a.report {
        let files = write_report(dir, &out, &opts)?;
        eprintln!("wrote report {} ({} files)", dir.display(), files.len());
    }
    if opts.mask.is_some() && scored == 0 {
        let why = format!(
            "--mask {} left no sample to score: it hides beams only on pings that arrived with all four beams, and it must leave a partial pattern (not all four beams hidden)",
            a.mask.as_deref().unwrap_or_default()
        );
        if !a.allow_empty_score {
            return Err(CliError::Runtime(format!("{why} (--allow-empty-score exits 0 anyway)")));
        }
        eprintln!("warning: {why}");
    }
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
