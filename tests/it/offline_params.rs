//! The offline commands take `--ros-args` as the node does (issue #41, item 2):
//! several `--params-file` and `-p`, resolved by the node's code path. A replay with
//! them writes the same bytes as a replay with one merged file, and a bad `-p` is
//! refused by `replay`, `train`, `eval` and `calibrate` with the node's message, exit 2.
//! No DDS: `node --check` stops before starting it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dvl_gapfill_rosargs::{read_params_file, ParamValue};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bin(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dvl_gapfill")).args(args).output().expect("runs the binary")
}

/// A synthetic 1 Hz DvlBeams recording with dropouts and outages, as MCAP.
fn recording(dir: &Path) -> PathBuf {
    use dvl_gapfill_core::geometry::BeamGeometry;
    use dvl_gapfill_sim::{SimConfig, Simulator};
    let sim = SimConfig { seed: 4, single_dropout_prob: 0.1, outage_rate_per_s: 0.03, ..SimConfig::default() };
    let pings = Simulator::new(sim, BeamGeometry::new(Default::default()).unwrap()).take_pings(300);
    let path = dir.join("rec.mcap");
    dvl_gapfill_tools::bag::write_mcap(&dvl_gapfill_tools::replay::pings_bag(&pings, "/dvl/beams").unwrap(), &path).unwrap();
    path
}

/// One params file holding `files` merged in order (later wins) and then `extra`, written
/// with dotted names, as a user would merge them by hand.
fn merged_file(dir: &Path, files: &[PathBuf], extra: (&str, ParamValue)) -> PathBuf {
    let mut merged: BTreeMap<String, ParamValue> = BTreeMap::new();
    for f in files {
        for (name, a) in read_params_file(f, "/dvl_gapfill").unwrap() {
            merged.insert(name, a.value);
        }
    }
    merged.insert(extra.0.to_string(), extra.1);
    let mut text = String::from("dvl_gapfill:\n  ros__parameters:\n");
    for (name, value) in &merged {
        text += &format!("    {name}: {value}\n");
    }
    let path = dir.join("merged.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

fn ok(o: &Output) -> &Output {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn replay_with_two_params_files_and_a_p_rule_equals_the_replay_of_the_merged_file_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let (params, preset) = (repo().join("config/params.yaml"), repo().join("config/presets/teledyne_workhorse.yaml"));
    let merged = merged_file(dir.path(), &[params.clone(), preset.clone()], ("engine.method", ParamValue::Str("adaptive_hold".into())));
    let (a, b, c) = (dir.path().join("ros_args.mcap"), dir.path().join("merged.mcap"), dir.path().join("default.mcap"));
    let replay = |out: &Path, tail: &[&std::ffi::OsStr]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["replay".as_ref(), rec.as_os_str(), "-o".as_ref(), out.as_os_str(), "--quiet".as_ref()];
        args.extend_from_slice(tail);
        ok(&bin(&args)).stderr.clone()
    };
    replay(
        &a,
        &[
            "--ros-args".as_ref(),
            "--params-file".as_ref(),
            params.as_os_str(),
            "--params-file".as_ref(),
            preset.as_os_str(),
            "-p".as_ref(),
            "engine.method:=adaptive_hold".as_ref(),
        ],
    );
    replay(&b, &["--config".as_ref(), merged.as_os_str()]);
    replay(&c, &["--config".as_ref(), params.as_os_str()]);
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    assert!(bytes(&a) == bytes(&b), "--ros-args and the merged file give other output bytes");
    // the override is not a no-op: the default method fills otherwise
    assert!(bytes(&a) != bytes(&c), "engine.method:=adaptive_hold changed nothing");
}

/// The node's message for `ros_args` (`node --check` stops before DDS).
fn node_message(ros_args: &[&str]) -> String {
    let args: Vec<&std::ffi::OsStr> = ["node", "--check", "--ros-args"].iter().chain(ros_args).map(std::ffi::OsStr::new).collect();
    let o = bin(&args);
    assert_eq!(o.status.code(), Some(2), "node --check {ros_args:?}");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_bad_p_rule_is_refused_by_every_offline_command_with_the_nodes_message_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let (out, bank) = (dir.path().join("out.mcap"), dir.path().join("bank"));
    let rec_s = rec.to_str().unwrap();
    let commands: [Vec<&str>; 4] = [
        vec!["replay", rec_s, "-o", out.to_str().unwrap()],
        vec!["calibrate", rec_s],
        vec!["eval", "--bag", rec_s],
        vec!["train", "--bag", rec_s, "--out", bank.to_str().unwrap()],
    ];
    let bad: [&[&str]; 3] = [
        &["-p", "engine.metod:=adaptive_hold"], // unknown key
        &["-p", "engine.method:=3"],            // wrong type
        &["-p", "geometry.tilt_deg:=95"],       // out of range
    ];
    for rule in bad {
        let expected = node_message(rule);
        assert!(expected.contains(rule[1].split(":=").next().unwrap()) || expected.contains("engine.method"), "{expected}");
        for cmd in &commands {
            let args: Vec<&std::ffi::OsStr> = cmd.iter().chain(&["--ros-args"]).chain(rule).map(std::ffi::OsStr::new).collect();
            let o = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill")).args(&args).current_dir(dir.path()).output().unwrap();
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{cmd:?} {rule:?}: {stderr}");
            assert_eq!(stderr, expected, "{cmd:?} {rule:?}: not the node's message");
        }
    }
    assert!(!out.exists(), "nothing written");
}
