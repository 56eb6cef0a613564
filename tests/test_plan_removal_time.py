"""Removal time T_MO: the sum of its parts' intervals (navigation legs, load, unload)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.config import load_robot_config
from namo_bt.estimators.bypass import AverageSpeedModel, trajectory_features
from namo_bt.estimators.interval import Interval
from namo_bt.planning.grid import OccupancyGrid, grid_from_map
from namo_bt.planning.paths import plan_path, poses_from_points
from namo_bt.planning.removal_time import (
    approach_point,
    drop_standpoint,
    leg_interval,
    plan_removal,
    removal_time,
)
from namo_bt.planning.stock import StockPose, find_stock_pose


class LinearModel:
    """T = 2 F_l + 3 F_s + 1 [s], sigma = 0.1 F_l + 0.2 [s]."""

    def predict(self, X):
        X = np.asarray(X, float).reshape(-1, 3)
        return 2.0 * X[:, 0] + 3.0 * X[:, 1] + 1.0, 0.1 * X[:, 0] + 0.2


def _leg(points):
    return poses_from_points(np.asarray(points, float))


def _by_hand(poses):
    f = trajectory_features(poses)
    m, s = 2 * f[0] + 3 * f[1] + 1.0, 0.1 * f[0] + 0.2
    return max(m - 2 * s, 0.0), m + 2 * s


def test_removal_time_is_sum_of_parts():
    legs = [_leg([[0, 0], [1, 0], [1, 2]]), _leg([[1, 2], [4, 2]]), _leg([[4, 2], [4, 0], [0, 0]])]
    t = removal_time(legs, LinearModel(), load_duration=4.0, unload_duration=3.0)
    parts = [_by_hand(p) for p in legs]
    assert t.lo == pytest.approx(sum(p[0] for p in parts) + 7.0)
    assert t.hi == pytest.approx(sum(p[1] for p in parts) + 7.0)
    assert isinstance(t, Interval)
    # each leg alone
    for leg, (lo, hi) in zip(legs, parts):
        i = leg_interval(leg, LinearModel())
        assert (i.lo, i.hi) == pytest.approx((lo, hi))


def test_no_path_is_infeasible_and_no_motion_is_zero():
    legs = [_leg([[0, 0], [1, 0]]), None, _leg([[1, 0], [0, 0]])]
    t = removal_time(legs, LinearModel(), 4.0, 3.0)
    assert math.isinf(t.lo) and math.isinf(t.hi)
    z = leg_interval(_leg([[2, 2]]), LinearModel())
    assert (z.lo, z.hi) == (0.0, 0.0)
    only = removal_time([_leg([[2, 2]])], LinearModel(), 4.0, 3.0)
    assert (only.lo, only.hi) == (7.0, 7.0)


def test_low_end_clipped_at_zero():
    class Wide:
        def predict(self, X):
            return np.array([1.0]), np.array([5.0])

    i = leg_interval(_leg([[0, 0], [1, 0]]), Wide())
    assert i.lo == 0.0 and i.hi == pytest.approx(11.0)


def test_approach_and_standpoint_geometry():
    a = approach_point([1.0, 1.0], [4.0, 5.0], 0.5)
    assert np.allclose(a, [1.3, 1.4])
    s = drop_standpoint(StockPose(2.0, 0.0, math.pi / 2, 1.0, 1.0, 2.0, 1.0), 0.6)
    assert np.allclose(s, [2.0, -0.6])


def test_plan_removal_in_the_room():
    world = pytest.importorskip("namo_bt.world")
    base = load_robot_config().base
    w = world.load_world("room")
    static = grid_from_map(world.rasterise(w, 0.05))
    grid = static.inflate(base.radius)
    r = w.region("MO")
    mo = np.array([r.x, r.y])
    robot = np.array([1.8, 2.6])
    approach = approach_point(mo, robot, 0.65)
    goal = (4.45, 0.8)
    ahead = plan_path(grid, approach, goal)
    stock = find_stock_pose(grid, static, mo, approach, ahead.waypoints, 0.25, base.radius)
    model = AverageSpeedModel(speed=0.4)
    plan = plan_removal(grid, robot, approach, stock, approach, model,
                        base.load_duration, base.unload_duration, standoff=0.65)
    assert plan.feasible
    legs = [plan.to_mo, plan.carry, plan.back]
    assert all(leg is not None for leg in legs)
    expect = base.load_duration + base.unload_duration + sum(trajectory_features(leg.poses)[0] / 0.4 for leg in legs)
    assert plan.interval.lo == pytest.approx(expect) and plan.interval.hi == pytest.approx(expect)
    # the legs join up: robot -> approach -> stand point -> back to the approach
    assert np.allclose(plan.to_mo.goal, approach, atol=0.3) and np.allclose(plan.back.start, plan.carry.goal)
    # no stock region: infeasible
    none = plan_removal(grid, robot, approach, None, approach, model, 4.0, 3.0, standoff=0.65)
    assert not none.feasible and math.isinf(none.interval.hi)


def test_plan_removal_unreachable_mo():
    occ = np.zeros((60, 100), bool)
    occ[:, 48:52] = True
    grid = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    stock = StockPose(4.0, 2.0, 0.0, 1.0, 1.0, 2.0, 1.0)
    plan = plan_removal(grid, (0.5, 1.5), (4.0, 1.5), stock, (0.5, 1.5), LinearModel(), 4.0, 3.0, 0.6)
    assert not plan.feasible and plan.to_mo is None


def test_durations_default_to_robot_config():
    base = load_robot_config().base
    legs = [_leg([[0, 0], [1, 0]])]
    t = removal_time(legs, LinearModel())
    lo, hi = _by_hand(legs[0])
    assert t.lo == pytest.approx(lo + base.load_duration + base.unload_duration)
    assert t.hi == pytest.approx(hi + base.load_duration + base.unload_duration)
