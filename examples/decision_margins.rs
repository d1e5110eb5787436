//! How firm the self-scoring's method choices are on a MissBeamNet-format
//! CSV: the node's engine (defaults, shipped bank from `models/`) steps
//! through every row; after each full ping every pattern's live report gives
//! the evidence behind its choice and the choice's lead over its challengers
//! (`PatternReport::evidence`, `PatternReport::decision_z`). Printed per
//! missing-beam count: how often the choice could move (evidence ≥
//! `MIN_EVIDENCE`), how often it led every challenger by z ≥ `SWITCH_Z` (where
//! more model passes would not change it soon) or tied with them exactly (on
//! synthesized beams every method solves one missing beam exactly), the
//! median lead, the switches, and
//! the model passes per full ping. This is the measurement behind "spend model
//! passes where the decision is still uncertain" (docs/performance.md).
//!
//! Run: `cargo run --release --example decision_margins -- CSV [MISSIONS|all] [PASSES_PER_PING]`,
//! e.g. `… ../shared/data/beamsnet/beamsnet_trainval.csv 8,9 0` (missions as `eval --missions`).

use std::path::{Path, PathBuf};

use dvl_gapfill_core::calibration::{MIN_EVIDENCE, SWITCH_Z};
use dvl_gapfill_core::engine::{Engine, EngineConfig, Method};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_tools::data::{self, MissionRule, Record};

/// Tallies of one missing-beam count.
#[derive(Default)]
struct Tally {
    pattern_pings: u64,
    can_move: u64,
    firm: u64,
    tied: u64,
    leads: Vec<f64>,
    switches: u64,
}

fn segments(path: &Path, missions: Option<&str>) -> Result<Vec<Vec<Record>>, Box<dyn std::error::Error>> {
    let rows = data::load_csv(path)?;
    Ok(match missions {
        None | Some("all") => vec![rows],
        Some(list) => {
            let found = data::missions(&rows, &MissionRule::default());
            data::mission_numbers(list, found.len(), path)?.into_iter().map(|i| rows[found[i].clone()].to_vec()).collect()
        }
    })
}

fn run(rows: &[Record], engine: &mut Engine, tally: &mut [Tally; 4]) -> Result<(), Box<dyn std::error::Error>> {
    let period_s = engine.config().sample_period_s;
    let mut chosen: Vec<Option<Method>> = vec![None; 16];
    for (k, r) in rows.iter().enumerate() {
        engine.step(&r.sample(k as f64 * period_s))?;
        for rep in engine.self_score() {
            let t = &mut tally[rep.pattern.missing_count()];
            t.pattern_pings += 1;
            t.can_move += u64::from(rep.evidence >= MIN_EVIDENCE);
            t.firm += u64::from(rep.evidence >= MIN_EVIDENCE && rep.decision_z.is_some_and(|z| z >= SWITCH_Z));
            t.tied += u64::from(rep.decision_z == Some(0.0));
            if let Some(z) = rep.decision_z.filter(|z| z.is_finite() && rep.evidence >= MIN_EVIDENCE) {
                t.leads.push(z);
            }
            let slot = &mut chosen[rep.pattern.bits() as usize & 15];
            t.switches += u64::from(slot.is_some_and(|m| m != rep.chosen));
            *slot = Some(rep.chosen);
        }
    }
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let mut args = std::env::args().skip(1);
    let path = PathBuf::from(args.next().ok_or("usage: decision_margins CSV [MISSIONS|all] [PASSES_PER_PING]")?);
    let missions = args.next();
    let passes: u32 = match args.next() {
        Some(s) => s.parse().map_err(|_| format!("PASSES_PER_PING: `{s}` is not a whole number"))?,
        None => 0,
    };
    let mut cfg = EngineConfig::default();
    cfg.self_score.passes_per_ping = passes;
    let expect = Expectation { geometry: cfg.geometry.clone(), window_len: cfg.window.length, sample_period_s: Some(cfg.sample_period_s) };
    let bank = ModelBank::load_dir(Path::new("models"), &expect, Backend::Fused);
    let mut tally: [Tally; 4] = Default::default();
    let (mut rows, mut passes_run) = (0usize, 0u64);
    for seg in segments(&path, missions.as_deref())? {
        let mut engine = Engine::new(cfg.clone(), bank.clone())?;
        run(&seg, &mut engine, &mut tally)?;
        rows += seg.len();
        passes_run += engine.pass_counts().run;
    }
    println!(
        "{}, missions {}, passes per ping {passes} (0 = no budget): {rows} full pings",
        path.display(),
        missions.as_deref().unwrap_or("all")
    );
    println!("model passes per full ping: {:.2}", passes_run as f64 / rows.max(1) as f64);
    println!("| missing | pattern-pings | evidence ≥ {MIN_EVIDENCE} | firm (lead z ≥ {SWITCH_Z}) | tied (no spread) | median lead z | switches |");
    println!("|---|---|---|---|---|---|---|");
    for (missing, t) in tally.iter_mut().enumerate().skip(1) {
        let n = t.pattern_pings.max(1) as f64;
        println!(
            "| {missing} | {} | {:.1} % | {:.1} % | {:.1} % | {:.2} | {} |",
            t.pattern_pings,
            100.0 * t.can_move as f64 / n,
            100.0 * t.firm as f64 / n,
            100.0 * t.tied as f64 / n,
            median(&mut t.leads),
            t.switches
        );
    }
    Ok(())
}
