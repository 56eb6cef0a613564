# The robot: geometry, limits and sensors. SI units, REP-103 frames (x forward, y left, z up).
base:
  radius: 0.30               # [m] footprint radius (Jackal-like)
  max_linear_speed: 0.5      # [m/s]
  max_angular_speed: 1.2     # [rad/s]
  max_linear_accel: 0.8      # [m/s^2]
  max_angular_accel: 2.5     # [rad/s^2]
  max_push_force: 200.0      # [N] bound on the force moving the base (it cannot push through walls)
  lift_travel: 0.25          # [m] prismatic lift stroke
  load_reach: 0.9            # [m] max robot-centre to MO-centre distance for a load
  load_bearing_tolerance: 0.5  # [rad] the MO must be within this bearing of the robot's heading
  load_duration: 4.0         # [s] one load attempt
  unload_duration: 3.0       # [s]
  inflation_margin: 0.10     # [m] clearance the planner keeps beyond the footprint: the localiser's p95
                             # error (6 cm) plus the follower's tracking error; the bypass-time model's
                             # training paths were planned with it too (namo-bench collect)
  carry_offset: -0.08        # [m] a carried MO sits on the lift above the base, its centre this far along x
  reverse_speed: 0.2         # [m/s] backing out with a loaded MO
  stuck_time: 15.0           # [s] robot time without 5 cm (or 0.05 rad turning in place) of progress before a drive gives up
  speed_scale_sigma: 0.06    # std of the per-drive ratio of true to commanded speed (0: exact drive)
  yaw_rate_bias_sigma: 0.02  # [rad/s] std of the per-drive yaw-rate bias while moving
  slip_per_kg: 0.004         # [1/kg] speed lost per kg carried (a 40 kg MO: 16% slower)
# The localiser's error drifts like AMCL's: correlated over seconds (tau 2.5 s), stationary
# sigma 2.5 cm per axis and 0.8 deg, so that its 95th percentile is about 6 cm and 1.6 deg, inside
# the 5-15 cm and 1-3 deg that laser Monte Carlo localisation gives on a warehouse floor without
# scan matching at taught-in spots (Rowekamper et al., IROS 2012). configs/robot-ideal.yaml is the
# white-noise localiser and exact drive for tests that need them.
localisation:
  rate: 20.0                 # [Hz] state/pose
  sigma_xy: 0.025            # [m] stationary, per axis
  sigma_theta: 0.014         # [rad] stationary
  correlation_time: 2.5      # [s] of the drifting error; 0: white noise (the ideal localiser)
  jitter_xy: 0.005           # [m] white noise on top of the drift
  jitter_theta: 0.002        # [rad]
lidar:
  rate: 10.0                 # [Hz]
  rays: 360
  range_min: 0.1             # [m]
  range_max: 10.0            # [m]
  sigma: 0.01                # [m]
  height: 0.2                # [m] scan plane above the floor
camera:
  rate: 5.0                  # [Hz]
  width: 320                 # [px]
  height: 240                # [px]
  horizontal_fov: 1.2        # [rad] (about 69 deg)
  range_max: 6.0             # [m]
  mount_height: 0.4          # [m]
  mount_x: 0.31              # [m] optical centre ahead of the base centre (base_link x)
  pitch: 0.25                # [rad] optical axis tilted down (sees a 0.45 m MO face whole from 1 m)
  image_rate: 1.0            # [Hz] full JPEG frames on sensors/image, only with namo-sim --images
  sigma_range_base: 0.02     # [m]  sigma_d = base + per_m * d
  sigma_range_per_m: 0.01    # [m/m]
  sigma_bearing: 0.01745     # [rad] sigma_phi = 1 deg
sensing:                     # the executive's limits on the age of what it drives on (robot clock)
  max_pose_age: 0.25         # [s] older state/pose: the robot stops and waits (5 poses at 20 Hz)
  max_scan_age: 0.5          # [s] older sensors/scan: the robot stops and waits (5 scans at 10 Hz)
  lost_after: 5.0            # [s] pose or scan this old: the mission fails, "sensing lost"
link:                        # the executive's link to the robot process (docs/operations.md "Network faults")
  grace: 3.0                 # [s] robot clock (wall clock in lockstep): an outage shorter than this pauses
                             # the mission and the robot keeps the lease; longer: exit 3, "link lost"
