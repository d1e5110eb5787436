//! What the dashboard knows: the latest twist, status and diagnostics, the
//! input rate and the last minute of speed.

use std::collections::VecDeque;

use dvl_gapfill_msgs::diagnostic_msgs::DiagnosticArray;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;

/// Something the dashboard shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A twist (boxed: it is the largest message).
    Twist(Box<TwistWithCovarianceStamped>),
    /// A status (boxed: it carries the 4 × 4 beam covariance).
    Status(Box<GapFillStatus>),
    /// A diagnostics array.
    Diagnostics(DiagnosticArray),
    /// The bag has been played to its end.
    EndOfBag,
}

/// Dashboard state.
#[derive(Debug, Clone, Default)]
pub struct Dashboard {
    /// Where the data comes from (header line).
    pub source: String,
    /// Twist topic (labels).
    pub twist_topic: String,
    /// Latest twist.
    pub twist: Option<TwistWithCovarianceStamped>,
    /// Latest status.
    pub status: Option<GapFillStatus>,
    /// Latest diagnostics.
    pub diagnostics: Option<DiagnosticArray>,
    /// (stamp, speed m/s) of the last 60 s of bag/header time.
    pub speeds: VecDeque<(f64, f64)>,
    /// Status stamps of the last 10 s, for the input rate.
    pub stamps: VecDeque<f64>,
    /// Statuses received.
    pub statuses: u64,
    /// Twists received.
    pub twists: u64,
    /// The bag is finished.
    pub ended: bool,
    /// Wall time (s since start) of the last event.
    pub last_event_wall: Option<f64>,
}

/// Speed |v| and its 1σ from the twist's linear covariance block (`sqrt(vᵀΣv)/|v|`).
pub fn speed_sigma(t: &TwistWithCovarianceStamped) -> (f64, f64) {
    let l = &t.twist.twist.linear;
    let v = [l.x, l.y, l.z];
    let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let c = &t.twist.covariance;
    let mut q = 0.0;
    for r in 0..3 {
        for k in 0..3 {
            q += v[r] * c[r * 6 + k] * v[k];
        }
    }
    let sigma = if s > 1e-9 { q.max(0.0).sqrt() / s } else { c[0].max(0.0).sqrt() };
    (s, sigma)
}

impl Dashboard {
    /// An empty dashboard.
    pub fn new(source: String, twist_topic: String) -> Self {
        Dashboard { source, twist_topic, ..Default::default() }
    }

    /// Takes one event (wall time `now`, s since start).
    pub fn on_event(&mut self, ev: Event, now: f64) {
        self.last_event_wall = Some(now);
        match ev {
            Event::Twist(t) => {
                let stamp = t.header.stamp.to_secs_f64();
                let (s, _) = speed_sigma(&t);
                if self.speeds.back().is_some_and(|(b, _)| stamp < *b) {
                    self.speeds.clear();
                }
                self.speeds.push_back((stamp, s));
                while self.speeds.front().is_some_and(|(a, _)| stamp - a > 60.0) || self.speeds.len() > 10_000 {
                    self.speeds.pop_front();
                }
                self.twists += 1;
                self.twist = Some(*t);
            }
            Event::Status(s) => {
                let stamp = s.header.stamp.to_secs_f64();
                if self.stamps.back().is_some_and(|b| stamp < *b) {
                    self.stamps.clear();
                }
                self.stamps.push_back(stamp);
                while self.stamps.front().is_some_and(|a| stamp - a > 10.0) || self.stamps.len() > 10_000 {
                    self.stamps.pop_front();
                }
                self.statuses += 1;
                self.status = Some(*s);
            }
            Event::Diagnostics(d) => self.diagnostics = Some(d),
            Event::EndOfBag => self.ended = true,
        }
    }

    /// Input rate from the status header stamps of the last 10 s, Hz.
    pub fn rate_hz(&self) -> f64 {
        match (self.stamps.front(), self.stamps.back()) {
            (Some(a), Some(b)) if b > a => (self.stamps.len() - 1) as f64 / (b - a),
            _ => 0.0,
        }
    }

    /// True when the latest twist has the latest status's stamp (the velocity is current).
    pub fn twist_is_current(&self) -> bool {
        match (&self.twist, &self.status) {
            (Some(t), Some(s)) => t.header.stamp == s.header.stamp,
            _ => false,
        }
    }
}
