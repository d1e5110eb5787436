//! The demo's console table: the column legend and one line per sample.

use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;

/// The demo's column legend, printed above the table.
pub const DEMO_LEGEND: &str =
    "columns: stamp = ping time [s]; ptn = missing-beam pattern (full, m2 = beam 2 missing, m23 = beams 2+3 ...); \
fill = how the velocity was completed (measured, model, hold, average, virtual_beam); beams = per beam 1..4: M measured, F filled, \
X measured but excluded as faulty, - lost; velocity and sigma = published twist and its 1-sigma per axis; \
err = |published - simulated truth| [m/s]; dvl (after an exclusion) = |the DVL's own four-beam solve - truth| [m/s]";

/// The column titles, in the widths of [`demo_line`].
pub fn demo_titles() -> String {
    format!("{:>10} {:>6} {:>8} {:^9} {:>26} {:>20} {:>7}", "stamp", "ptn", "fill", "beams", "velocity [m/s]", "sigma [m/s]", "err")
}

/// One sample's beams: `1M2F3X4-` (`M` measured, `F` filled, `X` excluded as faulty, `-` lost).
fn beams_column(s: &GapFillStatus) -> String {
    s.beam_source
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let c = match *b {
                GapFillStatus::SOURCE_MEASURED => 'M',
                GapFillStatus::SOURCE_FILLED => 'F',
                GapFillStatus::SOURCE_EXCLUDED => 'X',
                _ => '-',
            };
            format!("{}{c}", i + 1)
        })
        .collect()
}

/// What the demo knows of a sample beside its status and twist.
#[derive(Debug, Clone, Copy, Default)]
pub struct Known {
    /// The simulator's true velocity, m/s.
    pub truth: Option<nalgebra::Vector3<f64>>,
    /// |the four-beam least-squares solve of the beams sent − truth|, m/s (pings sent with four beams).
    pub dvl_err_mps: Option<f64>,
}

/// One console line: stamp, pattern, fill, per-beam state, velocity, σ and the error
/// against the simulator's truth; after an exclusion, the DVL's own solve's error too.
pub fn demo_line(s: &GapFillStatus, twist: Option<&TwistWithCovarianceStamped>, known: Known) -> String {
    let beams = beams_column(s);
    let stamp = s.header.stamp.to_secs_f64() % 100_000.0;
    let Some(t) = twist else {
        return format!("{stamp:>10.1} {:>6} {:>8} {beams:^9} {:>26} {}", s.pattern, s.fill, "(no velocity)", s.reason);
    };
    let l = &t.twist.twist.linear;
    let c = &t.twist.covariance;
    let err =
        known.truth.map(|v| format!("{:.3}", ((l.x - v.x).powi(2) + (l.y - v.y).powi(2) + (l.z - v.z).powi(2)).sqrt())).unwrap_or_default();
    let mut line = format!(
        "{stamp:>10.1} {:>6} {:>8} {beams:^9} [{:>7.3},{:>7.3},{:>7.3}] [{:.3},{:.3},{:.3}] {err:>7}",
        s.pattern,
        s.fill,
        l.x,
        l.y,
        l.z,
        c[0].sqrt(),
        c[7].sqrt(),
        c[14].sqrt()
    );
    let excluded = s.beam_source.contains(&GapFillStatus::SOURCE_EXCLUDED);
    if let (true, Some(d)) = (excluded, known.dvl_err_mps) {
        line += &format!("  dvl {d:.3}");
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_excluded_beam_is_x_and_its_row_shows_the_dvl_solve_error() {
        let mut s = GapFillStatus { pattern: "m3".into(), fill: "measured".into(), ..Default::default() };
        s.beam_source = [GapFillStatus::SOURCE_MEASURED, GapFillStatus::SOURCE_FILLED, GapFillStatus::SOURCE_EXCLUDED, 2];
        let t = TwistWithCovarianceStamped::default();
        let known = Known { truth: Some(nalgebra::Vector3::zeros()), dvl_err_mps: Some(0.1234) };
        let line = demo_line(&s, Some(&t), known);
        assert!(line.contains(" 1M2F3X4- ") && line.ends_with("  dvl 0.123"), "{line}");
        s.beam_source[2] = GapFillStatus::SOURCE_MEASURED;
        assert!(!demo_line(&s, Some(&t), known).contains("dvl"), "only after an exclusion");
    }
}
