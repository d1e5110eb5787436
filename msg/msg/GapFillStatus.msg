# What dvl_gapfill did with one DVL sample.

# Where each beam's value came from.
uint8 SOURCE_MEASURED=0
uint8 SOURCE_FILLED=1
uint8 SOURCE_LOST=2
# Measured, but excluded as faulty (inconsistent with the other beams or the prediction) and filled instead.
uint8 SOURCE_EXCLUDED=3

# Overall state of the published velocity.
uint8 STATE_MEASURED=0
uint8 STATE_FILLED_MODEL=1
uint8 STATE_FILLED_HOLD=2
uint8 STATE_WITHHELD=3

# stamp: the DVL sample's stamp; frame_id: the DVL frame.
std_msgs/Header header

# Beam-loss pattern [-]: "full" (all 4 measured), "none" (no beam), or "m" + the missing beam numbers, e.g. "m12".
string pattern

# Per-beam source [-], one of the SOURCE_* constants.
uint8[4] beam_source

# What produced the velocity [-]: "measured", "model", "hold" (plain or adaptive), "average", "virtual_beam" (baselines) or "none".
string fill

# Identifier of the model used for the fill [-]; empty if no model was used.
string model_id

# Time since the last sample with >= 3 measured beams [s]; 0 when not in an outage.
float64 outage_age

# Error velocity of the 4-beam solution [m/s]; NaN when fewer than 4 beams were measured.
float64 error_velocity

# Overall state [-], one of the STATE_* constants.
uint8 state

# Why the velocity was withheld or a fallback was used [-]; empty if none.
string reason

# Why beams were excluded as faulty (see beam_source) [-]: empty if none; "residual" (the four-beam solve
# was inconsistent and this beam disagreed most with the prediction), "innovation" (the beam was far outside
# the prediction's bound) or "device_flag" (the DVL marked the ping invalid and fault.device_flag is "trust").
string exclusion

# Live self-scoring of this sample's pattern (default method "model" with self-scoring on; see docs/estimator.md).
# Method chosen for this pattern and outage age [-]: "model", "adaptive_hold", "hold" or "state_space"; empty with 0 or 4 measured beams, no velocity, or self-scoring off.
string method

# True while that choice is still the prior: too few full pings or no decisive difference yet [-].
bool method_is_prior

# True when the outage guard fills with the plain hold because roll-outs show the choice worse at this outage age [-].
bool outage_guard

# Factor applied to the fill's covariance in the open directions [-]: 1 = the trained calibration; NaN when method is empty.
float64 covariance_scale

# Effective number of full pings behind the choice [-]: its paired test against the other
# methods, counting only the pings both were scored on; 0 when method is empty.
float64 score_evidence

# Running RMS error of the chosen method's shadow fills on full pings [m/s]; NaN until scored.
float64 score_rms

# Running RMS error of the plain hold's shadow fills on the same pings [m/s]; NaN until scored.
float64 hold_rms

# Covariance of the completed beams [m^2/s^2], row-major 4 x 4, beam 1 first: the beams of
# output.beams_topic (measured beams as measured, filled and excluded ones the velocity's projection).
# Measured x measured is diagonal; every other entry is b_i' S b_j from the velocity covariance S, so the
# correlation between filled beams, and between filled and measured ones, is here (docs/node.md).
# All NaN when no velocity or no covariance is published.
float64[16] beam_covariance

# The depth-rate row's use in this fill [-]: "used" (conditioned on the depth rate), "not_needed" (three or
# four beams measured, or no velocity), "off" (depth.rate_row false), "no_depth" (no depth rate on the ping),
# "no_attitude" (no attitude on the ping), "not_learnt" (its noise not learnt yet), "uninformative" (it
# barely informs the open directions) or "gated" (its innovation too large); docs/node.md. "not_needed" when rejected.
string depth_row
