//! `REPORT.md` of a training run: data, split, options, the per-model table,
//! and the held-out comparisons with the hold, the adaptive hold and the ridge anchor.

use std::fmt::Write as _;

use dvl_gapfill_core::model::{HoldBase, TargetKind};
use dvl_gapfill_core::pattern::Pattern;

use super::{Comparison, Trained};
use crate::replay::pooled::{pooled_table, PooledScore};

/// Everything the report shows.
#[derive(Debug, Clone, Default)]
pub struct ReportInput<'a> {
    /// Markdown bullet lines describing the data, split and options.
    pub data_lines: Vec<String>,
    /// The trained models.
    pub trained: &'a [(Pattern, Trained)],
    /// Single-sample comparison on the validation blocks, per pattern.
    pub validation: Vec<(Pattern, Comparison)>,
    /// Single-sample comparison on each held-out recording, per pattern.
    pub holdout_single: Vec<(String, Pattern, Comparison)>,
    /// Masked replay of the held-out recordings, pooled.
    pub holdout_replay: Vec<PooledScore>,
    /// Wall time of the whole run, s.
    pub seconds: f64,
}

fn gain(x: f64, reference: f64) -> String {
    if reference > 0.0 && x.is_finite() {
        format!("{:+.1} %", 100.0 * (x / reference - 1.0))
    } else {
        "–".into()
    }
}

fn hold_base_name(b: HoldBase) -> &'static str {
    match b {
        HoldBase::Hold => "hold",
        HoldBase::AdaptiveHold => "adaptive hold",
    }
}

fn models_table(s: &mut String, trained: &[(Pattern, Trained)]) {
    s.push_str("| pattern | target | windows | epochs | val. velocity RMSE model (m/s) | base hold | its RMSE (m/s) | gain | ridge weight | error σ (target units) | outage growth at 10 s | seconds |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (p, t) in trained {
        let k = t.meta.output_size();
        let sig: Vec<String> = (0..k).map(|j| format!("{:.4}", t.meta.error_covariance[j * k + j].sqrt())).collect();
        let h = &t.meta.heldout;
        let g = if t.meta.target == TargetKind::OpenVelocity { gain(h.velocity_rmse, h.hold_velocity_rmse) } else { "exact".into() };
        let _ = writeln!(
            s,
            "| {p} | {:?} | {} | {} | {:.4} | {} | {:.4} | {g} | {:.1} | {} | {:.2} | {:.0} |",
            t.meta.target,
            t.meta.training.windows,
            t.meta.training.epochs,
            h.velocity_rmse,
            if t.meta.target == TargetKind::OpenVelocity { hold_base_name(t.meta.hold_base) } else { "–" },
            h.hold_velocity_rmse,
            t.meta.training.ridge_weight,
            sig.join(", "),
            t.meta.outage_scale_at(10.0),
            t.seconds
        );
    }
}

fn comparison_table(s: &mut String, rows: &[(String, Pattern, Comparison)]) {
    s.push_str("| rows | pattern | samples | hold (m/s) | adaptive hold | ridge anchor | model | model vs hold | ridge vs hold |\n|---|---|---|---|---|---|---|---|---|\n");
    for (name, p, c) in rows {
        let _ = writeln!(
            s,
            "| {name} | {p} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} |",
            c.samples,
            c.hold,
            c.adaptive_hold,
            c.ridge,
            c.model,
            gain(c.model, c.hold),
            gain(c.ridge, c.hold)
        );
    }
    let pooled = |m: usize, f: &dyn Fn(&Comparison) -> f64| {
        let (se, n) = rows.iter().filter(|(_, p, _)| p.missing_count() == m).fold((0.0, 0usize), |(se, n), (_, _, c)| {
            let x = f(c);
            if x.is_finite() {
                (se + x * x * c.samples as f64, n + c.samples)
            } else {
                (se, n)
            }
        });
        (se / n.max(1) as f64).sqrt()
    };
    for m in [2, 3] {
        if rows.iter().any(|(_, p, _)| p.missing_count() == m) {
            let (h, a, r, md) = (pooled(m, &|c| c.hold), pooled(m, &|c| c.adaptive_hold), pooled(m, &|c| c.ridge), pooled(m, &|c| c.model));
            let _ = writeln!(s, "| **pooled** | {m} missing | | {h:.4} | {a:.4} | {r:.4} | {md:.4} | {} | {} |", gain(md, h), gain(r, h));
        }
    }
}

/// The scores of a report, for `train --scores FILE` (JSON).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Scores<'a> {
    /// Validation blocks: `(pattern, comparison)`.
    pub validation: Vec<(String, &'a Comparison)>,
    /// Held-out recordings, single samples: `(recording, pattern, comparison)`.
    pub holdout_single: Vec<(&'a str, String, &'a Comparison)>,
    /// Held-out recordings, masked replay, pooled.
    pub holdout_replay: &'a [PooledScore],
    /// Wall time of the run, s.
    pub seconds: f64,
}

impl<'a> ReportInput<'a> {
    /// The scores alone.
    pub fn scores(&'a self) -> Scores<'a> {
        Scores {
            validation: self.validation.iter().map(|(p, c)| (p.name(), c)).collect(),
            holdout_single: self.holdout_single.iter().map(|(r, p, c)| (r.as_str(), p.name(), c)).collect(),
            holdout_replay: &self.holdout_replay,
            seconds: self.seconds,
        }
    }
}

/// The markdown report.
pub fn report_markdown(r: &ReportInput<'_>) -> String {
    let mut s = String::from("# Model report\n\nWritten by `dvl_gapfill train`. Validation blocks are neither training nor calibration rows (model selection: best epoch, ridge λ); held-out recordings were used for nothing but these scores.\n\n");
    for l in &r.data_lines {
        let _ = writeln!(s, "- {l}");
    }
    let _ = writeln!(s, "- wall time of the whole run: {:.0} s\n", r.seconds);
    s.push_str("## Models\n\n");
    models_table(&mut s, r.trained);
    if !r.validation.is_empty() {
        s.push_str("\n## Validation blocks: single samples (full history, the pattern hidden on the current ping)\n\n");
        let rows: Vec<(String, Pattern, Comparison)> = r.validation.iter().map(|(p, c)| ("validation".into(), *p, *c)).collect();
        comparison_table(&mut s, &rows);
    }
    if !r.holdout_single.is_empty() {
        s.push_str("\n## Held-out recordings: single samples\n\n");
        comparison_table(&mut s, &r.holdout_single);
    }
    if !r.holdout_replay.is_empty() {
        s.push_str("\n## Held-out recordings: masked replay through the node pipeline (pooled over recordings and seeds)\n\n");
        s.push_str(&pooled_table(&r.holdout_replay));
    }
    s
}
