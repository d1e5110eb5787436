//! The output MCAP: its channels (the copied input topics, then twist, status,
//! completed beams when on, and diagnostics) and the writing of one sample's outputs.

use std::io::{Seek, Write};

use super::options::ReplayOptions;
use super::topics::{known_schema, output_topics, Topics};
use super::ReplayError;
use dvl_gapfill_msgs::diagnostic_msgs::DiagnosticArray;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::encode;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_msgs::marine_acoustic_msgs;
use dvl_gapfill_ros::pipeline::Outputs;

use crate::bag::{Bag, McapBagWriter};

/// Channels of the output MCAP: the copied input topics, then twist, status,
/// completed beams (when on), diagnostics.
pub(super) struct OutChannels {
    pub(super) copy: Vec<Option<u16>>,
    twist: u16,
    status: u16,
    beams: Option<u16>,
    diagnostics: u16,
}

pub(super) fn open_channels<W: Write + Seek>(
    w: &mut McapBagWriter<W>,
    bag: &Bag,
    topics: &Topics,
    o: &ReplayOptions,
) -> Result<OutChannels, ReplayError> {
    let mut copy = vec![None; bag.topics.len()];
    for (i, t) in bag.topics.iter().enumerate() {
        if topics.outputs.contains(&i) && !o.keep_output_topics {
            continue;
        }
        let schema = t.schema.clone().or_else(|| known_schema(&t.type_name)).unwrap_or_default();
        let ty = if t.type_name.contains("/msg/") || t.type_name.is_empty() {
            t.type_name.clone()
        } else {
            t.type_name.replacen('/', "/msg/", 1)
        };
        copy[i] = Some(w.add_topic(&t.name, &ty, &schema, &t.offered_qos_profiles)?);
    }
    let names = output_topics(&o.config);
    Ok(OutChannels {
        copy,
        twist: w.add_typed_topic::<TwistWithCovarianceStamped>(&names.twist)?,
        status: w.add_typed_topic::<GapFillStatus>(&names.status)?,
        beams: names.beams.as_deref().map(|b| w.add_typed_topic::<marine_acoustic_msgs::Dvl>(b)).transpose()?,
        diagnostics: w.add_typed_topic::<DiagnosticArray>(&names.diagnostics)?,
    })
}

/// Writes one sample's outputs (and `/diagnostics` every `period_s` of bag time).
pub(super) fn write_outputs<W: Write + Seek>(
    w: &mut McapBagWriter<W>,
    ch: &OutChannels,
    log_time_ns: u64,
    outputs: &Outputs,
    diagnostics: Option<&DiagnosticArray>,
) -> Result<(), ReplayError> {
    let enc = |what: &'static str| move |source| ReplayError::Encode { what, source };
    if let Some(t) = &outputs.twist {
        w.write(ch.twist, log_time_ns, &encode(t).map_err(enc("twist"))?)?;
    }
    w.write(ch.status, log_time_ns, &encode(&outputs.status).map_err(enc("status"))?)?;
    if let (Some(c), Some(b)) = (ch.beams, &outputs.beams) {
        w.write(c, log_time_ns, &encode(b).map_err(enc("completed beams"))?)?;
    }
    if let Some(d) = diagnostics {
        w.write(ch.diagnostics, log_time_ns, &encode(d).map_err(enc("diagnostics"))?)?;
    }
    Ok(())
}
