# The simulated robot's truth: what namo-sim makes the robot do that a real robot would show only
# when measured. Only the robot process reads this file (namo-sim --truth-config, default this
# one; namo-mission --truth-config hands a path to the robot process it starts and never opens
# it). The executive's spec is configs/robot.yaml; what it needs of these figures it gets on the
# wire (each pose and marker detection carries its covariance) or measures on the robot
# (namo-bench collect --drives loaded writes namo_bt/models/drive_model.json: the loaded slowdown
# and the back-out's spread, with their source). An import-linter contract keeps namo_bt from
# importing sim (pyproject.toml), so the executive cannot read this schema.
#
# Where the line is drawn: the error processes and their sizes, the drive's imperfection and the
# load's slip are here; the covariances the sensors state are the ones their noise really has
# (an honest sensor driver), so the camera and localiser noise models are stated from here too.
# The true load success rates and MO masses are the scenario's (configs/scenarios/*.yaml `mos`).
base:
  speed_scale_sigma: 0.06    # std of the per-drive ratio of true to commanded speed (0: exact drive)
  yaw_rate_bias_sigma: 0.02  # [rad/s] std of the per-drive yaw-rate bias while moving
  slip_per_kg: 0.004         # [1/kg] linear speed lost per kg carried (a 40 kg MO: 16% slower; turning is not slowed)
# The localiser's error drifts like AMCL's: correlated over seconds (tau 2.5 s), stationary
# sigma 2.5 cm per axis and 0.8 deg, so that its 95th percentile is about 6 cm and 1.6 deg, inside
# the 5-15 cm and 1-3 deg that laser Monte Carlo localisation gives on a warehouse floor without
# scan matching at taught-in spots (Rowekamper et al., IROS 2012). configs/robot-truth-ideal.yaml
# is the white-noise localiser and exact drive for tests that need them.
localisation:
  sigma_xy: 0.025            # [m] stationary, per axis
  sigma_theta: 0.014         # [rad] stationary
  correlation_time: 2.5      # [s] of the drifting error; 0: white noise (the ideal localiser)
  jitter_xy: 0.005           # [m] white noise on top of the drift
  jitter_theta: 0.002        # [rad]
lidar:
  sigma: 0.01                # [m] range noise
camera:                      # ArUco range and bearing noise, and the covariance each detection states
  sigma_range_base: 0.02     # [m]  sigma_d = base + per_m * d
  sigma_range_per_m: 0.01    # [m/m]
  sigma_bearing: 0.01745     # [rad] sigma_phi = 1 deg
