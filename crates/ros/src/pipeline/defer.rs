//! Deferring a suspect four-beam ping to the next one
//! ([`dvl_gapfill_core::defer`]): the node and replay hand every input to
//! [`NodeCore::on_message`], which (after the aiding wait, `wait`) answers it at once, or defers it and answers
//! it together with the next message (the deferred ping first, so outputs keep
//! their order), or at [`NodeCore::flush_deferred`] when no next ping came in
//! time. The core's [`dvl_gapfill_core::defer::Deferral`] keeps the ping and
//! says when it is released; this file only steps what it releases.

use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_core::pattern::Pattern;

use super::core::{NodeCore, Outputs};
use super::input::Decoded;

impl NodeCore {
    /// One ping released by the aiding wait ([`NodeCore::on_message`]): the
    /// outputs it releases, in stamp order. A deferred ping is stepped first, with this message's sample as its next
    /// ([`dvl_gapfill_core::engine::Engine::step_with_next`]); then this one
    /// is deferred when the engine says so
    /// ([`dvl_gapfill_core::engine::Engine::defers`]), else stepped.
    /// Without `fault.lookahead_max_s` (or on a DVL slower than it) this is
    /// exactly [`NodeCore::on_decoded`].
    pub(super) fn offer(&mut self, decoded: Decoded) -> Vec<Outputs> {
        let mut released = Vec::with_capacity(2);
        if let Some(deferred) = self.deferral.take() {
            released.push(self.step_deferred(deferred, decoded.sample.as_ref().ok()));
        }
        let defers = decoded.sample.as_ref().is_ok_and(|s| self.engine().defers(s));
        match self.deferral.offer(decoded, defers) {
            None => self.counters_mut().deferred += 1,
            Some(now) => released.push(self.on_decoded(now)),
        }
        released
    }

    /// Steps the deferred ping alone (decided from one side), when there is
    /// one: the node calls this [`NodeCore::max_deferral`] after deferring it
    /// with no next message, and replay at the end of the recording.
    pub fn flush_deferred(&mut self) -> Option<Outputs> {
        let deferred = self.deferral.take()?;
        Some(self.step_deferred(deferred, None))
    }

    /// True while a ping is deferred.
    pub fn is_deferring(&self) -> bool {
        self.deferral.is_waiting()
    }

    /// How long a deferred ping waits for the next message at most.
    pub fn max_deferral(&self) -> std::time::Duration {
        self.deferral.max_wait()
    }

    /// The deferred ping stepped with `next`, counted when it kept its four beams.
    pub(super) fn step_deferred(&mut self, deferred: Decoded, next: Option<&DvlSample>) -> Outputs {
        let out = self.step_decoded(deferred, next);
        if out.step.as_ref().is_some_and(|s| s.excluded.is_none() && s.pattern == Pattern::ALL_MEASURED) {
            self.counters_mut().deferred_kept_four_beams += 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use dvl_gapfill_core::engine::Engine;
    use dvl_gapfill_core::geometry::BeamGeometry;
    use dvl_gapfill_core::model::ModelBank;
    use dvl_gapfill_core::window::BeamSource;
    use dvl_gapfill_msgs::builtin_interfaces::Time;
    use dvl_gapfill_msgs::std_msgs::Header;
    use nalgebra::Vector3;

    use super::super::beams_out::BeamExtras;
    use super::*;
    use crate::params::{NodeConfig, RosEnv};

    /// A node core for a 10 Hz DVL (deferring is on) and its geometry.
    fn core_10hz() -> (NodeCore, BeamGeometry) {
        let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
        cfg.engine.sample_period_s = 0.1;
        let g = BeamGeometry::new(cfg.engine.geometry.clone()).unwrap();
        (NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg), g)
    }

    fn message(g: &BeamGeometry, k: u32, fault_mps: f64) -> Decoded {
        let mut beams = g.beams_from_velocity(&Vector3::new(1.0, 0.02 * k as f64, 0.05));
        beams[2] += fault_mps;
        let stamp = 50.0 + 0.1 * k as f64;
        Decoded {
            sample: Ok(DvlSample::new(stamp, beams.map(Some))),
            header: Header { stamp: Time::from_secs_f64(stamp).unwrap(), frame_id: "dvl".into() },
            device_velocity_mps: None,
            extras: BeamExtras::default(),
        }
    }

    #[test]
    fn a_suspect_ping_is_answered_with_the_next_one_first_and_in_order() {
        let (mut c, g) = core_10hz();
        for k in 0..5 {
            assert_eq!(c.on_message(message(&g, k, 0.0)).len(), 1, "a clean ping is answered at once");
        }
        assert!(c.on_message(message(&g, 5, 0.2)).is_empty(), "the suspect ping waits");
        assert!(c.is_deferring());
        let released = c.on_message(message(&g, 6, 0.0));
        let stamps: Vec<i32> = released.iter().map(|o| o.status.header.stamp.nanosec as i32).collect();
        assert_eq!(released.len(), 2, "{stamps:?}");
        let deferred = released[0].step.as_ref().unwrap();
        assert!((deferred.stamp - 50.5).abs() < 1e-9 && (released[1].step.as_ref().unwrap().stamp - 50.6).abs() < 1e-9);
        assert_eq!(deferred.source[2], BeamSource::Excluded, "{:?}", deferred.source);
        assert!(!c.is_deferring());
        assert_eq!((c.counters().deferred, c.counters().deferred_kept_four_beams), (1, 0));
    }

    #[test]
    fn a_deferred_ping_with_no_next_one_is_flushed_and_decided_from_one_side() {
        let (mut c, g) = core_10hz();
        for k in 0..5 {
            c.on_message(message(&g, k, 0.0));
        }
        assert!(c.on_message(message(&g, 5, 0.2)).is_empty());
        let flushed = c.flush_deferred().expect("the deferred ping");
        assert_eq!(flushed.step.as_ref().unwrap().source[2], BeamSource::Excluded);
        assert!(c.flush_deferred().is_none() && !c.is_deferring());
    }

    #[test]
    fn a_1_hz_dvl_is_never_deferred() {
        let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
        cfg.engine.sample_period_s = 1.0;
        let g = BeamGeometry::new(cfg.engine.geometry.clone()).unwrap();
        let mut c = NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg);
        for k in 0..8 {
            assert_eq!(c.on_message(message(&g, k, if k == 5 { 0.2 } else { 0.0 })).len(), 1);
        }
        assert_eq!(c.counters().deferred, 0);
    }
}
