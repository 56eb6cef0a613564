"""One Dijkstra rooted at the goal answers many starts exactly like separate queries."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt import world as W
from namo_bt.planning.collision import polyline_free
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import routes_to


@pytest.fixture(scope="module")
def planner():
    grid = W.rasterise("warehouse").inflate(0.3)
    return GridPlanner(grid)


def test_routes_to_a_goal_match_separate_queries(planner):
    rng = np.random.default_rng(5)
    rows, cols = np.nonzero(~planner.grid.occupied)
    free = planner.grid.cell_to_world(rows, cols)
    goal = free[rng.integers(len(free))]
    routes = routes_to(planner, goal)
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
    assert routes_to(planner, inside_shelf) is None
    routes = routes_to(planner, (2.8, 2.0))
    assert routes.path_from(inside_shelf) is None
    assert routes.distance(inside_shelf) == float("inf")


def test_path_along_a_route_is_free_and_ends_beside_it(planner):
    goal, start = np.array([2.8, 2.0]), np.array([0.0, -2.5])
    routes = routes_to(planner, goal)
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


def _with_blocks(grid, rng, n):
    """``grid`` with ``n`` random discs (0.3-0.6 m) more occupied: fewer free cells."""
    occ = grid.occupied.copy()
    rr, cc = np.mgrid[0 : grid.shape[0], 0 : grid.shape[1]]
    for _ in range(n):
        r, c = rng.integers(grid.shape[0]), rng.integers(grid.shape[1])
        k = rng.uniform(0.3, 0.6) / grid.resolution
        occ |= (rr - r) ** 2 + (cc - c) ** 2 <= k * k
    return grid.with_occupied(occ)


@pytest.mark.parametrize("seed", range(4))
def test_shared_routes_answer_exactly_like_a_search_of_their_own_grid(planner, seed):
    rng = np.random.default_rng(seed)
    rows, cols = np.nonzero(~planner.grid.occupied)
    free = planner.grid.cell_to_world(rows, cols)
    goal = free[rng.integers(len(free))]
    base = routes_to(planner, goal)
    sub = GridPlanner(_with_blocks(planner.grid, rng, 4))
    own, shared = routes_to(sub, goal), routes_to(sub, goal, base=base)
    for start in free[rng.integers(len(free), size=15)]:
        assert shared.distance(start) == pytest.approx(own.distance(start), abs=1e-9)
        path = shared.path_from(start)
        if own.path_from(start) is None:
            assert path is None
            continue
        assert polyline_free(sub.grid, path.vertices)
        assert path.grid_length == pytest.approx(own.distance(start), abs=1e-9)


def test_shared_routes_search_only_when_the_base_route_is_blocked(planner):
    goal, start = np.array([2.8, 2.0]), np.array([0.0, -2.5])
    base = routes_to(planner, goal)
    route = base.cells_from(start)
    # a block far from the route: answered from base, no search
    occ = planner.grid.occupied.copy()
    rows, cols = np.nonzero(~occ)
    cells = planner.grid.cell_to_world(rows, cols)
    away = np.min(np.hypot(cells[:, None, 0] - route[None, ::5, 0], cells[:, None, 1] - route[None, ::5, 1]), axis=1)
    occ[rows[away > 1.5], cols[away > 1.5]] = True
    far = routes_to(GridPlanner(planner.grid.with_occupied(occ)), goal, base=base)
    occ = planner.grid.occupied.copy()
    assert far.path_from(start) is not None and not far.searched
    # a block on the route: the grid is searched, and the way goes round it
    r, c = planner.grid.world_to_cell(route[len(route) // 2])
    occ[int(r[0]) - 4 : int(r[0]) + 5, int(c[0]) - 4 : int(c[0]) + 5] = True
    blocked = GridPlanner(planner.grid.with_occupied(occ))
    shared = routes_to(blocked, goal, base=base)
    path = shared.path_from(start)
    assert shared.searched
    assert path is None or polyline_free(blocked.grid, path.vertices)
    assert shared.distance(start) == pytest.approx(routes_to(blocked, goal).distance(start), abs=1e-9)
