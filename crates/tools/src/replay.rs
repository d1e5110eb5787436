//! `dvl_gapfill replay BAG -o OUT.mcap`: runs a recorded bag through the
//! node's own message logic ([`NodeCore::on_input`]) offline, in bag order,
//! on header stamps, and writes an output MCAP with the input topics copied
//! and the twist, status and `/diagnostics` (every `diagnostics.period_s` of
//! bag time) added. Outputs are identical to what the live node publishes for
//! the same messages (checked by `tests/it/replay_live.rs`).
//!
//! * `--mask SPEC` hides beams of four-beam pings (see [`mask`]) and scores the
//!   filled velocity against the four-beam solution of the same ping, for the
//!   configured method and, on the same pings, the other methods (`model`,
//!   `hold`, `adaptive_hold`, `average`, `virtual_beam`; one extra [`NodeCore`] each); `--json FILE` writes
//!   `{"mask": {...}, "seed": N, "bag": "...", "rows": [eval::Row, ...]}`.
//! * With `--mask` and an attitude source, every method's published velocity
//!   is dead-reckoned through each masked stretch against the unmasked run
//!   ([`dead_reckoning`]): the horizontal position error at the stretch's end.
//! * A MissBeamNet CSV (`.csv`) is accepted as the bag: rows become
//!   `DvlBeams` at 1 Hz, stamps `k·1 s`, on the input topic.

pub mod dead_reckoning;
mod input_bag;
pub mod mask;
mod options;
mod output;
pub mod pooled;
mod progress;
mod run;
mod scorer;
mod summary;
mod topics;

pub use dead_reckoning::DeadReckoning;
pub use input_bag::{csv_bag, pings_bag};
pub use mask::{MaskError, MaskSpec, Masker};
pub use options::{ReplayOptions, ReplayOutput, SampleRecord};
pub use run::replay;
pub use scorer::FullNees;
pub use summary::{AidingSummary, Episode, RefusalSummary, Summary};
pub use topics::{input_topic, resolve_topic};

/// Why a bag has no usable input topic for a configuration.
#[derive(Debug, thiserror::Error)]
pub enum InputTopicError {
    /// The input topic is not in the bag.
    #[error(transparent)]
    Missing(#[from] crate::bag::MissingTopic),
    /// The input topic has another type than configured.
    #[error("topic `{topic}` has type `{found}` but input.type is `{expected}`; set --input-type")]
    WrongType {
        /// Topic.
        topic: String,
        /// Type in the bag.
        found: String,
        /// Configured type.
        expected: String,
    },
}

/// Errors of a replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading or writing a bag failed.
    #[error(transparent)]
    Bag(#[from] crate::bag::BagError),
    /// The input topic is not in the bag, or has another type than configured.
    #[error("{bag}: {source}")]
    Input {
        /// Bag path.
        bag: String,
        /// What is wrong with the input topic.
        #[source]
        source: InputTopicError,
    },
    /// The engine rejected the configuration.
    #[error(transparent)]
    Node(#[from] dvl_gapfill_ros::node::NodeError),
    /// A message could not be encoded.
    #[error("encoding {what}: {source}")]
    Encode {
        /// What.
        what: &'static str,
        /// Cause.
        source: dvl_gapfill_msgs::MsgError,
    },
    /// A mask specification does not parse.
    #[error(transparent)]
    Mask(#[from] MaskError),
    /// CSV input unreadable.
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
}
