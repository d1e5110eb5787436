//! The shipped models give the golden output bits on every CPU the core is built for.
//!
//! `tests/data/golden_model_output_bits.json` holds the bits (`f64::to_bits`) of each shipped
//! MissBeamNet model's output on the fixed input of `tests/it/model_files.rs` (whose golden file
//! holds the same values as decimal text), written on x86-64 by this test with `UPDATE_GOLDEN=1`.
//! The fused pass does the same f32 operations in the same order
//! on every build (no fused multiply-add), so the bits must match exactly, not within a tolerance:
//! on x86-64 in every `Isa` build, and on aarch64 (NEON; cross-built and run under qemu-user,
//! `docs/performance.md`), alone and paired.

use std::collections::BTreeMap;
use std::path::PathBuf;

use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{Backend, Expectation, Isa, ModelBank, ModelMeta, Scratch};

fn golden_input(meta: &ModelMeta) -> Vec<f32> {
    let n = (meta.window_len + 1) * meta.features.len();
    (0..n).map(|k| (k as f32 * 0.37 + 0.1).sin() * 0.8).collect()
}

#[test]
fn every_shipped_model_gives_the_golden_output_bits_alone_paired_and_in_every_build() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let expect = Expectation { geometry: GeometryConfig::missbeamnet(), window_len: 6, sample_period_s: Some(1.0) };
    let bank = ModelBank::load_dir_strict(&root.join("models"), &expect, Backend::Fused).expect("the 14 shipped models load");
    let golden_path = root.join("tests/data/golden_model_output_bits.json");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        let mut now = BTreeMap::new();
        for (p, m) in bank.iter() {
            let mut out = [0.0; 3];
            m.predict(&golden_input(&m.meta), &mut Scratch::default(), &mut out).unwrap();
            now.insert(p.name(), bits(&out[..m.meta.output_size()]));
        }
        std::fs::write(&golden_path, serde_json::to_string_pretty(&now).unwrap()).unwrap();
    }
    let text = std::fs::read_to_string(&golden_path).expect("golden file (UPDATE_GOLDEN=1 writes it)");
    let want: BTreeMap<String, Vec<u64>> = serde_json::from_str(&text).expect("golden JSON");
    assert_eq!(want.len(), 14);
    for (p, m) in bank.iter() {
        let k = m.meta.output_size();
        let golden = &want[&p.name()];
        let x = golden_input(&m.meta);
        let mut alone = [0.0; 3];
        m.predict(&x, &mut Scratch::default(), &mut alone).unwrap();
        assert_eq!(&bits(&alone[..k]), golden, "{}: {:?} ({})", p.name(), &alone[..k], Isa::best().name());
        let other: Vec<f32> = x.iter().map(|v| v * 0.5).collect();
        let (mut first, mut second) = ([0.0; 3], [0.0; 3]);
        m.predict_pair([&x, &other], &mut Default::default(), [&mut first, &mut second]).unwrap();
        assert_eq!(&bits(&first[..k]), golden, "{}: paired", p.name());
        let fused = m.weights.fused();
        for isa in Isa::ALL {
            let mut raw = [0.0f32; 3];
            if fused.forward_on(isa, &x, &mut Scratch::default(), &mut raw[..k]) {
                let scaled: Vec<f64> = (0..k).map(|i| raw[i] as f64 * m.meta.target_scale[i]).collect();
                assert_eq!(&bits(&scaled), golden, "{}: the {} build", p.name(), isa.name());
            }
        }
    }
}
