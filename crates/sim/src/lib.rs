//! A seeded synthetic DVL: realistic AUV motion (survey legs, turns, depth
//! changes, 0.5–2.5 m/s) seen through any beam geometry, with per-beam noise and
//! dropout episodes (single pings and multi-second outages), and optionally
//! faulty beams ([`SpikeConfig`]: one beam off by centimetres per second for a
//! ping or a short burst, as real DVLs do). Tests, the demo and the benchmarks
//! use it; nothing here needs the shared data.

#![warn(missing_docs)]

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_core::geometry::{BeamGeometry, BEAMS};
use dvl_gapfill_core::pattern::Pattern;

/// Simulator parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// RNG seed.
    pub seed: u64,
    /// Ping rate, Hz.
    pub rate_hz: f64,
    /// Per-beam white noise σ, m/s.
    pub beam_noise_mps: f64,
    /// Probability that one beam drops out on one ping.
    pub single_dropout_prob: f64,
    /// Probability per second that a multi-second outage starts.
    pub outage_rate_per_s: f64,
    /// Outage length range, s.
    pub outage_s: [f64; 2],
    /// Forward speed range of survey legs, m/s.
    pub speed_mps: [f64; 2],
    /// Stamp of the first ping, s.
    pub start_stamp: f64,
    /// Faulty beams (off by default).
    pub spike: SpikeConfig,
}

/// The simulator's faulty-beam model: on each ping each beam is spiked with
/// probability `rate_per_beam`, by an amplitude drawn uniformly from
/// `amplitude_mps` with a random sign; a spike starts a burst with
/// probability `burst_prob`, spiking the same beam on the next
/// `burst_pings` pings too. Drawn from an RNG of its own, so a run with
/// spikes has the same motion, noise and dropouts as the run without.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpikeConfig {
    /// Probability that one beam is spiked on one ping (0 = off).
    pub rate_per_beam: f64,
    /// Range of the spike's magnitude, m/s.
    pub amplitude_mps: [f64; 2],
    /// Probability that a spike starts a burst.
    pub burst_prob: f64,
    /// Range of a burst's further pings.
    pub burst_pings: [u32; 2],
}

impl Default for SpikeConfig {
    fn default() -> Self {
        SpikeConfig { rate_per_beam: 0.0, amplitude_mps: [0.05, 0.30], burst_prob: 0.0, burst_pings: [1, 3] }
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 1,
            rate_hz: 1.0,
            beam_noise_mps: 0.0,
            single_dropout_prob: 0.02,
            outage_rate_per_s: 0.01,
            outage_s: [2.0, 20.0],
            speed_mps: [0.5, 2.5],
            start_stamp: 1_700_000_000.0,
            spike: SpikeConfig::default(),
        }
    }
}

/// One simulated ping.
#[derive(Debug, Clone, PartialEq)]
pub struct SimPing {
    /// Stamp, s.
    pub stamp: f64,
    /// True velocity in the DVL frame, m/s.
    pub velocity: Vector3<f64>,
    /// Noisy beams for all four (before dropout; spikes included), m/s.
    pub beams: [f64; BEAMS],
    /// Beams spiked on this ping ([`SpikeConfig`]).
    pub spiked: [bool; BEAMS],
    /// Which beams dropped out.
    pub pattern: Pattern,
    /// Altitude above the seafloor, m.
    pub altitude: f64,
    /// Depth, m.
    pub depth: f64,
}

impl SimPing {
    /// The ping as the engine sees it (dropped beams are `None`).
    pub fn sample(&self) -> DvlSample {
        let mut beams = [None; BEAMS];
        for i in self.pattern.measured_beams() {
            beams[i] = Some(self.beams[i]);
        }
        DvlSample {
            stamp: self.stamp,
            beams,
            beam_sigma: [None; BEAMS],
            altitude: Some(self.altitude),
            depth: Some(self.depth),
            device_valid: None,
            device_velocity_mps: None,
            dvl_to_ned: None,
            depth_rate_mps: None,
        }
    }

    /// The same ping with all four beams.
    pub fn full_sample(&self) -> DvlSample {
        DvlSample {
            stamp: self.stamp,
            beams: self.beams.map(Some),
            beam_sigma: [None; BEAMS],
            altitude: Some(self.altitude),
            depth: Some(self.depth),
            device_valid: None,
            device_velocity_mps: None,
            dvl_to_ned: None,
            depth_rate_mps: None,
        }
    }
}

/// The simulator: an iterator of pings.
#[derive(Debug, Clone)]
pub struct Simulator {
    cfg: SimConfig,
    geom: BeamGeometry,
    rng: rand::rngs::StdRng,
    k: u64,
    heading: f64,
    yaw_rate: f64,
    target_yaw_rate: f64,
    speed: f64,
    target_speed: f64,
    heave: f64,
    target_heave: f64,
    current: Vector3<f64>,
    depth: f64,
    seabed: f64,
    leg_left_s: f64,
    outage: Option<(Pattern, f64)>,
    spike_rng: rand::rngs::StdRng,
    /// A running burst: (beam, further pings).
    burst: Option<(usize, u32)>,
}

impl Simulator {
    /// A simulator for a geometry.
    pub fn new(cfg: SimConfig, geom: BeamGeometry) -> Self {
        let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
        let speed = rng.gen_range(cfg.speed_mps[0]..=cfg.speed_mps[1]);
        let cur = Vector3::new(rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3), 0.0);
        Simulator {
            heading: rng.gen_range(0.0..std::f64::consts::TAU),
            yaw_rate: 0.0,
            target_yaw_rate: 0.0,
            speed,
            target_speed: speed,
            heave: 0.0,
            target_heave: 0.0,
            current: cur,
            depth: 20.0,
            seabed: 60.0,
            leg_left_s: rng.gen_range(60.0..240.0),
            outage: None,
            spike_rng: rand::rngs::StdRng::seed_from_u64(cfg.seed ^ 0x5eed_5b1c_e000_0001),
            burst: None,
            k: 0,
            cfg,
            geom,
            rng,
        }
    }

    /// The first `n` pings.
    pub fn take_pings(&mut self, n: usize) -> Vec<SimPing> {
        (0..n).map(|_| self.next_ping()).collect()
    }

    /// Advances one ping.
    pub fn next_ping(&mut self) -> SimPing {
        let dt = 1.0 / self.cfg.rate_hz;
        let c = self.cfg.clone();
        // manoeuvre schedule: survey legs separated by turns, occasional depth changes
        self.leg_left_s -= dt;
        if self.leg_left_s <= 0.0 {
            if self.target_yaw_rate == 0.0 {
                let dir = if self.rng.gen_bool(0.5) { 1.0 } else { -1.0 };
                self.target_yaw_rate = dir * self.rng.gen_range(0.05..0.15);
                self.leg_left_s = self.rng.gen_range(10.0..30.0);
                self.target_speed = self.rng.gen_range(c.speed_mps[0]..=c.speed_mps[1]);
            } else {
                self.target_yaw_rate = 0.0;
                self.leg_left_s = self.rng.gen_range(60.0..240.0);
            }
            self.target_heave = if self.rng.gen_bool(0.3) { self.rng.gen_range(-0.4..0.4) } else { 0.0 };
        }
        let a = 1.0 - (-dt / 8.0f64).exp();
        self.yaw_rate += a * (self.target_yaw_rate - self.yaw_rate);
        self.speed += a * (self.target_speed - self.speed);
        self.heave += a * (self.target_heave - self.heave);
        if (self.depth < 5.0 && self.target_heave < 0.0) || (self.seabed - self.depth < 8.0 && self.target_heave > 0.0) {
            self.target_heave = -self.target_heave;
        }
        self.heading += self.yaw_rate * dt;
        self.depth += self.heave * dt;
        let t = self.k as f64 * dt;
        self.seabed = 60.0 + 15.0 * (t / 400.0).sin() + 5.0 * (t / 97.0).sin();
        // slow current drift
        self.current.x += 0.002 * self.rng.gen_range(-1.0..1.0);
        self.current.y += 0.002 * self.rng.gen_range(-1.0..1.0);
        let (s, co) = self.heading.sin_cos();
        // current seen in the body frame
        let cur_b = Vector3::new(co * self.current.x + s * self.current.y, -s * self.current.x + co * self.current.y, 0.0);
        // sway from turning (side-slip) and small surge/heave oscillation
        let sway = 0.8 * self.yaw_rate * self.speed;
        let osc = 0.03 * (t * 0.9).sin();
        let v = Vector3::new(self.speed + cur_b.x + osc, sway + cur_b.y, self.heave + 0.02 * (t * 0.37).sin());
        let truth = self.geom.beams_from_velocity(&v);
        let noise = Normal::new(0.0, c.beam_noise_mps.max(1e-300)).ok();
        let mut beams = truth;
        if c.beam_noise_mps > 0.0 {
            if let Some(n) = noise {
                for b in beams.iter_mut() {
                    *b += n.sample(&mut self.rng);
                }
            }
        }
        // dropouts
        let mut missing = 0u8;
        match self.outage {
            Some((p, left)) if left > 0.0 => {
                missing |= p.bits();
                self.outage = Some((p, left - dt));
            }
            _ => {
                self.outage = None;
                if self.rng.gen_bool((c.outage_rate_per_s * dt).clamp(0.0, 1.0)) {
                    let partial = Pattern::partial();
                    let p = partial[self.rng.gen_range(0..partial.len())];
                    let len = self.rng.gen_range(c.outage_s[0]..=c.outage_s[1].max(c.outage_s[0]));
                    missing |= p.bits();
                    self.outage = Some((p, len - dt));
                }
            }
        }
        for i in 0..BEAMS {
            if self.rng.gen_bool(c.single_dropout_prob.clamp(0.0, 1.0)) {
                missing |= 1 << i;
            }
        }
        let spiked = self.spike(&mut beams);
        let ping = SimPing {
            stamp: c.start_stamp + t,
            velocity: v,
            beams,
            spiked,
            pattern: Pattern::from_bits(missing).unwrap_or(Pattern::ALL_MEASURED),
            altitude: (self.seabed - self.depth).max(0.5),
            depth: self.depth,
        };
        self.k += 1;
        ping
    }
}

impl Simulator {
    /// Adds this ping's spikes ([`SpikeConfig`]) to `beams`; which beams.
    fn spike(&mut self, beams: &mut [f64; BEAMS]) -> [bool; BEAMS] {
        let c = &self.cfg.spike;
        let mut spiked = [false; BEAMS];
        if c.rate_per_beam <= 0.0 && self.burst.is_none() {
            return spiked;
        }
        let rng = &mut self.spike_rng;
        let amplitude = |rng: &mut rand::rngs::StdRng| {
            let a = rng.gen_range(c.amplitude_mps[0]..=c.amplitude_mps[1].max(c.amplitude_mps[0]));
            if rng.gen_bool(0.5) {
                a
            } else {
                -a
            }
        };
        if let Some((j, left)) = self.burst.take() {
            beams[j] += amplitude(rng);
            spiked[j] = true;
            self.burst = (left > 1).then_some((j, left - 1));
        }
        for (i, b) in beams.iter_mut().enumerate() {
            if !spiked[i] && rng.gen_bool(c.rate_per_beam.clamp(0.0, 1.0)) {
                *b += amplitude(rng);
                spiked[i] = true;
                if self.burst.is_none() && rng.gen_bool(c.burst_prob.clamp(0.0, 1.0)) {
                    self.burst = Some((i, rng.gen_range(c.burst_pings[0]..=c.burst_pings[1].max(c.burst_pings[0]))));
                }
            }
        }
        spiked
    }
}

impl Iterator for Simulator {
    type Item = SimPing;
    fn next(&mut self) -> Option<SimPing> {
        Some(self.next_ping())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_core::geometry::GeometryConfig;

    fn sim(seed: u64) -> Simulator {
        Simulator::new(SimConfig { seed, ..SimConfig::default() }, BeamGeometry::new(GeometryConfig::missbeamnet()).unwrap())
    }

    #[test]
    fn same_seed_gives_same_pings_and_other_seed_differs() {
        let a = sim(7).take_pings(500);
        let b = sim(7).take_pings(500);
        let c = sim(8).take_pings(500);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn speeds_stay_in_auv_range_and_outages_happen() {
        let pings = sim(3).take_pings(5000);
        let speeds: Vec<f64> = pings.iter().map(|p| p.velocity.norm()).collect();
        assert!(speeds.iter().all(|s| *s > 0.1 && *s < 3.5), "{:?}", speeds.iter().cloned().fold(0.0, f64::max));
        let partial = pings.iter().filter(|p| p.pattern.is_partial()).count();
        assert!(partial > 100, "{partial}");
        // a multi-second outage: some run of ≥ 3 consecutive pings with the same partial pattern
        let mut run = 0;
        let mut best = 0;
        for w in pings.windows(2) {
            if w[1].pattern.is_partial() && w[1].pattern == w[0].pattern {
                run += 1;
                best = best.max(run);
            } else {
                run = 0;
            }
        }
        assert!(best >= 3, "{best}");
    }

    #[test]
    fn spikes_come_at_their_rate_and_leave_motion_noise_and_dropouts_alone() {
        let g = BeamGeometry::new(GeometryConfig::janus(22.5)).unwrap();
        let cfg = SimConfig { rate_hz: 10.0, beam_noise_mps: 0.005, ..SimConfig::default() };
        let spike = SpikeConfig { rate_per_beam: 0.01, burst_prob: 0.2, ..SpikeConfig::default() };
        let clean = Simulator::new(cfg.clone(), g.clone()).take_pings(20_000);
        let spiky = Simulator::new(SimConfig { spike, ..cfg }, g).take_pings(20_000);
        let mut n = 0;
        for (a, b) in clean.iter().zip(&spiky) {
            assert_eq!((a.velocity, a.pattern, a.stamp), (b.velocity, b.pattern, b.stamp));
            assert!(!a.spiked.iter().any(|s| *s));
            for i in 0..BEAMS {
                let d = (b.beams[i] - a.beams[i]).abs();
                if b.spiked[i] {
                    n += 1;
                    assert!((0.05 - 1e-12..=0.30 + 1e-12).contains(&d), "{d}");
                } else {
                    assert_eq!(a.beams[i], b.beams[i]);
                }
            }
        }
        // 1 % per beam plus bursts of 1–3 after a fifth of them: about 1.4 % of beams
        let rate = n as f64 / (4.0 * 20_000.0);
        assert!((0.011..0.018).contains(&rate), "{rate}");
    }

    #[test]
    fn noise_free_beams_reproduce_velocity() {
        let g = BeamGeometry::new(GeometryConfig::janus(22.5)).unwrap();
        let mut s = Simulator::new(SimConfig::default(), g.clone());
        for p in s.take_pings(100) {
            assert!((g.solve_all(&p.beams) - p.velocity).norm() < 1e-12);
        }
    }
}
