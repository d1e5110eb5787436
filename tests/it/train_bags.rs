//! `dvl_gapfill train --bag`: banks trained from recordings written by
//! `rosbags` (an implementation nobody on this project wrote) of simulated
//! 10 Hz pings in the Water Linked A50 geometry, for each input type and
//! storage; the few-data and wrong-topic errors; an interrupted run leaves the
//! old bank as it was. No DDS.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_sim::{SimConfig, Simulator};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn a50() -> GeometryConfig {
    let mut g = GeometryConfig::janus(22.5);
    g.azimuths_deg = [135.0, 225.0, 315.0, 45.0];
    g
}

/// `n` simulated pings (10 Hz, 3 mm/s beam noise, dropouts) as the JSON make_bags.py reads.
fn pings_json(seed: u64, n: usize, file: &Path) {
    let cfg = SimConfig {
        seed,
        rate_hz: 10.0,
        beam_noise_mps: 0.003,
        single_dropout_prob: 0.01,
        outage_rate_per_s: 0.01,
        outage_s: [1.0, 3.0],
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(cfg, BeamGeometry::new(a50()).unwrap());
    let rows: Vec<serde_json::Value> = sim
        .take_pings(n)
        .iter()
        .map(|p| {
            let valid: Vec<bool> = (0..4).map(|i| p.pattern.measured_beams().any(|m| m == i)).collect();
            serde_json::json!({"stamp": p.stamp, "beams": p.beams, "valid": valid, "velocity": [p.velocity.x, p.velocity.y, p.velocity.z]})
        })
        .collect();
    std::fs::write(file, serde_json::to_string(&rows).unwrap()).unwrap();
}

/// A rosbag2 directory of `n` simulated pings written by rosbags.
fn recording(dir: &Path, name: &str, seed: u64, n: usize, kind: &str, storage: &str) -> PathBuf {
    let json = dir.join(format!("{name}.json"));
    pings_json(seed, n, &json);
    let out = dir.join(name);
    let st = Command::new("python3")
        .arg(repo().join("tests/peers/make_bags.py"))
        .arg("--repo")
        .arg(repo())
        .arg("pings")
        .arg(&json)
        .arg(&out)
        .args(["--kind", kind, "--storage", storage])
        .output()
        .expect("python3 with rosbags (scripts/test.sh installs it)");
    assert!(st.status.success(), "make_bags.py pings: {}", String::from_utf8_lossy(&st.stderr));
    out
}

fn train(args: &[&str], bags: &[&Path]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"));
    c.arg("train").arg("--config").arg(repo().join("config/presets/water_linked_a50.yaml")).args(["--input-topic", "/dvl/beams"]);
    for b in bags {
        c.arg("--bag").arg(b);
    }
    c.args(args).env("RAYON_NUM_THREADS", "1").output().unwrap()
}

fn pooled(rows: &[serde_json::Value], missing: usize, key: &str) -> f64 {
    let (mut se, mut n) = (0.0, 0.0);
    for r in rows {
        let p = r[1].as_str().unwrap();
        let c = &r[2];
        if p.len() - 1 == missing {
            let s = c["samples"].as_f64().unwrap();
            se += c[key].as_f64().unwrap().powi(2) * s;
            n += s;
        }
    }
    (se / n).sqrt()
}

#[test]
fn a_bank_trained_on_rosbags_recordings_of_each_input_type_loads_and_beats_the_hold_on_a_held_out_recording() {
    let d = tempfile::tempdir().unwrap();
    // each input type in another storage form: sqlite3 folder, MCAP folder, bare MCAP file
    for (kind, ty, storage, bare) in [
        ("dvl_beams", "dvl_gapfill_msgs/msg/DvlBeams", "sqlite3", false),
        ("marine_dvl", "marine_acoustic_msgs/msg/Dvl", "mcap", true),
        ("wl_dvl", "dvl_msgs/msg/DVL", "mcap", false),
    ] {
        let mut bags: Vec<PathBuf> = (1..=3).map(|s| recording(d.path(), &format!("{kind}_r{s}"), s, 1500, kind, storage)).collect();
        if bare {
            let file =
                std::fs::read_dir(&bags[2]).unwrap().flatten().map(|e| e.path()).find(|p| p.extension().is_some_and(|e| e == "mcap"));
            bags[2] = file.expect("the MCAP file inside the rosbags folder");
        }
        let out = d.path().join(format!("bank_{kind}"));
        let scores = d.path().join(format!("{kind}.json"));
        let refs: Vec<&Path> = bags.iter().map(PathBuf::as_path).collect();
        let held = format!("{kind}_r3");
        let o = train(
            &[
                "--input-type",
                ty,
                "--holdout",
                &held,
                "--hidden",
                "16",
                "--epochs",
                "8",
                "--batch",
                "64",
                "--out",
                out.to_str().unwrap(),
                "--scores",
                scores.to_str().unwrap(),
            ],
            &refs,
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{kind}: {err}");
        assert!(err.contains("full pings kept") && err.contains("(held out)"), "{kind}: {err}");
        let expect = Expectation { geometry: a50(), window_len: 6, sample_period_s: Some(0.1) };
        let bank = ModelBank::load_dir_strict(&out, &expect, Backend::Fused).unwrap_or_else(|e| panic!("{kind}: {e}"));
        assert_eq!(bank.len(), 14);
        let (_, m) = bank.iter().next().unwrap();
        assert!((m.meta.sample_period_s - 0.1).abs() < 1e-3, "{kind}: period {}", m.meta.sample_period_s);
        assert!(m.meta.training.sources.iter().any(|s| s == &format!("{kind}_r1")), "{:?}", m.meta.training.sources);
        let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
        assert!(report.contains("Held-out recordings: masked replay"), "{report}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&scores).unwrap()).unwrap();
        let rows = s["holdout_single"].as_array().unwrap();
        for missing in [2, 3] {
            let (hold, model) = (pooled(rows, missing, "hold"), pooled(rows, missing, "model"));
            assert!(model < hold, "{kind}: {missing} missing: model {model} vs hold {hold}");
        }
    }
}

#[test]
fn too_few_pings_and_a_wrong_topic_are_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let short = recording(d.path(), "short", 4, 120, "wl_dvl", "mcap");
    let o = train(&["--out", d.path().join("b").to_str().unwrap()], &[&short]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("need at least 300") && err.contains("full (four-beam) pings"), "{err}");
    assert!(err.contains("short:"), "names the recording: {err}");
    let mut c = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"));
    let o = c
        .arg("train")
        .arg("--config")
        .arg(repo().join("config/presets/water_linked_a50.yaml"))
        .arg("--bag")
        .arg(&short)
        .args(["--out", d.path().join("b").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no topic `/dvl/data`") && err.contains("/dvl/beams (dvl_msgs/msg/DVL)"), "{err}");
    assert!(!d.path().join("b").exists(), "nothing written on an error");
}

#[test]
fn an_interrupted_training_leaves_the_old_bank_intact() {
    let d = tempfile::tempdir().unwrap();
    let bag = recording(d.path(), "long", 5, 3000, "wl_dvl", "mcap");
    let out = d.path().join("bank");
    std::fs::create_dir_all(&out).unwrap();
    let old: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(repo().join("models"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .map(|p| {
            let dest = out.join(p.file_name().unwrap());
            std::fs::copy(&p, &dest).unwrap();
            (dest, std::fs::read(&p).unwrap())
        })
        .collect();
    assert_eq!(old.len(), 14);
    let mut child = Command::new(env!("CARGO_BIN_EXE_dvl_gapfill"))
        .arg("train")
        .arg("--config")
        .arg(repo().join("config/presets/water_linked_a50.yaml"))
        .args(["--input-topic", "/dvl/beams", "--epochs", "50", "--out", out.to_str().unwrap()])
        .arg("--bag")
        .arg(&bag)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // wait for training to be under way (the first epoch line), then Ctrl-C
    use std::io::BufRead;
    let stderr = child.stderr.take().unwrap();
    let mut lines = std::io::BufReader::new(stderr).lines();
    let started = lines.by_ref().take(200).map_while(Result::ok).any(|l| l.contains("epoch"));
    assert!(started, "training never reported an epoch");
    let st = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(st.success());
    let status = child.wait().unwrap();
    assert!(!status.success(), "interrupted: {status:?}");
    for (f, bytes) in &old {
        assert_eq!(&std::fs::read(f).unwrap(), bytes, "{} changed", f.display());
    }
    let names: Vec<String> = std::fs::read_dir(&out).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names.len(), 14, "no other file: {names:?}");
}
