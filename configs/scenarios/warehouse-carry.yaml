# The warehouse with one MO to carry: namo-bench collect --drives loaded measures the loaded
# slowdown and the back-out's spread here (namo_bt/bench/collect_loaded.py). The MO is of the
# missions' kind (0.45 m, 40 kg) and loads at once, right in front of the robot's start.
name: warehouse-carry
world: warehouse
description: one MO on the open south floor, in front of the start; for the loaded-drive collect
time_limit: 300.0
prior: {alpha: 7.0, beta: 3.0}
start: {area: carry, theta_min: -0.05, theta_max: 0.05, clearance: 0.4}
goal: {area: G, clearance: 0.35, tolerance: 0.3}
mos:
  - {region: CARRY, marker_id: 9, size: 0.45, success_rate: 1.0, jitter_xy: 0.0, jitter_yaw: 0.0, mass: 40.0}
