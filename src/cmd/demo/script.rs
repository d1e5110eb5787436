//! The demo's scripted 20 s cycle: which beams the simulated DVL loses and
//! when, the one four-beam ping with a faulty (spiked) beam, and the legend
//! line of each event. The same pings on every run.

use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_sim::{SimPing, Simulator};

/// What the simulated DVL does with its beams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenario {
    /// A fixed 20 s cycle of beam losses ([`SCRIPT`]) and one faulty beam ([`SPIKE`]):
    /// the same lines on every run.
    Scripted,
    /// Random single-beam dropouts and 1.5–8 s multi-beam outages (`--seed`).
    Random,
}

/// Length of the scripted cycle, s.
pub const SCRIPT_CYCLE_S: f64 = 20.0;

/// The scripted cycle: `(start_s, duration_s, missing beams (0-based), legend)`;
/// every other ping measures all four beams. The first 7 s fill the model's
/// window (6 pings) at 1 Hz; each event ends with a full ping.
pub const SCRIPT: [(f64, f64, &[usize], &str); 6] = [
    (7.0, 1.0, &[1], "beam 2 lost for one ping: the velocity is solved exactly from the other three"),
    (9.0, 1.0, &[0, 1], "beams 1+2 lost: the m12 model fills the direction the two measured beams leave open"),
    (11.0, 1.0, &[2, 3], "beams 3+4 lost: the m34 model"),
    (13.0, 1.0, &[0, 2, 3], "three beams lost: the m134 model fills two open directions"),
    (15.0, 4.0, &[0, 1, 2], "outage: beams 1-3 lost for 4 s; the model fills and sigma grows with the outage's age"),
    (19.0, 1.0, &[], "all four beams back: measured again, the outage is over"),
];

/// A faulty beam: on one four-beam ping, one beam the DVL still reports valid is off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spike {
    /// Time into the cycle of the spiked ping, s (its first ping at or after it).
    pub at_s: f64,
    /// The spiked beam (0-based).
    pub beam: usize,
    /// What is added to its velocity, m/s.
    pub mps: f64,
}

/// The scripted faulty beam: beam 3 off by 0.3 m/s on the full ping between the
/// one-beam exact solve and the m12 fill (about 30 of the demo's beam sigmas).
pub const SPIKE: Spike = Spike { at_s: 8.0, beam: 2, mps: 0.3 };

impl Spike {
    /// The legend line of the spiked ping, from what the node did with it (`s`).
    pub fn legend(&self, s: &GapFillStatus) -> String {
        let what = format!("beam {} spiked by {:+.2} m/s on a four-beam ping", self.beam + 1, self.mps);
        match s.beam_source.get(self.beam) {
            Some(&GapFillStatus::SOURCE_EXCLUDED) => format!(
                "{what}: excluded ({}), solved exactly from the other three; dvl = the DVL's own four-beam solve's error",
                s.exclusion
            ),
            _ => format!("{what}: not excluded"),
        }
    }
}

/// A legend line waiting for its sample's status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Legend {
    /// A scripted loss: the text of its [`SCRIPT`] row.
    Text(&'static str),
    /// The spiked ping: its text depends on what the node did ([`Spike::legend`]).
    Spike(Spike),
}

impl Legend {
    /// The legend's text for the sample whose status is `s`.
    pub fn text(&self, s: &GapFillStatus) -> String {
        match self {
            Legend::Text(t) => (*t).to_string(),
            Legend::Spike(spike) => spike.legend(s),
        }
    }
}

/// One ping of the script: its pattern, its spike, and its event's legend (first ping only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedPing {
    /// Which beams are lost.
    pub pattern: Pattern,
    /// The faulty beam of this ping, if any.
    pub spike: Option<Spike>,
    /// The legend, on the first ping of an event.
    pub legend: Option<Legend>,
}

/// The scripted ping at `t_s` into the run at ping period `period_s`.
pub fn scripted(t_s: f64, period_s: f64) -> ScriptedPing {
    let phase = t_s.rem_euclid(SCRIPT_CYCLE_S);
    let first_at = |start: f64| phase < start + period_s - 1e-9;
    for (start, dur, missing, legend) in SCRIPT {
        if phase >= start - 1e-9 && phase < start + dur - 1e-9 {
            let legend = first_at(start).then_some(Legend::Text(legend));
            return ScriptedPing { pattern: Pattern::from_missing(missing), spike: None, legend };
        }
    }
    let spiked = phase >= SPIKE.at_s - 1e-9 && first_at(SPIKE.at_s);
    ScriptedPing { pattern: Pattern::ALL_MEASURED, spike: spiked.then_some(SPIKE), legend: spiked.then_some(Legend::Spike(SPIKE)) }
}

/// Where the demo's run stands when it sends a ping.
#[derive(Debug, Clone, Copy)]
pub struct PingClock {
    /// Pings sent so far (this one's index from 0).
    pub index: u64,
    /// The ping rate, Hz.
    pub rate_hz: f64,
}

/// The next simulated ping (number `clock.index` at `clock.rate_hz`): scripted
/// losses and spike applied (and their legend), or the simulator's own.
pub fn next_ping(sim: &mut Simulator, scenario: Scenario, clock: PingClock) -> (SimPing, Option<Legend>) {
    let PingClock { index: i, rate_hz } = clock;
    let mut ping = sim.next_ping();
    if scenario == Scenario::Random {
        return (ping, None);
    }
    let s = scripted(i as f64 / rate_hz, 1.0 / rate_hz);
    ping.pattern = s.pattern;
    if let Some(spike) = s.spike {
        ping.beams[spike.beam] += spike.mps;
        ping.spiked[spike.beam] = true;
    }
    (ping, s.legend)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_shows_every_kind_of_sample_within_its_20_s_cycle_at_1_and_10_hz() {
        for rate_hz in [1.0, 10.0] {
            let period = 1.0 / rate_hz;
            let n = (SCRIPT_CYCLE_S * rate_hz).round() as usize;
            let pings: Vec<_> = (0..n).map(|i| scripted(i as f64 * period, period)).collect();
            let count = |m: usize| pings.iter().filter(|p| p.pattern.missing_count() == m).count();
            assert!(count(1) >= 1 && count(2) >= 2 && count(3) as f64 >= 4.0 * rate_hz, "{rate_hz} Hz");
            // every event is announced once, on its first ping; the spike included
            assert_eq!(pings.iter().filter(|p| p.legend.is_some()).count(), SCRIPT.len() + 1, "{rate_hz} Hz");
            // the model's window (6 pings) is full, and clean, before the first loss
            assert!(pings[..6].iter().all(|p| p.pattern == Pattern::ALL_MEASURED && p.spike.is_none()));
            // one spiked ping, a four-beam one, right after the one-beam exact solve's full ping
            let spiked: Vec<_> = pings.iter().enumerate().filter(|(_, p)| p.spike.is_some()).collect();
            assert_eq!(spiked.len(), 1, "{rate_hz} Hz");
            assert_eq!(spiked[0].1.pattern, Pattern::ALL_MEASURED);
            assert_eq!(spiked[0].0, (SPIKE.at_s * rate_hz).round() as usize);
            // the outage is one stretch of 4 s
            let outage = pings.iter().filter(|p| p.pattern.missing_count() == 3 && p.pattern.measured_count() == 1).count();
            assert!(outage as f64 >= 4.0 * rate_hz - 0.5, "{rate_hz} Hz: {outage}");
        }
        // the cycle repeats
        assert_eq!(scripted(27.0, 1.0), scripted(7.0, 1.0));
        assert_eq!(scripted(28.0, 1.0), scripted(8.0, 1.0));
    }

    #[test]
    fn the_spike_legend_says_what_the_node_did() {
        let mut s = GapFillStatus { exclusion: "residual".into(), ..Default::default() };
        s.beam_source[SPIKE.beam] = GapFillStatus::SOURCE_EXCLUDED;
        let t = Legend::Spike(SPIKE).text(&s);
        assert!(t.starts_with("beam 3 spiked by +0.30 m/s") && t.contains(": excluded (residual), solved exactly"), "{t}");
        s.beam_source[SPIKE.beam] = GapFillStatus::SOURCE_MEASURED;
        assert!(Legend::Spike(SPIKE).text(&s).ends_with(": not excluded"));
    }
}
