//! The report's dead-reckoning part: a markdown table of the end errors per
//! method and per masked stretch, and `dead_reckoning.png` (the end error of
//! each method at each stretch's end, over time).

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::{draw_err, draw_legend, ReportError, FAMILY};
use crate::replay::dead_reckoning::{DeadReckoning, MethodSummary};

/// Size of `dead_reckoning.png`, px.
pub const DEAD_RECKONING_PNG: (u32, u32) = (1400, 700);

/// What the report says when the replay had no attitude source.
pub const NO_ATTITUDE: &str = "no attitude: no dead reckoning (set attitude.source and attitude.topic to dead-reckon the masked stretches)";

fn pct(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.2} %")).unwrap_or_else(|| "–".into())
}

fn summary_row(s: &MethodSummary, primary: &str) -> String {
    let name = if s.method == primary { format!("**{}** (published)", s.method) } else { s.method.clone() };
    format!(
        "| {name} | {} | {:.3} | {:.3} | {:.3} | {} | {} | {} |\n",
        s.stretches,
        s.mean_m,
        s.rms_m,
        s.max_m,
        pct(s.mean_pct),
        pct(s.rms_pct),
        pct(s.max_pct)
    )
}

/// The markdown section: summary per method, then one row per stretch
/// (stamps since `t0`, s), and the plot when `png` is given.
pub fn markdown(dr: Option<&DeadReckoning>, t0: f64, png: Option<&str>) -> String {
    let mut md = String::from("## Dead reckoning through the masked stretches\n\n");
    let Some(dr) = dr else {
        return md + NO_ATTITUDE + "\n\n";
    };
    let _ = write!(
        md,
        "Horizontal position error at each stretch's end against the unmasked run ({}); integration: {}. \
         {} stretches, {} scored ({} without attitude, {} incomplete at the end of the recording).\n\n",
        dr.truth,
        dr.integration,
        dr.stretches.len(),
        dr.scored().count(),
        dr.stretches_without_attitude,
        dr.stretches.iter().filter(|s| !s.complete).count()
    );
    if dr.scored().count() == 0 {
        return md + "no attitude on the masked stretches: no dead reckoning\n\n";
    }
    md.push_str("| method | stretches | mean (m) | RMS (m) | max (m) | mean (% of distance) | RMS (%) | max (%) |\n|---|---|---|---|---|---|---|---|\n");
    for s in &dr.summary {
        md.push_str(&summary_row(s, &dr.primary));
    }
    let methods: Vec<&str> = dr.summary.iter().map(|s| s.method.as_str()).collect();
    let heads: Vec<String> = methods.iter().map(|m| format!("{m} (m, %)")).collect();
    let _ = write!(md, "\n| start (s) | pings | pattern | distance (m) | {} |\n|---|---|---|---|", heads.join(" | "));
    md.push_str(&"---|".repeat(methods.len()));
    md.push('\n');
    for s in dr.scored() {
        let _ = write!(md, "| {:.1} | {} | {} | {:.1} |", s.start_s - t0, s.pings, s.pattern, s.distance_m);
        for m in &methods {
            let cell = s.methods.iter().find(|e| e.method == *m).map(|e| format!(" {:.2}, {} |", e.end_error_m, pct(e.end_error_pct)));
            md.push_str(&cell.unwrap_or_else(|| " – |".into()));
        }
        md.push('\n');
    }
    if let Some(png) = png {
        let _ = write!(md, "\n![dead reckoning end errors]({png})\n");
    }
    md.push('\n');
    md
}

/// Colours of the methods' series, the published one first.
const COLOURS: [RGBColor; 6] = [BLUE, RED, RGBColor(0, 150, 0), RGBColor(230, 140, 0), MAGENTA, RGBColor(100, 100, 100)];

/// `dead_reckoning.png`: each method's end error (m) at each scored stretch's
/// start time since `t0`; the published method drawn thick.
pub fn png(path: &Path, dr: &DeadReckoning, t0: f64) -> Result<(), ReportError> {
    let e = draw_err(path);
    let root = BitMapBackend::new(path, DEAD_RECKONING_PNG).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let scored: Vec<_> = dr.scored().collect();
    let t1 = scored.iter().map(|s| s.start_s - t0).fold(1.0, f64::max) * 1.05;
    let top = scored.iter().flat_map(|s| s.methods.iter().map(|m| m.end_error_m)).filter(|x| x.is_finite()).fold(0.0, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("horizontal position error at the end of {} masked stretches (vs the unmasked run)", scored.len()), (FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t1, 0.0..(top * 1.5).max(1e-3))
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("stretch start, time since start [s]")
        .y_desc("end error [m]")
        .label_style((FAMILY, 15))
        .draw()
        .map_err(|x| e(&x))?;
    let mut names: Vec<&str> = vec![dr.primary.as_str()];
    names.extend(dr.summary.iter().map(|s| s.method.as_str()).filter(|m| *m != dr.primary));
    for (k, name) in names.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let width = if k == 0 { 3 } else { 1 };
        let pts: Vec<(f64, f64)> =
            scored.iter().filter_map(|s| s.methods.iter().find(|m| m.method == *name).map(|m| (s.start_s - t0, m.end_error_m))).collect();
        let label = dr.summary_of(name).map(|s| format!("{name}: RMS {:.2} m", s.rms_m)).unwrap_or_else(|| name.to_string());
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 2 + width, c.filled()))).map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(width)))
            .map_err(|x| e(&x))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(width)));
    }
    draw_legend(&mut chart, &e)?;
    root.present().map_err(|x| e(&x))
}
