//! `dvl_gapfill replay BAG -o OUT.mcap`: runs a recorded bag through the
//! node's own message logic ([`NodeCore::on_input`]) offline, in bag order,
//! on header stamps, and writes an output MCAP with the input topics copied
//! and the twist, status and `/diagnostics` (every `diagnostics.period_s` of
//! bag time) added. Outputs are identical to what the live node publishes for
//! the same messages (checked by `tests/replay_live.rs`).
//!
//! * `--mask SPEC` hides beams of four-beam pings (see [`mask`]) and scores the
//!   filled velocity against the four-beam solution of the same ping, for the
//!   configured method and, on the same pings, the other methods (`model`,
//!   `hold`, `adaptive_hold`, `average`, `virtual_beam`; one extra [`NodeCore`] each); `--json FILE` writes
//!   `{"mask": {...}, "seed": N, "bag": "...", "rows": [eval::Row, ...]}`.
//! * A MissBeamNet CSV (`.csv`) is accepted as the bag: rows become
//!   `DvlBeams` at 1 Hz, stamps `k·1 s`, on the input topic.

pub mod mask;
mod run;

pub use mask::{MaskError, MaskSpec, Masker};
pub use run::{csv_bag, pings_bag, replay, resolve_topic, Episode, ReplayOptions, ReplayOutput, SampleRecord, Summary};

use std::path::PathBuf;

use crate::error::CliError;
use crate::params::{InputType, NodeConfig, RosEnv};
use crate::rosargs::RosArgs;

/// Errors of a replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading or writing a bag failed.
    #[error(transparent)]
    Bag(#[from] crate::bag::BagError),
    /// The input topic is not in the bag.
    #[error("{bag}: no topic `{topic}` in the bag (topics: {available}); set --input-topic or input.topic in --config")]
    NoInputTopic {
        /// Bag path.
        bag: String,
        /// Topic looked for.
        topic: String,
        /// Topics present.
        available: String,
    },
    /// The input topic has another type than configured.
    #[error("{bag}: topic `{topic}` has type `{found}` but input.type is `{expected}`; set --input-type")]
    WrongType {
        /// Bag path.
        bag: String,
        /// Topic.
        topic: String,
        /// Type in the bag.
        found: String,
        /// Configured type.
        expected: String,
    },
    /// The engine rejected the configuration.
    #[error(transparent)]
    Node(#[from] crate::node::NodeError),
    /// A message could not be encoded.
    #[error("encoding {what}: {source}")]
    Encode {
        /// What.
        what: &'static str,
        /// Cause.
        source: crate::msgs::MsgError,
    },
    /// CSV input unreadable.
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
}

impl From<ReplayError> for CliError {
    fn from(e: ReplayError) -> Self {
        match e {
            ReplayError::NoInputTopic { .. } | ReplayError::WrongType { .. } | ReplayError::Data(_) | ReplayError::Node(_) => {
                CliError::Usage(e.to_string())
            }
            _ => CliError::Runtime(e.to_string()),
        }
    }
}

/// `dvl_gapfill replay` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// Input: a `.mcap` or `.db3` file, a rosbag2 directory, or a MissBeamNet `.csv`.
    pub bag: PathBuf,
    /// Output MCAP file.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// ROS params file, as the node reads it (e.g. config/params.yaml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Input DVL topic (overrides input.topic).
    #[arg(long)]
    pub input_topic: Option<String>,
    /// Input type: dvl_gapfill_msgs/msg/DvlBeams, marine_acoustic_msgs/msg/Dvl or dvl_msgs/msg/DVL.
    #[arg(long)]
    pub input_type: Option<String>,
    /// Depth topic (overrides depth.topic).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// Model directory (overrides model_dir).
    #[arg(long)]
    pub model_dir: Option<PathBuf>,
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
}

/// The node configuration a replay uses: `--config` (a ROS params file) then the flags.
pub fn replay_config(a: &ReplayArgs) -> Result<NodeConfig, CliError> {
    let mut ros: Vec<String> = vec!["--ros-args".into()];
    if let Some(c) = &a.config {
        ros.push("--params-file".into());
        ros.push(c.display().to_string());
    }
    let args = RosArgs::parse(&ros).map_err(crate::params::ConfigError::from)?;
    let mut cfg = NodeConfig::from_args(&args, &RosEnv::default())?;
    if let Some(t) = &a.input_topic {
        cfg.input_topic = t.clone();
    }
    if let Some(t) = &a.input_type {
        cfg.input_type = InputType::parse(t).ok_or_else(|| {
            CliError::Usage(format!(
                "--input-type `{t}`: expected dvl_gapfill_msgs/msg/DvlBeams, marine_acoustic_msgs/msg/Dvl or dvl_msgs/msg/DVL"
            ))
        })?;
    }
    if let Some(t) = &a.depth_topic {
        cfg.depth.topic = t.clone();
    }
    if let Some(d) = &a.model_dir {
        cfg.model_dir = Some(d.clone());
    }
    Ok(cfg)
}

/// Runs `dvl_gapfill replay`.
pub fn run(a: &ReplayArgs) -> Result<(), CliError> {
    let mut config = replay_config(a)?;
    let mask = a.mask.as_deref().map(MaskSpec::parse).transpose().map_err(|e| CliError::Usage(e.to_string()))?;
    let is_csv = a.bag.extension().and_then(|e| e.to_str()) == Some("csv");
    let bag = if is_csv {
        config.input_type = InputType::DvlBeams;
        csv_bag(&a.bag, &resolve_topic(&config.input_topic, &config.namespace))?
    } else {
        crate::bag::read_bag(&a.bag).map_err(ReplayError::from)?
    };
    let opts = ReplayOptions {
        config,
        mask,
        seed: a.seed,
        progress: !a.quiet,
        keep_records: a.report.is_some(),
        bag_name: a.bag.display().to_string(),
    };
    let mut writer = crate::bag::McapBagWriter::create(&a.output).map_err(ReplayError::from)?;
    let out = replay(&bag, Some(&mut writer), &opts)?;
    writer.finish().map_err(ReplayError::from)?;
    eprintln!("{}", out.summary.text());
    eprintln!("wrote {}", a.output.display());
    if let Some(j) = &a.json {
        let doc = serde_json::json!({
            "bag": a.bag.display().to_string(),
            "mask": opts.mask,
            "seed": a.seed,
            "reference": "four-beam solution of the same ping",
            "rows": out.rows,
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| CliError::Runtime(e.to_string()))?;
        std::fs::write(j, text).map_err(|e| CliError::Runtime(format!("{}: {e}", j.display())))?;
        eprintln!("wrote {}", j.display());
    }
    if let Some(dir) = &a.report {
        let files = crate::report::write_report(dir, &out, &opts).map_err(|e| CliError::Runtime(e.to_string()))?;
        eprintln!("wrote report {} ({} files)", dir.display(), files.len());
    }
    Ok(())
}
