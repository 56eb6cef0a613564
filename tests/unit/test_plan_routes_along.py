"""Routes: the remembering copy answers exactly as the routes it copies (goal, snapped goal,
paths); a path along a route says whether it reached the point asked for (its start is never
snapped, its goal is only when the last step is blocked), follows the route round a corner,
and does not step off the route's first point through a wall."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.collision import polyline_free
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import routes_to

RES = 0.1  # [m]


def _planner(occ: np.ndarray) -> GridPlanner:
    return GridPlanner(OccupancyGrid(occ, RES, (0.0, 0.0)))


def test_the_remembering_copy_answers_as_the_routes_it_copies():
    occ = np.zeros((20, 30), bool)
    occ[0:12, 15] = True
    occ[3, 25] = True  # the goal asked for is in a wall: snapped
    routes = routes_to(_planner(occ), (2.55, 0.35), remember=False)
    copy = routes.remembering()
    for start in [(0.55, 0.55), (0.35, 1.75), (2.95, 1.95)]:
        a, b = routes.route(start), copy.route(start)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]
        assert np.array_equal(b[3], routes.goal) and not np.array_equal(b[3], [2.55, 0.35])
        pa, pb = routes.path_from(start), copy.path_from(start)
        assert pb.goal_snapped and pa.goal_snapped
        assert np.array_equal(pa.vertices, pb.vertices) and np.array_equal(pa.goal, pb.goal)
    assert copy.route((0.55, 0.55))[1] is copy.route((0.55, 0.55))[1]  # kept: the same array


def test_a_path_along_a_route_says_whether_it_reached_the_point_asked_for():
    occ = np.zeros((20, 30), bool)
    occ[7, :] = True  # a wall along y 0.7 .. 0.8, above the route along row 5
    routes = routes_to(_planner(occ), (2.55, 0.55))
    start = np.array([0.55, 0.55])
    route = routes.cells_from(start)
    beside = routes.path_along(start, route, (1.05, 0.62))
    assert not beside.start_snapped and not beside.goal_snapped  # ends where asked
    walled = routes.path_along(start, route, (1.05, 0.85))
    assert not walled.start_snapped and walled.goal_snapped  # moved to the route point (1.05, 0.55)
    # nearest to the route's first point, across the wall: it stays on its side
    first = routes.path_along(start, route, (0.55, 0.85))
    assert first.goal.tolist() == pytest.approx([0.55, 0.55]) and first.goal_snapped


def test_a_path_along_a_route_follows_it_round_a_corner():
    occ = np.ones((30, 30), bool)
    occ[2:6, 2:26] = False  # an L: along y 0.2 .. 0.6, then up x 2.2 .. 2.6
    occ[2:28, 22:26] = False
    p = _planner(occ)
    routes = routes_to(p, (2.45, 2.65))
    start = np.array([0.45, 0.45])
    route = routes.cells_from(start)
    path = routes.path_along(start, route, (2.45, 2.05))
    assert polyline_free(p.grid, path.vertices)
    assert path.vertices[-1].tolist() == pytest.approx([2.45, 2.05])
    # no longer than along the corridors with a corner cut: 2.0 m east, then 1.6 m north
    assert 2.0 + 1.6 - 0.5 < path.length < 2.0 + 1.6

