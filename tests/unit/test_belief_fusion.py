"""A belief must not claim more than was seen: with a shared pose error, fusing many sightings
narrows only the camera's part (``estimators.yaml`` observation.shared_pose_error)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fixtures_world import corridor_grid
from namo_bt.transport import protocol as P
from namo_bt.config import load_estimator_config, load_robot_config
from namo_bt.estimators.observation import belief_ellipse
from namo_bt.knowledge import Knowledge

MO = np.array([3.0, 1.0])
SIGMA_POSE, SIGMA_THETA = 0.04, 0.02  # [m], [rad]: a drifting localiser's stationary error
SIGMA_RANGE, SIGMA_BEARING = 0.03, 0.0175  # [m], [rad]


def _coverage(shared: bool, trials: int = 300, sightings: int = 30) -> float:
    """Share of trials whose 95% belief region holds the true MO centre after ``sightings``
    sightings taken with one (drifting, here constant) pose error and fresh camera noise."""
    est = load_estimator_config()
    est = replace(est, observation=replace(est.observation, shared_pose_error=shared))
    rng = np.random.default_rng(7)
    cov_pose = np.diag([SIGMA_POSE ** 2, SIGMA_POSE ** 2, SIGMA_THETA ** 2])
    cov_meas = np.diag([SIGMA_RANGE ** 2, SIGMA_BEARING ** 2]).tolist()
    inside = 0
    for _ in range(trials):
        k = Knowledge(corridor_grid(6.0, 2.0), load_robot_config(), est, (7.0, 3.0))
        true_pose = np.array([1.0, 1.0, 0.0])
        error = rng.normal(0.0, 1.0, 3) * [SIGMA_POSE, SIGMA_POSE, SIGMA_THETA]
        believed = true_pose + error
        for s in range(sightings):
            d = MO - true_pose[:2]
            r = math.hypot(*d) + rng.normal(0.0, SIGMA_RANGE)
            b = math.atan2(d[1], d[0]) - true_pose[2] + rng.normal(0.0, SIGMA_BEARING)
            pose = P.Pose(0.1 * s, s, *believed, cov_pose.tolist())
            k.observe(pose, [P.Detection(1, r, b, cov_meas)], 0.1 * s)
        t = k.tracks[1]
        inside += bool(belief_ellipse(t.mean, t.cov, 0.95).contains(MO[None, :])[0])
    return inside / trials


def test_with_a_shared_pose_error_the_95_percent_region_holds_the_truth():
    assert _coverage(shared=True) >= 0.9


def test_independent_updates_count_the_shared_pose_error_again_and_claim_too_much():
    assert _coverage(shared=False) < 0.7
