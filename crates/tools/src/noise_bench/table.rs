//! The bench's text: one markdown table per cell and a summary of the
//! default method against the best baseline (the figures of the JSON, rounded).

use std::fmt::Write as _;

use dvl_gapfill_core::engine::Method;

use super::score::{CellResult, MethodScore, Ratio};
use super::{BenchReport, CellSource, BASELINES, MISSING_COUNTS};

/// `x` with `digits` decimals, or `–`.
fn num(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "–".to_string(), |x| format!("{x:.digits$}"))
}

/// The baselines' names joined by `sep`.
fn baseline_names(sep: &str) -> String {
    BASELINES.iter().map(|m| m.name()).collect::<Vec<_>>().join(sep)
}

/// How the cell's pings were made, in words.
fn source_text(c: &CellResult) -> String {
    match &c.source {
        CellSource::Sim { duration_s, .. } => format!("simulator, {duration_s} s per run"),
        CellSource::Recording { runs, pings, period_s, .. } => {
            format!("{runs} run{}, {pings} pings, period {period_s:.3} s", if *runs == 1 { "" } else { "s" })
        }
    }
}

/// A score's fills, with the withheld pings when there were any.
fn fills_text(s: &MethodScore) -> String {
    if s.withheld > 0 {
        format!("{} ({} withheld)", s.fills, s.withheld)
    } else {
        s.fills.to_string()
    }
}

/// A ratio with the baseline it is against: `1.23 (hold)`.
fn ratio_text(r: Option<&Ratio>) -> String {
    match r {
        Some(Ratio { ratio: Some(x), best: Some(b), .. }) => format!("{x:.2} ({b})"),
        _ => "–".to_string(),
    }
}

/// One cell's table: per method and missing count the open-direction RMSE,
/// the NEES per dimension and the fills scored; then the default method's ratio.
pub fn cell_table(c: &CellResult) -> String {
    let seeds: Vec<String> = c.seeds.iter().map(u64::to_string).collect();
    let mut s = format!("### {} ({}; seeds {})\n\n", c.name, source_text(c), seeds.join(", "));
    let _ = writeln!(s, "Configured beam σ {:.3} m/s, period {:.3} s; bank {}.\n", c.beam_sigma_mps, c.sample_period_s, c.bank);
    s.push_str("| method |");
    for m in MISSING_COUNTS {
        let _ = write!(s, " {m} missing: open RMSE (m/s) | NEES/dim | fills |");
    }
    s.push_str("\n|---|");
    s.push_str(&"---:|".repeat(3 * MISSING_COUNTS.len()));
    s.push('\n');
    for method in Method::ALL {
        let _ = write!(s, "| {method} |");
        for m in MISSING_COUNTS {
            match c.score(method, m) {
                Some(x) => {
                    let _ = write!(s, " {} | {} | {} |", num(x.open_rmse_mps, 4), num(x.nees_per_dim, 2), fills_text(x));
                }
                None => s.push_str(" – | – | – |"),
            }
        }
        s.push('\n');
    }
    let _ = write!(s, "| {} ÷ best of {} |", Method::default(), baseline_names(", "));
    for m in MISSING_COUNTS {
        let _ = write!(s, " {} | | |", ratio_text(c.ratio(m)));
    }
    s.push('\n');
    s
}

/// The summary over cells: the default method's ratio to the best baseline
/// and its NEES per dimension, per missing count.
pub fn summary_table(cells: &[CellResult]) -> String {
    let d = Method::default();
    let mut s = format!("### Summary: {d} ÷ best of {} (open-direction RMSE), and {d}'s NEES/dim\n\n| cell |", baseline_names(", "));
    for m in MISSING_COUNTS {
        let _ = write!(s, " {m} missing: ratio (best) |");
    }
    for m in MISSING_COUNTS {
        let _ = write!(s, " NEES/dim, {m} missing |");
    }
    s.push_str("\n|---|");
    s.push_str(&"---:|".repeat(2 * MISSING_COUNTS.len()));
    s.push('\n');
    for c in cells {
        let _ = write!(s, "| {} |", c.name);
        for m in MISSING_COUNTS {
            let _ = write!(s, " {} |", ratio_text(c.ratio(m)));
        }
        for m in MISSING_COUNTS {
            let _ = write!(s, " {} |", num(c.score(d, m).and_then(|x| x.nees_per_dim), 2));
        }
        s.push('\n');
    }
    s
}

/// The whole report: what was run, every cell's table, the summary, and the cells skipped.
pub fn report_text(r: &BenchReport) -> String {
    let seeds: Vec<String> = r.seeds.iter().map(u64::to_string).collect();
    let mut s = format!(
        "## Noisy-DVL bench{}\n\nMasks: {}; seeds {} pooled. Open RMSE: RMS length of the published velocity's error projected on the mask pattern's open directions; NEES/dim: its mean NEES per open dimension under the published covariance (1 = consistent; – = no covariance).\n\n",
        if r.quick { " (quick)" } else { "" },
        r.mask,
        seeds.join(", ")
    );
    for c in &r.cells {
        s.push_str(&cell_table(c));
        s.push('\n');
    }
    s.push_str(&summary_table(&r.cells));
    for why in &r.skipped {
        let _ = write!(s, "\nSkipped: {why}");
    }
    if !r.skipped.is_empty() {
        s.push('\n');
    }
    s
}
