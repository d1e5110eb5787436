//! `dvl_gapfill eval`: arguments and the run (tables to stdout, JSON/markdown files, acceptance checks).

use std::path::PathBuf;

use dvl_gapfill_core::engine::EngineConfig;
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_tools::data::{self, MissionRule};
use dvl_gapfill_tools::eval::{acceptance, evaluate_in, markdown, sim_records, EvalOptions};

use super::params::ParamArgs;
use crate::error::CliError;
use dvl_gapfill_ros::params::NodeConfig;
use dvl_gapfill_ros::pipeline::resolve_model_dir;
use dvl_gapfill_tools::bag::read_bag;
use dvl_gapfill_tools::replay::pooled::{pooled_table, score_recording, Pool};
use dvl_gapfill_tools::replay::ReplayError;

/// `dvl_gapfill eval` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// MissBeamNet-format CSV to evaluate on (ignored with --sim).
    #[arg(long, default_value = "../shared/data/missbeamnet/test_data.csv")]
    pub data: PathBuf,
    /// Evaluate only these missions of --data (comma list, numbered from 1; the
    /// boundaries are found from the data, see --list-missions): each mission
    /// is scored as its own recording (fresh window and engine) and the scores
    /// are pooled. E.g. the missions a `train --holdout-missions` run kept out.
    #[arg(long, value_name = "I,J")]
    pub missions: Option<String>,
    /// Print the missions found in --data (row ranges) and exit.
    #[arg(long)]
    pub list_missions: bool,
    /// Evaluate on this many simulated noise-free 1 Hz pings instead of a CSV.
    #[arg(long)]
    pub sim: Option<usize>,
    /// Seed for --sim.
    #[arg(long, default_value_t = 11)]
    pub sim_seed: u64,
    /// Folder with `lstm_<pattern>.safetensors`.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Write the rows as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the markdown tables here (they are printed to stdout too).
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Sustained outage lengths, s (comma list; empty = none).
    #[arg(long, default_value = "1,5,10,30")]
    pub outages: String,
    /// Clean samples (s at 1 Hz) between two sustained outages. Default: the
    /// window length + 2 (the published tables). The self-scoring's roll-outs
    /// learn an outage's covariance only from full-ping stretches at least as
    /// long as it, so a longer gap is closer to a vehicle with rare outages.
    #[arg(long)]
    pub outage_gap: Option<usize>,
    /// Drop the suspect block (|z| > 1.5 m/s with x, y ≈ 0) before scoring.
    #[arg(long)]
    pub exclude_suspect: bool,
    /// Check the acceptance thresholds of the engine issue and exit 1 if one fails.
    #[arg(long)]
    pub check: bool,
    /// Run the default method with online self-scoring (shadow fills on full
    /// pings choose the fill and scale the covariance per pattern, as the node
    /// does, in single samples and outages alike). Off by default: eval
    /// measures the trained models and their static calibration, so its
    /// tables stay comparable across versions.
    #[arg(long)]
    pub self_score: bool,
    /// With --self-score: model passes per full ping for the shadow fills and
    /// roll-outs together, as `engine.self_score_passes_per_ping` (0 = no budget).
    #[arg(long, default_value_t = dvl_gapfill_core::engine::DEFAULT_PASSES_PER_PING)]
    pub self_score_passes: u32,
    /// Also score a recording (repeatable; `.mcap`, `.db3` or a bag folder) by
    /// masked replay through the node pipeline with --config/--ros-args (random:0.3 with
    /// seeds 1-3, 2 s outages every 8 s): one table per recording. Without the
    /// CSV (--data missing) only these tables are made.
    #[arg(long = "bag")]
    pub bags: Vec<PathBuf>,
    /// The node configuration for --bag (geometry, input topic and type, model_dir; --models
    /// is not used for recordings): `--config FILE` and `--ros-args`, as the node resolves them.
    /// Checked on every run, used only with --bag.
    #[command(flatten)]
    pub params: ParamArgs,
}

/// `dvl_gapfill eval`.
pub fn run(a: &EvalArgs) -> Result<(), CliError> {
    // a bad parameter is refused (exit 2) whether or not --bag uses it
    let config = a.params.resolve()?;
    if !a.bags.is_empty() {
        score_bags(a, &config)?;
        if a.sim.is_none() && !a.data.exists() {
            eprintln!("note: {} not found: recordings only", a.data.display());
            return Ok(());
        }
    }
    let mut cfg = EngineConfig::default();
    cfg.self_score.passes_per_ping = a.self_score_passes;
    if !a.self_score {
        cfg.self_score.tau_s = 0.0;
    }
    let (rows, title) = match a.sim {
        Some(_) if a.missions.is_some() || a.list_missions => {
            return Err(CliError::Usage("--missions and --list-missions select rows of --data; they do not apply to --sim".into()))
        }
        Some(n) => (sim_records(n, a.sim_seed, &cfg.geometry)?, format!("simulator ({n} pings, seed {})", a.sim_seed)),
        None => (data::load_csv(&a.data)?, a.data.display().to_string()),
    };
    let missions = if a.list_missions || a.missions.is_some() { data::missions(&rows, &MissionRule::default()) } else { Vec::new() };
    if a.list_missions {
        println!(
            "{}: {} missions (boundaries found from the data)\n{}",
            a.data.display(),
            missions.len(),
            data::describe_missions(&missions)
        );
        return Ok(());
    }
    let (mut segments, title) = match &a.missions {
        None => (vec![rows], title),
        Some(list) => {
            let chosen = data::mission_numbers(list, missions.len(), &a.data).map_err(|e| CliError::Usage(format!("--missions: {e}")))?;
            let ranges: Vec<String> =
                chosen.iter().map(|&i| format!("{} (rows {}..{})", i + 1, missions[i].start, missions[i].end)).collect();
            let title = format!("{title}, missions {}", ranges.join(", "));
            (chosen.iter().map(|&i| rows[missions[i].clone()].to_vec()).collect(), title)
        }
    };
    if a.exclude_suspect {
        let before: usize = segments.iter().map(Vec::len).sum();
        segments.iter_mut().for_each(|s| s.retain(|r| !data::is_suspect(r)));
        eprintln!("excluded {} suspect rows", before - segments.iter().map(Vec::len).sum::<usize>());
    }
    let expect = Expectation { geometry: cfg.geometry.clone(), window_len: cfg.window.length, sample_period_s: Some(cfg.sample_period_s) };
    let bank = ModelBank::load_dir(&a.models, &expect, Backend::Fused);
    for (p, why) in &bank.problems {
        eprintln!("note: {p}: {why}");
    }
    let outages: Vec<usize> = a
        .outages
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse::<usize>().map_err(|_| CliError::Usage(format!("--outages: `{s}` is not a whole number of seconds"))))
        .collect::<Result<_, _>>()?;
    let o = EvalOptions { engine: cfg, outages, outage_gap: a.outage_gap, ..EvalOptions::default() };
    let t0 = std::time::Instant::now();
    let slices: Vec<&[data::Record]> = segments.iter().map(Vec::as_slice).collect();
    let result = evaluate_in(&slices, &bank, &o)?;
    let title = match a.outage_gap {
        Some(g) => format!("{title}, {g} clean samples between outages"),
        None => title,
    };
    let md = markdown(&result, &title);
    println!("{md}");
    eprintln!("evaluated {} rows in {:.1} s", slices.iter().map(|s| s.len()).sum::<usize>(), t0.elapsed().as_secs_f64());
    if let Some(p) = &a.markdown {
        std::fs::write(p, &md).map_err(CliError::io(p))?;
    }
    if let Some(p) = &a.json {
        let j = serde_json::to_string_pretty(&result).map_err(|e| CliError::Runtime(e.to_string()))?;
        std::fs::write(p, j).map_err(CliError::io(p))?;
    }
    if a.check {
        print_checks(&result)?;
    }
    Ok(())
}

/// Prints the acceptance checks of `--check`; an error when one fails.
fn print_checks(result: &[dvl_gapfill_tools::eval::Row]) -> Result<(), CliError> {
    let checks = acceptance(result);
    let mut ok = true;
    println!("\n### Acceptance checks\n");
    for (name, value, pass) in &checks {
        println!("- [{}] {name}: {value}", if *pass { "x" } else { " " });
        ok &= pass;
    }
    if !ok {
        return Err(CliError::Runtime("acceptance checks failed (see the list above)".into()));
    }
    Ok(())
}

/// One masked-replay table per recording of `--bag`.
fn score_bags(a: &EvalArgs, config: &NodeConfig) -> Result<(), CliError> {
    let dir = resolve_model_dir(config.model_dir.as_deref()).map_err(|e| CliError::Usage(e.to_string()))?.ok_or_else(|| {
        CliError::Usage(
            "--bag: the configuration sets no model_dir (empty); set one in --config or with --ros-args -p model_dir:=DIR".into(),
        )
    })?;
    for path in &a.bags {
        let name = path.display().to_string();
        let bag = read_bag(path).map_err(ReplayError::from)?;
        let mut pool = Pool::default();
        score_recording(&bag, &name, config, &dir, &mut pool)?;
        println!("### {name} (masked replay, model_dir {})\n\n{}", dir.display(), pooled_table(&pool.scores()));
    }
    Ok(())
}
