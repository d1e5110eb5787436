//! The completed-beams topic (`output.beams_topic`, `marine_acoustic_msgs/Dvl`)
//! on masked replays of rosbags-written bags of every input type: the output
//! bag holds one message per input sample, in order, and every message agrees
//! with the input, the twist and the status of the same sample (issue #28's
//! acceptance, here on synthetic bags; `scripts/check_completed_beams.py` runs
//! the same checks on the shared A50 recordings).

use std::path::{Path, PathBuf};
use std::process::Command;

use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::marine_acoustic_msgs::Dvl;
use dvl_gapfill_ros::params::{InputType, NodeConfig, RosEnv};
use dvl_gapfill_ros::pipeline::beams_out::{QUALITY_FILLED, QUALITY_LOST, QUALITY_MEASURED};
use dvl_gapfill_tools::bag::{read_bag, McapBagWriter};
use dvl_gapfill_tools::replay::{replay, MaskSpec, ReplayOptions, SampleRecord};

const KINDS: [(&str, InputType); 3] =
    [("dvl_beams", InputType::DvlBeams), ("marine_dvl", InputType::MarineAcousticDvl), ("wl_dvl", InputType::WaterLinkedDvl)];

/// GapFillStatus.beam_source values (msg/msg/GapFillStatus.msg).
const SOURCE_MEASURED: u8 = GapFillStatus::SOURCE_MEASURED;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn make_bags(dir: &Path) {
    let out = Command::new("python3")
        .arg(repo().join("tests/peers/make_bags.py"))
        .arg("--repo")
        .arg(repo())
        .args(["write", dir.to_str().unwrap()])
        .output()
        .expect("python3 not found: install Python 3 and `python3 -m pip install rosbags==0.11.9`");
    assert!(out.status.success(), "make_bags.py failed: {}", String::from_utf8_lossy(&out.stderr));
}

/// Replays `bag_dir` masked into `out`, returns the records and the decoded
/// completed-beams messages of the output bag.
fn replay_to_bag(bag_dir: &Path, ty: InputType, mask: &str, out: &Path) -> (Vec<SampleRecord>, Vec<Dvl>) {
    let bag = read_bag(bag_dir).unwrap();
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    cfg.input_type = ty;
    let mut o = ReplayOptions::new(cfg);
    o.mask = Some(MaskSpec::parse(mask).unwrap());
    let mut w = McapBagWriter::create(out).unwrap();
    let r = replay(&bag, Some(&mut w), &o).unwrap();
    w.finish().unwrap();
    let written = read_bag(out).unwrap();
    let topic = written.topic_index("/dvl/beams_completed").expect("the output bag has /dvl/beams_completed");
    assert_eq!(written.topics[topic].type_name, "marine_acoustic_msgs/msg/Dvl");
    let msgs = written.messages.iter().filter(|m| m.topic == topic).map(|m| dvl_gapfill_msgs::decode::<Dvl>(&m.data).unwrap()).collect();
    (r.records, msgs)
}

fn projection(m: &Dvl, i: usize) -> f64 {
    let u = m.beam_unit_vec[i];
    u.x * m.velocity.x + u.y * m.velocity.y + u.z * m.velocity.z
}

/// The three acceptance checks, plus the variances, qualities and 4 × 4.
fn check_message(what: &str, rec: &SampleRecord, m: &Dvl) {
    let status = &rec.outputs.status;
    assert_eq!(m.header, status.header, "{what}: stamp and frame of the input");
    let mut measured = 0;
    for i in 0..4 {
        let var = status.beam_covariance[i * 5];
        if status.beam_source[i] == SOURCE_MEASURED {
            measured += 1;
            let input = rec.input_beams[i].expect("a measured beam arrived");
            assert_eq!(m.beam_velocity[i], input as f32, "{what}: measured beam {i} as measured");
            assert_eq!(m.beam_quality[i], QUALITY_MEASURED, "{what}: beam {i}");
        } else if m.beam_velocities_valid {
            assert_eq!(m.beam_quality[i], QUALITY_FILLED, "{what}: beam {i}");
            let err = (projection(m, i) - f64::from(m.beam_velocity[i])).abs();
            assert!(err <= 1e-6, "{what}: filled beam {i} is {err} m/s off b_i·v");
        } else {
            assert_eq!(m.beam_quality[i], QUALITY_LOST, "{what}: beam {i}");
        }
        if m.beam_velocities_valid && var.is_finite() {
            assert_eq!(m.beam_velocity_covar[i], var as f32, "{what}: beam {i}'s variance is the status diagonal");
        }
    }
    assert_eq!(usize::from(m.num_good_beams), measured, "{what}");
    match &rec.outputs.twist {
        Some(t) => {
            assert!(m.beam_velocities_valid, "{what}: a twist went out, so the beams are valid");
            let l = &t.twist.twist.linear;
            assert_eq!((m.velocity.x, m.velocity.y, m.velocity.z), (l.x, l.y, l.z), "{what}: velocity == twist");
            for r in 0..3 {
                for c in 0..3 {
                    assert_eq!(m.velocity_covar[r * 3 + c], t.twist.covariance[r * 6 + c], "{what}: velocity_covar");
                }
            }
            check_beam_covariance(what, &status.beam_covariance);
        }
        None => assert!(!m.beam_velocities_valid, "{what}: withheld, so the beams are marked invalid"),
    }
}

/// Symmetric and positive semi-definite (within rounding).
fn check_beam_covariance(what: &str, c: &[f64; 16]) {
    let m = nalgebra::Matrix4::from_row_slice(c);
    assert!(m.iter().all(|x| x.is_finite()), "{what}: 4x4 beam covariance {m}");
    assert!((m - m.transpose()).abs().max() <= 1e-12 * m.abs().max().max(1e-30), "{what}: symmetric {m}");
    let eig = m.symmetric_eigen().eigenvalues;
    assert!(eig.min() >= -1e-9 * eig.max().abs(), "{what}: PSD, eigenvalues {eig}");
}

#[test]
fn every_completed_beams_message_agrees_with_the_input_the_twist_and_the_status() {
    let bags = tempfile::tempdir().unwrap();
    make_bags(bags.path());
    let out_dir = tempfile::tempdir().unwrap();
    let mut filled = 0;
    let mut withheld = 0;
    for (kind, ty) in KINDS {
        for mask in ["random:0.3", "outage:2s:every=5s:pattern=m12:start=1s"] {
            let out = out_dir.path().join(format!("{kind}.mcap"));
            let (records, msgs) = replay_to_bag(&bags.path().join(format!("{kind}_mcap")), ty, mask, &out);
            assert_eq!(msgs.len(), records.len(), "{kind} {mask}: one message per input sample");
            for (k, (rec, m)) in records.iter().zip(&msgs).enumerate() {
                check_message(&format!("{kind} {mask} sample {k}"), rec, m);
                filled += m.beam_quality.iter().filter(|q| **q == QUALITY_FILLED).count();
                withheld += usize::from(!m.beam_velocities_valid);
            }
        }
    }
    assert!(filled > 100, "the masks filled beams: {filled}");
    assert!(withheld > 0, "the bags' beamless ping gives a message marked invalid");
}

#[test]
fn an_empty_beams_topic_switches_the_output_off() {
    let bags = tempfile::tempdir().unwrap();
    make_bags(bags.path());
    let bag = read_bag(&bags.path().join("dvl_beams_mcap")).unwrap();
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    cfg.beams_topic = None;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("off.mcap");
    let mut w = McapBagWriter::create(&out).unwrap();
    let r = replay(&bag, Some(&mut w), &ReplayOptions::new(cfg)).unwrap();
    w.finish().unwrap();
    assert!(r.records.iter().all(|x| x.outputs.beams.is_none()));
    assert!(read_bag(&out).unwrap().topic_index("/dvl/beams_completed").is_none());
}
