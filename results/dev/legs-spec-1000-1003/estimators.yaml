# estimators.yaml with the legs measured by namo-bench legs on seeds [1000, 1003]
confidence: 0.95
max_attempts: 5
blockage:
  k: 3.0
  waypoint_spacing: 0.25
mo_size:
  mu: 0.45
  sigma: 0.05
prior:
  alpha: 7.0
  beta: 3.0
mission:
  time_limit: 300.0
  max_decisions: 20
observation:
  shared_pose_error: true
expected:
  approach:
    scale: 1.1517
    extra_sd: 0.3532
  carry:
    scale: 0.8981
    extra_sd: 0.0
  after:
    scale: 0.9298
    extra_sd: 0.0
  bypass:
    scale: 0.997
    extra_sd: 0.2601
lamb:
  xy_resolution: 0.1
  headings: 16
  vision_resolution: 0.2
  turn_cost: 0.01
  start_vision_radius: 1.0
  collision_slack: 0.05
  max_expansions: 150000
