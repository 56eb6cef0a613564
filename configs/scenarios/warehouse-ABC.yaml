# Warehouse with MOs in regions A B C. Start on the south floor, goal in aisle 2-3.
name: warehouse-ABC
world: warehouse
description: "MOs at A, B, C (every south aisle entry near G blocked)"
time_limit: 300.0          # [s] robot clock
prior: {alpha: 7.0, beta: 3.0}   # executive's Beta prior on the load success rate
start: {area: south, theta_min: 1.07, theta_max: 2.07, clearance: 0.45}
goal: {area: G, clearance: 0.35, tolerance: 0.3}
mos:   # success_rate is the TRUE (hidden) load success rate
  - {region: A, marker_id: 1, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
  - {region: B, marker_id: 2, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
  - {region: C, marker_id: 3, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
