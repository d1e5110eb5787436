//! The covariance scale's pooled evidence: the shadow NEES of every pattern
//! with the same number of missing beams, in one running mean per method.
//!
//! A pattern's own scale needs [`MIN_EVIDENCE`] effective pings of its own
//! model shadows. The models are shadow-scored in rotation (and fewer per ping
//! under a pass budget, [`super::CalibrationConfig::passes_per_ping`]), so a
//! pattern's own evidence comes slowly: at 1 Hz with a budget of 4 passes a
//! pattern is scored every 5 s and its τ mean holds about 24 effective pings,
//! under the 30 needed, for good. What makes a bank over- or underconfident on
//! a new vehicle is mostly shared by the patterns of one size (the DVL's noise,
//! the vehicle's dynamics against the training data's), so until a pattern's
//! own mean has its evidence, the mean of its group (the 6 two-missing or the
//! 4 three-missing patterns) stands in for it, per memory. The group gathers
//! evidence as fast as all its patterns together. It may widen a pattern's
//! covariance but not shrink it: the patterns of a group differ (a group's
//! shrink applied to the patterns short of their own evidence made the A50
//! bank's 2-missing fills overconfident at 10 Hz, docs/journal.md 2026-12-24),
//! and a shrink waits for the pattern's own evidence.

use super::candidates::SLOTS;
use super::evidence::{forgetting, scale_from, scale_of_memories, Ew, KAPPA_LONG_MEMORY, MIN_EVIDENCE};

/// Groups: patterns with 1, 2 or 3 missing beams.
const GROUPS: usize = 3;

/// The pooled NEES/k of one group, per candidate, over τ and the long memory.
/// The patterns of one ping share its dynamics, so their values are not
/// independent: a ping adds one value per candidate, the mean over the
/// group's patterns scored on it (counting each would overstate the evidence
/// by the group's size and let the pooled scale act after a second at 10 Hz).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Group {
    last_stamp: Option<f64>,
    nees: [Ew; SLOTS],
    nees_long: [Ew; SLOTS],
    nees_k: [usize; SLOTS],
    /// The ping being gathered: its stamp, and per candidate Σ NEES/k and count.
    pending_stamp: Option<f64>,
    pending: [(f64, u32); SLOTS],
}

impl Group {
    /// Adds the gathered ping's means (one value per candidate scored on it).
    fn flush(&mut self, tau_s: f64) {
        let Some(stamp) = self.pending_stamp.take() else { return };
        let lambda = forgetting(&mut self.last_stamp, stamp, tau_s);
        let lambda_long = lambda.powf(1.0 / KAPPA_LONG_MEMORY);
        for j in 0..SLOTS {
            self.nees[j].decay(lambda);
            self.nees_long[j].decay(lambda_long);
            let (sum, n) = std::mem::take(&mut self.pending[j]);
            if n > 0 {
                self.nees[j].add(sum / f64::from(n));
                self.nees_long[j].add(sum / f64::from(n));
            }
        }
    }
}

/// The pooled NEES of the three pattern sizes.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct PooledNees {
    groups: [Group; GROUPS],
}

impl PooledNees {
    /// The group of a pattern with `missing` missing beams (`None` outside 1..=3).
    fn group_mut(&mut self, missing: usize) -> Option<&mut Group> {
        self.groups.get_mut(missing.checked_sub(1)?)
    }

    /// Adds one shadow fill's NEES/k (`nees_per_dim`, dimension `k`) of
    /// candidate `j` for a pattern with `missing` missing beams, at `stamp`.
    /// The fills of one stamp are gathered and enter the means as one value
    /// when the next stamp arrives.
    pub(crate) fn add(&mut self, missing: usize, stamp: f64, tau_s: f64, j: usize, nees_per_dim: f64, k: usize) {
        let Some(g) = self.group_mut(missing) else { return };
        if j >= SLOTS {
            return;
        }
        if g.pending_stamp != Some(stamp) {
            g.flush(tau_s);
            g.pending_stamp = Some(stamp);
        }
        g.pending[j].0 += nees_per_dim;
        g.pending[j].1 += 1;
        g.nees_k[j] = k;
    }

    /// The covariance scale of candidate `j` for a pattern with `missing`
    /// missing beams whose own means are `own_short` / `own_long` (dimension
    /// `own_k`): per memory the own mean once it has its evidence, else the
    /// group's, as a widening only (at least 1); each gives a scale
    /// ([`scale_from`]), the larger applies.
    pub(crate) fn kappa(&self, missing: usize, j: usize, own_short: &Ew, own_long: &Ew, own_k: usize) -> f64 {
        let group = missing.checked_sub(1).and_then(|i| self.groups.get(i));
        let Some(g) = group.filter(|g| j < 3 && g.nees_k[j] > 0) else {
            return scale_of_memories(own_short, own_long, own_k);
        };
        // one memory's scale: the pattern's own once it has its evidence, else the group's,
        // which may widen but not shrink (a shrink needs the pattern's own evidence)
        let scale = |own: &Ew, pooled: &Ew| {
            if own.n_eff() >= MIN_EVIDENCE {
                scale_from(own, own_k)
            } else {
                scale_from(pooled, g.nees_k[j]).max(1.0)
            }
        };
        scale(own_short, &g.nees[j]).max(scale(own_long, &g.nees_long[j]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pattern_short_of_evidence_takes_its_groups_scale_and_its_own_once_it_has_enough() {
        let mut pooled = PooledNees::default();
        let (mut own, mut own_long) = (Ew::default(), Ew::default());
        // 2-missing group: five patterns' fills 3× overconfident on each ping, a minute at 1 Hz
        for t in 0..60 {
            for x in [2.0, 2.5, 3.0, 3.5, 4.0] {
                pooled.add(2, t as f64, 60.0, 2, x, 2);
            }
        }
        // the pings count once each, not once per pattern: 59 flushed so far
        let g = &pooled.groups[1];
        assert!((g.nees[2].n_eff() - 59.0).abs() < 15.0, "{}", g.nees[2].n_eff());
        assert_eq!(scale_from(&own, 2), 1.0);
        let k = pooled.kappa(2, 2, &own, &own_long, 0);
        assert!((k - 3.0).abs() < 0.05, "{k}");
        // the other groups know nothing
        assert_eq!(pooled.kappa(3, 2, &own, &own_long, 0), 1.0);
        // a calm group does not shrink a pattern short of its own evidence
        let mut calm = PooledNees::default();
        for t in 0..60 {
            calm.add(2, t as f64, 60.0, 2, 0.2, 2);
        }
        assert_eq!(calm.kappa(2, 2, &own, &own_long, 0), 1.0);
        // the pattern's own evidence, consistent, takes over once it has 30 effective pings
        for _ in 0..40 {
            own.add(1.0);
            own_long.add(1.0);
        }
        assert_eq!(pooled.kappa(2, 2, &own, &own_long, 2), 1.0);
    }

    #[test]
    fn pooling_stays_out_of_patterns_it_cannot_group() {
        let mut pooled = PooledNees::default();
        pooled.add(0, 1.0, 60.0, 2, 5.0, 2);
        pooled.add(4, 1.0, 60.0, 2, 5.0, 2);
        assert_eq!(pooled, PooledNees::default());
    }
}
