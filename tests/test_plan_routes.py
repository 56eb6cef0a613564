"""One Dijkstra rooted at the goal answers many starts exactly like separate queries."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt import world as W
from namo_bt.planning.grid import grid_from_map
from namo_bt.planning.paths import GridPlanner, polyline_free


@pytest.fixture(scope="module")
def planner():
    grid = grid_from_map(W.rasterise("warehouse")).inflate(0.3)
    return GridPlanner(grid)


def test_routes_to_a_goal_match_separate_queries(planner):
    rng = np.random.default_rng(5)
    rows, cols = np.nonzero(~planner.grid.occupied)
    free = planner.grid.cell_to_world(rows, cols)
    goal = free[rng.integers(len(free))]
    routes = planner.routes_to(goal)
    for start in free[rng.integers(len(free), size=12)]:
        single = planner.plan(start, goal)
        many = routes.path_from(start)
        if single is None:
            assert many is None
            continue
        assert many.grid_length == pytest.approx(single.grid_length, abs=1e-9)
        assert routes.distance(start) == pytest.approx(single.grid_length, abs=1e-9)
        assert np.allclose(many.vertices[0], start) and np.allclose(many.vertices[-1], goal)
        assert polyline_free(planner.grid, many.vertices)


def test_unreachable_and_occupied_goals(planner):
    inside_shelf = (0.0, 2.0)  # the middle of shelf 1
    assert planner.routes_to(inside_shelf) is None
    routes = planner.routes_to((2.8, 2.0))
    assert routes.path_from(inside_shelf) is None
    assert routes.distance(inside_shelf) == float("inf")


def test_path_along_a_route_is_free_and_ends_beside_it(planner):
    goal, start = np.array([2.8, 2.0]), np.array([0.0, -2.5])
    routes = planner.routes_to(goal)
    route = routes.cells_from(start)
    beside = route[len(route) // 2] + np.array([0.03, 0.02])
    part = routes.path_along(start, route, beside)
    assert np.allclose(part.vertices[0], start) and np.allclose(part.vertices[-1], beside)
    assert polyline_free(planner.grid, part.vertices)
    direct = planner.plan(start, beside)
    assert part.length == pytest.approx(direct.length, abs=0.1)


def test_the_removal_lower_bound_never_exceeds_the_way_the_removal_opens():
    from namo_bt.bench.perf_decision import blockage_world

    k, pose, goal, _ = blockage_world(seen=("A", "B", "C"))
    here = np.array(pose[:2])
    to_goal = k.static_routes_to(goal)
    for track in k.obstacles():
        opened = GridPlanner(k.planning_grid(exclude=[track.marker_id])).plan(here, goal)
        bound = k.removal_lower_bound(track, here, to_goal)
        assert opened is None or bound <= opened.grid_length + 1e-9
