//! Holding a suspect four-beam ping for the next one
//! ([`dvl_gapfill_core::lookahead`]): the node and replay hand every input to
//! [`NodeCore::on_message`], which answers it at once, or holds it and answers
//! it together with the next message (the held ping first, so outputs keep
//! their order), or at [`NodeCore::flush_held`] when no next ping came in time.

use dvl_gapfill_core::engine::DvlSample;
use dvl_gapfill_core::pattern::Pattern;

use super::core::{NodeCore, Outputs};
use super::input::Decoded;

impl NodeCore {
    /// One decoded input message: the outputs it releases, in stamp order.
    /// A held ping is stepped first, with this message's sample as its next
    /// ([`dvl_gapfill_core::engine::Engine::step_with_next`]); then this one
    /// is held when the engine says so
    /// ([`dvl_gapfill_core::engine::Engine::holds_for_next`]), else stepped.
    /// Without `fault.lookahead_max_s` (or on a DVL slower than it) this is
    /// exactly [`NodeCore::on_decoded`].
    pub fn on_message(&mut self, decoded: Decoded) -> Vec<Outputs> {
        let mut released = Vec::with_capacity(2);
        if let Some(held) = self.held.take() {
            released.push(self.step_held(held, decoded.sample.as_ref().ok()));
        }
        if decoded.sample.as_ref().is_ok_and(|s| self.engine().holds_for_next(s)) {
            self.counters_mut().held_for_next += 1;
            self.held = Some(decoded);
        } else {
            released.push(self.on_decoded(decoded));
        }
        released
    }

    /// Steps the held ping alone (decided from one side), when there is one:
    /// the node calls this `fault.lookahead_max_s` after holding it with no
    /// next message, and replay at the end of the recording.
    pub fn flush_held(&mut self) -> Option<Outputs> {
        let held = self.held.take()?;
        Some(self.step_held(held, None))
    }

    /// True while a ping is held.
    pub fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// The held ping stepped with `next`, counted when it kept its four beams.
    fn step_held(&mut self, held: Decoded, next: Option<&DvlSample>) -> Outputs {
        let out = self.step_decoded(held, next);
        if out.step.as_ref().is_some_and(|s| s.excluded.is_none() && s.pattern == Pattern::ALL_MEASURED) {
            self.counters_mut().held_kept_four_beams += 1;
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

    /// A node core for a 10 Hz DVL (the hold is on) and its geometry.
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
        assert!(c.holding());
        let released = c.on_message(message(&g, 6, 0.0));
        let stamps: Vec<i32> = released.iter().map(|o| o.status.header.stamp.nanosec as i32).collect();
        assert_eq!(released.len(), 2, "{stamps:?}");
        let held = released[0].step.as_ref().unwrap();
        assert!((held.stamp - 50.5).abs() < 1e-9 && (released[1].step.as_ref().unwrap().stamp - 50.6).abs() < 1e-9);
        assert_eq!(held.source[2], BeamSource::Excluded, "{:?}", held.source);
        assert!(!c.holding());
        assert_eq!((c.counters().held_for_next, c.counters().held_kept_four_beams), (1, 0));
    }

    #[test]
    fn a_held_ping_with_no_next_one_is_flushed_and_decided_from_one_side() {
        let (mut c, g) = core_10hz();
        for k in 0..5 {
            c.on_message(message(&g, k, 0.0));
        }
        assert!(c.on_message(message(&g, 5, 0.2)).is_empty());
        let flushed = c.flush_held().expect("the held ping");
        assert_eq!(flushed.step.as_ref().unwrap().source[2], BeamSource::Excluded);
        assert!(c.flush_held().is_none() && !c.holding());
    }

    #[test]
    fn a_1_hz_dvl_is_never_held() {
        let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
        cfg.engine.sample_period_s = 1.0;
        let g = BeamGeometry::new(cfg.engine.geometry.clone()).unwrap();
        let mut c = NodeCore::new(Engine::new(cfg.engine.clone(), ModelBank::empty()).unwrap(), cfg);
        for k in 0..8 {
            assert_eq!(c.on_message(message(&g, k, if k == 5 { 0.2 } else { 0.0 })).len(), 1);
        }
        assert_eq!(c.counters().held_for_next, 0);
    }
}
