//! Drawing the dashboard with ratatui.

use ratatui::layout::{Constraint, Direction, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Sparkline, Wrap};
use ratatui::Frame;

use super::state::{speed_sigma, Dashboard};
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;

fn level_name(l: u8) -> (&'static str, Color) {
    match l {
        0 => ("OK", Color::Green),
        1 => ("WARN", Color::Yellow),
        2 => ("ERROR", Color::Red),
        _ => ("STALE", Color::Magenta),
    }
}

/// Draws one frame (`now` = wall s since start).
pub fn draw(f: &mut Frame, d: &Dashboard, now: f64) {
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Length(1),
            Constraint::Length(6),
            Constraint::Length(9),
            Constraint::Length(7),
            Constraint::Min(4),
            Constraint::Length(1),
        ])
        .split(f.area());
    let ended = if d.ended { "  [end of bag]" } else { "" };
    f.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled("dvl_gapfill monitor", Style::default().add_modifier(Modifier::BOLD)),
            Span::raw(format!("  source: {}{ended}", d.source)),
        ])),
        rows[0],
    );

    let vel = velocity_lines(d);
    f.render_widget(
        Paragraph::new(vel).block(Block::default().borders(Borders::ALL).title(format!(" velocity ({}) ", d.twist_topic))),
        rows[1],
    );

    let st = status_lines(d);
    f.render_widget(
        Paragraph::new(st).wrap(Wrap { trim: true }).block(Block::default().borders(Borders::ALL).title(" beams and status ")),
        rows[2],
    );

    let (tail, title) = speed_bars(d, rows[3].width.saturating_sub(2) as usize);
    f.render_widget(
        Sparkline::default().block(Block::default().borders(Borders::ALL).title(title)).data(&tail).style(Style::default().fg(Color::Cyan)),
        rows[3],
    );

    let diag = diagnostics_lines(d);
    f.render_widget(
        Paragraph::new(diag).wrap(Wrap { trim: true }).block(Block::default().borders(Borders::ALL).title(" /diagnostics ")),
        rows[4],
    );
    let idle = d.last_event_wall.map(|t| now - t).unwrap_or(now);
    f.render_widget(Paragraph::new(format!("q / Esc / Ctrl-C quits   last message {idle:.1} s ago")), rows[5]);
}

/// The velocity panel: stamp, velocity, σ per axis, speed.
fn velocity_lines(d: &Dashboard) -> Vec<Line<'static>> {
    match &d.twist {
        Some(t) => {
            let l = &t.twist.twist.linear;
            let c = &t.twist.covariance;
            let (s, ss) = speed_sigma(t);
            let sd = |k: usize| c[k * 6 + k].max(0.0).sqrt();
            vec![
                Line::from(format!(
                    "stamp {:.3} s{}",
                    t.header.stamp.to_secs_f64(),
                    if d.twist_is_current() { "" } else { "  (latest sample withheld: velocity is older)" }
                )),
                Line::from(format!("velocity  x {:>8.3}  y {:>8.3}  z {:>8.3}  m/s", l.x, l.y, l.z)),
                Line::from(format!("sigma     x {:>8.4}  y {:>8.4}  z {:>8.4}  m/s", sd(0), sd(1), sd(2))),
                Line::from(Span::styled(format!("speed {s:.3} m/s  ± {ss:.4} m/s (1σ)"), Style::default().add_modifier(Modifier::BOLD))),
            ]
        }
        None => vec![Line::from("no twist yet")],
    }
}

/// The beams and status panel.
fn status_lines(d: &Dashboard) -> Vec<Line<'_>> {
    match &d.status {
        Some(s) => {
            let beams: Vec<Span> = s
                .beam_source
                .iter()
                .enumerate()
                .map(|(i, b)| {
                    let (txt, c) = match *b {
                        GapFillStatus::SOURCE_MEASURED => ("measured", Color::Green),
                        GapFillStatus::SOURCE_FILLED => ("FILLED", Color::Yellow),
                        GapFillStatus::SOURCE_EXCLUDED => ("EXCLUDED", Color::Magenta),
                        _ => ("lost", Color::Red),
                    };
                    Span::styled(format!("beam {}: {txt:<9}", i + 1), Style::default().fg(c))
                })
                .collect();
            vec![
                Line::from(beams),
                Line::from(beam_sigma_text(s)),
                Line::from(format!(
                    "pattern {}   fill {}   model {}",
                    s.pattern,
                    s.fill,
                    if s.model_id.is_empty() { "-" } else { &s.model_id }
                )),
                Line::from(format!(
                    "outage age {:.1} s   input rate {:.2} Hz   statuses {}  twists {}",
                    s.outage_age,
                    d.rate_hz(),
                    d.statuses,
                    d.twists
                )),
                Line::from(format!(
                    "error velocity {}",
                    if s.error_velocity.is_finite() { format!("{:.4} m/s", s.error_velocity) } else { "- (not 4 beams)".into() }
                )),
                Line::from(live_text(s)),
                Line::from(format!("reason: {}", if s.reason.is_empty() { "-" } else { &s.reason })),
                Line::from(exclusion_text(s)),
            ]
        }
        None => vec![Line::from("no status yet")],
    }
}

/// The status's beam-σ line: each completed beam's σ (the diagonal of
/// `beam_covariance`), mm/s, or `-` where there is none.
pub fn beam_sigma_text(s: &GapFillStatus) -> String {
    let sigma = |i: usize| {
        let var = s.beam_covariance[i * 5];
        if var.is_finite() && var >= 0.0 {
            format!("{:.1}", var.sqrt() * 1000.0)
        } else {
            "-".into()
        }
    };
    let beams: Vec<String> = (0..4).map(|i| format!("{}: {:>5}", i + 1, sigma(i))).collect();
    format!("beam sigma  {}  mm/s", beams.join("   "))
}

/// The status's faulty-beam line: which beams were excluded and why.
pub fn exclusion_text(s: &GapFillStatus) -> String {
    let beams: Vec<String> = (0..4).filter(|&i| s.beam_source[i] == GapFillStatus::SOURCE_EXCLUDED).map(|i| (i + 1).to_string()).collect();
    if beams.is_empty() {
        return "faulty beams: none excluded".into();
    }
    format!("faulty beams: beam {} excluded ({})", beams.join(", "), if s.exclusion.is_empty() { "-" } else { &s.exclusion })
}

/// The status's self-scoring line: the method chosen for the pattern, the
/// covariance factor and the live RMS of that method against the plain hold.
pub fn live_text(s: &GapFillStatus) -> String {
    if s.method.is_empty() {
        return "self-scoring: - (full ping, no beam, or off)".into();
    }
    let rms = |x: f64| if x.is_finite() { format!("{x:.4}") } else { "-".into() };
    format!(
        "self-scoring: using {}{}{}   cov x{:.2}   RMS {} vs hold {} m/s over {:.0} full pings",
        s.method,
        if s.method_is_prior { " (prior)" } else { "" },
        if s.outage_guard { " (outage guard)" } else { "" },
        s.covariance_scale,
        rms(s.score_rms),
        rms(s.hold_rms),
        s.score_evidence
    )
}

/// The last minute of speed (mm/s), bars from just below the minute's
/// minimum so the variation is visible, and the panel title.
fn speed_bars(d: &Dashboard, width: usize) -> (Vec<u64>, String) {
    let (lo, hi) = d.speeds.iter().fold((f64::INFINITY, 0.0f64), |(a, b), (_, s)| (a.min(*s), b.max(*s)));
    let base = if lo.is_finite() { lo - 0.1 * (hi - lo).max(0.01) } else { 0.0 };
    let data: Vec<u64> = d.speeds.iter().map(|(_, s)| ((s - base) * 1000.0).max(0.0) as u64).collect();
    let title = if d.speeds.is_empty() {
        " speed, last 60 s ".to_string()
    } else {
        format!(" speed, last 60 s (min {lo:.2}, max {hi:.2} m/s; bars from {base:.2} m/s) ")
    };
    (data[data.len().saturating_sub(width)..].to_vec(), title)
}

/// The `/diagnostics` panel: level, message and the key values.
fn diagnostics_lines(d: &Dashboard) -> Vec<Line<'_>> {
    match d.diagnostics.as_ref().and_then(|a| a.status.first()) {
        Some(s) => {
            let (lvl, c) = level_name(s.level);
            let mut v = vec![Line::from(vec![
                Span::styled(format!("{lvl} "), Style::default().fg(c).add_modifier(Modifier::BOLD)),
                Span::raw(format!("{}: {}", s.name, s.message)),
            ])];
            for kv in s.values.iter().filter(|kv| {
                [
                    "input rate (header stamps) [Hz]",
                    "models loaded",
                    "fallbacks no_model",
                    "fallbacks warmup",
                    "median |error velocity| [m/s]",
                    "geometry check",
                ]
                .contains(&kv.key.as_str())
            }) {
                v.push(Line::from(format!("{}: {}", kv.key, kv.value)));
            }
            // the online self-score of the pattern the last status reported (scores, chosen method, κ)
            if let Some(pattern) = d.status.as_ref().map(|st| st.pattern.as_str()).filter(|p| !p.is_empty() && *p != "full") {
                let key = format!("self-score {pattern}");
                if let Some(kv) = s.values.iter().find(|kv| kv.key == key) {
                    v.push(Line::from(format!("{key}: {}", kv.value)));
                }
            }
            v
        }
        None => vec![Line::from("no /diagnostics yet")],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_beam_sigma_line_shows_each_beams_sigma_in_mm_per_s_and_a_dash_without_one() {
        let mut s = GapFillStatus { beam_covariance: [f64::NAN; 16], ..GapFillStatus::default() };
        assert_eq!(beam_sigma_text(&s), "beam sigma  1:     -   2:     -   3:     -   4:     -  mm/s");
        for (i, var) in [1.6e-5, 4e-6, 1e-4, 2.5e-5].into_iter().enumerate() {
            s.beam_covariance[i * 5] = var;
        }
        assert_eq!(beam_sigma_text(&s), "beam sigma  1:   4.0   2:   2.0   3:  10.0   4:   5.0  mm/s");
    }

    #[test]
    fn the_exclusion_line_names_the_excluded_beams_and_why() {
        let mut s = GapFillStatus::default();
        assert_eq!(exclusion_text(&s), "faulty beams: none excluded");
        s.beam_source = [0, GapFillStatus::SOURCE_EXCLUDED, 0, 0];
        s.exclusion = "residual".into();
        assert_eq!(exclusion_text(&s), "faulty beams: beam 2 excluded (residual)");
    }

    #[test]
    fn the_live_line_names_method_guard_scale_and_both_rms_and_says_when_there_is_none() {
        let s = GapFillStatus {
            method: "hold".into(),
            method_is_prior: false,
            outage_guard: true,
            covariance_scale: 1.5,
            score_evidence: 42.4,
            score_rms: 0.01234,
            hold_rms: f64::NAN,
            ..GapFillStatus::default()
        };
        assert_eq!(live_text(&s), "self-scoring: using hold (outage guard)   cov x1.50   RMS 0.0123 vs hold - m/s over 42 full pings");
        let prior = GapFillStatus { method: "model".into(), method_is_prior: true, outage_guard: false, covariance_scale: 1.0, ..s };
        assert!(live_text(&prior).starts_with("self-scoring: using model (prior)   cov x1.00"));
        assert!(live_text(&GapFillStatus::default()).contains("- (full ping"));
    }
}
