"""Routes to one goal on small hand-made grids: the cost field is the octile distance, starts
and goals are snapped as the planner snaps them, walled-off cells have no route, traced routes
are kept per start cell, a path along a route ends beside it only over a free step, and shared
routes fall back to a search of their own grid exactly when the emptier grid's answer cannot
hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner, path_length
from namo_bt.planning.routes import SharedRoutes, routes_to

RES = 0.1  # [m]


def _planner(occ: np.ndarray) -> GridPlanner:
    return GridPlanner(OccupancyGrid(occ, RES, (0.0, 0.0)))


def _open(rows: int = 20, cols: int = 30) -> np.ndarray:
    return np.zeros((rows, cols), bool)


def _octile(dr, dc):
    dr, dc = np.abs(dr), np.abs(dc)
    return np.maximum(dr, dc) - np.minimum(dr, dc) + math.sqrt(2) * np.minimum(dr, dc)


def test_the_cost_to_the_goal_is_the_octile_distance_on_an_open_grid():
    p = _planner(_open())
    routes = routes_to(p, (1.05, 0.75))  # the centre of cell (7, 10)
    rr, cc = np.mgrid[0:20, 0:30]
    assert np.allclose(routes.cum, _octile(rr - 7, cc - 10))
    assert routes.cum[7, 10] == 0.0
    # distance [m] is the cost [cells] times the resolution, from the point's own cell
    assert routes.distance((1.55, 0.75)) == pytest.approx(5 * RES)
    assert routes.distance((1.32, 1.08)) == pytest.approx(_octile(3, 3) * RES)
    assert routes.goal.tolist() == [1.05, 0.75]


def test_cells_walled_off_from_the_goal_have_no_route():
    occ = _open()
    occ[0:6, 5] = True
    occ[5, 0:6] = True  # a closed pocket: rows 0..4, columns 0..4
    p = _planner(occ)
    routes = routes_to(p, (2.55, 1.55))
    pocket = (0.25, 0.25)
    assert np.isinf(routes.cum[0:5, 0:5]).all() and np.isfinite(routes.cum[10, 10])
    assert routes.route(pocket) is None
    assert routes.path_from(pocket) is None
    assert routes.cells_from(pocket) is None
    assert routes.distance(pocket) == math.inf


def test_a_start_in_a_wall_is_snapped_to_the_nearest_free_cell_and_the_path_says_so():
    occ = _open()
    occ[0:15, 15] = True  # a wall at x 1.5 .. 1.6 with a gap at y >= 1.5
    p = _planner(occ)
    routes = routes_to(p, (2.55, 0.55))
    s, cells, length, goal = routes.route((1.52, 0.55))
    assert s.tolist() == pytest.approx([1.45, 0.55])  # column 14's centre, 7 cm away
    assert tuple(cells[0]) == (5, 14) and tuple(cells[-1]) == (5, 25)  # start cell to goal cell
    assert goal.tolist() == [2.55, 0.55]
    assert length == pytest.approx(routes.cum[5, 14])
    path = routes.path_from((1.52, 0.55))
    assert path.start_snapped and not path.goal_snapped
    assert path.vertices[0].tolist() == pytest.approx([1.45, 0.55])
    assert path.vertices[-1].tolist() == pytest.approx([2.55, 0.55])
    # the way goes round the wall's end: longer than straight across
    assert path.grid_length == pytest.approx(routes.cum[5, 14] * RES) and path.grid_length > 1.5
    # a start deeper in an obstacle than the snap radius (0.3 m) has no route
    occ2 = _open()
    occ2[:, 10:20] = True
    occ2[:, 0:2] = True
    routes2 = routes_to(_planner(occ2), (2.55, 0.55))
    assert routes2.route((1.5, 0.55)) is None and routes2.path_from((1.5, 0.55)) is None
    assert routes2.distance((1.5, 0.55)) == math.inf
    assert routes2.distance((1.02, 0.55)) == pytest.approx(routes2.cum[5, 9] * RES)  # snapped west


def test_a_goal_in_a_wall_is_snapped_and_the_path_says_so():
    occ = _open()
    occ[:, 20] = True
    p = _planner(occ)
    routes = routes_to(p, (2.03, 0.55))  # in the wall, 8 cm from column 19's centre
    assert routes.goal.tolist() == pytest.approx([1.95, 0.55])
    path = routes.path_from((0.55, 0.55))
    assert path.goal_snapped and not path.start_snapped
    assert path.goal.tolist() == pytest.approx([1.95, 0.55])
    assert path.vertices[-1].tolist() == pytest.approx([1.95, 0.55])
    assert path.grid_length == pytest.approx(14 * RES)
    # a goal deeper in an obstacle than the snap radius: no routes at all
    wide = _open()
    wide[:, 10:20] = True
    assert routes_to(_planner(wide), (1.5, 0.55)) is None


def test_traced_routes_are_kept_per_start_cell_unless_told_not_to():
    p = _planner(_open())
    kept = routes_to(p, (2.55, 1.55))
    a = kept.route((0.52, 0.51))[1]
    assert kept.route((0.58, 0.57))[1] is a  # the same cell: the same trace
    assert kept.route((0.65, 0.55))[1] is not a  # another cell: traced anew
    fresh = routes_to(p, (2.55, 1.55), remember=False)
    b, c = fresh.route((0.52, 0.51))[1], fresh.route((0.52, 0.51))[1]
    assert b is not c and np.array_equal(b, c) and np.array_equal(b, a)


def test_cells_from_is_the_raw_route_as_cell_centres():
    p = _planner(_open())
    routes = routes_to(p, (2.55, 0.55))
    centres = routes.cells_from((0.51, 0.58))
    assert centres.shape == (21, 2)  # the 21 cells of row 5 from column 5 to 25
    assert np.allclose(centres[:, 1], 0.55) and np.allclose(centres[:, 0], 0.55 + RES * np.arange(21))


def test_a_path_along_a_route_ends_beside_it_only_over_a_free_step():
    occ = _open()
    occ[7, :] = True  # a wall along y 0.7 .. 0.8, above the route along row 5
    p = _planner(occ)
    routes = routes_to(p, (2.55, 0.55))
    start = np.array([0.55, 0.55])
    route = routes.cells_from(start)
    # beside the route on its side of the wall: ends there
    free_side = routes.path_along(start, route, (1.05, 0.62))
    assert free_side.vertices[0].tolist() == pytest.approx([0.55, 0.55])
    assert free_side.vertices[-1].tolist() == pytest.approx([1.05, 0.62])
    assert free_side.grid_length == pytest.approx(path_length(route[:6]))  # along the route to (1.05, 0.55)
    assert free_side.grid_length == pytest.approx(0.5)
    # beyond the wall: the step there is blocked, so it ends at the route point nearest it
    walled = routes.path_along(start, route, (1.05, 0.85))
    assert walled.vertices[-1].tolist() == pytest.approx([1.05, 0.55])
    assert walled.goal.tolist() == pytest.approx([1.05, 0.55])


def test_shared_routes_need_the_same_geometry():
    p = _planner(_open())
    base = routes_to(p, (2.55, 0.55))
    for other in (OccupancyGrid(_open(), RES, (0.1, 0.0)), OccupancyGrid(_open(19, 30), RES, (0.0, 0.0)),
                  OccupancyGrid(_open(20, 29), RES, (0.0, 0.0))):
        with pytest.raises(ValueError, match="^base routes must be on a grid of the same geometry$"):
            routes_to(GridPlanner(other), (2.55, 0.55), base=base)


def test_shared_routes_answer_from_the_emptier_grid_while_its_route_is_free():
    p = _planner(_open())
    base = routes_to(p, (2.55, 0.55))
    occ = _open()
    occ[15:, :] = True  # blocked far from the route along row 5
    shared = routes_to(_planner(occ), (2.55, 0.55), base=base)
    assert isinstance(shared, SharedRoutes)
    s, cells, length, goal = shared.route((0.55, 0.55))
    assert not shared.searched
    assert np.array_equal(cells, base.route((0.55, 0.55))[1]) and length == pytest.approx(20.0)
    assert goal is base.goal
    assert shared.distance((0.55, 0.55)) == pytest.approx(2.0) and not shared.searched
    assert shared.route((0.55, 1.65)) is not None  # snapped out of the block, still from base
    assert not shared.searched
    # a start in the block deeper than the snap radius has no route, and needs no search
    assert shared.route((0.55, 1.95)) is None and not shared.searched
    assert shared.distance((0.55, 1.95)) == math.inf


def test_shared_routes_search_their_grid_once_a_route_is_blocked_there():
    p = _planner(_open())
    base = routes_to(p, (2.55, 0.55))
    occ = _open()
    occ[0:12, 15] = True  # a wall across the straight route
    sub = _planner(occ)
    shared, own = routes_to(sub, (2.55, 0.55), base=base), routes_to(sub, (2.55, 0.55))
    assert shared.distance((0.55, 0.55)) == pytest.approx(own.distance((0.55, 0.55)))
    assert shared.searched and shared.distance((0.55, 0.55)) > 2.0 + 1e-9
    path = shared.path_from((0.55, 0.55))
    assert path.grid_length == pytest.approx(own.path_from((0.55, 0.55)).grid_length)
    assert np.array_equal(shared.cum, own.cum)


def test_shared_routes_search_when_the_goal_is_blocked_on_their_grid():
    p = _planner(_open())
    base = routes_to(p, (2.55, 0.55))
    occ = _open()
    occ[5, 25] = True  # the goal's own cell
    sub = _planner(occ)
    shared, own = routes_to(sub, (2.55, 0.55), base=base), routes_to(sub, (2.55, 0.55))
    found = shared.route((0.55, 0.55))
    assert not sub.grid.occupied[found[1][:, 0], found[1][:, 1]].any()
    assert shared.searched
    assert shared.distance((0.55, 0.55)) == pytest.approx(own.distance((0.55, 0.55)))


def test_shared_cum_is_the_search_of_their_own_grid():
    p = _planner(_open())
    base = routes_to(p, (1.55, 0.55))
    occ = _open()
    occ[3:8, 10] = True
    sub = _planner(occ)
    shared = routes_to(sub, (1.55, 0.55), base=base)
    assert not shared.searched
    assert np.array_equal(shared.cum, routes_to(sub, (1.55, 0.55)).cum) and shared.searched
    # the goal buried on their grid beyond the snap radius: nothing reaches it
    buried = _open()
    buried[:, 10:22] = True
    none = routes_to(_planner(buried), (1.55, 0.55), base=base)
    assert np.isinf(none.cum).all() and none.cum.shape == (20, 30)
    assert none.route((0.55, 0.55)) is None and none.distance((0.55, 0.55)) == math.inf
    assert none.path_from((0.55, 0.55)) is None


def test_a_start_the_emptier_grid_cannot_reach_is_unreachable_without_a_search():
    occ = _open()
    occ[0:6, 5] = True
    occ[5, 0:6] = True  # a closed pocket on both grids
    base = routes_to(_planner(occ), (2.55, 1.55))
    fuller = occ.copy()
    fuller[10:, 0:3] = True  # more occupied, away from the goal
    shared = routes_to(_planner(fuller), (2.55, 1.55), base=base)
    assert shared.route((0.25, 0.25)) is None and not shared.searched
    assert shared.distance((0.25, 0.25)) == math.inf and not shared.searched
