//! The output messages an engine step turns into, apart from the node's
//! state: the [`GapFillStatus`] (fill, state, reasons, the live self-scoring
//! fields) and the 6×6 twist covariance.

use dvl_gapfill_core::engine::{Fill, LiveChoice, StepOutput, Withheld};
use dvl_gapfill_core::vertical::DepthRowUse;
use dvl_gapfill_core::window::{BeamSource, TimeEvent};
use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::std_msgs::Header;

/// The `GapFillStatus` of an engine step.
pub(super) fn status_of(out: &StepOutput, stamp_time: Time, frame: &str) -> GapFillStatus {
    let mut reasons = Vec::new();
    if let Some(w) = out.withheld {
        reasons.push(withheld_name(w).to_string());
    }
    if let Some(f) = out.fallback {
        reasons.push(match f {
            dvl_gapfill_core::engine::Fallback::NoModel => "fallback: no_model".to_string(),
            dvl_gapfill_core::engine::Fallback::Warmup => "fallback: warmup".to_string(),
            dvl_gapfill_core::engine::Fallback::OutOfEnvelope => "fallback: input outside the model's training envelope".to_string(),
            dvl_gapfill_core::engine::Fallback::RateMismatch => "fallback: DVL ping period differs from the model's".to_string(),
            dvl_gapfill_core::engine::Fallback::ModelFailed => "fallback: the model's pass failed".to_string(),
        });
    }
    if out.envelope_clamped {
        reasons.push("model input clamped to its training envelope (hold covariance)".to_string());
    }
    match out.time_event {
        TimeEvent::BackwardsReset => reasons.push("time went backwards: history reset".into()),
        TimeEvent::GapReset => reasons.push("gap longer than window.max_gap_s: history reset".into()),
        _ => {}
    }
    let (fill, state) = match (out.fill, out.withheld) {
        (_, Some(_)) | (None, _) => ("none", GapFillStatus::STATE_WITHHELD),
        (Some(Fill::Measured), _) => ("measured", GapFillStatus::STATE_MEASURED),
        (Some(Fill::Model), _) => ("model", GapFillStatus::STATE_FILLED_MODEL),
        (Some(Fill::Hold), _) => ("hold", GapFillStatus::STATE_FILLED_HOLD),
        (Some(Fill::Average), _) => ("average", GapFillStatus::STATE_FILLED_HOLD),
        (Some(Fill::VirtualBeam), _) => ("virtual_beam", GapFillStatus::STATE_FILLED_HOLD),
        (Some(Fill::StateSpace), _) => ("state_space", GapFillStatus::STATE_FILLED_HOLD),
    };
    GapFillStatus {
        header: Header { stamp: stamp_time, frame_id: frame.to_string() },
        pattern: out.pattern.name(),
        beam_source: out.source.map(BeamSource::code),
        fill: fill.into(),
        model_id: out.model_id.clone().unwrap_or_default(),
        outage_age: out.outage_age_s,
        error_velocity: out.error_velocity.unwrap_or(f64::NAN),
        state,
        reason: reasons.join("; "),
        exclusion: out.excluded.map(|e| e.name().to_string()).unwrap_or_default(),
        beam_covariance: beam_covariance_row_major(out.beam_covariance.as_ref()),
        depth_row: out.depth_row.name().to_string(),
        ..live_fields(out.live.as_ref())
    }
}

/// A status whose self-scoring fields say `live` (empty method, NaN scale
/// and scores, 0 evidence without one); the beam covariance unknown (NaN),
/// the other fields defaults.
pub(super) fn live_fields(live: Option<&LiveChoice>) -> GapFillStatus {
    let nan_if_none = |x: Option<f64>| x.unwrap_or(f64::NAN);
    let base = GapFillStatus {
        beam_covariance: beam_covariance_row_major(None),
        depth_row: DepthRowUse::default().name().to_string(),
        ..GapFillStatus::default()
    };
    match live {
        Some(l) => GapFillStatus {
            method: l.method.name().into(),
            method_is_prior: l.default_choice,
            outage_guard: l.outage_guard,
            covariance_scale: l.covariance_scale,
            score_evidence: l.evidence,
            score_rms: nan_if_none(l.rms_mps),
            hold_rms: nan_if_none(l.hold_rms_mps),
            ..base
        },
        None => GapFillStatus { covariance_scale: f64::NAN, score_rms: f64::NAN, hold_rms: f64::NAN, ..base },
    }
}

/// The status field `beam_covariance`: `cov` row-major, all NaN when `None`.
pub fn beam_covariance_row_major(cov: Option<&nalgebra::Matrix4<f64>>) -> [f64; 16] {
    let mut out = [f64::NAN; 16];
    if let Some(c) = cov {
        for (k, x) in out.iter_mut().enumerate() {
            *x = c[(k / 4, k % 4)];
        }
    }
    out
}

fn withheld_name(w: Withheld) -> &'static str {
    match w {
        Withheld::NoBeams => "withheld: no_beams",
        Withheld::NoHistory => "withheld: no_prior",
        Withheld::OutageTooLong => "withheld: outage_too_long",
        Withheld::Implausible => "withheld: implausible",
        Withheld::InvalidCovariance => "withheld: invalid_covariance (not finite or not positive semi-definite)",
    }
}

/// The 6×6 row-major twist covariance: linear block = the engine's 3×3
/// covariance (or `angular_variance` on the diagonal when the method gives
/// none), angular block = `angular_variance` on the diagonal, zeros elsewhere.
pub fn twist_covariance(cov: Option<&nalgebra::Matrix3<f64>>, angular_variance: f64) -> [f64; 36] {
    let mut c = [0.0; 36];
    for r in 0..3 {
        for k in 0..3 {
            c[r * 6 + k] = match cov {
                Some(m) => m[(r, k)],
                None if r == k => angular_variance,
                None => 0.0,
            };
        }
        c[(r + 3) * 6 + (r + 3)] = angular_variance;
    }
    c
}
