//! The running statistics of the self-scoring: exponentially forgetting sums
//! ([`Ew`]), their decay ([`forgetting`]), and the covariance scale a mean of
//! NEES/k values gives ([`scale_from`]), with the constants of its tests.
//! Shared by the per-pattern scores (`super::self_score`), their pooled
//! groups (`super::pooled`) and the roll-outs (`super::rollout`).

/// Fewest effective full pings before anything is decided.
pub const MIN_EVIDENCE: f64 = 30.0;
/// One-sided z of the switch and calibration tests.
pub const SWITCH_Z: f64 = 3.0;
/// The covariance scale's second memory, in units of τ: the scale shrinks
/// only as fast as this longer mean allows (widening follows τ).
pub(crate) const KAPPA_LONG_MEMORY: f64 = 10.0;
/// z of the upper confidence limit a covariance shrink stops at ([`scale_from`]).
pub(super) const SHRINK_Z: f64 = 1.0;
/// Smallest covariance scale applied.
pub(crate) const KAPPA_MIN: f64 = 0.01;
/// Largest covariance scale applied.
pub(crate) const KAPPA_MAX: f64 = 100.0;

/// Exponentially forgetting sums of one quantity: Σw·x, Σw·x², Σw, Σw².
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Ew {
    s1: f64,
    s2: f64,
    pub(crate) w: f64,
    w2: f64,
}

impl Ew {
    pub(crate) fn decay(&mut self, lambda: f64) {
        self.s1 *= lambda;
        self.s2 *= lambda;
        self.w *= lambda;
        self.w2 *= lambda * lambda;
    }
    pub(crate) fn add(&mut self, x: f64) {
        self.s1 += x;
        self.s2 += x * x;
        self.w += 1.0;
        self.w2 += 1.0;
    }
    /// Effective number of samples `(Σw)²/Σw²`.
    pub(crate) fn n_eff(&self) -> f64 {
        if self.w2 > 0.0 {
            self.w * self.w / self.w2
        } else {
            0.0
        }
    }
    pub(crate) fn mean(&self) -> f64 {
        self.s1 / self.w
    }
    /// Mean and its standard error (from the weighted spread and the
    /// effective count); an infinite error without samples.
    pub(crate) fn mean_and_se(&self) -> (f64, f64) {
        if self.w <= 0.0 {
            return (0.0, f64::INFINITY);
        }
        let mean = self.mean();
        let var = (self.s2 / self.w - mean * mean).max(0.0);
        (mean, (var / self.n_eff()).sqrt())
    }
}

/// The scale of `nees` (NEES/k values) when their mean rejects 1 (`|κ − 1| >
/// z·√(2/(k·n_eff))`, at least [`MIN_EVIDENCE`] effective pings), else 1,
/// clamped to [[`KAPPA_MIN`], [`KAPPA_MAX`]]. A widening applies the mean; a
/// shrink applies the upper confidence limit `mean + z·se` ([`SHRINK_Z`]) with the values'
/// own spread (`se` = their standard error over `n_eff`): a shrink moves only
/// as far as its evidence allows, and heavy-tailed NEES (calm pings and a
/// few manoeuvres) cannot collapse the covariance.
pub(crate) fn scale_from(nees: &Ew, k: usize) -> f64 {
    let n = nees.n_eff();
    if k == 0 || n < MIN_EVIDENCE {
        return 1.0;
    }
    let (kappa, se) = nees.mean_and_se();
    if !kappa.is_finite() || (kappa - 1.0).abs() <= SWITCH_Z * (2.0 / (k as f64 * n)).sqrt() {
        return 1.0;
    }
    let applied = if kappa < 1.0 { (kappa + SHRINK_Z * se).min(1.0) } else { kappa };
    applied.clamp(KAPPA_MIN, KAPPA_MAX)
}

/// The scale of one quantity kept over τ (`short`) and the long memory
/// (`long`), dimension `k`: each gives one ([`scale_from`]), the larger
/// applies (widen fast, shrink slowly).
pub(crate) fn scale_of_memories(short: &Ew, long: &Ew, k: usize) -> f64 {
    scale_from(short, k).max(scale_from(long, k))
}

/// The decay factor `exp(−(stamp − last)/τ)` of exponentially forgetting
/// sums last updated at `*last` (1 on the first update or when time did not
/// advance); records `stamp` as the last update.
pub(crate) fn forgetting(last: &mut Option<f64>, stamp: f64, tau_s: f64) -> f64 {
    let lambda = match *last {
        Some(t) if stamp > t => (-(stamp - t) / tau_s).exp(),
        _ => 1.0,
    };
    *last = Some(stamp);
    lambda
}
