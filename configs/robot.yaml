# The robot's spec: what the executive may know of its robot, the figures a datasheet, a
# drawing or a configuration would give. SI units, REP-103 frames (x forward, y left, z up).
#
# Where the line is drawn: a figure is spec when it is set or designed (geometry, limits,
# commanded speeds, how long an action is allowed to take, sensor rates, resolutions and mounts,
# the executive's own limits on the age of what it drives on, the link's grace). A figure is the
# simulator's truth (configs/robot-truth.yaml, read by namo-sim only) when a real robot would
# only show it by being measured: how far the localiser errs and how it drifts, the lidar's and
# the camera's noise, how a drive misses its commanded speed and heading, how much a load slows
# it. What the executive needs of those it gets on the wire (each pose and marker carries its
# covariance) or measures (namo-bench collect --drives loaded: namo_bt/models/drive_model.json).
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
localisation:                # its error, drift and covariance: configs/robot-truth.yaml
  rate: 20.0                 # [Hz] state/pose
lidar:
  rate: 10.0                 # [Hz]
  rays: 360
  range_min: 0.1             # [m]
  range_max: 10.0            # [m]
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
sensing:                     # the executive's limits on the age of what it drives on (robot clock)
  max_pose_age: 0.25         # [s] older state/pose: the robot stops and waits (5 poses at 20 Hz)
  max_scan_age: 0.5          # [s] older sensors/scan: the robot stops and waits (5 scans at 10 Hz)
  lost_after: 5.0            # [s] pose or scan this old: the mission fails, "sensing lost"
link:                        # the executive's link to the robot process (docs/operations.md "Network faults")
  grace: 3.0                 # [s] robot clock (wall clock in lockstep): an outage shorter than this pauses
                             # the mission and the robot keeps the lease; longer: exit 3, "link lost"
