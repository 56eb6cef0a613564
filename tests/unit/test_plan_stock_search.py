"""Stock search: the caller's ``accept`` is asked best first, candidates near a turned-down one
are skipped, the search gives up after ``max_rejected``, the carry search's tracebacks, and the
path-distance field when the path misses the window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.stock import find_stock_pose, narrowest_chord, path_distance_field

ROBOT_R, MO_R, RES = 0.3, 0.25, 0.05


def _room():
    occ = np.zeros((120, 200), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    static = OccupancyGrid(occ, RES, (0.0, 0.0))
    return static, static.inflate(ROBOT_R)


PATH = np.array([[1.0, 3.0], [9.0, 3.0]])
MO, APPROACH = np.array([5.0, 3.0]), np.array([4.35, 3.0])


def _search(**kw):
    static, grid = _room()
    return find_stock_pose(grid, static, MO, APPROACH, PATH, MO_R, ROBOT_R, **kw)


def test_accept_is_asked_best_first_and_far_from_what_it_turned_down():
    asked = []

    def accept(stock):
        asked.append(stock)
        return len(asked) == 4  # turn down the three best

    stock = _search(accept=accept, rejected_spacing=0.4)
    assert stock is asked[-1] and len(asked) == 4
    score = [s.carry_distance + s.path_distance for s in asked]
    assert score == sorted(score)  # best first
    for i, s in enumerate(asked):  # none within 0.4 m of one turned down before it
        assert all(math.dist(s.xy, t.xy) >= 0.4 for t in asked[:i])
    # and the first one asked is what the search takes without a test
    assert _search().xy.tolist() == asked[0].xy.tolist()


def test_the_search_gives_up_after_max_rejected_turned_down():
    asked = []

    def never(stock):
        asked.append(stock)
        return False

    assert _search(accept=never, max_rejected=5) is None
    assert len(asked) == 5
    asked.clear()
    assert _search(accept=never, max_rejected=1) is None and len(asked) == 1


def test_a_stock_pose_heads_from_the_approach_point_to_the_drop_point():
    stock = _search()
    assert stock.theta == pytest.approx(math.atan2(stock.y - APPROACH[1], stock.x - APPROACH[0]))
    assert stock.xy.tolist() == [stock.x, stock.y]
    assert stock.width >= 2 * MO_R + 4 * ROBOT_R - 1e-9 and stock.clearance >= MO_R + 2 * ROBOT_R


def test_the_carry_search_traces_the_cells_from_the_approach_point():
    static, grid = _room()
    stock = _search()
    s = stock.search
    cells, length = s.cells_to(stock.xy)
    (r0,), (c0,) = grid.world_to_cell(APPROACH)
    (r1,), (c1,) = grid.world_to_cell(stock.xy)
    assert tuple(cells[0]) == (r0, c0) and tuple(cells[-1]) == (r1, c1)  # full-grid cells
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1 and (steps.sum(axis=1) >= 1).all()  # 8-connected
    octile = np.where(steps.sum(axis=1) == 2, math.sqrt(2), 1.0).sum()
    assert length == pytest.approx(octile) and length * RES == pytest.approx(stock.carry_distance)
    assert not grid.occupied[cells[:, 0], cells[:, 1]].any()
    assert s.cells_to([0.5, 0.5]) is None  # outside the searched window
    assert s.cells_to([5.0, 0.02]) is None  # in the window but in the wall


def test_a_different_geometry_for_the_two_grids_is_refused():
    static, grid = _room()
    shifted = OccupancyGrid(static.occupied, RES, (0.05, 0.0))
    with pytest.raises(ValueError, match="same geometry"):
        find_stock_pose(grid, shifted, MO, APPROACH, PATH, MO_R, ROBOT_R)
    small = OccupancyGrid(static.occupied[:-1], RES, (0.0, 0.0))
    with pytest.raises(ValueError, match="same geometry"):
        find_stock_pose(grid, small, MO, APPROACH, PATH, MO_R, ROBOT_R)


def test_an_approach_point_deep_in_an_obstacle_beyond_the_snap_radius_gives_none():
    static, grid = _room()
    occ = static.occupied.copy()
    occ[40:80, 60:100] = True  # a 2 x 2 m block at x 3..5, y 2..4
    static = OccupancyGrid(occ, RES, (0.0, 0.0))
    grid = static.inflate(ROBOT_R)
    assert find_stock_pose(grid, static, MO, [4.0, 3.0], PATH, MO_R, ROBOT_R, snap_radius=0.5) is None
    assert find_stock_pose(grid, static, MO, [4.0, 3.0], PATH, MO_R, ROBOT_R, snap_radius=2.0) is not None


def test_the_path_distance_field_of_a_path_outside_the_window_is_to_its_nearest_waypoint():
    w = OccupancyGrid(np.zeros((4, 5), bool), 0.1, (1.0, 1.0))
    path = np.array([[0.0, 0.0], [0.0, 5.0]])  # west of the window, never crossing it
    d = path_distance_field(w, path)
    rr, cc = np.mgrid[0:4, 0:5]
    centres = w.cell_to_world(rr.ravel(), cc.ravel())
    ref = np.min(np.hypot(centres[:, None, 0] - path[None, :, 0], centres[:, None, 1] - path[None, :, 1]), axis=1)
    assert d.shape == (4, 5) and np.allclose(d.ravel(), ref)
    assert np.isinf(path_distance_field(w, np.zeros((0, 2)))).all()


def test_the_path_distance_field_is_zero_on_the_path_and_grows_off_it():
    w = OccupancyGrid(np.zeros((10, 10), bool), 0.1, (0.0, 0.0))
    d = path_distance_field(w, [[0.05, 0.45], [0.95, 0.45]])  # along row 4
    assert (d[4] == 0).all()
    assert np.allclose(d[7], 0.3, atol=1e-3) and np.allclose(d[0], 0.4, atol=1e-3)
    one = path_distance_field(w, [[0.55, 0.55]])  # a one-point path: its cell
    assert one[5, 5] == 0 and one[5, 8] == pytest.approx(0.3, abs=1e-3)


def test_the_narrowest_chord_of_a_corridor_is_its_width():
    occ = np.zeros((60, 100), bool)
    occ[:10] = occ[30:] = True  # a 1.0 m corridor along x, y in [0.5, 1.5)
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    w = narrowest_chord(g, [[2.0, 1.0], [3.0, 0.7]], max_range=3.0)
    assert np.allclose(w, 1.0, atol=1e-9)
    assert narrowest_chord(g, np.zeros((0, 2)), 3.0).shape == (0,)
    # a chord capped by the range on both sides
    open_ = OccupancyGrid(np.zeros((100, 100), bool), 0.05, (0.0, 0.0))
    assert narrowest_chord(open_, [[2.5, 2.5]], max_range=0.5)[0] == pytest.approx(1.0)
