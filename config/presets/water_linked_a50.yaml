# Water Linked DVL A50, input from the Water Linked ROS 2 driver (dvl_msgs/msg/DVL,
# beams in DVLBeam[] with velocity/valid/id).
# Use: --params-file config/params.yaml --params-file config/presets/water_linked_a50.yaml
#
# Geometry: 4 transducers at 22.5 deg from the z axis, in the DVL body frame of the
# Water Linked docs (docs.waterlinked.com/dvl/axes): x forward (LED side on the A50),
# y right (starboard), z down towards the transducers. Beam i here is the message's
# transducer id i-1 (ids 0..3, placed by id, see crates/ros/src/pipeline/convert.rs).
# The values are FITTED, not taken from a drawing: each beam's velocity was regressed on
# the DVL's own `velocity` over the full pings of the three real A50 recordings in
# shared/data/waterlinked_a50 (circle, fast and slow rectangle; 299/361/407 pings).
# Fitted per recording: id 0 at azimuth 133.3..134.1 deg, id 1 at 223.3..224.0,
# id 2 at 314.2..319.9, id 3 at 44.2..46.0; tilt 22.0..24.6 deg (mean 22.6); every beam's
# vector has +z, so all signs +1 (positive beam velocity = DVL moving along the beam
# vector). The rounded values below were verified with shared/tools/a50_geometry_check.py
# (node velocity vs the DVL's own velocity on full pings): on all three recordings the same
# as with the unrounded fit, so rounding costs nothing (docs/evaluation.md, A50 section).
# The earlier [45, 135, 225, 315] (every beam 90 deg off) rotated the published velocity by 90 deg;
# the error velocity cannot see such a rotation, so re-fit if you change driver or mount.
# Water Linked DVLs ping several times a second (these recordings: 8-10 Hz); the engine
# keeps every ping in its history (native rate), so engine.sample_period_s is the DVL's
# period. Models: the bank in models/water_linked_a50 (model_dir shipped/water_linked_a50),
# trained with `dvl_gapfill train --bag` on the full pings of the same three recordings
# in this geometry at 0.1 s (models/water_linked_a50/REPORT.md; leave-one-recording-out
# scores in docs/training.md). Three recordings of one vehicle are little data: train a
# bank on your own recordings (docs/training.md) and point model_dir at it.
# engine.min_sigma_mps (the floor on every published sigma): 0.001 m/s. Source: the A50's own
# four-beam noise on the three shared recordings (2026-12-22): per-beam sigma 0.0025..0.0049 m/s
# (1.4826 x median |four-beam residual| / 0.6745), which puts the four-beam velocity's
# best-known (vertical) direction at 0.54 x that = 0.0013..0.0026 m/s on this 22.5 deg head;
# a fill cannot know a direction better than a measurement, and 0.001 stays under every
# measured ping so only overconfident fills are raised.
# fault.lookahead_gate_sigma 2 (default 3): a four-beam ping whose residual is over 2 beam
# sigmas is deferred to the next ping (fault.lookahead_max_s, default 0.25 s: one 0.1 s period)
# and its faulty beam named from both neighbours, the four-beam solve kept as a candidate
# (docs/faults.md, "Faulty beams"). Source: this preset leaves engine.beam_sigma_mps at
# its default 0.01 m/s, 2-4x the A50's own per-beam sigma above, so 2 configured sigmas are
# 4-8 of the DVL's. In the simulator, with the configured sigma twice the real one, the
# 2-sigma deferring gate lost no clean beams (crates/core/tests/it/faults.rs); with an honest sigma it
# lost some (docs/journal.md, 2026-12-25), hence the default 3. Chosen by looking at the
# faulty-beam tool's scores on the three shared recordings (a selection on them, not an
# independent score: docs/evaluation.md, "Faulty beams on the A50 recordings").
# If you set engine.beam_sigma_mps near the DVL's real noise, set this back to 3.
/**:
  ros__parameters:
    input:
      type: dvl_msgs/msg/DVL
      topic: dvl/data
    geometry:
      tilt_deg: 22.5
      azimuths_deg: [135.0, 225.0, 315.0, 45.0]
      signs: [1.0, 1.0, 1.0, 1.0]
    engine:
      sample_period_s: 0.1
      min_sigma_mps: 0.001
    fault:
      lookahead_gate_sigma: 2.0
    model_dir: shipped/water_linked_a50
