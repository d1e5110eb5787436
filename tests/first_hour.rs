//! The traps a new user met in the first hour (issue #14), each pinned:
//! `monitor` without a terminal, a `--mask` that leaves nothing to score,
//! replaying a bag that already holds the node's outputs, a missing model folder.

use std::path::Path;
use std::process::{Command, Stdio};

use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::sim::{SimConfig, Simulator};
use dvl_gapfill_tools::bag::{read_bag, write_mcap};
use dvl_gapfill_tools::replay::pings_bag;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
}

/// A simulated input bag (`DvlBeams` on /dvl/beams, 1 Hz); `dropout` = share of pings missing one beam.
fn input_bag(dir: &Path, n: usize, dropout: f64) -> std::path::PathBuf {
    let cfg = SimConfig { seed: 3, rate_hz: 1.0, single_dropout_prob: dropout, outage_rate_per_s: 0.0, ..SimConfig::default() };
    let mut sim = Simulator::new(cfg, BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap());
    let bag = pings_bag(&sim.take_pings(n), "/dvl/beams").unwrap();
    let path = dir.join("in.mcap");
    write_mcap(&bag, &path).unwrap();
    path
}

#[test]
fn monitor_without_a_terminal_exits_2_with_a_hint_and_no_panic() {
    let d = tempfile::tempdir().unwrap();
    let bag = input_bag(d.path(), 20, 0.0);
    let out = bin().args(["monitor", "--bag"]).arg(&bag).stdin(Stdio::null()).stdout(Stdio::piped()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("needs a terminal") && err.contains("replay"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn mask_with_nothing_to_score_exits_1_and_scores_are_null_unless_allowed() {
    let d = tempfile::tempdir().unwrap();
    // every ping already misses a beam: the mask never finds a four-beam ping to hide beams on
    let bag = input_bag(d.path(), 40, 1.0);
    let json = d.path().join("s.json");
    let run = |extra: &[&str]| {
        bin()
            .arg("replay")
            .arg(&bag)
            .arg("-o")
            .arg(d.path().join("o.mcap"))
            .args(["--mask", "random:0.3", "--quiet", "--json"])
            .arg(&json)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run(&[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("left no sample to score") && err.contains("--allow-empty-score"), "{err}");
    let out = run(&["--allow-empty-score"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: --mask random:0.3 left no sample to score"), "{err}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for row in j["rows"].as_array().unwrap() {
        assert!(row["samples"] != 0 || row["velocity_rmse"].is_null(), "a row without samples has a score: {row}");
    }
}

#[test]
fn replaying_an_output_bag_drops_the_node_outputs_from_the_copy_and_says_which() {
    let d = tempfile::tempdir().unwrap();
    let bag = input_bag(d.path(), 30, 0.1);
    let first = d.path().join("first.mcap");
    let st = bin().arg("replay").arg(&bag).arg("-o").arg(&first).arg("--quiet").output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let second = d.path().join("second.mcap");
    let st = bin().arg("replay").arg(&first).arg("-o").arg(&second).arg("--quiet").output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains("not copied") && err.contains("/dvl/twist") && err.contains("/diagnostics"), "{err}");
    let (a, b) = (read_bag(&first).unwrap(), read_bag(&second).unwrap());
    let count = |bag: &dvl_gapfill_tools::bag::Bag, name: &str| {
        let idx: Vec<usize> = bag.topics.iter().enumerate().filter(|(_, t)| t.name == name).map(|(i, _)| i).collect();
        assert_eq!(idx.len(), 1, "{name} appears {} times in the topic list", idx.len());
        bag.messages.iter().filter(|m| m.topic == idx[0]).count()
    };
    for topic in ["/dvl/twist", "/dvl/gapfill_status", "/dvl/beams"] {
        assert_eq!(count(&a, topic), count(&b, topic), "{topic}: the second replay holds one stream, as the first");
    }
    let st = bin()
        .arg("replay")
        .arg(&first)
        .arg("-o")
        .arg(d.path().join("kept.mcap"))
        .args(["--quiet", "--keep-output-topics"])
        .output()
        .unwrap();
    assert!(st.status.success());
    assert!(!String::from_utf8_lossy(&st.stderr).contains("not copied"));
}

#[test]
fn missing_model_folder_is_one_warning_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let bag = input_bag(d.path(), 10, 0.0);
    let missing = d.path().join("no_such_models");
    let out = bin()
        .arg("replay")
        .arg(&bag)
        .arg("-o")
        .arg(d.path().join("o.mcap"))
        .arg("--quiet")
        .arg("--model-dir")
        .arg(&missing)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("WARN") && l.contains("no_such_models")).collect();
    assert_eq!(warnings.len(), 1, "one warning naming the folder:\n{err}");
    assert!(err.lines().filter(|l| l.contains("WARN")).count() == 1, "no other warnings:\n{err}");
}

#[test]
fn demo_shows_the_legend_and_model_fills_with_the_shipped_models() {
    // loopback only: the demo's participants are restricted to 127.0.0.1, and
    // scripts/test.sh runs every test inside a private network namespace
    let domain = (std::process::id() % 200 + 20).to_string();
    let out = bin().args(["demo", "--duration", "30", "--seed", "2", "--domain", &domain]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("columns: stamp"), "legend missing:\n{text}");
    let model_rows = text.lines().filter(|l| l.split_whitespace().nth(2) == Some("model")).count();
    assert!(model_rows > 0, "no model fill in the demo:\n{text}");
    assert!(!String::from_utf8_lossy(&out.stderr).contains("no models"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn the_a50_preset_loads_the_shipped_a50_bank_and_fills_with_it() {
    let d = tempfile::tempdir().unwrap();
    let mut g = GeometryConfig::janus(22.5);
    g.azimuths_deg = [135.0, 225.0, 315.0, 45.0];
    let cfg = SimConfig {
        seed: 8,
        rate_hz: 10.0,
        beam_noise_mps: 0.003,
        single_dropout_prob: 0.1,
        outage_rate_per_s: 0.3,
        outage_s: [0.3, 1.0],
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(cfg, BeamGeometry::new(g).unwrap());
    let bag = pings_bag(&sim.take_pings(300), "/dvl/beams").unwrap();
    let path = d.path().join("a50.mcap");
    write_mcap(&bag, &path).unwrap();
    let out = bin()
        .arg("replay")
        .arg(&path)
        .arg("-o")
        .arg(d.path().join("o.mcap"))
        .arg("--quiet")
        .arg("--config")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/presets/water_linked_a50.yaml"))
        .args(["--input-type", "dvl_gapfill_msgs/msg/DvlBeams", "--input-topic", "/dvl/beams"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("WARN"), "every model of the A50 bank loads:\n{err}");
    // two or three beams were missing on many pings: no pattern lacked a model
    let patterns = err.lines().find(|l| l.starts_with("patterns:")).unwrap_or_default();
    let multi =
        patterns.split([' ', ',']).filter(|w| w.starts_with('m') && w.len() >= 3 && w[1..].chars().all(|c| c.is_ascii_digit())).count();
    assert!(multi > 0, "the simulation hides two or more beams somewhere: {patterns}");
    assert!(err.contains("no_model 0,"), "{err}");
}
