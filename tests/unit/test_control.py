"""Pure pursuit on a unicycle: arrival, limits, cross-track error, rotate-in-place at corners."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.control import FollowerParams, PurePursuit
from namo_bt.geometry import wrap_angle

PARAMS = FollowerParams()
DT = 0.05


def _drive(path, pose, params=PARAMS, max_steps=4000):
    """Integrate the unicycle exactly under the follower's commands; return the trace."""
    follower = PurePursuit(np.asarray(path, float), params)
    x, y, th = pose
    trace, cmds = [(x, y, th)], []
    for _ in range(max_steps):
        cmd = follower.command((x, y, th), DT)
        cmds.append((cmd.v, cmd.w))
        if cmd.arrived and abs(cmd.v) < 1e-9:
            return np.array(trace), np.array(cmds), True
        if abs(cmd.w) > 1e-9:
            r = cmd.v / cmd.w
            x += r * (math.sin(th + cmd.w * DT) - math.sin(th))
            y -= r * (math.cos(th + cmd.w * DT) - math.cos(th))
        else:
            x += cmd.v * DT * math.cos(th)
            y += cmd.v * DT * math.sin(th)
        th = wrap_angle(th + cmd.w * DT)
        trace.append((x, y, th))
    return np.array(trace), np.array(cmds), False


def _cross_track(trace, path):
    path = np.asarray(path, float)
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in pairwise(path)])
    d = np.hypot(trace[:, None, 0] - dense[None, :, 0], trace[:, None, 1] - dense[None, :, 1])
    return d.min(axis=1)


def test_straight_line_reaches_goal_at_the_speed_limit():
    trace, cmds, arrived = _drive([(0, 0), (5, 0)], (0, 0, 0))
    assert arrived
    assert np.hypot(*(trace[-1, :2] - (5, 0))) <= PARAMS.goal_tolerance
    assert cmds[:, 0].max() == pytest.approx(PARAMS.max_linear_speed)
    # 5 m at 0.5 m/s with 0.8 m/s^2 ramps: 10 s cruise + ramps of 0.625 s, about 10.6 s.
    assert 10.3 <= len(cmds) * DT <= 11.5


def test_l_corner_turns_in_place_and_stays_close_to_the_path():
    path = [(0, 0), (3, 0), (3, 3)]
    trace, cmds, arrived = _drive(path, (0, 0, 0))
    assert arrived
    assert _cross_track(trace, path).max() < 0.25
    spins = (np.abs(cmds[:, 0]) < 0.05) & (np.abs(cmds[:, 1]) > 0.5)
    assert spins.any(), "a 90 degree corner is taken by turning in place"


def test_starting_backwards_turns_round_first():
    trace, cmds, arrived = _drive([(0, 0), (2, 0)], (0, 0, math.pi))
    assert arrived
    assert trace[:, 0].min() > -0.1, "it does not drive away from the path first"


def test_commands_respect_speed_and_acceleration_limits():
    _, cmds, arrived = _drive([(0, 0), (2, 1), (2, 3), (-1, 3), (-1, 0)], (0, 0, 0.3))
    assert arrived
    assert np.all(cmds[:, 0] >= 0) and np.all(cmds[:, 0] <= PARAMS.max_linear_speed + 1e-12)
    assert np.all(np.abs(cmds[:, 1]) <= PARAMS.max_angular_speed + 1e-12)
    dv = np.abs(np.diff(np.vstack([[0, 0], cmds]), axis=0))
    assert dv[:, 0].max() <= PARAMS.max_linear_accel * DT + 1e-12
    assert dv[:, 1].max() <= PARAMS.max_angular_accel * DT + 1e-12


def test_single_waypoint_and_bad_paths():
    trace, _, arrived = _drive([(1.0, 0.0)], (0, 0, 0))
    assert arrived and np.hypot(*(trace[-1, :2] - (1, 0))) <= PARAMS.goal_tolerance
    with pytest.raises(ValueError, match="path"):
        PurePursuit(np.zeros((0, 2)), PARAMS)
    with pytest.raises(ValueError, match="path"):
        PurePursuit(np.array([[0, 0], [np.nan, 1]]), PARAMS)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4)), min_size=2, max_size=5),
       st.floats(-math.pi, math.pi))
def test_random_polylines_are_followed_to_the_end(points, heading):
    path = np.array([(0.0, 0.0)] + points)
    trace, _, arrived = _drive(path, (0.0, 0.0, heading), max_steps=6000)
    assert arrived
    assert np.hypot(*(trace[-1, :2] - path[-1])) <= PARAMS.goal_tolerance + 1e-9
