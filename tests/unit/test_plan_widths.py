"""Passage widths by perpendicular ray casting vs an exact per-waypoint ray/box reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import plan_path
from namo_bt.planning.widths import passage_widths, ray_distances


def _exact_ray(grid: OccupancyGrid, o, ang, max_range):
    """Exact distance along one ray to the first occupied cell or the map edge (slab test)."""
    res = grid.resolution
    rows, cols = np.nonzero(grid.occupied)
    lo = np.stack([grid.origin[0] + cols * res, grid.origin[1] + rows * res], axis=1)
    hi = lo + res
    d = np.array([math.cos(ang), math.sin(ang)])
    if grid.is_occupied(np.asarray(o)[None])[0]:
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / d
        t2 = (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    hit = (tmax >= tmin) & (tmax >= 0)
    best = tmin[hit].min() if hit.any() else math.inf
    # the map edge
    x0, y0 = grid.origin
    x1, y1 = x0 + grid.width, y0 + grid.height
    edge = []
    for k, (a, b) in enumerate(((x0, x1), (y0, y1))):
        if abs(d[k]) > 1e-12:
            edge.append(((b if d[k] > 0 else a) - o[k]) / d[k])
    return min(best, min(edge), max_range)


def _brute_widths(grid, poses, max_range):
    out = []
    for x, y, th in poses:  # one waypoint at a time
        left = _exact_ray(grid, np.array([x, y]), th + math.pi / 2, max_range)
        right = _exact_ray(grid, np.array([x, y]), th - math.pi / 2, max_range)
        out.append(left + right)
    return np.array(out)


@pytest.mark.parametrize("seed", range(5))
def test_widths_match_brute_force_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((50, 60)) < 0.02
    g = OccupancyGrid(occ, 0.05, (0.3, -0.7)).inflate(0.06)
    free = np.argwhere(~g.occupied)
    pick = free[rng.choice(len(free), 60, replace=False)]
    xy = g.cell_to_world(pick[:, 0], pick[:, 1]) + rng.uniform(-0.02, 0.02, (60, 2))
    poses = np.column_stack([xy, rng.uniform(-math.pi, math.pi, 60)])
    got = passage_widths(g, poses, max_range=1.0)
    ref = _brute_widths(g, poses, 1.0)
    assert np.all(np.abs(got - ref) <= g.resolution)
    assert np.all(got <= 2.0 + 1e-12)


def test_corridor_width_and_cap():
    occ = np.zeros((60, 100), bool)
    occ[:10, :] = True  # y < 0.5
    occ[30:, :] = True  # y >= 1.5: a 1.0 m corridor
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    poses = np.array([[1.0, 0.8, 0.0], [2.0, 1.2, math.pi], [3.0, 1.0, 0.3]])
    w = passage_widths(g, poses)
    assert w[0] == pytest.approx(1.0, abs=0.05) and w[1] == pytest.approx(1.0, abs=0.05)
    assert w[2] == pytest.approx(1.0 / math.cos(0.3), abs=0.05)
    # open space: capped at max_range per side
    g2 = OccupancyGrid(np.zeros((200, 200), bool), 0.05, (0.0, 0.0))
    assert passage_widths(g2, [[5.0, 5.0, 0.0]], max_range=2.0)[0] == pytest.approx(4.0)
    # waypoint inside an obstacle: zero distance on both sides
    assert ray_distances(g, [[1.0, 0.2]], [0.0])[0] == 0.0


def test_warehouse_path_widths_match_brute_force():
    world = pytest.importorskip("namo_bt.world")
    static = world.rasterise("warehouse", 0.05)
    grid = static.inflate(0.3)
    free = np.argwhere(~grid.occupied)
    s, e = free[np.argmin(free.sum(axis=1))], free[np.argmax(free.sum(axis=1))]
    p = plan_path(grid, grid.cell_to_world([s[0]], [s[1]])[0], grid.cell_to_world([e[0]], [e[1]])[0])
    poses = p.poses[::4]
    got = passage_widths(static, poses, max_range=3.0)
    ref = _brute_widths(static, poses, 3.0)
    assert np.all(np.abs(got - ref) <= static.resolution)
    assert got.min() >= 2 * 0.3  # the robot fits everywhere on its own path


def test_blockage_widths_only_unexplored_waypoints():
    from namo_bt.planning.explored import ExploredMap
    from namo_bt.planning.widths import blockage_widths

    occ = np.zeros((60, 200), bool)
    occ[:10, :] = occ[30:, :] = True  # a 1.0 m corridor along x
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    poses = np.column_stack([np.arange(0.5, 9.5, 0.25), np.full(36, 1.0), np.zeros(36)])
    assert len(blockage_widths(g, poses)) == 36
    m = ExploredMap(g, 1.2, 3.0)
    m.update((0.2, 1.0, 0.0))
    w = blockage_widths(g, poses, m)
    n_seen = int(m.is_explored(poses[:, :2]).sum())
    assert 0 < n_seen < 36 and len(w) == 36 - n_seen
    assert np.allclose(w, 1.0, atol=0.05)
