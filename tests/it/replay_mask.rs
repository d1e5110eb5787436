//! `--mask` scoring agrees with `eval` on the same data and patterns, and the
//! report writes readable PNGs of the documented sizes.

use std::path::PathBuf;

use dvl_gapfill_core::engine::Method;
use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_sim::{SimConfig, Simulator};
use dvl_gapfill_tools::data::Record;
use dvl_gapfill_tools::eval::{self, EvalOptions};
use dvl_gapfill_tools::replay::{pings_bag, replay, MaskSpec, ReplayOptions};
use dvl_gapfill_tools::report::{self, write_report};

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn config() -> NodeConfig {
    let mut c = NodeConfig::defaults(&RosEnv::default()).unwrap();
    c.model_dir = Some(models());
    c
}

fn clean_pings(n: usize, seed: u64) -> Vec<dvl_gapfill_sim::SimPing> {
    let cfg = SimConfig {
        seed,
        rate_hz: 1.0,
        beam_noise_mps: 0.0,
        single_dropout_prob: 0.0,
        outage_rate_per_s: 0.0,
        start_stamp: 1000.0,
        ..SimConfig::default()
    };
    Simulator::new(cfg, BeamGeometry::new(Default::default()).unwrap()).take_pings(n)
}

#[test]
fn outage_mask_reproduces_eval_sustained_rmse_within_one_percent() {
    let cfg = config();
    let pings = clean_pings(400, 5);
    let records: Vec<Record> = pings.iter().map(|p| Record { beams: p.beams, altitude: p.altitude, velocity: p.velocity }).collect();
    let expect = Expectation {
        geometry: cfg.engine.geometry.clone(),
        window_len: cfg.engine.window.length,
        sample_period_s: Some(cfg.engine.sample_period_s),
    };
    let bank = ModelBank::load_dir(&models(), &expect, Backend::Fused);
    assert!(bank.len() >= 10, "shipped models load: {:?}", bank.problems);
    let len = 10usize;
    let gap = cfg.engine.window.length + 2;
    let opts = EvalOptions { engine: cfg.engine.clone(), outages: vec![len], ..EvalOptions::default() };
    let want = eval::sustained(&records, &bank, &opts, len).unwrap();
    let bag = pings_bag(&pings, "/dvl/beams").unwrap();
    let mut compared = 0;
    for p in ["m12", "m134", "m2"] {
        let pat = Pattern::parse(p).unwrap();
        let spec = MaskSpec::parse(&format!("outage:{len}s:every={}s:pattern={p}:start={gap}s", len + gap)).unwrap();
        let mut o = ReplayOptions::new(cfg.clone());
        o.mask = Some(spec);
        let got = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &o).unwrap();
        for m in [Method::Model, Method::Hold, Method::Average, Method::VirtualBeam] {
            let w = want.iter().find(|r| r.method == m.name() && r.pattern == pat.missing_list()).unwrap();
            let g = got
                .rows
                .iter()
                .find(|r| r.method == m.name() && r.pattern == pat.missing_list())
                .unwrap_or_else(|| panic!("no row {m:?} {p}: {:?}", got.rows));
            assert_eq!(g.samples, w.samples, "{p} {m:?}: same pings scored");
            assert_eq!(g.outage_s, len as f64);
            let rel = (g.velocity_rmse - w.velocity_rmse).abs() / w.velocity_rmse.max(1e-12);
            eprintln!("{p} {:>12}: replay {:.6e} eval {:.6e} ({} pings)", m.name(), g.velocity_rmse, w.velocity_rmse, g.samples);
            // one missing beam: both are ~1e-16 (exact three-beam solution); compare absolutely
            if w.velocity_rmse > 1e-9 {
                assert!(rel < 0.01, "{p} {m:?}: replay {} vs eval {} ({:.3} %)", g.velocity_rmse, w.velocity_rmse, 100.0 * rel);
            } else {
                assert!(g.velocity_rmse < 1e-9, "{p} {m:?}: {}", g.velocity_rmse);
            }
            compared += 1;
        }
        // the model is not the hold: the comparison can tell methods apart
        let gm = got.rows.iter().find(|r| r.method == "model").unwrap();
        let gh = got.rows.iter().find(|r| r.method == "hold").unwrap();
        if pat.missing_count() >= 2 {
            assert_ne!(gm.velocity_rmse, gh.velocity_rmse, "{p}");
        }
    }
    assert_eq!(compared, 12);
}

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert!(b.len() > 1000, "{}: {} bytes", path.display(), b.len());
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}: PNG magic", path.display());
    assert_eq!(&b[12..16], b"IHDR", "{}: IHDR first", path.display());
    let w = u32::from_be_bytes([b[16], b[17], b[18], b[19]]);
    let h = u32::from_be_bytes([b[20], b[21], b[22], b[23]]);
    (w, h)
}

#[test]
fn report_writes_markdown_and_pngs_of_the_documented_sizes() {
    let cfg = SimConfig {
        seed: 3,
        rate_hz: 1.0,
        beam_noise_mps: 0.005,
        single_dropout_prob: 0.03,
        outage_rate_per_s: 0.02,
        outage_s: [4.0, 12.0],
        start_stamp: 1000.0,
        ..SimConfig::default()
    };
    let pings = Simulator::new(cfg, BeamGeometry::new(Default::default()).unwrap()).take_pings(300);
    let bag = pings_bag(&pings, "/dvl/beams").unwrap();
    let mut o = ReplayOptions::new(config());
    o.mask = Some(MaskSpec::parse("random:0.1").unwrap());
    o.bag_name = "synthetic".into();
    let out = replay::<std::io::Cursor<Vec<u8>>>(&bag, None, &o).unwrap();
    assert!(!out.rows.is_empty());
    let dir = tempfile::tempdir().unwrap();
    let files = write_report(dir.path(), &out, &o).unwrap();
    assert_eq!(files.len(), 5, "{files:?}");
    for (name, size) in [
        ("velocity.png", report::VELOCITY_PNG),
        ("beams.png", report::BEAMS_PNG),
        ("patterns.png", report::PATTERNS_PNG),
        ("error_hist.png", report::HIST_PNG),
    ] {
        assert_eq!(png_size(&dir.path().join(name)), size, "{name}");
    }
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for s in ["velocity.png", "beams.png", "patterns.png", "error_hist.png", "| model |", "outage episodes"] {
        assert!(md.contains(s), "report.md lacks {s}:\n{md}");
    }
    if let Ok(keep) = std::env::var("DVL_GAPFILL_KEEP_REPORT") {
        for f in &files {
            std::fs::copy(f, PathBuf::from(&keep).join(f.file_name().unwrap())).unwrap();
        }
    }
}
