//! The declared parameters ([`table`]): every node parameter with its type,
//! default, unit, range and meaning, in `config/params.yaml` order.

use super::*;

// One parameter a line: `p!(name, kind, default, unit, [range = lo, hi,] description)`.
macro_rules! p {
    ($name:expr, $kind:ident, $default:expr, $unit:expr, range = $lo:expr, $hi:expr, $desc:expr) => {
        ParamSpec { range: Some(($lo, $hi)), ..p!($name, $kind, $default, $unit, $desc) }
    };
    ($name:expr, $kind:ident, $default:expr, $unit:expr, $desc:expr) => {
        ParamSpec {
            name: $name,
            kind: ParamKind::$kind,
            default: $default,
            unit: $unit,
            description: $desc,
            range: None,
            choices: &[],
            len: None,
        }
    };
}

fn s(x: &str) -> ParamValue {
    ParamValue::Str(x.to_string())
}
fn d(x: f64) -> ParamValue {
    ParamValue::Double(x)
}

/// The declared parameters, in `config/params.yaml` order.
pub fn table() -> Vec<ParamSpec> {
    let e = EngineConfig::default();
    let g = GeometryConfig::missbeamnet();
    let w = WindowConfig::default();
    vec![
        p!("input.topic", Str, s("dvl/beams"), "", "DVL input topic (relative names resolve in the node namespace)"),
        ParamSpec {
            choices: &InputType::NAMES,
            ..p!("input.type", Str, s("dvl_gapfill_msgs/msg/DvlBeams"), "", "DVL input message type")
        },
        ParamSpec {
            choices: &["best_effort", "reliable"],
            ..p!("input.qos.reliability", Str, s("best_effort"), "", "subscription reliability (best_effort matches both best-effort and reliable publishers)")
        },
        p!("input.qos.depth", Int, ParamValue::Int(10), "samples", range = 1.0, 1000.0, "subscription keep-last depth"),
        ParamSpec {
            choices: &DepthSource::NAMES,
            ..p!("depth.source", Str, s("none"), "", "depth input: sensor_msgs/FluidPressure, std_msgs/Float64 depth, or none")
        },
        p!("depth.topic", Str, s("pressure"), "", "depth or pressure input topic"),
        p!("depth.rho_kg_m3", Double, d(1025.0), "kg/m^3", range = 900.0, 1100.0, "water density for pressure to depth"),
        p!("depth.p_atm_pa", Double, d(101_325.0), "Pa", range = 0.0, 200_000.0, "atmospheric pressure subtracted before pressure to depth"),
        p!("depth.gravity_mps2", Double, d(9.80665), "m/s^2", range = 9.7, 9.9, "gravity for pressure to depth"),
        p!("depth.timeout_s", Double, d(2.0), "s", range = 0.0, 3600.0, "a depth whose stamp is older than this versus the DVL stamp is stale and not used"),
        p!("depth.time_offset_s", Double, d(0.0), "s", range = -5.0, 5.0, "the depth sensor's stamps are late by this: a ping stamped t takes the depth (rate) at t + offset"),
        p!("depth.rate_row", Bool, ParamValue::Bool(e.depth_row.enabled), "", "use the depth rate, with the attitude, as a measurement of the world-vertical velocity in fills (only where it informs the directions the measured beams leave open)"),
        p!("depth.rate_sigma_floor_mps", Double, d(e.depth_row.sigma_floor_mps), "m/s", range = 0.0001, 1.0, "floor on the depth rate's noise sigma, which is learnt from four-beam pings"),
        p!("depth.rate_min_variance_reduction", Double, d(e.depth_row.min_variance_reduction), "", range = 0.0, 1.0, "the depth rate is used only where it shrinks the open directions' variance by at least this fraction"),
        p!("depth.rate_gate_sigma", Double, d(e.depth_row.gate_sigma), "sigma", range = 1.0, 100.0, "a depth rate whose innovation is beyond this many sigma is not used"),
        ParamSpec {
            choices: &AttitudeSource::NAMES,
            ..p!("attitude.source", Str, s("none"), "", "attitude input: imu (sensor_msgs/Imu orientation), odometry (nav_msgs/Odometry pose orientation), or none")
        },
        p!("attitude.topic", Str, s("imu/data"), "", "attitude input topic"),
        p!("attitude.timeout_s", Double, d(1.0), "s", range = 0.001, 3600.0, "a ping whose target stamp is farther than this from the attitude messages around it gets no attitude"),
        ParamSpec {
            choices: &WorldFrame::NAMES,
            ..p!("attitude.world_frame", Str, s("enu"), "", "the orientation's frames: enu (REP-103, ENU world and FLU body) or ned (NED world and FRD body)")
        },
        ParamSpec {
            len: Some(3),
            ..p!("attitude.dvl_to_body_rpy_deg", DoubleArray, ParamValue::DoubleArray(vec![0.0; 3]), "deg", range = -360.0, 360.0, "rotation from the DVL beam frame to the body frame in FRD axes: roll, pitch, yaw")
        },
        p!("attitude.time_offset_s", Double, d(0.0), "s", range = -5.0, 5.0, "the attitude's stamps are late by this: a ping stamped t takes the attitude at t + offset"),
        p!("attitude.max_rate_dps", Double, d(180.0), "deg/s", range = 1.0, 100_000.0, "an attitude message whose rotation from the previous one implies a faster turn is refused as jumping"),
        p!("output.twist_topic", Str, s("dvl/twist"), "", "geometry_msgs/TwistWithCovarianceStamped output topic"),
        p!("output.status_topic", Str, s("dvl/gapfill_status"), "", "dvl_gapfill_msgs/GapFillStatus output topic (one per input sample)"),
        p!("output.beams_topic", Str, s("dvl/beams_completed"), "", "marine_acoustic_msgs/Dvl completed-beams output topic (one per input sample); empty switches it off"),
        p!("output.diagnostics_topic", Str, s("/diagnostics"), "", "diagnostic_msgs/DiagnosticArray topic"),
        p!("output.frame_id", Str, s(""), "", "frame_id of the outputs; empty copies the input header's frame_id"),
        p!("output.angular_variance", Double, d(1.0e6), "rad^2/s^2", range = 1.0, 1.0e12, "variance on the (unknown) angular diagonal of the twist covariance"),
        ParamSpec {
            choices: &["best_effort", "reliable"],
            ..p!("output.qos.reliability", Str, s("reliable"), "", "publication reliability")
        },
        p!("output.qos.depth", Int, ParamValue::Int(10), "samples", range = 1.0, 1000.0, "publication keep-last depth"),
        p!("diagnostics.period_s", Double, d(1.0), "s", range = 0.1, 60.0, "diagnostics publication period (header-stamp time)"),
        p!("diagnostics.max_error_velocity_mps", Double, d(0.2), "m/s", range = 0.0, 10.0, "median |error velocity| above this warns: wrong preset (tilt/azimuths/signs)?"),
        p!("model_dir", Str, s("shipped"), "", "directory with lstm_<pattern>.safetensors; `shipped` = the models shipped with dvl_gapfill (found beside the binary), `shipped/<bank>` = a bank shipped beside them (e.g. shipped/water_linked_a50), empty = physics hold only"),
        ParamSpec { choices: &["fused", "candle"], ..p!("model.backend", Str, s("fused"), "", "model forward pass") },
        ParamSpec {
            choices: &Method::NAMES,
            ..p!("engine.method", Str, s(e.method.name()), "", "fill method: model (default: self-scored per pattern among the holds, the model and the state-space base), hold, adaptive_hold, average, virtual_beam, state_space (a Kalman filter of the velocity whose noises are learnt from the DVL's four-beam pings)")
        },
        p!("engine.sample_period_s", Double, d(e.sample_period_s), "s", range = 0.001, 60.0, "the DVL's nominal ping period (default 1 s = MissBeamNet; 0.1 for a 10 Hz DVL); the history keeps every ping, models must declare this period within ±50 % (checked at load and against the stamps)"),
        p!("engine.self_score_tau_s", Double, d(e.self_score.tau_s), "s", range = 0.0, 86400.0, "forgetting time constant of the online shadow-fill scores that choose the default method's fill and scale its covariance per pattern, and of the shadow roll-outs that scale it in sustained outages per age and switch an outage to the plain hold where the chosen method is measurably worse; 0 = off"),
        p!("engine.self_score_passes_per_ping", Int, ParamValue::Int(i64::from(e.self_score.passes_per_ping)), "passes", range = 0.0, 64.0, "model passes per full ping the self-scoring may spend on shadow fills (half, rounded up) and roll-outs (half, at least one), on top of the per-second rotation (one model shadow and one roll-out per ping at 10 Hz, ten each at 1 Hz); under a budget the model's scores forget at the share of its shadows that still runs (the choice switches later, not never); 0 = no budget"),
        p!("engine.beam_sigma_mps", Double, d(e.beam_sigma_mps), "m/s", range = 1e-6, 10.0, "beam noise sigma when the message gives none"),
        p!("engine.max_beam_mps", Double, d(e.max_beam_mps), "m/s", range = 0.01, 100.0, "a beam with |value| above this is invalid"),
        p!("engine.max_speed_mps", Double, d(e.max_speed_mps), "m/s", range = 0.01, 100.0, "a completed velocity above this is withheld"),
        p!("engine.max_outage_s", Double, d(e.max_outage_s), "s", range = 0.001, 3600.0, "no velocity after this long with fewer than 3 beams"),
        p!("engine.hold_sigma_mps", Double, d(e.hold_sigma_mps), "m/s", range = 1e-6, 10.0, "physics-hold sigma per open direction after one period"),
        p!("engine.min_sigma_mps", Double, d(e.min_sigma_mps), "m/s", range = 0.0, 10.0, "floor on the published sigma in every direction (0 = none): no calibration factor makes the node claim a velocity better than the DVL measures it; per preset"),
        p!("fault.enabled", Bool, ParamValue::Bool(e.fault.enabled), "", "screen every ping for faulty beams: a beam inconsistent with the others (four beams) or far from the prediction (three) is excluded and filled"),
        p!("fault.residual_gate_sigma", Double, d(e.fault.residual_gate_sigma), "sigma", range = 0.5, 100.0, "a four-beam ping whose least-squares residual exceeds this many beam sigmas (the message's, else engine.beam_sigma_mps) is inconsistent: the beam furthest from the prediction is excluded"),
        p!("fault.flagged_residual_gate_sigma", Double, d(e.fault.flagged_residual_gate_sigma), "sigma", range = 0.5, 100.0, "the residual gate for a four-beam ping the DVL flagged invalid (fault.device_flag evidence or trust); at most fault.residual_gate_sigma"),
        p!("fault.innovation_gate_sigma", Double, d(e.fault.innovation_gate_sigma), "sigma", range = 0.0, 100.0, "on a two- or three-beam ping, a beam whose innovation against the previous velocity exceeds this many of its sigmas (innovation scale learnt on clean four-beam pings, plus beam noise) is excluded; 0 = off (default: on real 1 Hz motion it excluded good beams of manoeuvres)"),
        ParamSpec {
            choices: &DeviceFlag::NAMES,
            ..p!("fault.device_flag", Str, s("evidence"), "", "the DVL's own ping validity flag (dvl_msgs/DVL velocity_valid): ignore | evidence (a flagged four-beam ping is gated at fault.flagged_residual_gate_sigma) | trust (also exclude a beam on every flagged four-beam ping)")
        },
        p!("fault.device_velocity", Bool, ParamValue::Bool(e.fault.device_velocity), "", "use the DVL's own velocity solution (dvl_msgs/DVL and marine_acoustic_msgs/Dvl velocity) as a second prediction when naming the faulty beam of an inconsistent four-beam ping; it counts only after it has agreed with the node's four-beam solve on clean pings"),
        p!("fault.lookahead_max_s", Double, d(e.fault.lookahead_max_s), "s", range = 0.0, FaultConfig::LOOKAHEAD_MAX_S_LIMIT, "defer a suspect four-beam ping (residual over fault.lookahead_gate_sigma) to the next ping, at most this long, and name its faulty beam from both neighbours; on only when engine.sample_period_s is at most this (default 0.25: a 10 Hz DVL's suspect pings are published one period late, with their own stamp; a 1 Hz DVL's never wait); 0 = off"),
        p!("fault.lookahead_gate_sigma", Double, d(e.fault.lookahead_gate_sigma), "sigma", range = 0.5, 100.0, "the residual gate, in beam sigmas, over which a four-beam ping is deferred to the next one (fault.lookahead_max_s); the four-beam solve stays a candidate, so a deferred ping whose beams agree with both neighbours is published as measured; at most fault.residual_gate_sigma"),
        p!("geometry.tilt_deg", Double, d(g.tilt_deg), "deg", range = 1.0, 89.0, "beam tilt from the DVL z axis"),
        ParamSpec {
            len: Some(BEAMS),
            ..p!("geometry.azimuths_deg", DoubleArray, ParamValue::DoubleArray(g.azimuths_deg.to_vec()), "deg", range = -360.0, 360.0, "azimuth of beams 1..4 from +x towards +y")
        },
        ParamSpec {
            len: Some(BEAMS),
            ..p!("geometry.signs", DoubleArray, ParamValue::DoubleArray(g.signs.to_vec()), "", range = -1.0, 1.0, "+1 or -1 per beam (sign convention)")
        },
        p!("window.length", Int, ParamValue::Int(w.length as i64), "samples", range = 1.0, 64.0, "history length the models read"),
        p!("window.max_gap_s", Double, d(w.max_gap_s), "s", range = 0.001, 3600.0, "a gap longer than this clears the history"),
    ]
}
