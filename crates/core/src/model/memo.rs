//! The last two model passes of each pattern, kept with their exact inputs.
//!
//! A full ping asks some passes twice: the shadow fill of a pattern and the
//! first step of that pattern's roll-out (started on the previous full ping)
//! see the same window, the same ping and the same outage age, so the same
//! model input; a roll-out mirroring the engine's own outage repeats the
//! engine's fill of the same partial ping. A model's output depends on its
//! input alone (every pass starts the LSTM from zero state; [`super::Scratch`]
//! only holds buffers), so a pass whose input equals the kept one bit for bit
//! returns the kept output: the same bits, one pass fewer. Each pattern keeps
//! its last two passes, so a paired pass ([`super::GapModel::predict_pair`])
//! can leave both of its results for the fills that follow.

use crate::pattern::Pattern;

/// Number of patterns: one per 4-bit pattern code.
const SLOTS: usize = 16;
/// Passes kept per pattern.
const KEPT: usize = 2;

/// One kept pass: its input sequence, output and success.
#[derive(Debug, Clone, Default)]
struct Slot {
    input: Vec<f32>,
    output: [f64; 3],
    ok: bool,
    filled: bool,
    /// Run ahead of its fill, in a pair ([`PassMemo::put_paired`]), and not asked for yet.
    ahead: bool,
}

impl Slot {
    /// True when `seq` is this slot's input bit for bit (so `-0.0` and `0.0`
    /// differ, and a NaN never matches a different NaN payload).
    fn holds(&self, seq: &[f32]) -> bool {
        self.filled && self.input.len() == seq.len() && self.input.iter().zip(seq).all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

/// How many passes ran and how many were answered from the memo.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PassCounts {
    /// Forward passes run.
    pub run: u64,
    /// Passes answered by the kept output of the same model on the same input
    /// (a pass run ahead in a pair and then asked for counts here too).
    pub reused: u64,
    /// Passes run in pairs ahead of their fills ([`PassMemo::put_paired`]);
    /// each is also counted in `run`.
    pub paired: u64,
    /// Of `paired`, those a fill then asked for (the rest were run for nothing).
    pub paired_used: u64,
}

impl PassCounts {
    /// The passes the fills asked for: the reused ones and those run for a
    /// fill, not counting paired passes twice or a paired pass nobody asked for.
    pub fn asked(&self) -> u64 {
        self.run + self.reused - self.paired
    }
}

/// The last pass of each pattern's model with its input (see the module
/// docs). Keyed by pattern: a bank holds one model per pattern and does not
/// change under an engine.
#[derive(Debug, Clone)]
pub(crate) struct PassMemo {
    slots: [[Slot; KEPT]; SLOTS],
    /// Per pattern, the slot used last (kept or hit): a new pass replaces the other.
    newest: [usize; SLOTS],
    counts: PassCounts,
    reuse: bool,
}

impl Default for PassMemo {
    /// An empty memo that reuses.
    fn default() -> Self {
        PassMemo { slots: Default::default(), newest: [0; SLOTS], counts: PassCounts::default(), reuse: true }
    }
}

impl PassMemo {
    /// Turns reuse on (the default) or off (every pass runs: the reference
    /// the reuse is checked and measured against); off forgets what is kept.
    pub(crate) fn set_reuse(&mut self, on: bool) {
        self.reuse = on;
        if !on {
            self.slots = Default::default();
        }
    }

    /// The kept `(success, output)` of pattern `p`'s model when its last pass
    /// had input `seq` exactly; counts a reuse.
    pub(crate) fn get(&mut self, p: Pattern, seq: &[f32]) -> Option<(bool, [f64; 3])> {
        let k = p.bits() as usize % SLOTS;
        let i = self.slots[k].iter().position(|slot| slot.holds(seq))?;
        self.newest[k] = i;
        self.counts.reused += 1;
        if std::mem::take(&mut self.slots[k][i].ahead) {
            self.counts.paired_used += 1;
        }
        Some((self.slots[k][i].ok, self.slots[k][i].output))
    }

    /// True when pattern `p`'s model has a kept pass on `seq` (nothing counted).
    pub(crate) fn holds(&self, p: Pattern, seq: &[f32]) -> bool {
        self.slots[p.bits() as usize % SLOTS].iter().any(|slot| slot.holds(seq))
    }

    /// Keeps the pass of pattern `p`'s model on `seq` (output `out`, success
    /// `ok`) in place of the older of the two kept; counts a run.
    pub(crate) fn put(&mut self, p: Pattern, seq: &[f32], ok: bool, out: &[f64; 3]) {
        self.counts.run += 1;
        if !self.reuse {
            return;
        }
        let k = p.bits() as usize % SLOTS;
        let i = 1 - self.newest[k];
        self.newest[k] = i;
        let slot = &mut self.slots[k][i];
        slot.input.clear();
        slot.input.extend_from_slice(seq);
        slot.output = *out;
        slot.ok = ok;
        slot.filled = true;
        slot.ahead = false;
    }

    /// [`PassMemo::put`] for a pass run in a pair ahead of the fill that will ask for it.
    pub(crate) fn put_paired(&mut self, p: Pattern, seq: &[f32], ok: bool, out: &[f64; 3]) {
        self.put(p, seq, ok, out);
        self.counts.paired += 1;
        if self.reuse {
            let k = p.bits() as usize % SLOTS;
            self.slots[k][self.newest[k]].ahead = true;
        }
    }

    /// True when kept passes are reused ([`PassMemo::set_reuse`]).
    pub(crate) fn reuses(&self) -> bool {
        self.reuse
    }

    /// Passes run and reused so far.
    pub(crate) fn counts(&self) -> PassCounts {
        self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(bits: u8) -> Pattern {
        Pattern::from_bits(bits).expect("a 4-bit pattern")
    }

    #[test]
    fn a_kept_pass_answers_only_the_same_pattern_on_the_same_input_bits() {
        let mut memo = PassMemo::default();
        let seq = [0.5f32, -1.25, 0.0, 3.0];
        assert_eq!(memo.get(p(3), &seq), None, "nothing kept yet");
        memo.put(p(3), &seq, true, &[1.0, 2.0, 3.0]);
        assert_eq!(memo.get(p(3), &seq), Some((true, [1.0, 2.0, 3.0])));
        assert_eq!(memo.get(p(5), &seq), None, "another pattern's model");
        let mut signed_zero = seq;
        signed_zero[2] = -0.0;
        assert_eq!(memo.get(p(3), &signed_zero), None, "-0.0 is another input");
        let mut next = seq;
        next[1] = f32::from_bits(next[1].to_bits() + 1);
        assert_eq!(memo.get(p(3), &next), None, "one ulp is another input");
        assert_eq!(memo.get(p(3), &seq[..3]), None, "a shorter input");
        assert_eq!(memo.counts(), PassCounts { run: 1, reused: 1, ..PassCounts::default() });
    }

    #[test]
    fn the_last_two_passes_are_kept_a_third_replaces_the_least_recently_used_and_a_failed_pass_is_kept_as_failed() {
        let mut memo = PassMemo::default();
        memo.put(p(3), &[1.0], true, &[1.0, 0.0, 0.0]);
        memo.put(p(3), &[2.0], false, &[f64::NAN, 0.0, 0.0]);
        assert_eq!(memo.get(p(3), &[1.0]), Some((true, [1.0, 0.0, 0.0])), "both kept");
        let (ok, out) = memo.get(p(3), &[2.0]).expect("kept");
        assert!(!ok && out[0].is_nan());
        // [2.0] was used last: a third pass replaces [1.0]
        memo.put(p(3), &[3.0], true, &[3.0, 0.0, 0.0]);
        assert_eq!(memo.get(p(3), &[1.0]), None);
        assert!(memo.holds(p(3), &[2.0]) && memo.holds(p(3), &[3.0]));
    }

    #[test]
    fn a_paired_pass_counts_as_run_and_paired_and_as_used_once_a_fill_asks_for_it() {
        let mut memo = PassMemo::default();
        memo.put_paired(p(3), &[1.0], true, &[1.0, 0.0, 0.0]);
        memo.put_paired(p(3), &[2.0], true, &[2.0, 0.0, 0.0]);
        assert_eq!(memo.get(p(3), &[2.0]), Some((true, [2.0, 0.0, 0.0])));
        assert_eq!(memo.get(p(3), &[2.0]), Some((true, [2.0, 0.0, 0.0])), "a repeat is a plain reuse");
        assert_eq!(memo.counts(), PassCounts { run: 2, reused: 2, paired: 2, paired_used: 1 });
        assert_eq!(memo.counts().asked(), 2);
    }

    #[test]
    fn with_reuse_off_every_pass_runs() {
        let mut memo = PassMemo::default();
        memo.put(p(3), &[1.0], true, &[1.0, 0.0, 0.0]);
        memo.set_reuse(false);
        assert_eq!(memo.get(p(3), &[1.0]), None, "what was kept is forgotten");
        memo.put(p(3), &[1.0], true, &[1.0, 0.0, 0.0]);
        assert_eq!(memo.get(p(3), &[1.0]), None);
        assert_eq!(memo.counts(), PassCounts { run: 2, reused: 0, ..PassCounts::default() });
    }
}
