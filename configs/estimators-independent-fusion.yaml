# estimators.yaml as before the drifting localiser: successive sightings of an MO fused as if
# their errors were independent (each Kalman update also narrows the robot's own pose error,
# which successive sightings share). Everything else as in the built-in defaults (the same as
# estimators.yaml). For the side-by-side belief coverage in docs/results.md:
#   namo-bench overall --strategies namounc --estimator-config configs/estimators-independent-fusion.yaml
observation:
  shared_pose_error: false
