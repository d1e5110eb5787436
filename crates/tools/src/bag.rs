//! rosbag2 bags: read MCAP (`.mcap`), sqlite3 (`.db3`) and bag directories
//! (`metadata.yaml` + storage files); write MCAP with `ros2msg` schemas.
//!
//! * Reading loads the whole bag into memory (bags of DVL-rate topics are
//!   small) and returns the messages sorted by receive time (`log_time`),
//!   stable, i.e. in the order `ros2 bag play` would publish them.
//! * Every failure names the file (and topic where known); a corrupt bag is
//!   an error, never a panic.
//! * Writing: one schema per type (`pkg/msg/Name`, encoding `ros2msg`, data =
//!   the full schema text, see [`dvl_gapfill_msgs::schema_text`]), one channel per
//!   topic with message encoding `cdr` and the rosbag2 channel metadata key
//!   `offered_qos_profiles`, so Foxglove, PlotJuggler and `rosbags` decode it.

mod mcap_io;
mod sqlite;

pub use mcap_io::{read_mcap, read_mcap_bytes, McapBagWriter};
pub use sqlite::read_db3;

use std::path::{Path, PathBuf};

/// Largest bag file this reader loads, bytes (4 GiB).
pub const MAX_BAG_BYTES: u64 = 4 << 30;

/// Errors reading or writing bags.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file or directory could not be read or written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The path.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The MCAP library refused the file (corrupt, truncated, not MCAP).
    #[error("{}: not a readable MCAP file: {reason}", file.display())]
    Mcap {
        /// The path.
        file: PathBuf,
        /// The library's message.
        reason: String,
    },
    /// The sqlite3 file is not a rosbag2 database.
    #[error("{}: not a readable rosbag2 sqlite3 bag (need tables `topics` and `messages`): {reason}", file.display())]
    Sqlite {
        /// The path.
        file: PathBuf,
        /// The library's message.
        reason: String,
    },
    /// `metadata.yaml` is missing fields or names no storage file.
    #[error("{}: {reason}", file.display())]
    Metadata {
        /// The `metadata.yaml` path.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Extension not recognised.
    #[error("{}: unknown bag format (expected a `.mcap` or `.db3` file or a rosbag2 directory with metadata.yaml)", file.display())]
    UnknownFormat {
        /// The path.
        file: PathBuf,
    },
    /// A message references a topic id the bag does not declare.
    #[error("{}: message {index} references unknown topic id {topic_id}", file.display())]
    UnknownTopic {
        /// The path.
        file: PathBuf,
        /// Message index.
        index: usize,
        /// The id.
        topic_id: i64,
    },
    /// The file exceeds [`MAX_BAG_BYTES`].
    #[error("{}: {len} bytes exceeds the {max}-byte bag size limit", file.display())]
    TooLarge {
        /// The path.
        file: PathBuf,
        /// Size, bytes.
        len: u64,
        /// Limit, bytes.
        max: u64,
    },
}

impl BagError {
    pub(crate) fn io(file: &Path, source: std::io::Error) -> Self {
        BagError::Io { file: file.to_path_buf(), source }
    }
}

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name, e.g. `/dvl/beams`.
    pub name: String,
    /// ROS type, e.g. `dvl_gapfill_msgs/msg/DvlBeams`.
    pub type_name: String,
    /// Serialization format (`cdr`).
    pub serialization_format: String,
    /// Schema text as stored in the bag (`ros2msg`), if any.
    pub schema: Option<String>,
    /// rosbag2's `offered_qos_profiles` string, if any.
    pub offered_qos_profiles: String,
}

/// One stored message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Index into [`Bag::topics`].
    pub topic: usize,
    /// Receive time, ns since the epoch.
    pub log_time_ns: u64,
    /// Serialized payload (CDR with the 4-byte encapsulation header).
    pub data: Vec<u8>,
}

/// A bag in memory.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Bag {
    /// Topics.
    pub topics: Vec<TopicInfo>,
    /// Messages sorted by `log_time_ns` (stable).
    pub messages: Vec<BagMessage>,
}

/// A topic a tool needs is not in the bag.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no topic `{topic}` in the bag (topics: {available}); set --input-topic or input.topic in --config")]
pub struct MissingTopic {
    /// The topic looked for.
    pub topic: String,
    /// The bag's topics with their types, comma-separated.
    pub available: String,
}

impl Bag {
    /// Index of `name` in [`Bag::topics`].
    pub fn topic_index(&self, name: &str) -> Option<usize> {
        self.topics.iter().position(|t| t.name == name)
    }

    /// Index of `name` in [`Bag::topics`], or an error listing the topics the bag has.
    pub fn require_topic(&self, name: &str) -> Result<usize, MissingTopic> {
        self.topic_index(name).ok_or_else(|| MissingTopic {
            topic: name.to_string(),
            available: self.topics.iter().map(|t| format!("{} ({})", t.name, t.type_name)).collect::<Vec<_>>().join(", "),
        })
    }

    fn sort(&mut self) {
        self.messages.sort_by_key(|m| m.log_time_ns);
    }

    /// Appends another bag's topics and messages (topics with the same name merge).
    fn merge(&mut self, other: Bag) {
        let mut map = Vec::with_capacity(other.topics.len());
        for t in other.topics {
            match self.topic_index(&t.name) {
                Some(i) => map.push(i),
                None => {
                    self.topics.push(t);
                    map.push(self.topics.len() - 1);
                }
            }
        }
        for mut m in other.messages {
            m.topic = map[m.topic];
            self.messages.push(m);
        }
    }
}

/// Reads a bag: a `.mcap` file, a `.db3` file or a rosbag2 directory.
pub fn read_bag(path: &Path) -> Result<Bag, BagError> {
    let mut bag = if path.is_dir() {
        read_dir(path)?
    } else {
        match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") => read_mcap(path)?,
            Some("db3") => read_db3(path)?,
            _ => return Err(BagError::UnknownFormat { file: path.into() }),
        }
    };
    bag.sort();
    Ok(bag)
}

fn read_dir(dir: &Path) -> Result<Bag, BagError> {
    let meta = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&meta).map_err(|e| BagError::io(&meta, e))?;
    let files = metadata_files(&meta, &text)?;
    let mut bag = Bag::default();
    for f in files {
        let p = dir.join(&f);
        let part = match p.extension().and_then(|e| e.to_str()) {
            Some("mcap") => read_mcap(&p)?,
            Some("db3") => read_db3(&p)?,
            _ => return Err(BagError::UnknownFormat { file: p }),
        };
        bag.merge(part);
    }
    Ok(bag)
}

/// Deepest nesting of lists and maps read in a `metadata.yaml`.
const MAX_METADATA_DEPTH: usize = 128;

/// The storage files a rosbag2 `metadata.yaml` (text of `meta`) lists, in order;
/// an error if it lists none or the bag is compressed.
fn metadata_files(meta: &Path, text: &str) -> Result<Vec<String>, BagError> {
    use saphyr::{LoadableYamlNode, Yaml};
    /// The node under any local tags (as serde_yaml's accessors looked through them).
    fn untag<'a, 'y>(y: &'a Yaml<'y>) -> &'a Yaml<'y> {
        match y {
            Yaml::Tagged(_, inner) => untag(inner),
            other => other,
        }
    }
    let bad = |reason: String| BagError::Metadata { file: meta.to_path_buf(), reason };
    // lists and maps nested at most 128 levels (serde_yaml's limit, kept): saphyr
    // has none for block nesting, and a crafted file's deep tree could overflow
    // the stack when dropped
    let mut depth = 0usize;
    for ev in saphyr_parser::Parser::new_from_str(text) {
        match ev.map_err(|e| bad(format!("not YAML: {e}")))?.0 {
            saphyr_parser::Event::SequenceStart(..) | saphyr_parser::Event::MappingStart(..) => {
                depth += 1;
                if depth > MAX_METADATA_DEPTH {
                    return Err(bad(format!("not YAML: lists and maps nested deeper than {MAX_METADATA_DEPTH} levels")));
                }
            }
            saphyr_parser::Event::SequenceEnd | saphyr_parser::Event::MappingEnd => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    let docs = Yaml::load_from_str(text).map_err(|e| bad(format!("not YAML: {e}")))?;
    if docs.len() > 1 {
        return Err(bad("not YAML: more than one YAML document (a second `---`) is not supported".into()));
    }
    let info = docs
        .first()
        .and_then(|y| untag(y).as_mapping_get("rosbag2_bagfile_information"))
        .ok_or_else(|| bad("no `rosbag2_bagfile_information` key".into()))?;
    let info = untag(info);
    let files: Vec<String> = info
        .as_mapping_get("relative_file_paths")
        .and_then(|v| untag(v).as_vec())
        .ok_or_else(|| bad("no `relative_file_paths` list".into()))?
        .iter()
        .filter_map(|v| untag(v).as_str().map(String::from))
        .collect();
    if files.is_empty() {
        return Err(bad("`relative_file_paths` is empty".into()));
    }
    if let Some(c) = info.as_mapping_get("compression_format").and_then(|v| untag(v).as_str()) {
        if !c.is_empty() {
            return Err(bad(format!("compressed bags (`{c}`) are not supported: decompress with `ros2 bag decompress`")));
        }
    }
    Ok(files)
}

/// The `offered_qos_profiles` string rosbag2 writes for a reliable, volatile,
/// keep-last publisher (Humble+ YAML form).
pub const DEFAULT_QOS_YAML: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";

/// Writes a whole in-memory bag to an MCAP file (topics with their stored schemas).
pub fn write_mcap(bag: &Bag, path: &Path) -> Result<(), BagError> {
    let mut w = McapBagWriter::create(path)?;
    let mut ch = Vec::with_capacity(bag.topics.len());
    for t in &bag.topics {
        ch.push(w.add_topic(&t.name, &t.type_name, t.schema.as_deref().unwrap_or(""), &t.offered_qos_profiles)?);
    }
    for m in &bag.messages {
        let c = *ch.get(m.topic).ok_or(BagError::UnknownTopic { file: path.into(), index: 0, topic_id: m.topic as i64 })?;
        w.write(c, m.log_time_ns, &m.data)?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(text: &str) -> Result<Vec<String>, String> {
        metadata_files(Path::new("rec/metadata.yaml"), text).map_err(|e| e.to_string())
    }

    #[test]
    fn metadata_lists_the_storage_files() {
        // as rosbag2 (Humble) writes it
        let humble = "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    nanoseconds: 1000\n  relative_file_paths:\n    - rec_0.mcap\n    - rec_1.mcap\n  compression_format: \"\"\n  compression_mode: \"\"\n  topics_with_message_count:\n    - topic_metadata:\n        name: /dvl/beams\n        offered_qos_profiles: \"- history: 3\\n  depth: 0\"\n      message_count: 20\n";
        assert_eq!(files(humble), Ok(vec!["rec_0.mcap".to_string(), "rec_1.mcap".to_string()]));
        let flow = "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [rec_0.mcap]\n";
        assert_eq!(files(flow), Ok(vec!["rec_0.mcap".to_string()]));
        let anchored = "a: &f rec_0.db3\nrosbag2_bagfile_information:\n  relative_file_paths: [*f, 'rec_1.db3']\n";
        assert_eq!(files(anchored), Ok(vec!["rec_0.db3".to_string(), "rec_1.db3".to_string()]));
    }

    #[test]
    fn bad_metadata_is_an_error_naming_the_file() {
        for (text, why) in [
            ("", "no `rosbag2_bagfile_information` key"),
            ("other: 1\n", "no `rosbag2_bagfile_information` key"),
            ("rosbag2_bagfile_information: {}\n", "no `relative_file_paths` list"),
            ("rosbag2_bagfile_information:\n  relative_file_paths: rec_0.mcap\n", "no `relative_file_paths` list"),
            ("rosbag2_bagfile_information:\n  relative_file_paths: []\n", "`relative_file_paths` is empty"),
            ("rosbag2_bagfile_information:\n  relative_file_paths: [a.mcap]\n  compression_format: zstd\n", "compressed bags (`zstd`)"),
            ("rosbag2_bagfile_information: [1\n", "not YAML: "),
            ("rosbag2_bagfile_information:\n  relative_file_paths: [a.mcap]\n---\nx: 1\n", "not YAML: "),
            ("rosbag2_bagfile_information:\n  relative_file_paths: [a.mcap]\n  relative_file_paths: [b.mcap]\n", "not YAML: "),
        ] {
            let e = files(text).expect_err(text);
            assert!(e.starts_with("rec/metadata.yaml") && e.contains(why), "{text:?}: {e}");
        }
        for text in [format!("{}1", "- ".repeat(129)), format!("{}1", "- ".repeat(200_000))] {
            let e = files(&text).expect_err("too deep");
            assert!(e.contains("not YAML: lists and maps nested deeper than 128 levels"), "{e}");
        }
        let nested =
            |d: usize| format!("rosbag2_bagfile_information:\n  relative_file_paths: [a.mcap]\n  x: {}1{}\n", "[".repeat(d), "]".repeat(d));
        assert_eq!(files(&nested(126)), Ok(vec!["a.mcap".to_string()]));
        assert!(files(&nested(127)).expect_err("too deep").contains("nested deeper than 128 levels"));
    }
}
