//! What the roll-outs report per missing-beam count, method and age bucket
//! ([`OutageScaleReport`]), for `/diagnostics` and replay's summary.

use crate::fixed::{push_fixed_or_dash, Fixed};
use crate::outcome::Method;

/// The learnt outage scale of one missing-beam count, method and age bucket.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutageScaleReport {
    /// Missing beams (2 or 3).
    pub missing: usize,
    /// The method.
    pub method: Method,
    /// Age bucket, s: (from, to].
    pub age_from_s: f64,
    /// Upper edge, s.
    pub age_to_s: f64,
    /// Effective scores behind it (long memory).
    pub evidence: f64,
    /// Mean NEES/dimension (long memory), `None` when not scored.
    pub nees_per_dim: Option<f64>,
    /// The scale applied.
    pub scale: f64,
    /// The patterns of this missing count whose outages of this age the
    /// guard fills with the plain hold instead of this method (names).
    pub hold_instead: Vec<String>,
}

impl OutageScaleReport {
    /// One line for `/diagnostics` and replay's summary.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        // one buffer: the diagnostics write 24 of these every period
        let mut s = String::with_capacity(96);
        let _ = write!(
            s,
            "{} missing, {}, age {}-{} s: {} scores, raw NEES/dim ",
            self.missing,
            self.method.name(),
            Fixed(self.age_from_s, 2),
            Fixed(self.age_to_s, 0),
            Fixed(self.evidence, 0)
        );
        push_fixed_or_dash(&mut s, self.nees_per_dim, 2);
        let _ = write!(s, ", cov x{}", Fixed(self.scale, 2));
        if !self.hold_instead.is_empty() {
            s.push_str(", worse than the hold, hold fills ");
            s.push_str(&self.hold_instead.join(" "));
        }
        s
    }
}
