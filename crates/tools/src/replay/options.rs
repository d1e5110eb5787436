//! What a replay is asked to do ([`ReplayOptions`]) and what it hands back
//! ([`ReplayOutput`], [`SampleRecord`]): the types at the replay's boundary,
//! apart from the loop that fills them.

use nalgebra::Vector3;

use super::dead_reckoning::DeadReckoning;
use super::mask::MaskSpec;
use super::summary::Summary;
use dvl_gapfill_core::geometry::BEAMS;
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::params::NodeConfig;
use dvl_gapfill_ros::pipeline::Outputs;

use crate::eval::Row;

/// Replay options.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The node configuration (topics, input type, engine, models).
    pub config: NodeConfig,
    /// Beams to hide, and score.
    pub mask: Option<MaskSpec>,
    /// Mask seed.
    pub seed: u64,
    /// Print a progress line on stderr.
    pub progress: bool,
    /// Keep one [`SampleRecord`] per DVL sample (for the report and tests).
    pub keep_records: bool,
    /// Bag name for messages.
    pub bag_name: String,
    /// Copy topics of the input that are the node's own outputs (twist,
    /// status, diagnostics) into the output too; by default they are dropped,
    /// since the output would then hold two streams on each.
    pub keep_output_topics: bool,
}

impl ReplayOptions {
    /// Options for `config` with no mask, no progress, records kept.
    pub fn new(config: NodeConfig) -> Self {
        ReplayOptions {
            config,
            mask: None,
            seed: 1,
            progress: false,
            keep_records: true,
            bag_name: String::new(),
            keep_output_topics: false,
        }
    }
}

/// One DVL sample as replay saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRecord {
    /// Header stamp, s.
    pub stamp: f64,
    /// Beams as they arrived (before the mask); `None` = not valid.
    pub input_beams: [Option<f64>; BEAMS],
    /// Beams the mask hid.
    pub masked: Pattern,
    /// The four-beam solution of the ping (only when it arrived with four beams).
    pub reference: Option<Vector3<f64>>,
    /// What the node produced.
    pub outputs: Outputs,
}

/// What a replay returns.
#[derive(Debug, Clone, Default)]
pub struct ReplayOutput {
    /// Summary.
    pub summary: Summary,
    /// Score rows (eval schema) when a mask was given.
    pub rows: Vec<Row>,
    /// Per-sample records (when `keep_records`).
    pub records: Vec<SampleRecord>,
    /// With `--mask` and an attitude source: every method's published
    /// velocity dead-reckoned through the masked stretches against the
    /// unmasked run ([`super::dead_reckoning`]); `None` otherwise.
    pub dead_reckoning: Option<DeadReckoning>,
}
