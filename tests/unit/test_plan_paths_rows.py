"""Paths: the headings of a two-point polyline point along it (not zeros, which one point gets),
and a plan from a start and goal given as (1, 2) rows has (2,) end points and calls them
unsnapped."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner, headings, poses_from_points


def test_two_points_head_from_the_first_to_the_second():
    assert headings([[0.0, 0.0], [0.0, 1.0]]) == pytest.approx([math.pi / 2, math.pi / 2])
    assert headings([[1.0, 1.0], [0.0, 0.0]]) == pytest.approx([-3 * math.pi / 4] * 2)
    assert poses_from_points([[0.0, 0.0], [-1.0, 0.0]])[:, 2] == pytest.approx([math.pi, math.pi])
    assert headings([[2.0, 3.0]]).tolist() == [0.0]


def test_a_plan_between_points_given_as_rows_calls_them_unsnapped():
    planner = GridPlanner(OccupancyGrid(np.zeros((20, 30), bool), 0.1, (0.0, 0.0)))
    path = planner.plan(np.array([[0.55, 0.55]]), np.array([[2.55, 1.55]]))
    assert path.start.shape == (2,) and path.goal.shape == (2,)
    assert not path.start_snapped and not path.goal_snapped
    assert path.start.tolist() == [0.55, 0.55] and path.goal.tolist() == [2.55, 1.55]
