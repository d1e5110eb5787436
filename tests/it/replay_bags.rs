//! Replay on bags written by an independent implementation (`rosbags`, Python),
//! for each input type in MCAP and sqlite3; the output MCAP read back by
//! `rosbags` with every added message decoded; a corrupt bag is an error.

use std::path::{Path, PathBuf};
use std::process::Command;

use dvl_gapfill_ros::params::{InputType, NodeConfig, RosEnv};
use dvl_gapfill_tools::bag::read_bag;
use dvl_gapfill_tools::replay::{replay, ReplayOptions};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn python(args: &[&str]) -> std::process::Output {
    let out = Command::new("python3")
        .arg(repo().join("tests/peers/make_bags.py"))
        .arg("--repo")
        .arg(repo())
        .args(args)
        .output()
        .expect("python3 not found: install Python 3 and `python3 -m pip install rosbags==0.11.9`");
    assert!(
        out.status.success(),
        "make_bags.py {args:?} failed (is rosbags installed? `python3 -m pip install rosbags==0.11.9`): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

const KINDS: [(&str, InputType); 3] =
    [("dvl_beams", InputType::DvlBeams), ("marine_dvl", InputType::MarineAcousticDvl), ("wl_dvl", InputType::WaterLinkedDvl)];

fn make_bags() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    python(&["write", dir.path().to_str().unwrap()]);
    dir
}

fn storage_file(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3")))
        .expect("storage file in the rosbags bag directory")
}

#[test]
fn rosbags_bags_of_every_input_type_and_storage_replay_and_read_back() {
    let bags = make_bags();
    let out_dir = tempfile::tempdir().unwrap();
    for (kind, ty) in KINDS {
        for storage in ["mcap", "sqlite3"] {
            let dir = bags.path().join(format!("{kind}_{storage}"));
            // library: both the directory and the bare storage file read the same
            let a = read_bag(&dir).unwrap_or_else(|e| panic!("{kind}/{storage}: {e}"));
            let b = read_bag(&storage_file(&dir)).unwrap();
            assert_eq!(a, b, "{kind}/{storage}: dir vs file");
            assert_eq!(a.messages.len(), 120, "{kind}/{storage}: 60 DVL + 60 pressure");
            let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
            cfg.input_type = ty;
            let r = replay::<std::io::Cursor<Vec<u8>>>(&a, None, &ReplayOptions::new(cfg)).unwrap();
            assert_eq!(r.summary.samples, 60, "{kind}/{storage}");
            assert_eq!(r.summary.undecodable, 0);
            // ping 50 has no beam: status only; every other ping has a velocity
            assert_eq!(r.summary.twists, 59, "{kind}/{storage}: {}", r.summary.text());
            assert_eq!(r.summary.patterns.get("m12"), Some(&10));
            assert_eq!(r.summary.patterns.get("m3"), Some(&1));
            assert_eq!(r.summary.episodes.len(), 2);

            // CLI: replay the directory with the shipped params file, read back with rosbags
            let out = out_dir.path().join(format!("{kind}_{storage}.mcap"));
            let st = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
                .args(["replay", dir.to_str().unwrap(), "-o", out.to_str().unwrap(), "--quiet", "--config"])
                .arg(repo().join("config/params.yaml"))
                .args(["--input-type", ty.ros_name()])
                .output()
                .unwrap();
            assert!(st.status.success(), "{kind}/{storage}: {}", String::from_utf8_lossy(&st.stderr));
            let back = python(&["check", out.to_str().unwrap()]);
            let j: serde_json::Value = serde_json::from_slice(&back.stdout).unwrap();
            let c = &j["counts"];
            assert_eq!(c["/dvl/beams"], 60, "{j}");
            assert_eq!(c["/pressure"], 60, "{j}");
            assert_eq!(c["/dvl/twist"], 59, "{j}");
            assert_eq!(c["/dvl/gapfill_status"], 60, "{j}");
            assert!(c["/diagnostics"].as_u64().unwrap_or(0) >= 11, "one per second of 12 s: {j}");
            assert_eq!(j["types"]["/dvl/twist"], "geometry_msgs/msg/TwistWithCovarianceStamped");
            assert_eq!(j["types"]["/dvl/beams"], ty.ros_name());
            assert_eq!(j["first"]["/dvl/gapfill_status"], "full");
            assert_eq!(j["first"]["/diagnostics"], "dvl_gapfill: DVL gap fill");
            // the first twist rosbags decoded is the first twist replay computed
            let t0 = r.records.iter().find_map(|x| x.outputs.twist.clone()).unwrap();
            // (exact: Python's repr round-trips, Rust's str::parse is correctly rounded)
            let num = |k: usize| j["first"]["/dvl/twist"][k].as_str().unwrap().parse::<f64>().unwrap();
            assert_eq!(num(0), t0.twist.twist.linear.x);
            assert_eq!(num(1), t0.twist.covariance[0]);
        }
    }
}

#[test]
fn corrupt_and_wrong_bags_are_errors_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("bad.mcap");
    std::fs::write(&m, b"\x89MCAP0\r\nthis is not an mcap file at all").unwrap();
    let e = read_bag(&m).unwrap_err().to_string();
    assert!(e.contains("bad.mcap"), "{e}");
    let s = d.path().join("bad.db3");
    std::fs::write(&s, b"SQLite format 3\0garbage garbage garbage").unwrap();
    let e = read_bag(&s).unwrap_err().to_string();
    assert!(e.contains("bad.db3"), "{e}");
    let e = read_bag(&d.path().join("x.bag")).unwrap_err().to_string();
    assert!(e.contains("unknown bag format"), "{e}");
    // a truncated real bag
    let bags = make_bags();
    let f = storage_file(&bags.path().join("dvl_beams_mcap"));
    let bytes = std::fs::read(&f).unwrap();
    let t = d.path().join("trunc.mcap");
    std::fs::write(&t, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_bag(&t).unwrap_err().to_string();
    assert!(e.contains("trunc.mcap"), "{e}");
    // wrong input type: error names the topic and both types
    let bag = read_bag(&bags.path().join("wl_dvl_mcap")).unwrap();
    let cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    let e = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &ReplayOptions::new(cfg.clone())).unwrap_err().to_string();
    assert!(e.contains("/dvl/beams") && e.contains("dvl_msgs/msg/DVL"), "{e}");
    let mut c2 = cfg;
    c2.input_topic = "nope".into();
    let e = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &ReplayOptions::new(c2)).unwrap_err().to_string();
    assert!(e.contains("/nope") && e.contains("topics:"), "{e}");
}

#[test]
fn csv_input_with_mask_json_and_report_through_the_cli() {
    use dvl_gapfill_core::geometry::BeamGeometry;
    use dvl_gapfill_sim::{SimConfig, Simulator};
    let g = BeamGeometry::new(Default::default()).unwrap();
    let pings =
        Simulator::new(SimConfig { seed: 2, single_dropout_prob: 0.0, outage_rate_per_s: 0.0, ..SimConfig::default() }, g).take_pings(120);
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("data.csv");
    let mut text = String::from("beam 1,beam 2,beam 3,beam 4,altitude,x speed,y speed,z speed\n");
    for p in &pings {
        let b = p.beams;
        text.push_str(&format!("{},{},{},{},{},{},{},{}\n", b[0], b[1], b[2], b[3], p.altitude, p.velocity.x, p.velocity.y, p.velocity.z));
    }
    std::fs::write(&csv, text).unwrap();
    let out = d.path().join("out.mcap");
    let json = d.path().join("scores.json");
    let rep = d.path().join("report");
    let st = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
        .args(["replay", csv.to_str().unwrap(), "-o", out.to_str().unwrap(), "--mask", "random:0.2", "--seed", "7", "--json"])
        .arg(&json)
        .arg("--report")
        .arg(&rep)
        .arg("--model-dir")
        .arg(repo().join("models"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains("replay: 120 samples") && err.contains("throughput:") && err.contains("patterns: full"), "{err}");
    let bag = read_bag(&out).unwrap();
    let beams = bag.topic_index("/dvl/beams").unwrap();
    assert_eq!(bag.topics[beams].type_name, "dvl_gapfill_msgs/msg/DvlBeams");
    let first: Vec<_> = bag.messages.iter().filter(|m| m.topic == beams).take(3).map(|m| m.log_time_ns).collect();
    assert_eq!(first, [0, 1_000_000_000, 2_000_000_000], "stamps k·1 s");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["mask"]["kind"], "random");
    assert_eq!(j["seed"], 7);
    let rows: Vec<dvl_gapfill_tools::eval::Row> = serde_json::from_value(j["rows"].clone()).unwrap();
    for m in ["model", "hold", "adaptive_hold", "average", "virtual_beam"] {
        assert!(rows.iter().any(|r| r.method == m && r.samples > 0), "{m}: {rows:?}");
    }
    assert!(rep.join("report.md").exists() && rep.join("error_hist.png").exists());
    // bad mask: usage error (exit 2) naming the flag
    let st = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
        .args(["replay", csv.to_str().unwrap(), "-o", out.to_str().unwrap(), "--mask", "random:7"])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("--mask"));
}

#[test]
fn a_corrupt_message_inside_a_good_bag_is_counted_not_a_panic() {
    use dvl_gapfill_core::geometry::BeamGeometry;
    use dvl_gapfill_sim::{SimConfig, Simulator};
    use dvl_gapfill_tools::replay::pings_bag;
    let pings = Simulator::new(SimConfig::default(), BeamGeometry::new(Default::default()).unwrap()).take_pings(30);
    let mut bag = pings_bag(&pings, "/dvl/beams").unwrap();
    bag.messages[5].data.truncate(9);
    bag.messages[6].data = vec![0xff; 4000];
    bag.messages[7].data.clear();
    let cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    let r = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &ReplayOptions::new(cfg)).unwrap();
    assert_eq!(r.summary.undecodable, 3);
    assert_eq!(r.summary.samples, 27);
}

/// Three synthetic recordings (different seeds, with dropouts) as MCAP files in `dir`.
fn synthetic_recordings(dir: &Path) -> Vec<PathBuf> {
    use dvl_gapfill_core::geometry::BeamGeometry;
    use dvl_gapfill_sim::{SimConfig, Simulator};
    (1..=3)
        .map(|seed| {
            let sim = SimConfig { seed, single_dropout_prob: 0.05, outage_rate_per_s: 0.02, ..SimConfig::default() };
            let pings = Simulator::new(sim, BeamGeometry::new(Default::default()).unwrap()).take_pings(400);
            let path = dir.join(format!("rec{seed}.mcap"));
            dvl_gapfill_tools::bag::write_mcap(&dvl_gapfill_tools::replay::pings_bag(&pings, "/dvl/beams").unwrap(), &path).unwrap();
            path
        })
        .collect()
}

fn replay_cli(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dvl_gapfill")).arg("replay").args(args).arg("--quiet").output().unwrap()
}

#[test]
fn replay_jobs_runs_several_inputs_at_once_with_the_outputs_of_one_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let recs = synthetic_recordings(dir.path());
    let (many, json) = (dir.path().join("many"), dir.path().join("json"));
    let mut args: Vec<&std::ffi::OsStr> = recs.iter().map(|p| p.as_os_str()).collect();
    args.extend(["-o".as_ref(), many.as_os_str(), "--json".as_ref(), json.as_os_str()]);
    args.extend(["--jobs", "2", "--mask", "random:0.2"].map(std::ffi::OsStr::new));
    let out = replay_cli(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let order: Vec<usize> = ["rec1.mcap", "rec2.mcap", "rec3.mcap"].iter().map(|n| stderr.find(&format!("many/{n}")).unwrap()).collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "summaries in input order:\n{stderr}");
    for rec in &recs {
        let single = dir.path().join("single.mcap");
        let single_json = dir.path().join("single.json");
        let o = replay_cli(&[
            rec.as_os_str(),
            "-o".as_ref(),
            single.as_os_str(),
            "--json".as_ref(),
            single_json.as_os_str(),
            "--mask".as_ref(),
            "random:0.2".as_ref(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stem = rec.file_stem().unwrap().to_str().unwrap();
        assert_eq!(read_bag(&single).unwrap(), read_bag(&many.join(format!("{stem}.mcap"))).unwrap(), "{stem}: same output bag");
        let rows = |p: &Path| serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(p).unwrap()).unwrap()["rows"].clone();
        assert_eq!(rows(&single_json), rows(&json.join(format!("{stem}.json"))), "{stem}: same score rows");
    }
}

#[test]
fn replay_of_several_inputs_refuses_two_with_one_stem_and_reports_each_failure() {
    let dir = tempfile::tempdir().unwrap();
    let recs = synthetic_recordings(dir.path());
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let twin = other.join("rec1.mcap");
    std::fs::copy(&recs[0], &twin).unwrap();
    let out_dir = dir.path().join("out");
    let o = replay_cli(&[recs[0].as_os_str(), twin.as_os_str(), "-o".as_ref(), out_dir.as_os_str()]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("would both write rec1.mcap"));
    // one broken input: the others are still written, the failure names it, the exit is non-zero
    let broken = dir.path().join("broken.mcap");
    std::fs::write(&broken, b"not an mcap").unwrap();
    let o = replay_cli(&[
        recs[1].as_os_str(),
        broken.as_os_str(),
        recs[2].as_os_str(),
        "-o".as_ref(),
        out_dir.as_os_str(),
        "--jobs".as_ref(),
        "3".as_ref(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("replay of") && stderr.contains("broken.mcap"), "{stderr}");
    assert!(out_dir.join("rec2.mcap").exists() && out_dir.join("rec3.mcap").exists(), "{stderr}");
    assert!(!out_dir.join("broken.mcap").exists());
}
