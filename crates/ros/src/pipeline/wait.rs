//! The aiding sensors at the node core: depth and attitude messages into
//! their histories ([`super::aiding`]), their pairing at a ping's stamp, and
//! the wait for aiding stamped after a ping. With `attitude.source` set,
//! [`NodeCore::on_message`] holds a ping until an attitude (and, for the
//! depth-rate row, a depth) message stamped at or after the ping's target
//! stamp (`t + attitude.time_offset_s`, `t + depth.time_offset_s`) has
//! arrived, until a DVL ping stamped more than the timeout after the target
//! comes (a ping does not wait for an aiding that has not started or whose
//! newest message is more than the timeout before its target), or until [`NodeCore::flush_all`] (the node's timer after
//! [`NodeCore::max_aiding_wait`], the end of a recording). Released pings go,
//! in stamp order, to the faulty-beam deferral (`defer`), so both compose:
//! the aiding wait comes first. Without an attitude source no ping waits.

use std::time::Duration;

use dvl_gapfill_msgs::diagnostic_msgs::KeyValue;
use nalgebra::UnitQuaternion;

use super::aiding::Refusal;
use super::attitude::{dvl_to_ned, AttitudeEvent};
use super::core::{level, NodeCore, Outputs};
use super::input::{Decoded, DepthEvent};
use crate::params::DepthSource;
use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_core::fixed::Fixed;

impl NodeCore {
    /// One decoded input message: the outputs it releases, in stamp order
    /// (none while it waits for its aiding; module docs). Without an attitude
    /// source this is the faulty-beam deferral's `offer` alone.
    pub fn on_message(&mut self, decoded: Decoded) -> Vec<Outputs> {
        let mut released = Vec::new();
        if let Ok(s) = &decoded.sample {
            // a stamp going back (a restarted recording) releases what waits: the aiding will not come
            if self.newest_dvl_stamp_s.is_some_and(|n| s.stamp < n) {
                released.extend(self.release_waiting(true));
            }
            self.newest_dvl_stamp_s = Some(self.newest_dvl_stamp_s.map_or(s.stamp, |n| n.max(s.stamp)));
        }
        self.waiting.push_back(decoded);
        released.extend(self.release_waiting(false));
        self.counters_mut().aiding_waits += u64::from(!self.waiting.is_empty());
        released
    }

    /// A depth message ([`DepthEvent`]): stamped depths are valid at their
    /// stamp, unstamped ones at the latest DVL stamp. Checked and kept (or
    /// refused, counted); the pings it lets go are returned, in order.
    pub fn on_depth_event(&mut self, event: DepthEvent) -> Vec<Outputs> {
        match event {
            DepthEvent::Stamped(stamp, depth) => self.on_depth(stamp, depth),
            DepthEvent::Unstamped(depth) => self.on_unstamped_depth(depth),
        }
        self.release_waiting(false)
    }

    /// A `sensor_msgs/FluidPressure` or other stamped depth, m, valid at `stamp`.
    pub fn on_depth(&mut self, stamp: f64, depth: Option<f64>) {
        self.counters_mut().depth_msgs += 1;
        let mut restarts = 0;
        let pushed = self.depth_history.push(stamp, depth, &mut restarts);
        self.accept_depth(pushed, stamp, depth, restarts);
    }

    /// An unstamped depth (`std_msgs/Float64`): valid at the latest DVL stamp
    /// (with an attitude source, the latest offered, which may still wait:
    /// the depth is then not older than the pings that wait for it).
    pub fn on_unstamped_depth(&mut self, depth: Option<f64>) {
        self.counters_mut().depth_msgs += 1;
        let latest = match self.config().attitude.wanted() {
            true => self.newest_dvl_stamp_s.or(self.last_dvl_stamp_for_depth),
            false => self.last_dvl_stamp_for_depth,
        };
        let Some(t) = latest else { return };
        let mut restarts = 0;
        let pushed = self.depth_history.push_unstamped(t, depth, &mut restarts);
        self.accept_depth(pushed, t, depth, restarts);
    }

    fn accept_depth(&mut self, pushed: Result<(), Refusal>, stamp: f64, depth: Option<f64>, restarts: u64) {
        let c = self.counters_mut();
        c.depth_refused.restarts += restarts;
        match (pushed, depth) {
            (Ok(()), Some(d)) => self.set_latest_depth(stamp, d),
            (Err(why), _) => c.depth_refused.count(why),
            (Ok(()), None) => {}
        }
    }

    /// An attitude message: checked and kept (or refused, counted); the pings
    /// it lets go are returned, in order.
    pub fn on_attitude(&mut self, event: AttitudeEvent) -> Vec<Outputs> {
        self.counters_mut().attitude_msgs += 1;
        let mut restarts = 0;
        let pushed = self.attitude.push(event.stamp_s, event.xyzw, &mut restarts);
        let c = self.counters_mut();
        c.attitude_refused.restarts += restarts;
        if let Err(why) = pushed {
            c.attitude_refused.count(why);
        }
        self.release_waiting(false)
    }

    /// Everything held, stepped now (the aiding wait's pings, then the
    /// deferred one): the node's timer after [`NodeCore::max_aiding_wait`]
    /// and the end of a recording.
    pub fn flush_all(&mut self) -> Vec<Outputs> {
        let mut out = self.release_waiting(true);
        out.extend(self.flush_deferred());
        out
    }

    /// Every ping waiting for its aiding, stepped now without what has not
    /// come (the node's timer, [`NodeCore::max_aiding_wait`] after a ping began to wait).
    pub fn release_all_waiting(&mut self) -> Vec<Outputs> {
        self.release_waiting(true)
    }

    /// True while a ping waits for its aiding.
    pub fn is_waiting_for_aiding(&self) -> bool {
        !self.waiting.is_empty()
    }

    /// How long a ping waits for its aiding at most, wall time: the largest
    /// positive offset plus its timeout.
    pub fn max_aiding_wait(&self) -> Duration {
        let a = &self.config().attitude;
        let d = &self.config().depth;
        let s =
            (a.time_offset_s.max(0.0) + a.timeout_s).max(if self.waits_for_depth() { d.time_offset_s.max(0.0) + d.timeout_s } else { 0.0 });
        Duration::from_secs_f64(s.clamp(0.01, 3600.0))
    }

    /// True when pings wait for a depth stamped after them: the depth rate is
    /// used (`depth.rate_row` with a depth and an attitude source).
    fn waits_for_depth(&self) -> bool {
        let c = self.config();
        c.depth.source != DepthSource::None && c.attitude.wanted() && c.engine.depth_row.enabled
    }

    /// Pings at the front of the wait whose aiding is there (all when `all`),
    /// offered to the deferral in order.
    /// A ping the faulty-beam deferral holds goes as soon as its successor is
    /// here, even while that one still waits for its aiding (the successor's
    /// beams are what it is decided with).
    fn release_waiting(&mut self, all: bool) -> Vec<Outputs> {
        let mut out = Vec::new();
        while self.waiting.front().is_some_and(|d| all || self.aiding_ready(d)) {
            let Some(d) = self.waiting.pop_front() else { break };
            out.extend(self.offer(d));
        }
        if let Some(next) = self.waiting.front().filter(|_| self.is_deferring()).map(|d| d.sample.clone().ok()) {
            if let Some(deferred) = self.deferral.take() {
                out.push(self.step_deferred(deferred, next.as_ref()));
            }
        }
        out
    }

    /// Whether `d` can be stepped: no stamp, or for each aiding it waits for a
    /// message at or after its target, or a DVL ping past the target's
    /// timeout, or an aiding that is not coming (none yet, or the newest more
    /// than the timeout before the newest DVL ping: the topic stopped; not
    /// before the target, which a late-stamped aiding's newest message always
    /// is by about the offset).
    fn aiding_ready(&self, d: &Decoded) -> bool {
        let Ok(s) = &d.sample else { return true };
        let newest_dvl = self.newest_dvl_stamp_s.unwrap_or(s.stamp);
        let arrived = |newest: Option<f64>, offset_s: f64, timeout_s: f64| {
            let target = s.stamp + offset_s;
            newest.is_none_or(|n| n >= target || n < newest_dvl - timeout_s) || newest_dvl > target + timeout_s
        };
        let a = &self.config().attitude;
        let d = &self.config().depth;
        (!a.wanted() || arrived(self.attitude.newest_stamp(), a.time_offset_s, a.timeout_s))
            && (!self.waits_for_depth() || arrived(self.depth_history.newest_stamp(), d.time_offset_s, d.timeout_s))
    }

    /// Sets the ping's attitude (DVL to NED) and depth rate from the
    /// histories, where a source is configured, counting pings without them.
    pub(super) fn pair_aiding(&mut self, sample: &mut DvlSample) {
        let cfg = self.config();
        let (a, d, period_s) = (&cfg.attitude, &cfg.depth, cfg.engine.sample_period_s);
        let attitude = a.wanted().then(|| {
            let q = self.attitude.at(sample.stamp + a.time_offset_s, a.timeout_s);
            q.map(|q| dvl_to_ned(&q, a.world_frame, &self.dvl_to_body))
        });
        let rate = (d.source != DepthSource::None).then(|| self.depth_history.rate(sample.stamp + d.time_offset_s, period_s, d.timeout_s));
        if let Some(q) = attitude {
            sample.dvl_to_ned = q;
            self.counters_mut().attitude_stale += u64::from(q.is_none());
        }
        if let Some(r) = rate {
            sample.depth_rate_mps = r;
            self.counters_mut().depth_rate_missing += u64::from(r.is_none());
        }
        self.last_aiding = (sample.dvl_to_ned, sample.depth_rate_mps);
    }

    /// The attitude (DVL to NED) and depth rate paired with the last ping
    /// stepped (`None` where none was, or no source is configured).
    pub fn last_aiding(&self) -> (Option<UnitQuaternion<f64>>, Option<f64>) {
        self.last_aiding
    }

    /// The newest attitude's age against the latest DVL stamp's target, s.
    fn attitude_age_s(&self) -> Option<f64> {
        let t = self.last_stamp()?;
        Some(t + self.config().attitude.time_offset_s - self.attitude.newest_stamp()?)
    }

    /// The aiding's diagnostics: WARN when the attitude is wanted but missing
    /// or stale, or when messages were refused.
    pub(super) fn aiding_problems(&self) -> Vec<(u8, String)> {
        let (cfg, c) = (self.config(), self.counters());
        let mut p = Vec::new();
        if cfg.attitude.wanted() && self.attitude_age_s().is_none_or(|a| a.abs() > cfg.attitude.timeout_s) {
            p.push((level::WARN, format!("attitude on {} missing or stale (timeout {} s)", cfg.attitude.topic, cfg.attitude.timeout_s)));
        }
        if c.attitude_refused.total() > 0 {
            p.push((level::WARN, format!("{} attitude messages refused ({})", c.attitude_refused.total(), c.attitude_refused.text())));
        }
        if c.depth_refused.total() > 0 {
            p.push((level::WARN, format!("{} depth messages refused ({})", c.depth_refused.total(), c.depth_refused.text())));
        }
        p
    }

    /// The aiding's diagnostic key-values: the depth ones with a depth
    /// source, the attitude ones with an attitude source (none without either,
    /// so `/diagnostics` stays as it was).
    pub(super) fn aiding_values(&self) -> Vec<KeyValue> {
        let (cfg, c) = (self.config(), self.counters());
        let kv = |k: &str, v: String| KeyValue { key: k.to_string(), value: v };
        let mut v = Vec::new();
        if cfg.depth.source != DepthSource::None {
            v.push(kv("depth messages refused", c.depth_refused.text()));
            v.push(kv("samples without a depth rate", c.depth_rate_missing.to_string()));
        }
        if cfg.attitude.wanted() {
            v.extend([
                kv(
                    "attitude source",
                    format!("{} on {} ({})", cfg.attitude.source.name(), cfg.attitude.topic, cfg.attitude.world_frame.name()),
                ),
                kv("attitude age vs DVL target stamp [s]", self.attitude_age_s().map(|a| Fixed(a, 3).to_string()).unwrap_or_default()),
                kv("attitude messages", c.attitude_msgs.to_string()),
                kv("attitude messages refused", c.attitude_refused.text()),
                kv("samples without attitude", c.attitude_stale.to_string()),
                kv("pings held for their aiding", c.aiding_waits.to_string()),
            ]);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use dvl_gapfill_core::engine::Engine;
    use dvl_gapfill_core::geometry::BeamGeometry;
    use dvl_gapfill_core::model::ModelBank;
    use dvl_gapfill_msgs::builtin_interfaces::Time;
    use dvl_gapfill_msgs::std_msgs::Header;
    use nalgebra::Vector3;

    use super::super::attitude::AttitudeSource;
    use super::super::beams_out::BeamExtras;
    use super::*;
    use crate::params::{NodeConfig, RosEnv};

    fn core(offset_s: f64, period_s: f64) -> (NodeCore, BeamGeometry) {
        core_timeout(offset_s, period_s, 1.0)
    }

    fn core_timeout(offset_s: f64, period_s: f64, timeout_s: f64) -> (NodeCore, BeamGeometry) {
        let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
        cfg.engine.sample_period_s = period_s;
        cfg.attitude.source = AttitudeSource::Imu;
        cfg.attitude.time_offset_s = offset_s;
        cfg.attitude.world_frame = crate::pipeline::attitude::WorldFrame::Ned;
        cfg.depth.source = DepthSource::FluidPressure;
        cfg.depth.time_offset_s = offset_s;
        (cfg.attitude.timeout_s, cfg.depth.timeout_s) = (timeout_s, timeout_s);
        let g = BeamGeometry::new(cfg.engine.geometry.clone()).unwrap();
        (NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg), g)
    }

    fn ping(g: &BeamGeometry, t: f64, fault_mps: f64) -> Decoded {
        let mut beams = g.beams_from_velocity(&Vector3::new(1.0, 0.05, 0.1));
        beams[2] += fault_mps;
        Decoded {
            sample: Ok(DvlSample::new(t, beams.map(Some))),
            header: Header { stamp: Time::from_secs_f64(t).unwrap(), frame_id: "dvl".into() },
            device_velocity_mps: None,
            extras: BeamExtras::default(),
        }
    }

    fn pitch(t: f64, deg: f64) -> AttitudeEvent {
        let q = UnitQuaternion::from_euler_angles(0.0, deg.to_radians(), 0.0);
        AttitudeEvent { stamp_s: t, xyzw: [q.i, q.j, q.k, q.w] }
    }

    fn stamps(out: &[Outputs]) -> Vec<f64> {
        out.iter().map(|o| o.status.header.stamp.to_secs_f64()).collect()
    }

    #[test]
    fn a_ping_waits_for_the_aiding_stamped_after_its_target_and_is_released_in_order() {
        let (mut c, g) = core_timeout(0.3, 1.0, 2.0);
        for t in [9.0, 10.0] {
            c.on_attitude(pitch(t, 0.0));
            c.on_depth(t, Some(10.0 + 0.2 * (t - 9.0)));
        }
        assert!(c.on_message(ping(&g, 10.0, 0.0)).is_empty(), "the aiding for 10.3 is not there yet");
        assert!(c.on_message(ping(&g, 11.0, 0.0)).is_empty());
        assert!(c.is_waiting_for_aiding());
        assert!(c.on_depth_event(DepthEvent::Stamped(12.0, Some(10.6))).is_empty(), "the attitude is still missing");
        let released = c.on_attitude(pitch(12.0, -10.0));
        assert_eq!(stamps(&released), [10.0, 11.0]);
        let (q, rate) = c.last_aiding();
        let q = q.expect("an attitude on the ping");
        // 11.3 between pitch 0 at 10 and -10 at 12: -6.5 deg
        assert!((q.euler_angles().1.to_degrees() + 6.5).abs() < 1e-9, "{:?}", q.euler_angles());
        let rate = rate.expect("a depth rate");
        assert!((rate - 0.2).abs() < 1e-12, "{rate}");
        assert_eq!(c.counters().aiding_waits, 2);
        assert_eq!((c.counters().attitude_stale, c.counters().depth_rate_missing), (0, 0));
    }

    #[test]
    fn a_later_dvl_ping_past_the_timeout_or_a_stopped_topic_releases_a_ping_without_aiding() {
        let (mut c, g) = core(0.0, 1.0);
        c.on_attitude(pitch(9.5, 0.0));
        assert!(c.on_message(ping(&g, 10.0, 0.0)).is_empty());
        assert!(c.on_message(ping(&g, 10.5, 0.0)).is_empty());
        // 11.5 > 10.0 + 1.0 s: 10.0 goes; the newest attitude (9.5) is now more than its
        // timeout before the newest ping: the topic stopped, nothing waits for it
        assert_eq!(stamps(&c.on_message(ping(&g, 11.5, 0.0))), [10.0, 10.5, 11.5]);
        assert!(c.flush_all().is_empty());
        assert_eq!(c.counters().attitude_stale, 3);
        assert!(!c.is_waiting_for_aiding());
    }

    #[test]
    fn an_aiding_stamped_later_than_its_timeout_is_waited_for_not_taken_as_stopped() {
        // an INS stamping 2 s late with a 1 s timeout: its newest message always trails the target by 2 s
        let (mut c, g) = core(2.0, 1.0);
        let mut out = Vec::new();
        for k in 0..6 {
            let t = 100.0 + k as f64;
            out.extend(c.on_attitude(pitch(t, 0.0)));
            out.extend(c.on_message(ping(&g, t, 0.0)));
        }
        assert_eq!(stamps(&out), [100.0, 101.0, 102.0, 103.0], "each released by the attitude two seconds on");
        assert_eq!(c.counters().attitude_stale, 0);
    }

    #[test]
    fn the_aiding_wait_comes_before_the_faulty_beam_deferral_and_both_keep_order() {
        let (mut c, g) = core(0.05, 0.1);
        let mut out = Vec::new();
        for t in [49.86, 49.96] {
            c.on_attitude(pitch(t, 0.0));
            c.on_depth(t, Some(10.0));
        }
        for k in 0..12 {
            let t = 50.0 + 0.1 * k as f64;
            out.extend(c.on_message(ping(&g, t, if k == 8 { 0.2 } else { 0.0 })));
            out.extend(c.on_attitude(pitch(t + 0.06, 0.0)));
            out.extend(c.on_depth_event(DepthEvent::Stamped(t + 0.06, Some(10.0))));
        }
        out.extend(c.flush_all());
        let s = stamps(&out);
        assert_eq!(s.len(), 12, "{s:?}");
        assert!(s.windows(2).all(|w| w[0] < w[1]), "{s:?}");
        assert_eq!(c.counters().deferred, 1, "the suspect ping was deferred once it had its aiding");
        assert_eq!(c.counters().attitude_stale, 0);
    }

    #[test]
    fn an_unstamped_depth_takes_the_newest_ping_stamp_even_while_it_waits() {
        let (mut c, g) = core(0.0, 1.0);
        let mut cfg = c.config().clone();
        cfg.depth.source = DepthSource::Depth;
        c = NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg);
        c.on_attitude(pitch(9.5, 0.0));
        c.on_depth_event(DepthEvent::Unstamped(Some(4.0))); // before any ping: dropped, counted
        assert!(c.on_message(ping(&g, 10.0, 0.0)).is_empty(), "the attitude for 10.0 is not there yet");
        assert!(c.on_depth_event(DepthEvent::Unstamped(Some(4.1))).is_empty(), "the depth came, the attitude not");
        assert_eq!(c.depth_history.newest_stamp(), Some(10.0));
        assert_eq!(stamps(&c.on_attitude(pitch(10.1, 0.0))), [10.0]);
        assert_eq!(c.counters().depth_msgs, 2);
    }

    #[test]
    fn a_deferred_ping_is_decided_with_its_successor_while_that_one_waits_for_its_attitude() {
        let (mut c, g) = core(0.05, 0.1);
        for t in [49.86, 49.96] {
            c.on_attitude(pitch(t, 0.0));
        }
        let mut out = Vec::new();
        for k in 0..8 {
            let t = 50.0 + 0.1 * k as f64;
            out.extend(c.on_message(ping(&g, t, if k == 5 { 0.2 } else { 0.0 })));
            if k < 6 {
                // the attitude of ping 6 and later is late: ping 5 is deferred, and goes when 6 arrives
                out.extend(c.on_attitude(pitch(t + 0.06, 0.0)));
            }
        }
        let s = stamps(&out);
        assert_eq!(s.len(), 6, "pings 0..5 answered, 6 and 7 wait: {s:?}");
        let deferred = out[5].step.as_ref().unwrap();
        assert_eq!(deferred.source[2], dvl_gapfill_core::window::BeamSource::Excluded);
        assert_eq!(c.counters().deferred, 1);
        assert!(c.is_waiting_for_aiding() && !c.is_deferring());
        assert_eq!(stamps(&c.flush_all()).len(), 2);
    }

    #[test]
    fn without_an_attitude_source_nothing_waits() {
        let (mut c, g) = core(0.5, 1.0);
        let mut cfg = c.config().clone();
        cfg.attitude.source = AttitudeSource::None;
        c = NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg);
        for k in 0..3 {
            assert_eq!(c.on_message(ping(&g, 10.0 + k as f64, 0.0)).len(), 1);
        }
        assert_eq!(c.counters().aiding_waits, 0);
        // depth with a rate, no attitude: the rate is paired, nothing is held
        assert_eq!(c.counters().depth_rate_missing, 3);
    }

    #[test]
    fn refused_aiding_is_counted_in_diagnostics_with_a_warning() {
        let (mut c, g) = core(0.0, 1.0);
        c.on_attitude(AttitudeEvent { stamp_s: 1.0, xyzw: [f64::NAN, 0.0, 0.0, 1.0] });
        c.on_attitude(AttitudeEvent { stamp_s: 1.0, xyzw: [0.0, 0.0, 0.0, 2.0] });
        c.on_depth(1.0, Some(f64::INFINITY));
        c.on_message(ping(&g, 1.0, 0.0));
        c.flush_all();
        let d = c.diagnostics(Some(0.0));
        let m = &d.status[0].message;
        assert_eq!(d.status[0].level, level::WARN);
        assert!(m.contains("attitude on /imu/data missing or stale"), "{m}");
        assert!(m.contains("2 attitude messages refused (not finite 1, non-unit 1"), "{m}");
        assert!(m.contains("1 depth messages refused (not finite 1"), "{m}");
        let v = |k: &str| d.status[0].values.iter().find(|kv| kv.key == k).map(|kv| kv.value.clone()).unwrap();
        assert_eq!(v("samples without attitude"), "1");
    }
}
