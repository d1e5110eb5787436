//! `replay --report DIR`: a markdown report with PNG plots (plotters, bitmap
//! backend, text rendered with the embedded DejaVu Sans through `ab_glyph`, so
//! no system fonts are needed).
//!
//! Files: `report.md`, `velocity.png` (components over time, ±2σ band,
//! filled spans shaded), `beams.png` (measured vs filled beams),
//! `patterns.png` (pattern timeline) and, with a mask, `error_hist.png`
//! (histogram of |v − v₄| on the masked pings) and, with a mask and an
//! attitude source, `dead_reckoning.png` (each method's horizontal position
//! error at each masked stretch's end, [`dead_reckoning`]).

pub mod dead_reckoning;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

pub use self::dead_reckoning::DEAD_RECKONING_PNG;
use crate::replay::{ReplayOptions, ReplayOutput, SampleRecord};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;

/// Size of `velocity.png`, px.
pub const VELOCITY_PNG: (u32, u32) = (1400, 1000);
/// Size of `beams.png`, px.
pub const BEAMS_PNG: (u32, u32) = (1400, 1100);
/// Size of `patterns.png`, px.
pub const PATTERNS_PNG: (u32, u32) = (1400, 500);
/// Size of `error_hist.png`, px.
pub const HIST_PNG: (u32, u32) = (1000, 600);
/// Most points drawn per series (longer replays are decimated evenly).
pub const MAX_POINTS: usize = 6000;

/// Errors writing the report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// File system.
    #[error("{}: {source}", path.display())]
    Io {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Drawing failed.
    #[error("{}: drawing failed: {reason}", path.display())]
    Draw {
        /// Path.
        path: PathBuf,
        /// Cause.
        reason: String,
    },
    /// Nothing to plot.
    #[error("report: the replay produced no DVL samples to plot")]
    Empty,
}

static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn register_font() {
    static DONE: OnceLock<bool> = OnceLock::new();
    DONE.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
}

fn draw_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> ReportError + '_ {
    move |e| ReportError::Draw { path: path.to_path_buf(), reason: e.to_string() }
}

/// A time-series panel (f64 time since start × f64 value) on the bitmap backend.
type TimeChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A captioned panel over `[0, t1] × [lo, hi]` with the time axis and `y_desc` labelled.
fn time_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: String,
    y_desc: String,
    t1: f64,
    (lo, hi): (f64, f64),
    e: &impl Fn(&dyn std::fmt::Display) -> ReportError,
) -> Result<TimeChart<'a, 'b>, ReportError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 22))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t1.max(1.0), lo..hi)
        .map_err(|x| e(&x))?;
    chart.configure_mesh().x_desc("time since start [s]").y_desc(y_desc).label_style((FAMILY, 15)).draw().map_err(|x| e(&x))?;
    Ok(chart)
}

/// The series legend, upper right, on a translucent white box.
fn draw_legend<'a, 'b: 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'b>, CT>,
    e: &impl Fn(&dyn std::fmt::Display) -> ReportError,
) -> Result<(), ReportError> {
    chart
        .configure_series_labels()
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|x| e(&x))
}

fn decimate(recs: &[SampleRecord]) -> Vec<&SampleRecord> {
    let step = recs.len().div_ceil(MAX_POINTS).max(1);
    recs.iter().step_by(step).collect()
}

fn is_filled(r: &SampleRecord) -> bool {
    matches!(r.outputs.status.state, GapFillStatus::STATE_FILLED_MODEL | GapFillStatus::STATE_FILLED_HOLD)
}

/// Spans `[t0, t1]` of consecutive filled samples.
fn filled_spans(recs: &[SampleRecord]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut cur: Option<(f64, f64)> = None;
    for r in recs {
        if is_filled(r) {
            cur = Some(match cur {
                Some((a, _)) => (a, r.stamp),
                None => (r.stamp, r.stamp),
            });
        } else if let Some(c) = cur.take() {
            out.push(c);
        }
    }
    out.extend(cur);
    out
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(0.05);
    (lo - pad, hi + pad)
}

/// Writes the report into `dir` (created); returns the files written.
pub fn write_report(dir: &Path, out: &ReplayOutput, o: &ReplayOptions) -> Result<Vec<PathBuf>, ReportError> {
    if out.records.is_empty() {
        return Err(ReportError::Empty);
    }
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io { path: dir.into(), source })?;
    register_font();
    let t0 = out.records[0].stamp;
    let mut files = Vec::new();
    let p = dir.join("velocity.png");
    velocity_png(&p, &out.records, t0)?;
    files.push(p);
    let p = dir.join("beams.png");
    beams_png(&p, &out.records, t0)?;
    files.push(p);
    let p = dir.join("patterns.png");
    patterns_png(&p, &out.records, t0)?;
    files.push(p);
    let masked = out.records.iter().any(|r| r.masked.is_partial());
    if masked {
        let p = dir.join("error_hist.png");
        hist_png(&p, &out.records)?;
        files.push(p);
    }
    let mut md = format!("# Replay report: {}\n\n", if o.bag_name.is_empty() { "bag" } else { &o.bag_name });
    md.push_str(&format!(
        "Input `{}` ({}), method `{}`, models: {}.\n\n",
        o.config.input_topic,
        o.config.input_type.ros_name(),
        o.config.engine.method.name(),
        o.config.model_dir.as_ref().map(|d| d.display().to_string()).unwrap_or_else(|| "none (physics hold)".into())
    ));
    md.push_str("```\n");
    md.push_str(&out.summary.text());
    md.push_str("\n```\n\n");
    if let Some(m) = &o.mask {
        md.push_str(&format!("## Masked pings (`{}`, seed {}), scored against the four-beam solution of the same ping\n\n| method | missing | samples | beam RMSE (m/s) | velocity RMSE (m/s) |\n|---|---|---|---|---|\n", serde_json::to_string(m).unwrap_or_default(), o.seed));
        for r in &out.rows {
            md.push_str(&format!("| {} | {} | {} | {:.4} | {:.4} |\n", r.method, r.pattern, r.samples, r.beam_rmse, r.velocity_rmse));
        }
        md.push('\n');
        let dr = out.dead_reckoning.as_ref().filter(|d| d.scored().count() > 0);
        let png = match dr {
            Some(d) => {
                let p = dir.join("dead_reckoning.png");
                dead_reckoning::png(&p, d, t0)?;
                files.push(p);
                Some("dead_reckoning.png")
            }
            None => None,
        };
        md.push_str(&dead_reckoning::markdown(out.dead_reckoning.as_ref(), t0, png));
    }
    md.push_str(
        "## Velocity\n\n![velocity](velocity.png)\n\n## Beams\n\n![beams](beams.png)\n\n## Patterns\n\n![patterns](patterns.png)\n\n",
    );
    if masked {
        md.push_str("## Error on masked pings\n\n![error histogram](error_hist.png)\n");
    }
    let p = dir.join("report.md");
    std::fs::write(&p, md).map_err(|source| ReportError::Io { path: p.clone(), source })?;
    files.push(p);
    Ok(files)
}

fn velocity_png(path: &Path, recs: &[SampleRecord], t0: f64) -> Result<(), ReportError> {
    let e = draw_err(path);
    let root = BitMapBackend::new(path, VELOCITY_PNG).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let pts = decimate(recs);
    let spans = filled_spans(recs);
    let t1 = recs.last().map(|r| r.stamp).unwrap_or(t0) - t0;
    let names = ["v_x", "v_y", "v_z"];
    for (c, area) in root.split_evenly((3, 1)).iter().enumerate() {
        let series: Vec<(f64, f64, f64)> = pts
            .iter()
            .filter_map(|r| {
                let t = r.outputs.twist.as_ref()?;
                let l = &t.twist.twist.linear;
                let v = [l.x, l.y, l.z][c];
                let var = t.twist.covariance[c * 6 + c];
                let s = if var.is_finite() && var < 1e3 { var.max(0.0).sqrt() } else { f64::NAN };
                Some((r.stamp - t0, v, s))
            })
            .collect();
        let (lo, hi) = range(
            series
                .iter()
                .flat_map(|(_, v, s)| [v - 2.0 * s.max(0.0), v + 2.0 * s.max(0.0), *v])
                .chain(pts.iter().filter_map(|r| r.reference.map(|v| v[c]))),
        );
        let mut chart = time_chart(area, format!("{} (DVL frame)", names[c]), format!("{} [m/s]", names[c]), t1, (lo, hi), &e)?;
        let shade = RGBColor(255, 165, 0).mix(0.25);
        chart
            .draw_series(spans.iter().map(|(a, b)| Rectangle::new([(a - t0 - 0.5, lo), (b - t0 + 0.5, hi)], shade.filled())))
            .map_err(|x| e(&x))?
            .label("filled (< 4 beams used)")
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], shade.filled()));
        let band = BLUE.mix(0.2);
        // ±2σ band as thin vertical bars (robust to gaps)
        chart
            .draw_series(
                series
                    .iter()
                    .filter(|(_, _, s)| s.is_finite())
                    .map(|(t, v, s)| PathElement::new(vec![(*t, v - 2.0 * s), (*t, v + 2.0 * s)], band.stroke_width(3))),
            )
            .map_err(|x| e(&x))?
            .label("±2σ (twist covariance)")
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], band.filled()));
        let refs: Vec<(f64, f64)> =
            pts.iter().filter(|r| r.masked.is_partial()).filter_map(|r| r.reference.map(|v| (r.stamp - t0, v[c]))).collect();
        if !refs.is_empty() {
            chart
                .draw_series(refs.iter().map(|p| Circle::new(*p, 2, BLACK.filled())))
                .map_err(|x| e(&x))?
                .label("four-beam solution (masked pings)")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
        }
        chart
            .draw_series(LineSeries::new(series.iter().map(|(t, v, _)| (*t, *v)), BLUE.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("published velocity")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        draw_legend(&mut chart, &e)?;
    }
    root.present().map_err(|x| e(&x))
}

fn beams_png(path: &Path, recs: &[SampleRecord], t0: f64) -> Result<(), ReportError> {
    let e = draw_err(path);
    let root = BitMapBackend::new(path, BEAMS_PNG).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let pts = decimate(recs);
    let t1 = recs.last().map(|r| r.stamp).unwrap_or(t0) - t0;
    for (i, area) in root.split_evenly((4, 1)).iter().enumerate() {
        let measured: Vec<(f64, f64)> =
            pts.iter().filter(|r| !r.masked.is_missing(i)).filter_map(|r| r.input_beams[i].map(|b| (r.stamp - t0, b))).collect();
        let filled: Vec<(f64, f64)> = pts
            .iter()
            .filter_map(|r| {
                let st = r.outputs.step.as_ref()?;
                (r.outputs.status.beam_source[i] == GapFillStatus::SOURCE_FILLED && st.beams[i].is_finite())
                    .then_some((r.stamp - t0, st.beams[i]))
            })
            .collect();
        let hidden: Vec<(f64, f64)> =
            pts.iter().filter(|r| r.masked.is_missing(i)).filter_map(|r| r.input_beams[i].map(|b| (r.stamp - t0, b))).collect();
        let (lo, hi) = range(measured.iter().chain(&filled).chain(&hidden).map(|p| p.1));
        let mut chart = time_chart(area, format!("beam {}", i + 1), "along-beam velocity [m/s]".into(), t1, (lo, hi), &e)?;
        chart
            .draw_series(measured.iter().map(|p| Circle::new(*p, 1, BLUE.filled())))
            .map_err(|x| e(&x))?
            .label("measured")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
        if !hidden.is_empty() {
            chart
                .draw_series(hidden.iter().map(|p| Circle::new(*p, 2, BLACK.filled())))
                .map_err(|x| e(&x))?
                .label("measured but masked (truth)")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
        }
        chart
            .draw_series(filled.iter().map(|p| Cross::new(*p, 3, RED.stroke_width(2))))
            .map_err(|x| e(&x))?
            .label("filled by the engine")
            .legend(|(x, y)| Cross::new((x + 10, y), 4, RED.stroke_width(2)));
        draw_legend(&mut chart, &e)?;
    }
    root.present().map_err(|x| e(&x))
}

fn patterns_png(path: &Path, recs: &[SampleRecord], t0: f64) -> Result<(), ReportError> {
    let e = draw_err(path);
    let root = BitMapBackend::new(path, PATTERNS_PNG).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let all = Pattern::all();
    let idx = |name: &str| all.iter().position(|p| p.name() == name).unwrap_or(0) as i32;
    let t1 = recs.last().map(|r| r.stamp).unwrap_or(t0) - t0;
    let names: Vec<String> = all.iter().map(|p| p.name()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption("beam-loss pattern per sample (after the mask)", (FAMILY, 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t1.max(1.0), -1i32..all.len() as i32)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("time since start [s]")
        .y_desc("pattern (m = missing beams)")
        .y_labels(all.len() + 2)
        .y_label_formatter(&|y| names.get(*y as usize).cloned().unwrap_or_default())
        .label_style((FAMILY, 14))
        .draw()
        .map_err(|x| e(&x))?;
    let pts = decimate(recs);
    let colour = |r: &SampleRecord| match r.outputs.status.state {
        GapFillStatus::STATE_MEASURED => BLUE,
        GapFillStatus::STATE_FILLED_MODEL => GREEN,
        GapFillStatus::STATE_FILLED_HOLD => RGBColor(230, 140, 0),
        _ => RED,
    };
    for (label, state) in [
        ("measured", GapFillStatus::STATE_MEASURED),
        ("filled: model", GapFillStatus::STATE_FILLED_MODEL),
        ("filled: hold", GapFillStatus::STATE_FILLED_HOLD),
        ("withheld", GapFillStatus::STATE_WITHHELD),
    ] {
        let sel: Vec<&&SampleRecord> = pts.iter().filter(|r| r.outputs.status.state == state).collect();
        let c = sel.first().map(|r| colour(r)).unwrap_or(BLACK);
        chart
            .draw_series(sel.iter().map(|r| {
                Rectangle::new(
                    [(r.stamp - t0 - 0.5, idx(&r.outputs.status.pattern)), (r.stamp - t0 + 0.5, idx(&r.outputs.status.pattern))],
                    c.stroke_width(8),
                )
            }))
            .map_err(|x| e(&x))?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.filled()));
    }
    draw_legend(&mut chart, &e)?;
    root.present().map_err(|x| e(&x))
}

fn hist_png(path: &Path, recs: &[SampleRecord]) -> Result<(), ReportError> {
    let e = draw_err(path);
    let errs: Vec<f64> = recs
        .iter()
        .filter(|r| r.masked.is_partial())
        .filter_map(|r| {
            let v = r.outputs.step.as_ref()?.velocity?;
            Some((v - r.reference?).norm())
        })
        .collect();
    let root = BitMapBackend::new(path, HIST_PNG).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let bins = 40usize;
    let max = errs.iter().cloned().fold(0.0, f64::max).max(1e-6);
    let w = max / bins as f64;
    let mut counts = vec![0u32; bins];
    for x in &errs {
        counts[((x / w) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("|v − v₄| on {} masked pings", errs.len()), (FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max, 0u32..top + top / 10 + 1)
        .map_err(|x| e(&x))?;
    chart.configure_mesh().x_desc("velocity error norm [m/s]").y_desc("pings").label_style((FAMILY, 15)).draw().map_err(|x| e(&x))?;
    chart
        .draw_series(
            counts.iter().enumerate().map(|(k, c)| Rectangle::new([(k as f64 * w, 0), ((k + 1) as f64 * w, *c)], BLUE.mix(0.6).filled())),
        )
        .map_err(|x| e(&x))?
        .label("masked pings (published method)")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], BLUE.mix(0.6).filled()));
    chart
        .configure_series_labels()
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}
