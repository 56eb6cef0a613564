# The ideal robot's truth: white-noise localisation (a fresh error every message) and an exact
# drive. Everything not named here is as in robot-truth.yaml's defaults. For tests that need a
# clean robot: namo-sim --truth-config configs/robot-truth-ideal.yaml, or namo-mission
# --truth-config configs/robot-truth-ideal.yaml (handed to the robot process it starts).
base:
  speed_scale_sigma: 0.0
  yaw_rate_bias_sigma: 0.0
  slip_per_kg: 0.0
localisation:
  sigma_xy: 0.02
  sigma_theta: 0.01
  correlation_time: 0.0
  jitter_xy: 0.0
  jitter_theta: 0.0
