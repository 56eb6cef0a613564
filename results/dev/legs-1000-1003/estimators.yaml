# estimators.yaml with the legs measured by namo-bench legs on seeds [1000, 1003]
confidence: 0.95
max_attempts: 5
blockage:
  k: 3.0
  waypoint_spacing: 0.25
mo_size:
  mu: 0.45
  sigma: 0.05
mo_mass: 40.0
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
    scale: 1.1674
    extra_sd: 0.115
  carry:
    scale: 0.8256
    extra_sd: 0.0
  after:
    scale: 0.9275
    extra_sd: 0.0
  bypass:
    scale: 0.997
    extra_sd: 0.2601
