//! The noisy-DVL bench (issue #39): every fill method through the node's
//! engine on the simulator at beam noise 0.001 / 0.01 / 0.03 m/s × 0.3 and
//! 2 m/s × 1, 3 and 10 Hz, and on the shared recordings with 0.01 and 0.03 m/s
//! of added beam noise; seeded random masks in the second half of each run.
//! The library is `dvl_gapfill_tools::noise_bench`; the columns are explained
//! in `docs/evaluation.md`, "Noisy-DVL bench".
//!
//! Run from the repository root:
//! `cargo run --release --example noisy_bench -- [--quick] [--json OUT] [--data DIR] [--models DIR]`
//! (`--quick`: the three sim noise levels at 0.3 m/s and 3 Hz, 300 s each, no
//! recordings). The tables go to stdout, the time taken to stderr.

use std::path::PathBuf;

use dvl_gapfill_tools::noise_bench::{report_text, run_bench, write_json, BenchOptions};

const USAGE: &str = "usage: noisy_bench [--quick] [--json OUT] [--data DIR (default ../shared/data)] [--models DIR (default models)]";

/// The command line: the bench's options and where the JSON goes.
fn parse_args() -> Result<(BenchOptions, Option<PathBuf>), String> {
    let mut o = BenchOptions::default();
    let mut json = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |flag: &str| args.next().map(PathBuf::from).ok_or_else(|| format!("{flag} needs a value\n{USAGE}"));
        match a.as_str() {
            "--quick" => o.quick = true,
            "--json" => json = Some(value("--json")?),
            "--data" => o.data_dir = value("--data")?,
            "--models" => o.models_dir = value("--models")?,
            "-h" | "--help" => return Err(USAGE.to_string()),
            other => return Err(format!("unknown argument `{other}`\n{USAGE}")),
        }
    }
    Ok((o, json))
}

fn main() -> std::process::ExitCode {
    // candle's thread pool: one thread, the project's convention for repeatable runs
    std::env::set_var("RAYON_NUM_THREADS", "1");
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("noisy_bench: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Runs the bench: the tables to stdout, the JSON where `--json` says.
fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (o, json) = parse_args()?;
    let t0 = std::time::Instant::now();
    let report = run_bench(&o, |cell| eprintln!("[{:6.1} s] {cell}", t0.elapsed().as_secs_f64()))?;
    print!("{}", report_text(&report));
    if let Some(path) = &json {
        write_json(&report, path)?;
        eprintln!("wrote {}", path.display());
    }
    eprintln!("bench: {} cells in {:.1} s", report.cells.len(), t0.elapsed().as_secs_f64());
    Ok(())
}
