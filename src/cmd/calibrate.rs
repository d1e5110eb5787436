//! `dvl_gapfill calibrate BAG... --config FILE`: fits the beam directions from
//! recordings whose input messages carry the DVL's own velocity, prints the
//! fit and the preset fragment to use (the tilt snapped to a common value only
//! when that lies within two standard errors of the fit, else as fitted), and
//! checks the configured geometry; with a depth and an attitude source
//! configured, fits their time offset too ([`super::calibrate_aiding`]).

use std::path::PathBuf;

use dvl_gapfill_core::beam_fit::{fit_beam_directions, GeometryCheck, GeometryVerdict, PingPair};
use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_ros::params::NodeConfig;
use dvl_gapfill_ros::pipeline::decode_input;
use dvl_gapfill_tools::bag::{read_bag, Bag};
use dvl_gapfill_tools::replay::resolve_topic;

use super::calibrate_aiding;
use super::replay::NodeConfigArgs;
use crate::error::CliError;

/// `dvl_gapfill calibrate` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct CalibrateArgs {
    /// Recordings (pooled): `.mcap` or `.db3` files or rosbag2 directories, with
    /// the DVL input topic of a type that carries the DVL's own velocity
    /// (dvl_msgs/msg/DVL or marine_acoustic_msgs/msg/Dvl) for the geometry fit,
    /// and with depth and attitude topics (depth.source, attitude.source) for
    /// their time offset.
    #[arg(required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    /// The node configuration (topic, input type, and the geometry to check).
    #[command(flatten)]
    pub node: NodeConfigArgs,
}

/// Full pings of the recording with the device velocity: `(beams, velocity)`;
/// `None` when no message carries a device velocity.
fn full_pings(bag: &Bag, config: &NodeConfig, bag_name: &str) -> Result<Option<Vec<PingPair>>, CliError> {
    let topic = resolve_topic(&config.input_topic, &config.namespace);
    let idx = bag.require_topic(&topic).map_err(|e| CliError::Usage(format!("{bag_name}: {e}")))?;
    let mut pairs = Vec::new();
    let mut with_velocity = 0usize;
    for m in bag.messages.iter().filter(|m| m.topic == idx) {
        let Ok(d) = decode_input(config.input_type, &m.data) else { continue };
        let Some(v) = d.device_velocity_mps else { continue };
        with_velocity += 1;
        if let Some(beams) = d.sample.as_ref().ok().and_then(DvlSample::full_beams) {
            pairs.push((beams, v));
        }
    }
    Ok((with_velocity > 0).then_some(pairs))
}

/// Runs `dvl_gapfill calibrate`.
pub fn run(a: &CalibrateArgs) -> Result<(), CliError> {
    let config = a.node.resolve()?;
    let mut pairs: Option<Vec<PingPair>> = None;
    let mut aided = Vec::new();
    for path in &a.bags {
        let name = path.display().to_string();
        let bag = read_bag(path).map_err(dvl_gapfill_tools::replay::ReplayError::from)?;
        if let Some(p) = full_pings(&bag, &config, &name)? {
            pairs.get_or_insert_with(Vec::new).extend(p);
        }
        if calibrate_aiding::wanted(&config) {
            aided.push(calibrate_aiding::read(&bag, &config, &name)?);
        }
    }
    let names = a.bags.iter().map(|b| b.display().to_string()).collect::<Vec<_>>().join(", ");
    let verdict = match pairs {
        Some(pairs) => Some(geometry(&config, &pairs, &names)?),
        None if calibrate_aiding::wanted(&config) => {
            println!("{names}: no device velocity on `{}` ({}): the geometry is not fitted", config.input_topic, config.input_type);
            None
        }
        None => {
            return Err(CliError::Usage(format!(
                "{names}: no message on `{}` carries a valid device velocity ({}): calibrate needs dvl_msgs/msg/DVL or marine_acoustic_msgs/msg/Dvl input (set --input-type), or a depth and an attitude source to fit their time offset",
                config.input_topic, config.input_type
            )))
        }
    };
    if calibrate_aiding::wanted(&config) {
        calibrate_aiding::fit_and_print(&config, &aided)?;
    }
    match verdict {
        Some(GeometryVerdict::Mismatch { .. }) => {
            Err(CliError::Runtime("the configured geometry does not match this recording (see above)".into()))
        }
        _ => Ok(()),
    }
}

/// Fits and prints the beam directions of `pairs`, and checks the configured geometry.
fn geometry(config: &NodeConfig, pairs: &[PingPair], name: &str) -> Result<GeometryVerdict, CliError> {
    let fit = fit_beam_directions(pairs).map_err(|e| CliError::Usage(format!("{name}: {e}")))?;
    println!("{name}: {} full pings with the DVL's own velocity", fit.count);
    println!("beam  tilt [deg]  azimuth [deg]  sign  residual [m/s]");
    for i in 0..fit.tilt_deg.len() {
        println!(
            "{:>4}  {:>10.2}  {:>13.2}  {:>+4.0}  {:>14.4}",
            i + 1,
            fit.tilt_deg[i],
            fit.azimuth_deg[i],
            fit.signs[i],
            fit.residual_rms_mps[i]
        );
    }
    println!("\n# preset fragment (under ros__parameters):\n{}", fit.preset_fragment());
    let mut check = GeometryCheck::new(config.engine.geometry.clone()).map_err(|e| CliError::Usage(e.to_string()))?;
    let verdict = pairs.iter().fold(GeometryVerdict::Pending { seen: 0, needed: 0 }, |_, (b, v)| check.push(*b, *v));
    println!("configured geometry ({:?} tilt {} deg): {verdict}", config.engine.geometry.azimuths_deg, config.engine.geometry.tilt_deg);
    Ok(verdict)
}
