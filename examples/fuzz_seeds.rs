//! Writes the small seed corpus of the fuzz targets into `fuzz/corpus/<target>/`:
//! valid encodings of each input message (full and with dropped beams),
//! params text, and one shipped model file.
//! Run: `cargo run --example fuzz_seeds`.

use std::path::Path;

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_msgs::encode;
use dvl_gapfill_msgs::sensor_msgs::FluidPressure;
use dvl_gapfill_msgs::std_msgs::Float64;
use dvl_gapfill_ros::fake;
use dvl_gapfill_sim::{SimConfig, Simulator};

fn write(target: &str, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(target);
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join(name), bytes)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = SimConfig { seed: 9, single_dropout_prob: 0.5, ..SimConfig::default() };
    let mut sim = Simulator::new(cfg, BeamGeometry::new(Default::default())?);
    for k in 0..4 {
        let p = sim.next_ping();
        write("decode_dvl_beams", &format!("seed_{k}"), &encode(&fake::dvl_beams(&p, "dvl_link"))?)?;
        write("decode_marine_dvl", &format!("seed_{k}"), &encode(&fake::marine_dvl(&p, "dvl_link"))?)?;
        write("decode_waterlinked_dvl", &format!("seed_{k}"), &encode(&fake::waterlinked_dvl(&p, "dvl_link"))?)?;
        let fp = FluidPressure { header: fake::dvl_beams(&p, "ps").header, fluid_pressure: 101_325.0 + 1e4 * k as f64, variance: 0.0 };
        write("decode_fluid_pressure", &format!("seed_{k}"), &encode(&fp)?)?;
        write("decode_float64", &format!("seed_{k}"), &encode(&Float64 { data: k as f64 * 2.5 })?)?;
    }
    write("ros_args", "seed_0", b"--ros-args\n-r\n__node:=gapfill\n-p\nengine.max_outage_s:=12.5\n-r\ndvl/beams:=/auv/beams")?;
    write("ros_args", "seed_1", include_bytes!("../config/params.yaml"))?;
    write(
        "ros_args",
        "seed_2",
        b"/**:\n  ros__parameters:\n    input.type: dvl_msgs/msg/DVL\n    geometry.azimuths_deg: [45.0, 135.0, 225.0, 315.0]\n",
    )?;
    write("model_from_bytes", "lstm_m12", &std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("models/lstm_m12.safetensors"))?)?;
    println!("seeds written to fuzz/corpus/");
    Ok(())
}
