//! The counters behind `/diagnostics` and replay's summary ([`Counters`]),
//! and the counting of what an engine answer refused or withheld.

use dvl_gapfill_core::engine::{StepOutput, Withheld};

use super::aiding::Refusals;

/// Counters behind `/diagnostics`, since start.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counters {
    /// Input messages received.
    pub inputs: u64,
    /// Twists produced.
    pub twists: u64,
    /// Samples withheld (no velocity).
    pub withheld: u64,
    /// Samples the engine or the conversion rejected.
    pub rejected: u64,
    /// Backwards-in-time resets.
    pub backwards_resets: u64,
    /// Gap resets.
    pub gap_resets: u64,
    /// Duplicate stamps.
    pub duplicates: u64,
    /// Samples filled by the hold because no model was loaded for the pattern.
    pub fallback_no_model: u64,
    /// Samples filled by the hold while the model window warmed up.
    pub fallback_warmup: u64,
    /// Samples where the input was outside the model's training envelope.
    pub fallback_out_of_envelope: u64,
    /// Samples where the DVL's measured ping period did not match the model's.
    pub fallback_rate_mismatch: u64,
    /// Samples where the model's pass failed or gave a non-finite output.
    pub fallback_model_failed: u64,
    /// Samples a 2-/3-missing model filled from its input clamped into its
    /// training envelope (the input lay outside it).
    pub model_envelope_clamped: u64,
    /// Beams excluded as faulty, per beam (beam 1 first; [`dvl_gapfill_core::faults`]).
    pub excluded_beams: [u64; 4],
    /// Samples with at least one beam excluded as faulty.
    pub excluded_samples: u64,
    /// Suspect four-beam pings deferred to the next one ([`NodeCore::on_message`]).
    pub deferred: u64,
    /// Deferred pings published with all four beams (the two-sided decision kept them).
    pub deferred_kept_four_beams: u64,
    /// Samples where depth was configured but stale or missing.
    pub depth_stale: u64,
    /// Depth messages received.
    pub depth_msgs: u64,
    /// Depth messages refused, by reason ([`super::aiding`]).
    pub depth_refused: Refusals,
    /// Samples with a depth source but no depth rate paired (no depth around
    /// the ping's window within `depth.timeout_s`).
    pub depth_rate_missing: u64,
    /// Attitude messages received.
    pub attitude_msgs: u64,
    /// Attitude messages refused, by reason.
    pub attitude_refused: Refusals,
    /// Samples with an attitude source but no attitude paired (missing or
    /// stale: none within `attitude.timeout_s` on both sides of the target).
    pub attitude_stale: u64,
    /// Pings held for aiding stamped after them ([`super::NodeCore::on_message`]).
    pub aiding_waits: u64,
    /// Input messages DDS delivered but that could not be decoded (corrupt,
    /// wrong type, or declaring more data than they hold).
    pub read_errors: u64,
    /// Publishers seen on an input topic whose offered QoS is incompatible with
    /// the node's requested QoS (they are never received).
    pub incompatible_qos: u64,
    /// Input pings refused because their `velocity_mode` is not bottom track
    /// (`marine_acoustic_msgs/Dvl` water track or an undefined mode:
    /// [`super::convert::from_marine_dvl`]); each is also counted `rejected`.
    pub not_bottom_track: u64,
    /// Samples whose DVL velocity was refused as evidence (not finite, or
    /// faster than `engine.max_beam_mps`: [`StepOutput::device_velocity_rejected`]).
    pub device_velocity_refused: u64,
    /// Samples withheld because the covariance to publish was not finite or not
    /// positive semi-definite ([`super::guard`]); each is also counted `withheld`.
    pub invalid_covariance: u64,
}

impl Counters {
    /// Counts what `out` refused or withheld: a refused device velocity, an
    /// answer withheld for its covariance.
    pub(super) fn count_refusals(&mut self, out: &StepOutput) {
        self.device_velocity_refused += u64::from(out.device_velocity_rejected.is_some());
        self.invalid_covariance += u64::from(out.withheld == Some(Withheld::InvalidCovariance));
    }

    /// The `/diagnostics` key-values of the refusal counters.
    pub(super) fn refusal_values(&self) -> [(&'static str, String); 3] {
        [
            ("pings refused: not bottom track", self.not_bottom_track.to_string()),
            ("DVL velocities refused (not finite or over engine.max_beam_mps)", self.device_velocity_refused.to_string()),
            ("withheld: covariance not finite or not PSD", self.invalid_covariance.to_string()),
        ]
    }

    /// The messages `/diagnostics` raises WARN with for the refusal counters
    /// (none while they are 0).
    pub(super) fn refusal_warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.not_bottom_track > 0 {
            w.push(format!(
                "{} pings refused: velocity_mode not bottom track (water track is velocity relative to the water, not over ground)",
                self.not_bottom_track
            ));
        }
        if self.device_velocity_refused > 0 {
            w.push(format!(
                "{} DVL velocities refused as evidence: not finite or faster than engine.max_beam_mps (driver sends garbage?)",
                self.device_velocity_refused
            ));
        }
        if self.invalid_covariance > 0 {
            w.push(format!("{} outputs withheld: covariance not finite or not positive semi-definite", self.invalid_covariance));
        }
        w
    }
}
