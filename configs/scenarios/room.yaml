# The room: one MO blocks the only way to the goal. Start and goal drawn per seed.
name: room
world: room
description: the only corridor to G is blocked by one MO
time_limit: 300.0          # [s] robot clock
prior: {alpha: 7.0, beta: 3.0}   # executive's Beta prior on the load success rate
start: {area: start, theta_min: 1.07, theta_max: 2.07, clearance: 0.45}
goal: {area: G, clearance: 0.35, tolerance: 0.3}
mos:
  # success_rate is the TRUE (hidden) load success rate
  - {region: MO, marker_id: 7, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
