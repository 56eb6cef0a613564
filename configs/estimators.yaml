# NAMOUnc parameters (paper section 4).
confidence: 0.95             # T_conf
max_attempts: 5              # M: load attempts before giving up and bypassing
blockage:
  k: 3.0                     # K, obstacle appearance parameter in p(pt_i) = W_i K / A (see docs/results.md)
  waypoint_spacing: 0.25     # [m] fixed, so that p(b|T) does not depend on the planner's sampling
mo_size:                     # MO diameter l_MO ~ N(mu, sigma)
  mu: 0.45                   # [m]
  sigma: 0.05                # [m]
prior:                       # Beta(alpha, beta) counts of load outcomes from prior trials
  alpha: 7.0
  beta: 3.0
mission:
  time_limit: 300.0          # [s] robot clock
  max_decisions: 20
observation:
  shared_pose_error: true    # with a drifting localiser: the pose error of successive sightings is one
expected:                    # strategy namounc_expected only: its legs as this robot drives them, fitted by
                             # `namo-bench legs --from results/dev/calibration-expected-spec` on dev seeds 1000-1003
                             # (actual = scale x GLR mean, GLR sigma scaled plus extra_sd [s]); docs/results.md
  approach: {scale: 1.1517, extra_sd: 0.3532}
  carry: {scale: 0.8981, extra_sd: 0.0}
  after: {scale: 0.9298, extra_sd: 0.0}
  bypass: {scale: 0.997, extra_sd: 0.2601}
lamb:                        # strategy lamb only (Muguira-Iturralde et al. 2023), values of the authors' code
                             # (aidan-curtis/movo_manipulation planners/lamb.py, environments/environment.py)
  xy_resolution: 0.1         # [m] lattice step; the code's GRID_RESOLUTION is 0.2 (0.1 here: this robot's band in a
                             # 0.9 m corridor is 0.1-0.2 m wide, which a 0.2 m lattice can miss)
  headings: 16               # pi/8, as the code's lattice
  vision_resolution: 0.2     # [m] visibility cell: the code's voxel (GRID_RESOLUTION)
  turn_cost: 0.01            # [m/rad] the code's distance(): R = 0.01 per rad of turn
  start_vision_radius: 1.0   # [m] seen around the start: the code's get_circular_vision(radius=1)
  collision_slack: 0.05      # [m] ours: lattice points may lie this far inside the planner's 0.1 m margin
  max_expansions: 150000     # ours: a search gives up after this many expansions (the code has no bound)
