# The Snapir AUV of the A-KIT and MissBeamNet data: Teledyne RDI Workhorse Navigator (1 Hz,
# Janus X, 30 deg beams) with depth and attitude from its iXblue Phins INS, as
# scripts/akit_to_bag.py writes them (docs/evaluation.md, "A-KIT: depth and attitude").
# Use: --params-file config/params.yaml --params-file config/presets/snapir_ins.yaml
#
# Geometry and rate: those of config/presets/teledyne_workhorse.yaml (read its comments:
# the MissBeamNet beam matrix, beam i at 45 + 90 (i-1) deg, the shipped models' geometry).
# Depth: sensor_msgs/FluidPressure on `pressure`, converted with the default depth.rho_kg_m3,
# depth.p_atm_pa and depth.gravity_mps2 (the converter writes 101325 + 1025 * 9.80665 * depth).
# Attitude: sensor_msgs/Imu orientation on `imu/data`, per REP-103/REP-145 (body FLU into world
# ENU). The DVL frame of these bags is the data's body frame, x forward, y right, z down
# (FRD): R_ned_frd * v_dvl matches the INS's NED velocity (the data's README; no fixed
# misalignment over 0.7 deg). attitude.dvl_to_body_rpy_deg is given in FRD axes (the node turns
# an FLU body into FRD itself), so it stays at its default [0, 0, 0].
# Time offsets: on the A-KIT data the INS stamps late (its row k+1 fits the DVL row k; the depth
# rate agrees best at about 2 s, the rate over the second before t + offset). That is a property
# of a data set, not of the vehicle: they stay at 0.0 here; `dvl_gapfill calibrate BAG --config
# THIS` fits them on your recording (or scripts/akit_eval.py --apply-offset, leave-one-out), and
# you set them with -p depth.time_offset_s:=... -p attitude.time_offset_s:=... A positive offset
# holds each ping until its aiding has come (latency = the offset).
/**:
  ros__parameters:
    input:
      type: dvl_gapfill_msgs/msg/DvlBeams
    geometry:
      tilt_deg: 30.0
      azimuths_deg: [45.0, 135.0, 225.0, 315.0]
      signs: [1.0, 1.0, 1.0, 1.0]
    engine:
      # MissBeamNet / A-KIT rate: 1 Hz
      sample_period_s: 1.0
    depth:
      source: fluid_pressure
      topic: pressure
      # INS depth stamp minus the DVL stamp of the same instant, s: fitted (see above). 0.0 here.
      time_offset_s: 0.0
    attitude:
      source: imu
      topic: imu/data
      # The Imu orientation's world frame: enu (REP-103), as scripts/akit_to_bag.py writes it.
      world_frame: enu
      # INS attitude stamp minus the DVL stamp of the same instant, s: fitted (see above). 0.0 here.
      time_offset_s: 0.0
