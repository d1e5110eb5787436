//! `dvl_gapfill calibrate`'s second part: the time offset of the depth and
//! attitude sensors ([`dvl_gapfill_tools::aiding_offset`]), fitted from the
//! recordings' four-beam solves when the configuration names a depth and an
//! attitude source.

use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::params::{DepthSource, NodeConfig};
use dvl_gapfill_ros::pipeline::{decode_attitude, decode_depth, decode_input, AttitudeSource, DepthEvent};
use dvl_gapfill_tools::aiding_offset::{fit_offset, AidingSeries, OffsetFit, OffsetGrid, Recording};
use dvl_gapfill_tools::bag::Bag;
use dvl_gapfill_tools::replay::resolve_topic;
use nalgebra::Vector3;

use crate::error::CliError;

/// True when the configuration has both aiding inputs.
pub(super) fn wanted(config: &NodeConfig) -> bool {
    config.depth.source != DepthSource::None && config.attitude.source != AttitudeSource::None
}

/// One recording's four-beam solves and aiding messages.
pub(super) struct AidedRecording {
    solves: Vec<(f64, Vector3<f64>)>,
    series: AidingSeries,
}

/// Reads the four-beam solves and the aiding messages of `bag`.
pub(super) fn read(bag: &Bag, config: &NodeConfig, bag_name: &str) -> Result<AidedRecording, CliError> {
    let geometry = BeamGeometry::new(config.engine.geometry.clone()).map_err(|e| CliError::Usage(e.to_string()))?;
    let topic = |t: &str| {
        let name = resolve_topic(t, &config.namespace);
        bag.require_topic(&name).map_err(|e| CliError::Usage(format!("{bag_name}: {e} (calibrate fits the aiding offset from it)")))
    };
    let (input, depth, attitude) = (topic(&config.input_topic)?, topic(&config.depth.topic)?, topic(&config.attitude.topic)?);
    let mut rec = AidedRecording { solves: Vec::new(), series: AidingSeries::default() };
    for m in &bag.messages {
        if m.topic == input {
            let Some(s) = decode_input(config.input_type, &m.data).ok().and_then(|d| d.sample.ok()) else { continue };
            if let Some(beams) = s.full_beams() {
                if let Some(u) = geometry.solve(Pattern::ALL_MEASURED, &beams, &[1.0; BEAMS]) {
                    rec.solves.push((s.stamp, u));
                }
            }
        } else if m.topic == depth {
            if let Some(DepthEvent::Stamped(t, d)) = decode_depth(&config.depth, &m.data) {
                rec.series.depth_m.push((t, d));
            }
        } else if m.topic == attitude {
            if let Some(e) = decode_attitude(config.attitude.source, &m.data) {
                rec.series.attitude_xyzw.push((e.stamp_s, e.xyzw));
            }
        }
    }
    rec.solves.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(rec)
}

/// Fits one offset over `recordings` and prints it with the parameters to set.
pub(super) fn fit_and_print(config: &NodeConfig, recordings: &[AidedRecording]) -> Result<OffsetFit, CliError> {
    let mut recs: Vec<Recording<'_>> = recordings
        .iter()
        .map(|r| {
            let stamps: Vec<f64> = r.solves.iter().map(|(t, _)| *t).collect();
            Recording { solves: &r.solves, paired: Box::new(move |tau| r.series.pair(config, &stamps, tau)) }
        })
        .collect();
    let fit = fit_offset(&OffsetGrid::default(), &mut recs, 30).ok_or_else(|| {
        CliError::Usage(format!(
            "no four-beam ping pairs with a depth rate and an attitude on `{}` and `{}` (offsets −3…3 s): are the topics and timeouts right?",
            config.depth.topic, config.attitude.topic
        ))
    })?;
    println!("\naiding time offset: {} four-beam pings paired", fit.pings);
    println!(
        "  depth rate against the DVL's world-vertical velocity: RMS {:.4} m/s at {:+.2} s{}",
        fit.rms_mps,
        fit.offset_s,
        fit.rms_at_zero_mps.map(|r| format!(" ({r:.4} m/s at 0 s)")).unwrap_or_default()
    );
    println!("# parameters (the aiding stamps late by this much):");
    println!("depth:\n  time_offset_s: {:.2}\nattitude:\n  time_offset_s: {:.2}", fit.offset_s, fit.offset_s);
    Ok(fit)
}
