//! The screening's parameters ([`FaultConfig`]) and how the DVL's own flag
//! counts ([`DeviceFlag`]); [`FaultConfig::check`] is where each is validated.

use serde::{Deserialize, Serialize};

/// How the DVL's own validity flag for a ping counts ([`FaultConfig::device_flag`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DeviceFlag {
    /// Not used.
    Ignore,
    /// A flagged four-beam ping is gated at `flagged_residual_gate_sigma` (default).
    #[default]
    Evidence,
    /// As `evidence`, and a flagged four-beam ping is treated as inconsistent
    /// whatever its residual.
    Trust,
}

impl DeviceFlag {
    /// Every choice, in the order of the `fault.device_flag` parameter's choices.
    pub const NAMES: [&'static str; 3] = ["ignore", "evidence", "trust"];
}

/// An unknown `fault.device_flag` name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown device flag rule `{0}`: expected one of ignore, evidence, trust")]
pub struct UnknownDeviceFlag(pub String);

impl std::str::FromStr for DeviceFlag {
    type Err = UnknownDeviceFlag;
    fn from_str(s: &str) -> Result<Self, UnknownDeviceFlag> {
        match s {
            "ignore" => Ok(DeviceFlag::Ignore),
            "evidence" => Ok(DeviceFlag::Evidence),
            "trust" => Ok(DeviceFlag::Trust),
            _ => Err(UnknownDeviceFlag(s.to_string())),
        }
    }
}

/// The screening's parameters (units and defaults also in `config/params.yaml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    /// Screening on (default) or off (every valid beam is used as measured).
    pub enabled: bool,
    /// Four-beam gate on the residual, in beam σ (the message's σ, else
    /// `beam_sigma_mps`): χ² above its square is inconsistent. Default 3
    /// (0.27 % false alarms on Gaussian noise of that σ).
    pub residual_gate_sigma: f64,
    /// The residual gate for a four-beam ping the DVL flagged invalid (with
    /// `device_flag` `evidence` or `trust`), in beam σ; at most
    /// `residual_gate_sigma`. Default 2.
    pub flagged_residual_gate_sigma: f64,
    /// Two- and three-beam gate on a beam's innovation against the
    /// prediction, in the innovation's σ; 0 = off (the default: on real
    /// motion at 1 Hz a gate excludes good beams of manoeuvres). The
    /// measurements behind it are in `docs/faults.md`.
    pub innovation_gate_sigma: f64,
    /// How the DVL's own validity flag counts.
    pub device_flag: DeviceFlag,
    /// Use the DVL's own velocity solution, where the message has one, as a
    /// second prediction when naming the faulty beam of an inconsistent
    /// four-beam ping ([`DevicePrediction`]). Default true; it counts only
    /// after [`DeviceAgreement`] has learnt how it agrees with the four-beam
    /// solve, so a driver that fills it otherwise is not used.
    pub device_velocity: bool,
    /// How long a driver may defer a suspect four-beam ping to decide it with
    /// the next one, s ([`crate::defer`]); deferring is on only when the DVL's
    /// period (`engine.sample_period_s`) is at most this, and 0 turns it off;
    /// at most [`FaultConfig::LOOKAHEAD_MAX_S_LIMIT`]. Default 0.25: a 10 Hz
    /// DVL's suspect pings are published one period late (with their own
    /// stamp), a 1 Hz DVL's never wait.
    pub lookahead_max_s: f64,
    /// The residual gate, in beam σ, above which a four-beam ping is deferred
    /// to the next one and then decided from both sides; at most
    /// `residual_gate_sigma`. Default 3, the one-sided gate: a deferred ping
    /// keeps its four-beam solve among the candidates, but a gate under the
    /// DVL's real noise still costs clean pings' beams; lower it only where σ
    /// is conservative (A50 preset: 2; `docs/journal.md`, 2026-12-25).
    pub lookahead_gate_sigma: f64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            enabled: true,
            residual_gate_sigma: 3.0,
            flagged_residual_gate_sigma: 2.0,
            innovation_gate_sigma: 0.0,
            device_flag: DeviceFlag::Evidence,
            device_velocity: true,
            lookahead_max_s: 0.25,
            lookahead_gate_sigma: 3.0,
        }
    }
}

impl FaultConfig {
    /// The four-beam residual gate, in beam σ, for a ping with the DVL's flag
    /// `device_valid`, decided from one side or (`two_sided`) from both.
    pub(crate) fn residual_gate(&self, device_valid: Option<bool>, two_sided: bool) -> f64 {
        let one_sided = match (self.device_flag, device_valid) {
            (DeviceFlag::Evidence | DeviceFlag::Trust, Some(false)) => self.flagged_residual_gate_sigma,
            _ => self.residual_gate_sigma,
        };
        if two_sided {
            one_sided.min(self.lookahead_gate_sigma)
        } else {
            one_sided
        }
    }

    /// The largest [`FaultConfig::lookahead_max_s`], s: a DVL slower than
    /// this is not worth waiting for.
    pub const LOOKAHEAD_MAX_S_LIMIT: f64 = 10.0;

    /// True when a driver should defer a suspect ping to the next one at this
    /// DVL period (`sample_period_s`): screening and deferring on, the next
    /// ping expected within `lookahead_max_s`.
    pub(crate) fn defers_at(&self, sample_period_s: f64) -> bool {
        self.enabled && self.lookahead_max_s > 0.0 && sample_period_s <= self.lookahead_max_s
    }

    /// Checks the numbers (the one place each is validated): gates finite and
    /// positive, the flagged and the deferred gate at most the plain one, the
    /// deferring time within 0..=[`FaultConfig::LOOKAHEAD_MAX_S_LIMIT`].
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("residual_gate_sigma", self.residual_gate_sigma),
            ("flagged_residual_gate_sigma", self.flagged_residual_gate_sigma),
            ("lookahead_gate_sigma", self.lookahead_gate_sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("`fault.{name}` must be a finite positive number, got {v}"));
            }
        }
        let g = self.innovation_gate_sigma;
        if !(g.is_finite() && g >= 0.0) {
            return Err(format!("`fault.innovation_gate_sigma` must be 0 (off) or a finite positive number, got {g}"));
        }
        let l = self.lookahead_max_s;
        if !(l.is_finite() && (0.0..=Self::LOOKAHEAD_MAX_S_LIMIT).contains(&l)) {
            return Err(format!(
                "`fault.lookahead_max_s` must be 0 (off) or a positive number of seconds up to {}, got {l}",
                Self::LOOKAHEAD_MAX_S_LIMIT
            ));
        }
        if self.lookahead_gate_sigma > self.residual_gate_sigma {
            return Err(format!(
                "`fault.lookahead_gate_sigma` ({}) must not exceed `fault.residual_gate_sigma` ({}): a ping decided from both sides is deferred at a lower gate, not a higher one",
                self.lookahead_gate_sigma, self.residual_gate_sigma
            ));
        }
        if self.flagged_residual_gate_sigma > self.residual_gate_sigma {
            return Err(format!(
                "`fault.flagged_residual_gate_sigma` ({}) must not exceed `fault.residual_gate_sigma` ({}): the DVL's flag is evidence for a fault, not against one",
                self.flagged_residual_gate_sigma, self.residual_gate_sigma
            ));
        }
        Ok(())
    }
}
