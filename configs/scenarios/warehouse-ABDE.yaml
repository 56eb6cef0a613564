# Warehouse with MOs in regions A B D E: every way to the goal is blocked (issue 12): the south
# mouths of aisles 1-2 and 2-3 (A, B), the west passage (D) and the north passage with aisle 3-4's
# north end (E). A bypass-only strategy cannot reach the goal; removing one MO can.
name: warehouse-ABDE
world: warehouse
description: MOs at A, B, D and E (every way to the goal blocked)
time_limit: 300.0          # [s] robot clock
prior: {alpha: 7.0, beta: 3.0}   # executive's Beta prior on the load success rate
start: {area: south, theta_min: 1.07, theta_max: 2.07, clearance: 0.45}
goal: {area: G, clearance: 0.35, tolerance: 0.3}
mos:   # success_rate is the TRUE (hidden) load success rate
  - {region: A, marker_id: 1, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
  - {region: B, marker_id: 2, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
  - {region: D, marker_id: 4, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
  - {region: E, marker_id: 5, size: 0.45, success_rate: 0.7, jitter_xy: 0.05, jitter_yaw: 0.15, mass: 40.0}
