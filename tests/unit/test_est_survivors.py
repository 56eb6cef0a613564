"""Tests written from the mutation survivors of ``make mutants`` (docs/mutation.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.estimators import bypass
from namo_bt.estimators.observation import belief_ellipse


def test_batched_intervals_of_short_legs_are_not_clipped_up_to_one_second():
    model = bypass.AverageSpeedModel(speed=0.5)
    X = np.array([[0.2, 0.0, 0.0], [0.3, 0.0, 0.0]])  # 0.2 m and 0.3 m legs: 0.4 s and 0.6 s
    lo, hi = model.intervals(X)
    assert lo == pytest.approx([0.4, 0.6]) and hi == pytest.approx([0.4, 0.6])


def test_the_belief_ellipse_angle_is_in_minus_half_pi_to_half_pi():
    # whichever way the eigenvector points, the angle of the major axis comes out in (-pi/2, pi/2]
    for deg in range(-89, 91):
        a = math.radians(deg)
        r = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        e = belief_ellipse(np.zeros(2), r @ np.diag([0.04, 0.01]) @ r.T, 0.95)
        assert e.angle == pytest.approx(a, abs=1e-9), deg
