//! The replay's progress line on stderr, rate-limited so that printing does
//! not slow the loop.

use std::time::Instant;

/// A progress line on stderr at most every 200 ms.
pub(super) struct Progress {
    pub(super) on: bool,
    pub(super) total: usize,
    pub(super) last: Instant,
}

impl Progress {
    pub(super) fn tick(&mut self, k: usize) {
        if self.on && (self.last.elapsed().as_millis() >= 200 || k + 1 == self.total) {
            self.last = Instant::now();
            eprint!("\rreplay: {:>5.1} % ({}/{} messages)", 100.0 * (k + 1) as f64 / self.total.max(1) as f64, k + 1, self.total);
            if k + 1 == self.total {
                eprintln!();
            }
        }
    }
}
