//! The methods the self-scoring chooses among and their slots: the index of
//! every per-candidate score array in [`super::self_score`], [`super::pooled`]
//! and [`super::rollout`].

use crate::outcome::Method;

/// The methods the self-scoring chooses among, in slot order.
pub(crate) const CANDIDATES: [Method; SLOTS] = [Method::Hold, Method::AdaptiveHold, Method::Model, Method::StateSpace];

/// How many candidates the self-scoring chooses among.
pub(crate) const SLOTS: usize = 4;

/// The model's slot in [`CANDIDATES`] (its evidence forgets at the pass budget's rate).
pub(crate) const MODEL_SLOT: usize = 2;

/// The slot of method `m` in [`CANDIDATES`].
pub(crate) fn slot(m: Method) -> Option<usize> {
    CANDIDATES.iter().position(|&c| c == m)
}
