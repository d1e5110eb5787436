//! The node's cost per ping without DDS: one `DvlBeams` payload decoded, through
//! `NodeCore` (engine step, twist, status, completed beams) and every output
//! message CDR-encoded, as the node's event loop does before it publishes.
//! `node_ping/<method>/<beams>/<pattern>`: `beams_on` with the completed-beams
//! topic (`output.beams_topic`, the default), `beams_off` with it switched off,
//! each on four-beam pings (`full`) and on `m12` pings, in one run, so their
//! ratio is the topic's cost (issue #28: at most 1.05 on the full ping).
//! Run: `cargo bench --bench node_ping` (RAYON_NUM_THREADS=1 is set here).

use std::path::Path;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dvl_gapfill_core::engine::{Engine, EngineConfig, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{encode, MsgError};
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_ros::pipeline::{decode_input, InputType, NodeCore, Outputs};
use dvl_gapfill_sim::{SimConfig, SimPing, Simulator};

fn bank() -> ModelBank {
    let e = Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) };
    ModelBank::load_dir_strict(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models"), &e, Backend::Fused).expect("shipped models")
}

fn pings() -> Vec<SimPing> {
    let g = BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap();
    Simulator::new(SimConfig { seed: 3, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() }, g).take_pings(64)
}

/// `ping` as the `DvlBeams` payload the node receives, stamped `stamp`, `hide`'s beams invalid.
fn payload(ping: &SimPing, stamp: f64, hide: Pattern) -> Vec<u8> {
    let s = ping.full_sample();
    let mut m = DvlBeams {
        header: Header { stamp: Time::from_secs_f64(stamp).unwrap(), frame_id: "dvl".into() },
        velocity_variance: [-1.0; 4],
        altitude: f64::NAN,
        range: [f64::NAN; 4],
        ..DvlBeams::default()
    };
    for i in 0..4 {
        m.velocity[i] = s.beams[i].unwrap_or(0.0);
        m.valid[i] = !hide.is_missing(i);
    }
    encode(&m).unwrap()
}

/// Every message the node would publish for `out`, encoded.
fn encode_outputs(out: &Outputs) -> Result<usize, MsgError> {
    let mut bytes = encode(&out.status)?.len();
    if let Some(t) = &out.twist {
        bytes += encode(t)?.len();
    }
    if let Some(b) = &out.beams {
        bytes += encode(b)?.len();
    }
    Ok(bytes)
}

fn node_bench(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let pings = pings();
    let mut group = c.benchmark_group("node_ping");
    for (name, method) in [("model", Method::Model), ("hold", Method::Hold)] {
        for (beams, topic) in [("beams_on", Some("dvl/beams_completed".to_string())), ("beams_off", None)] {
            for hide in [Pattern::ALL_MEASURED, Pattern::from_missing(&[0, 1])] {
                let mut config = NodeConfig::defaults(&RosEnv::default()).unwrap();
                config.beams_topic = topic.clone();
                let engine = Engine::new(EngineConfig { method, max_outage_s: 1e12, ..EngineConfig::default() }, bank()).unwrap();
                let mut core = NodeCore::new(engine, config);
                for (k, ping) in pings[..6].iter().enumerate() {
                    core.on_decoded(decode_input(InputType::DvlBeams, &payload(ping, k as f64, Pattern::ALL_MEASURED)).unwrap());
                }
                let payloads: Vec<Vec<u8>> = (0..pings.len()).map(|k| payload(&pings[k], 0.0, hide)).collect();
                let (mut k, mut stamp) = (6usize, 5.0);
                group.bench_function(format!("{name}/{beams}/{}", hide.name()), |b| {
                    b.iter(|| {
                        stamp += 1.0;
                        let mut msg = payloads[k % payloads.len()].clone();
                        // the stamp's seconds (CDR: 4-byte encapsulation, then int32 sec)
                        msg[4..8].copy_from_slice(&(stamp as i32).to_le_bytes());
                        k += 1;
                        // the node's own path: a ping may be held for the next one (not at 1 Hz)
                        for out in core.on_message(decode_input(InputType::DvlBeams, black_box(&msg)).unwrap()) {
                            black_box(encode_outputs(&out).unwrap());
                        }
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_millis(500)).without_plots();
    targets = node_bench
}
criterion_main!(benches);
