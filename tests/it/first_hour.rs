//! The traps a new user met in the first hour (issue #14), each pinned:
//! `monitor` without a terminal, a `--mask` that leaves nothing to score,
//! replaying a bag that already holds the node's outputs, a missing model folder; and
//! the first minute (issue #27): the scripted demo, its README capture, the A50 preset's demo.

use std::path::Path;
use std::process::{Command, Stdio};

use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_sim::{SimConfig, Simulator};
use dvl_gapfill_tools::bag::{read_bag, write_mcap};
use dvl_gapfill_tools::replay::pings_bag;

use crate::common;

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

/// The scripted demo's stdout at ten times its speed (`extra` appended), and its stderr.
fn demo(extra: &[&str]) -> (String, String) {
    // loopback only: the demo's participants are restricted to 127.0.0.1, and
    // scripts/test.sh runs every test inside a private network namespace
    // its own DDS domain per run: the tests run in parallel
    let domain = common::unique_domain().to_string();
    let out = bin().args(["demo", "--duration", "2.5", "--speed", "10", "--domain", &domain]).args(extra).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string());
    assert!(out.status.success(), "{stderr}");
    (stdout, stderr)
}

/// The lines of the README's demo capture (the code block after its marker).
fn readme_capture() -> Vec<String> {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let after = readme.split("<!-- demo capture:").nth(1).expect("README has the demo capture marker");
    let block = after.split("```").nth(1).expect("a code block after the marker");
    block.lines().filter(|l| !l.trim().is_empty()).map(str::to_string).collect()
}

/// True when `wanted` appear in `text`'s lines in this order (other lines between them).
fn in_order(text: &str, wanted: &[String]) -> Result<(), String> {
    let mut lines = text.lines();
    for w in wanted {
        if !lines.any(|l| l == w) {
            return Err(format!("README capture line not in the demo's output (in order):\n{w}"));
        }
    }
    Ok(())
}

#[test]
fn the_scripted_demo_shows_every_kind_of_sample_the_same_on_every_run_and_matches_the_readme() {
    let (text, err) = demo(&[]);
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split_whitespace().collect()).filter(|w: &Vec<&str>| w.len() > 3).collect();
    let kind = |ptn_len: usize, fill: &str| rows.iter().filter(|w| w[1].len() == ptn_len && w[2] == fill).count();
    assert!(text.contains("columns: stamp"), "legend missing:\n{text}");
    assert!(kind(4, "measured") >= 10, "full pings:\n{text}");
    assert!(kind(2, "measured") >= 1, "a one-beam exact solve:\n{text}");
    assert!(kind(3, "model") >= 2 && kind(4, "model") >= 5, "2- and 3-missing model fills, an outage:\n{text}");
    // the faulty beam: its legend says it was excluded, its row shows X and the DVL's own solve's error
    let spike = text.lines().position(|l| l.contains("-- beam 3 spiked") && l.contains(": excluded (residual)")).expect(&text);
    let row = text.lines().nth(spike + 1).unwrap_or_default();
    assert!(row.trim_start().starts_with("8.0 ") && row.contains(" 1M2M3X4M ") && row.contains("  dvl "), "{row}");
    let w: Vec<f64> = row.split_whitespace().rev().step_by(2).take(2).map(|x| x.parse().unwrap_or(f64::NAN)).collect();
    assert!(w[0] > 3.0 * w[1], "the DVL's own solve ({}) is far worse than the node's ({}): {row}", w[0], w[1]);
    let first = text.lines().find(|l| l.starts_with("demo:")).and_then(|l| l.split("first twist after ").nth(1)).unwrap_or_default();
    let first_s: f64 = first.split(' ').next().unwrap_or_default().parse().unwrap_or(f64::INFINITY);
    // 2 s on an idle machine (the issue's check: `timeout 25 dvl_gapfill demo`); the suite runs
    // other DDS tests beside this one, so discovery may take longer here
    assert!(first_s <= 5.0, "first twist after {first}");
    assert!(!err.contains("no models"), "{err}");
    // the same lines on every run: the table of the first 20 s cycle (the header and summary
    // carry wall times and the domain; where --duration cuts the second cycle varies)
    let cycle = |t: &str| {
        let rows: Vec<String> = t.lines().skip_while(|l| !l.starts_with("columns:")).map(String::from).collect();
        let end = rows.iter().position(|l| l.trim_start().starts_with("19.0 ")).expect("the cycle's last ping");
        rows[..=end].to_vec()
    };
    assert_eq!(cycle(&text), cycle(&demo(&[]).0), "a second run printed other lines");
    in_order(&text, &readme_capture()).unwrap();
    // the check can fail: an edited capture line is not found
    let mut edited = readme_capture();
    edited[2] = edited[2].replace('2', "3");
    assert!(in_order(&text, &edited).is_err());
}

#[test]
fn the_a50_preset_demo_runs_at_10_hz_with_its_own_bank() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let preset = dir.join("config/presets/water_linked_a50.yaml");
    let (text, err) = demo(&["--preset", preset.to_str().unwrap()]);
    assert!(text.contains("simulated DVL 10 Hz"), "{text}");
    let outage_model = text.lines().filter(|l| l.contains(" m123 ") && l.contains(" model ")).count();
    assert!(outage_model >= 30, "the 4 s outage is filled by the A50 bank's m123 at 10 Hz:\n{text}");
    assert!(!err.contains("WARN"), "every model of the A50 bank loads:\n{err}");
    assert!(bin().args(["demo", "--preset", "no_such_preset"]).output().unwrap().status.code() == Some(2));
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

/// A rosbag2 folder `dir/rec` (metadata.yaml + one MCAP file) of 20 simulated pings.
fn bag_folder(dir: &Path) -> std::path::PathBuf {
    let folder = dir.join("rec");
    std::fs::create_dir(&folder).unwrap();
    let file = input_bag(&folder, 20, 0.1);
    std::fs::rename(file, folder.join("rec_0.mcap")).unwrap();
    std::fs::write(
        folder.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [rec_0.mcap]\n",
    )
    .unwrap();
    folder
}

/// Every file in `dir` (not its folders) with its bytes.
fn snapshot(dir: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    files.sort();
    files
}

#[test]
fn replay_and_train_refuse_an_output_that_is_or_lies_inside_their_input_and_leave_it_untouched() {
    let d = tempfile::tempdir().unwrap();
    let single = input_bag(d.path(), 20, 0.1);
    let before = std::fs::read(&single).unwrap();
    let folder = bag_folder(d.path());
    let folder_before = snapshot(&folder);
    let file_in_folder = folder.join("rec_0.mcap");
    let refused = |args: &[&std::ffi::OsStr], what: &str| {
        let out = bin().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("never"), "{what}: the error says why: {err}");
    };
    let os = |p: &Path| p.as_os_str().to_owned();
    let (replay, o) = (std::ffi::OsString::from("replay"), std::ffi::OsString::from("-o"));
    refused(&[&replay, &os(&single), &o, &os(&single)], "output = input file");
    refused(&[&replay, &os(&folder), &o, &os(&folder.join("out.mcap"))], "output inside the input's bag folder");
    refused(&[&replay, &os(&file_in_folder), &o, &os(&folder.join("out.mcap"))], "output beside the given file in its bag folder");
    refused(&[&replay, &os(&file_in_folder), &o, &os(&file_in_folder)], "output = the bag folder's file");
    let (json, out_dir) = (std::ffi::OsString::from("--json"), d.path().join("out.mcap"));
    refused(&[&replay, &os(&folder), &o, &os(&out_dir), &json, &os(&folder.join("scores.json"))], "--json inside an input");
    assert!(!out_dir.exists(), "a refused run writes nothing");
    let train: Vec<std::ffi::OsString> = ["train", "--bag"].map(Into::into).to_vec();
    let mut args = train.clone();
    args.extend([os(&folder), "--out".into(), os(&folder.join("models"))]);
    refused(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>(), "train --out inside a --bag folder");
    assert_eq!(std::fs::read(&single).unwrap(), before, "the input file is unchanged");
    assert_eq!(snapshot(&folder), folder_before, "the bag folder is unchanged (no file added)");
    // an output beside the input is written, through a temporary renamed into place
    let ok = bin().args([&replay, &os(&single), &o, &os(&out_dir), &"--quiet".into()]).output().unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(out_dir.is_file());
    let leftovers: Vec<_> = snapshot(d.path()).into_iter().filter(|(p, _)| p.to_string_lossy().contains(".partial-")).collect();
    assert!(leftovers.is_empty(), "no temporary left behind");
}
