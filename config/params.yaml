# dvl_gapfill node parameters: every declared parameter with its default.
# Use: dvl_gapfill node --ros-args --params-file config/params.yaml
# The top key is the default node name; with a namespace use `/ns/dvl_gapfill:`
# or `/**:` (as rcl, a key without a leading slash means `/dvl_gapfill`).
# Values are checked at start-up: an unknown key, a wrong type or an
# out-of-range value stops the node with an error naming the key and line.
dvl_gapfill:
  ros__parameters:
    input:
      # DVL input topic; relative names resolve in the node namespace. Default dvl/beams.
      topic: dvl/beams
      # DVL message type: dvl_gapfill_msgs/msg/DvlBeams | marine_acoustic_msgs/msg/Dvl | dvl_msgs/msg/DVL.
      type: dvl_gapfill_msgs/msg/DvlBeams
      qos:
        # Subscription reliability: best_effort (default; matches best-effort and reliable publishers) | reliable.
        reliability: best_effort
        # Subscription keep-last depth, samples (1..1000). Default 10.
        depth: 10
    depth:
      # Depth input: fluid_pressure (sensor_msgs/FluidPressure) | depth (std_msgs/Float64, m) | none. Default none.
      source: none
      # Depth or pressure topic. Default pressure.
      topic: pressure
      # Water density rho, kg/m^3 (900..1100), for depth = (p - p_atm) / (rho g). Default 1025.
      rho_kg_m3: 1025.0
      # Atmospheric pressure p_atm, Pa (0..200000). Default 101325.
      p_atm_pa: 101325.0
      # Gravity g, m/s^2 (9.7..9.9). Default 9.80665.
      gravity_mps2: 9.80665
      # Depth older than this versus the DVL stamp (header stamps), s, is stale and not used (0..3600). Default 2.
      timeout_s: 2.0
      # The depth sensor's stamps are late by this, s (-5..5): a ping stamped t takes the depth (and
      # the depth rate over the ping period before) at t + offset. Default 0.
      time_offset_s: 0.0
      # Use the depth rate, with the attitude (attitude.source), as a measurement of the
      # world-vertical velocity in fills, only where it informs the directions the measured
      # beams leave open. Its noise is learnt from four-beam pings. Default true.
      rate_row: true
      # Floor on the learnt depth-rate sigma, m/s (0.0001..1). Default 0.005.
      rate_sigma_floor_mps: 0.005
      # Used only where it shrinks the open directions' variance by at least this fraction (0..1). Default 0.02.
      rate_min_variance_reduction: 0.02
      # A depth rate whose innovation is beyond this many sigma is not used (1..100). Default 5.
      rate_gate_sigma: 5.0
    attitude:
      # Attitude input: imu (sensor_msgs/Imu orientation) | odometry (nav_msgs/Odometry
      # pose.pose.orientation) | none. Default none. With a source set, each ping waits for an
      # attitude message stamped at or after its target stamp (docs/node.md, Inputs).
      source: none
      # Attitude topic. Default imu/data.
      topic: imu/data
      # A ping whose target stamp is farther than this from the attitude messages on either side
      # of it gets no attitude, s (0.001..3600). Default 1.
      timeout_s: 1.0
      # The orientation's frames: enu (REP-103: ENU world, FLU body) | ned (NED world, FRD body,
      # as many marine INS publish). Default enu.
      world_frame: enu
      # Rotation from the DVL beam frame to the vehicle body frame in FRD axes, deg (-360..360):
      # [roll, pitch, yaw], R = Rz(yaw) Ry(pitch) Rx(roll). Default [0, 0, 0] (DVL aligned).
      dvl_to_body_rpy_deg: [0.0, 0.0, 0.0]
      # The attitude's stamps are late by this, s (-5..5): a ping stamped t takes the attitude
      # at t + offset (slerped between the messages around it). Default 0.
      time_offset_s: 0.0
      # A message whose rotation from the previous one implies a faster turn is refused as
      # jumping, deg/s (1..100000). Default 180.
      max_rate_dps: 180.0
    output:
      # geometry_msgs/TwistWithCovarianceStamped output topic. Default dvl/twist.
      twist_topic: dvl/twist
      # dvl_gapfill_msgs/GapFillStatus output topic, one message per input sample. Default dvl/gapfill_status.
      status_topic: dvl/gapfill_status
      # marine_acoustic_msgs/Dvl completed-beams output topic, one message per input sample (measured beams as
      # measured, filled and excluded ones the velocity's projection, per-beam variance; docs/node.md). Empty
      # switches it off. Default dvl/beams_completed.
      beams_topic: dvl/beams_completed
      # diagnostic_msgs/DiagnosticArray topic. Default /diagnostics.
      diagnostics_topic: /diagnostics
      # frame_id of the outputs; empty copies the input header's frame_id. Default "".
      frame_id: ""
      # Variance on the angular diagonal of the twist covariance, rad^2/s^2 (1..1e12): the
      # DVL measures no angular rate; disable angular in robot_localization's twist0_config. Default 1e6.
      angular_variance: 1000000.0
      qos:
        # Publication reliability: reliable (default) | best_effort.
        reliability: reliable
        # Publication keep-last depth, samples (1..1000). Default 10.
        depth: 10
    diagnostics:
      # Diagnostics period, s of header-stamp time (0.1..60). Default 1.
      period_s: 1.0
      # Median |error velocity| (4-beam samples), m/s, above which diagnostics warn "wrong preset?" (0..10). Default 0.2.
      max_error_velocity_mps: 0.2
    # Directory with lstm_<pattern>.safetensors models; `shipped` = the models shipped with
    # dvl_gapfill (share/dvl_gapfill/models of an installed package, from bin/ or lib/dvl_gapfill/,
    # models/ beside the binary, or the source tree's models/ for a binary built there);
    # `shipped/<bank>` = a bank shipped in a subfolder there (shipped/water_linked_a50: the
    # A50 preset's); empty = physics hold only. Default shipped.
    model_dir: shipped
    model:
      # Model forward pass: fused (default) | candle.
      backend: fused
    engine:
      # Fill method: model (default; corrects its model's base hold, plain or adaptive as the model
      # file says, and falls back to that hold; with self-scoring on it chooses per pattern among
      # the holds, the model and the state-space base) | hold | adaptive_hold (hold from the jitter-adaptive reference, no
      # learning) | average | virtual_beam | state_space (a random-walk Kalman filter of the
      # velocity, updated with every ping's accepted beams, whose solve and process noises are
      # learnt online from the DVL's own four-beam pings, about a minute of memory: docs/estimator.md).
      method: model
      # The DVL's nominal ping period, s (0.001..60). Default 1 (MissBeamNet, 1 Hz); 0.1 for a
      # 10 Hz DVL. The history keeps every ping as it comes (native rate); this is the time
      # unit of the hold's covariance growth, and a model must declare the same period within
      # +-50 % (checked when it loads, and at run time against the period measured from the
      # header stamps), else it is refused with one diagnostic: train for this DVL.
      sample_period_s: 1.0
      # Online self-scoring (method model only): on every 4-beam ping the hold, the adaptive
      # hold, the model and (1-2 beams) the state-space base are scored on shadow fills of every
      # partial pattern; per pattern the significant winner fills (until then the default choice:
      # the model where loaded, else the plain hold)
      # and the covariance is scaled so its running NEES stays at its dimension (the scale
      # widens within this time, shrinks only as fast as a 10x longer memory allows). Shadow
      # roll-outs (replayed outages of up to 16 s on full pings, the window fed by their own
      # fills, and the node's own outages scored on the full ping that ends them) scale the
      # covariance of sustained outages the same way, per age, and fill an
      # outage with the plain hold where they show the chosen method measurably worse than
      # it (per pattern and age; at 10 Hz that needs outages of the pattern about every 40 s,
      # or about 250 s or more here). This is
      # the forgetting time constant of those scores, s (0..86400; 0 = off). Default 60.
      self_score_tau_s: 60.0
      # Model passes per full ping the self-scoring may spend (0..64; 0 = no budget, the default):
      # half (rounded up) on shadow fills, half (at least one) on roll-outs, never more than the
      # per-second rotation (one of each per ping at 10 Hz, ten each at 1 Hz). A budget cuts the
      # cost of a 1 Hz DVL's full ping and slows each pattern's evidence by as much: the model's
      # scores then forget at the share of its shadows that still runs, so the method choice
      # switches later but still switches; the covariance factor pools the evidence of the
      # patterns with as many missing beams (docs/estimator.md; what a full ping costs:
      # docs/performance.md). GapFillStatus.score_evidence shows what the choice stands on.
      self_score_passes_per_ping: 0
      # Beam noise sigma when the message gives none, m/s. Default 0.01. With the online
      # self-scoring (method model) the covariance scales it by the running four-beam
      # residual of full pings (the velocity does not depend on it).
      beam_sigma_mps: 0.01
      # A beam with |value| above this is invalid, m/s. Default 20.
      max_beam_mps: 20.0
      # A completed velocity with norm above this is withheld, m/s. Default 20.
      max_speed_mps: 20.0
      # After this long with fewer than 3 beams no velocity is claimed, s. Default 30.
      max_outage_s: 30.0
      # Physics-hold sigma per open direction after one sample period, m/s (variance grows with age). Default 0.06.
      hold_sigma_mps: 0.06
      # Floor on the published sigma in every direction, m/s (0..10; 0 = none, the default). No
      # calibration factor can then make the node claim to know the velocity better than the
      # DVL measures it. Set per DVL: the A50 preset's cites its source.
      min_sigma_mps: 0.0
    fault:
      # Faulty-beam screening (docs/faults.md, "Faulty beams"). A measured beam that is
      # inconsistent with the others (four beams) or far outside the prediction (three beams)
      # is excluded: filled like a missing beam, GapFillStatus beam_source EXCLUDED, counted
      # per beam in /diagnostics. Default true; false uses every valid beam as measured.
      enabled: true
      # Four-beam gate on the least-squares residual, in beam sigmas (the message's sigma, else
      # engine.beam_sigma_mps; 0.5..100). Above it the ping is inconsistent and the beam whose
      # removal lands closest to the previous velocity is excluded. Default 3 (0.27 % false
      # alarms on Gaussian noise of that sigma).
      residual_gate_sigma: 3.0
      # The same gate for a four-beam ping the DVL itself flagged invalid (device_flag evidence
      # or trust), beam sigmas (0.5..100, at most residual_gate_sigma). Default 2.
      flagged_residual_gate_sigma: 2.0
      # Two-/three-beam gate on one beam's innovation against the previous velocity, in the
      # innovation's sigma (the innovation scale learnt on clean four-beam pings, the hold
      # sigma until learnt, times the periods since the last ping, plus the beam's; 0..100). 0 = off,
      # the default: at 6 the MissBeamNet test split's one-missing fills excluded good beams
      # of real manoeuvres. 5 catches spikes of centimetres per second on three-beam pings of a
      # smooth 10 Hz vehicle in the simulator (crates/core/tests/it/faults.rs).
      innovation_gate_sigma: 0.0
      # The DVL's own ping validity flag (dvl_msgs/DVL velocity_valid; the other inputs have
      # none): ignore | evidence (default: a flagged four-beam ping is gated at
      # flagged_residual_gate_sigma) | trust (as evidence, and every flagged four-beam ping
      # loses its worst beam).
      device_flag: evidence
      # The DVL's own velocity solution (dvl_msgs/DVL and marine_acoustic_msgs/Dvl velocity) as a
      # second prediction when naming the faulty beam of an inconsistent four-beam ping, with as
      # much weight as the previous velocity, less the further it strays from the node's
      # four-beam solve on clean pings; not used before 30 such pings (a driver that fills it
      # with zeros or in another frame strays by the velocity itself). Default true.
      device_velocity: true
      # Defer a suspect four-beam ping to the next ping, at most this long, s (0..10; 0 = off), and
      # name its faulty beam from both neighbours (crates/core/src/defer.rs): the prediction is
      # the interpolation between the previous velocity and the next ping's four-beam solve, and
      # the four-beam solve stays a candidate. On only when engine.sample_period_s is at most this.
      # Default 0.25: a 10 Hz DVL's suspect pings are published one period late
      # with their own stamp (robot_localization: smooth_lagged_data: true fuses them at it); a
      # 1 Hz DVL's never wait. What it changes at the A50's faulty pings: docs/evaluation.md,
      # "Faulty beams on the A50 recordings".
      lookahead_max_s: 0.25
      # The residual gate over which a ping is deferred, in beam sigmas (0.5..100, at most
      # residual_gate_sigma). Default 3, the one-sided gate. A deferred ping keeps its four-beam solve
      # among the candidates, but between two noisy neighbours a three-beam solve can still land
      # nearer: in the simulator a 2-sigma deferring gate lost clean pings' beams with the configured sigma
      # equal to the real one, none with it twice the real one (docs/journal.md, 2026-12-25).
      # Lower it only where engine.beam_sigma_mps (or the message's sigma) is well above the
      # DVL's real noise, as the A50 preset does (2; its source there).
      lookahead_gate_sigma: 3.0
    geometry:
      # Beam tilt from the DVL z axis, deg (1..89). Default 30 (Teledyne RDI Workhorse / MissBeamNet).
      tilt_deg: 30.0
      # Azimuth of beams 1..4 in the DVL x-y plane, deg from +x towards +y. Default [45, 135, 225, 315].
      azimuths_deg: [45.0, 135.0, 225.0, 315.0]
      # Sign of each beam: +1 = positive beam velocity means motion along the beam vector. Default [1, 1, 1, 1].
      signs: [1.0, 1.0, 1.0, 1.0]
    window:
      # History length (samples) the models read (1..64). Default 6.
      length: 6
      # A gap between samples longer than this clears the history, s. Default 3.
      max_gap_s: 3.0
