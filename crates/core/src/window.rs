//! The ring buffer of past samples the models read, and its time rules.
//!
//! # Time rules
//! * **Start-up**: the window is empty; until it holds `length` samples the
//!   learned models cannot run and the engine falls back to the physics hold
//!   (status `warmup`). With ≥ 3 measured beams the velocity is solved directly
//!   and needs no history at all.
//! * **Native rate**: every sample with a velocity enters the window, so the
//!   window is the last `length` pings as they came (1–26 Hz DVLs alike) and
//!   the adaptive hold's window mean is as fresh as the DVL allows. The DVL's
//!   ping period is measured from the window's stamps
//!   ([`Window::median_interval`]); a model trained at another period is not
//!   run on it (the engine's `rate_mismatch` fallback). `min_spacing_s` (default
//!   0) can still thin the history, for experiments only.
//! * **Gap**: a sample more than `max_gap_s` after the last one makes the
//!   history stale: the window is cleared (start-up again) and the event reported.
//! * **Backwards** (a bag restarted, a clock reset): the window is cleared.
//! * **Duplicate** stamp (equal to the last one): the sample is rejected by the
//!   engine with a typed error; the window is unchanged.

use nalgebra::Vector3;

use crate::geometry::BEAMS;

/// Where a beam value in a stored sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeamSource {
    /// Measured by the DVL.
    Measured,
    /// Filled by the engine (model or hold).
    Filled,
    /// Neither measured nor filled (no velocity could be claimed).
    Lost,
    /// Measured, but excluded as faulty ([`crate::faults`]) and filled instead.
    Excluded,
}

impl BeamSource {
    /// Stable numeric code used on the wire (`GapFillStatus.beam_source`).
    pub fn code(self) -> u8 {
        match self {
            BeamSource::Measured => 0,
            BeamSource::Filled => 1,
            BeamSource::Lost => 2,
            BeamSource::Excluded => 3,
        }
    }
}

/// One completed sample kept in the window.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowSample {
    /// Sample time, seconds (from the message header).
    pub stamp: f64,
    /// Beam velocities (measured or completed), m/s.
    pub beams: [f64; BEAMS],
    /// Source of each beam.
    pub source: [BeamSource; BEAMS],
    /// Altitude above the seafloor, m, if known.
    pub altitude: Option<f64>,
    /// Depth below the surface, m, if known.
    pub depth: Option<f64>,
    /// Velocity (measured or completed), m/s, DVL frame.
    pub velocity: Vector3<f64>,
    /// The hold track, m/s: equal to `velocity` when ≥ 3 beams were
    /// measured; during an outage, the previous hold track minimally corrected
    /// to the measured beams (the model's base hold). Models read this, never
    /// their own outputs, so model errors do not feed back and compound in long
    /// outages.
    pub hold_track: Vector3<f64>,
    /// Outage age at this sample, s (0 when ≥ 3 beams were measured).
    pub outage_age_s: f64,
}

/// Time rules of the window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WindowConfig {
    /// Number of past samples the models read (the paper's 6).
    pub length: usize,
    /// A gap longer than this (s) clears the window.
    pub max_gap_s: f64,
    /// Minimum spacing (s) between window entries; 0 (default) keeps every ping.
    #[serde(default)]
    pub min_spacing_s: f64,
}

impl Default for WindowConfig {
    fn default() -> Self {
        WindowConfig { length: 6, max_gap_s: 3.0, min_spacing_s: 0.0 }
    }
}

/// What the time check found for an incoming stamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeEvent {
    /// Normal: after the last sample, within the gap limit (or the very first sample).
    Ok,
    /// Longer than `max_gap_s` after the last sample: window cleared.
    GapReset,
    /// Before the last sample: window cleared.
    BackwardsReset,
    /// Same stamp as the last sample: rejected.
    Duplicate,
}

/// Ring buffer of the last pings (at the DVL's own rate), plus the latest sample.
#[derive(Debug, Clone)]
pub struct Window {
    config: WindowConfig,
    entries: std::collections::VecDeque<WindowSample>,
    last: Option<WindowSample>,
}

impl Window {
    /// An empty window.
    pub fn new(config: WindowConfig) -> Self {
        Window { config, entries: std::collections::VecDeque::with_capacity(config.length + 1), last: None }
    }

    /// The time rules in force.
    pub fn config(&self) -> &WindowConfig {
        &self.config
    }

    /// Classifies `stamp` against the last sample without changing anything.
    pub fn check(&self, stamp: f64) -> TimeEvent {
        match &self.last {
            None => TimeEvent::Ok,
            Some(l) if stamp == l.stamp => TimeEvent::Duplicate,
            Some(l) if stamp < l.stamp => TimeEvent::BackwardsReset,
            Some(l) if stamp - l.stamp > self.config.max_gap_s => TimeEvent::GapReset,
            Some(_) => TimeEvent::Ok,
        }
    }

    /// Applies the time rules for `stamp`: clears the window on a gap or on time
    /// going backwards. Returns what happened (a duplicate changes nothing).
    pub(crate) fn admit(&mut self, stamp: f64) -> TimeEvent {
        let ev = self.check(stamp);
        if matches!(ev, TimeEvent::GapReset | TimeEvent::BackwardsReset) {
            self.clear();
        }
        ev
    }

    /// Forgets all history.
    pub fn clear(&mut self) {
        self.entries.clear();
        self.last = None;
    }

    /// Records a completed sample: always as [`Window::last`], and as a window
    /// entry when it is at least `min_spacing_s` after the newest entry.
    pub fn push(&mut self, s: WindowSample) {
        let keep = match self.entries.back() {
            None => true,
            Some(b) => s.stamp - b.stamp >= self.config.min_spacing_s,
        };
        if keep {
            if self.entries.len() == self.config.length {
                self.entries.pop_front();
            }
            self.entries.push_back(s.clone());
        }
        self.last = Some(s);
    }

    /// True when the window holds `length` entries.
    pub fn is_full(&self) -> bool {
        self.entries.len() == self.config.length
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when the window holds no entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Entries oldest first.
    pub fn entries(&self) -> impl Iterator<Item = &WindowSample> {
        self.entries.iter()
    }

    /// The latest sample (where the physics hold starts).
    pub fn last(&self) -> Option<&WindowSample> {
        self.last.as_ref()
    }

    /// The DVL's ping period as the window sees it, s: the median of the
    /// intervals between consecutive entries (`None` with fewer than two
    /// entries). The median ignores the odd longer interval left by a withheld
    /// ping.
    pub fn median_interval(&self) -> Option<f64> {
        let mut d = [0.0f64; 64];
        let mut n = 0;
        let mut prev: Option<f64> = None;
        for e in self.entries.iter().rev().take(d.len() + 1) {
            if let Some(p) = prev {
                d[n] = p - e.stamp;
                n += 1;
            }
            prev = Some(e.stamp);
        }
        if n == 0 {
            return None;
        }
        let d = &mut d[..n];
        d.sort_by(f64::total_cmp);
        Some(if n % 2 == 1 { d[n / 2] } else { 0.5 * (d[n / 2 - 1] + d[n / 2]) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> WindowSample {
        WindowSample {
            stamp: t,
            beams: [0.0; 4],
            source: [BeamSource::Measured; 4],
            altitude: Some(10.0),
            depth: None,
            velocity: Vector3::new(t, 0.0, 0.0),
            hold_track: Vector3::new(t, 0.0, 0.0),
            outage_age_s: 0.0,
        }
    }

    #[test]
    fn startup_fills_after_length_samples_and_then_rolls() {
        let mut w = Window::new(WindowConfig::default());
        for k in 0..6 {
            assert!(!w.is_full());
            assert_eq!(w.admit(k as f64), TimeEvent::Ok);
            w.push(sample(k as f64));
        }
        assert!(w.is_full());
        w.push(sample(6.0));
        assert_eq!(w.len(), 6);
        assert_eq!(w.entries().next().unwrap().stamp, 1.0);
    }

    #[test]
    fn gap_longer_than_limit_clears_window() {
        let mut w = Window::new(WindowConfig::default());
        for k in 0..6 {
            w.push(sample(k as f64));
        }
        assert_eq!(w.admit(5.0 + 3.5), TimeEvent::GapReset);
        assert!(w.is_empty());
        assert!(w.last().is_none());
    }

    #[test]
    fn gap_at_limit_keeps_window() {
        let mut w = Window::new(WindowConfig::default());
        w.push(sample(0.0));
        assert_eq!(w.admit(3.0), TimeEvent::Ok);
        assert_eq!(w.len(), 1);
    }

    #[test]
    fn backwards_stamp_clears_window_and_duplicate_changes_nothing() {
        let mut w = Window::new(WindowConfig::default());
        for k in 0..4 {
            w.push(sample(k as f64));
        }
        assert_eq!(w.admit(3.0), TimeEvent::Duplicate);
        assert_eq!(w.len(), 4);
        assert_eq!(w.admit(1.0), TimeEvent::BackwardsReset);
        assert!(w.is_empty());
    }

    #[test]
    fn fast_samples_all_enter_the_window_and_give_the_period() {
        let mut w = Window::new(WindowConfig::default());
        for k in 0..30 {
            w.push(sample(k as f64 * 0.1));
        }
        assert!(w.is_full());
        let st: Vec<f64> = w.entries().map(|e| e.stamp).collect();
        assert!((st[0] - 2.4).abs() < 1e-9, "{st:?}");
        assert!((w.median_interval().unwrap() - 0.1).abs() < 1e-9);
        let mut one = Window::new(WindowConfig::default());
        one.push(sample(0.0));
        assert_eq!(one.median_interval(), None);
    }

    #[test]
    fn min_spacing_still_thins_the_history_when_asked() {
        let mut w = Window::new(WindowConfig { min_spacing_s: 0.5, ..WindowConfig::default() });
        for k in 0..30 {
            w.push(sample(k as f64 * 0.2));
        }
        // 5 Hz for 5.8 s: entries kept every 0.6 s (first ≥ 0.5 s after the previous)
        assert!(w.is_full());
        let st: Vec<f64> = w.entries().map(|e| e.stamp).collect();
        for p in st.windows(2) {
            assert!(p[1] - p[0] >= 0.5 - 1e-9);
        }
        assert!((w.last().unwrap().stamp - 5.8).abs() < 1e-9);
    }
}
