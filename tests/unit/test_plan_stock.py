"""Stock-region search: free, reachable, off the path, out of narrow passages, or None."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner, plan_path
from namo_bt.planning.stock import find_stock_pose, narrowest_chord
from namo_bt.planning.widths import ray_distances

ROBOT_R, MO_R, RES = 0.3, 0.25, 0.05


def _grid(occ):
    static = OccupancyGrid(occ, RES, (0.0, 0.0))
    return static, static.inflate(ROBOT_R)


def _segment_distance(p, path):
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
    return np.hypot(*(a + t[:, None] * ab - p).T).min()


def _check(stock, static, grid, mo, approach, path, search_radius=3.0):
    assert stock is not None
    xy = stock.xy
    assert grid.is_free(xy[None])[0]  # the carrying robot fits there
    # the MO's footprint clears the static map
    ang = np.linspace(0, 2 * math.pi, 32, endpoint=False)
    assert np.all(ray_distances(static, np.repeat(xy[None], 32, 0), ang, 1.0) >= MO_R)
    assert math.dist(xy, mo) <= search_radius + 1e-9
    assert _segment_distance(xy, path) >= MO_R + ROBOT_R + 0.15 - RES  # off the path
    assert narrowest_chord(static, xy[None], 3.0)[0] >= 2 * MO_R + 4 * ROBOT_R - 1e-9
    assert plan_path(grid, approach, xy) is not None  # reachable
    assert stock.carry_distance == pytest.approx(GridPlanner(grid).plan(approach, xy).grid_length, abs=2 * RES)


def test_open_room_stock_is_off_path():
    occ = np.zeros((120, 200), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    static, grid = _grid(occ)
    path = np.array([[1.0, 3.0], [9.0, 3.0]])
    mo, approach = np.array([5.0, 3.0]), np.array([4.35, 3.0])
    stock = find_stock_pose(grid, static, mo, approach, path, MO_R, ROBOT_R)
    _check(stock, static, grid, mo, approach, path)
    # the nearest admissible place: just beyond the clearance from the path
    assert abs(stock.y - 3.0) == pytest.approx(MO_R + ROBOT_R + 0.15, abs=2 * RES)
    assert stock.path_distance >= MO_R + ROBOT_R + 0.15


def test_narrow_corridor_has_no_stock_region():
    occ = np.zeros((120, 200), bool)
    occ[:50, :] = True
    occ[70:, :] = True  # a 1.0 m corridor, y in [2.5, 3.5]
    static, grid = _grid(occ)
    path = np.array([[0.5, 3.0], [9.5, 3.0]])
    assert find_stock_pose(grid, static, [5.0, 3.0], [4.35, 3.0], path, MO_R, ROBOT_R) is None
    # an alcove off the corridor, 2 m wide, is found
    occ2 = occ.copy()
    occ2[70:110, 110:150] = False  # x 5.5..7.5, y 3.5..5.5
    static2, grid2 = _grid(occ2)
    stock = find_stock_pose(grid2, static2, [5.0, 3.0], [4.35, 3.0], path, MO_R, ROBOT_R)
    _check(stock, static2, grid2, np.array([5.0, 3.0]), np.array([4.35, 3.0]), path)
    assert 5.5 < stock.x < 7.5 and stock.y > 3.5


def test_unreachable_approach_gives_none():
    occ = np.zeros((120, 200), bool)
    occ[:, 98:102] = True  # full wall; the approach point lies deep in a block
    occ[40:80, 20:60] = True
    static, grid = _grid(occ)
    path = np.array([[0.5, 0.5], [4.5, 0.5]])
    assert find_stock_pose(grid, static, [2.0, 3.0], [2.0, 3.0], path, MO_R, ROBOT_R) is None


def test_warehouse_regions():
    world = pytest.importorskip("namo_bt.world")
    w = world.load_world("warehouse")
    static = world.rasterise(w, RES)
    grid = static.inflate(ROBOT_R)
    b = w.region("B")
    mo = np.array([b.x, b.y])
    p = plan_path(grid, (2.775, -2.5), (2.775, 2.0))
    approach = mo + [0.0, -0.65]
    stock = find_stock_pose(grid, static, mo, approach, p.waypoints, MO_R, ROBOT_R)
    _check(stock, static, grid, mo, approach, p.waypoints)
    assert stock.y < 0.0  # out of the 0.97 m aisle, on the open floor to the south
    # E: north end of aisle 3-4, between narrow aisles and the 1.3 m north passage: none
    e = w.region("E")
    mo_e = np.array([e.x, e.y])
    pe = plan_path(grid, (3.5, 4.6), (6.5, 4.6))
    assert find_stock_pose(grid, static, mo_e, mo_e + [0.0, 0.65], pe.waypoints, MO_R, ROBOT_R) is None


def test_room_stock_in_the_open_west_part():
    world = pytest.importorskip("namo_bt.world")
    w = world.load_world("room")
    static = world.rasterise(w, RES)
    grid = static.inflate(ROBOT_R)
    r = w.region("MO")
    mo = np.array([r.x, r.y])
    approach = mo - [0.65, 0.0]
    p = plan_path(grid, approach, (4.45, 0.8))
    assert p is not None
    stock = find_stock_pose(grid, static, mo, approach, p.waypoints, MO_R, ROBOT_R)
    _check(stock, static, grid, mo, approach, p.waypoints)
    assert stock.x < 2.2 and stock.clearance >= MO_R + 2 * ROBOT_R


def test_clearance_field_matches_brute_force():
    from namo_bt.planning.stock import clearance_field

    rng = np.random.default_rng(3)
    occ = rng.random((40, 50)) < 0.01
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    got = clearance_field(g, 5, 7, (20, 30), pad=60)
    obst = np.argwhere(occ)
    # the map edge: the ring of cells just outside the map
    ring = [(r, c) for r in range(-1, 41) for c in (-1, 50)] + [(r, c) for r in (-1, 40) for c in range(50)]
    obst = np.vstack([obst, np.array(ring)])
    rr, cc = np.mgrid[5:25, 7:37]
    d = np.sqrt(((np.stack([rr.ravel(), cc.ravel()], 1)[:, None, :] - obst[None]) ** 2).sum(2)).min(1)
    ref = np.maximum(d - 0.5, 0) * 0.1
    assert np.allclose(got.ravel(), ref, atol=1e-4)
