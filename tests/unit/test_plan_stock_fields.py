"""Stock search fields: the clearance field sees ``pad`` cells beyond its window on every side,
also for a window much taller than wide or wider than tall, and caps what lies farther at
``pad`` cells (it reported about 9.2e17 m with nothing in sight); the path-distance field of a
path that misses the window is the distance to the nearest waypoint, in both coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.stock import clearance_field, path_distance_field


def _reference(occ, r0, c0, shape, pad):
    """Brute force: centre-to-centre distance to the nearest occupied cell or the ring just
    outside the map [cells], minus half a cell, capped at ``pad`` cells minus half a cell."""
    rows, cols = occ.shape
    ring = [(r, c) for r in range(-1, rows + 1) for c in (-1, cols)] + [(r, c) for r in (-1, rows) for c in range(cols)]
    obst = np.vstack([np.argwhere(occ).reshape(-1, 2), np.array(ring)])
    rr, cc = np.mgrid[r0 : r0 + shape[0], c0 : c0 + shape[1]]
    d = np.sqrt(((np.stack([rr.ravel(), cc.ravel()], 1)[:, None, :] - obst[None]) ** 2).sum(2)).min(1)
    return (np.minimum(d, pad) - 0.5).reshape(shape)


@pytest.mark.parametrize("shape", [(30, 4), (4, 30), (12, 12)])
def test_the_clearance_field_sees_pad_cells_beyond_each_side_of_its_window(shape):
    pad = 5
    r0, c0 = 20, 20
    for side in ("below", "above", "left", "right"):
        occ = np.zeros((80, 80), bool)
        # one obstacle cell pad - 1 cells beyond the window's middle on one side
        mid_r, mid_c = r0 + shape[0] // 2, c0 + shape[1] // 2
        k = pad - 1
        cell = {"below": (r0 - k, mid_c), "above": (r0 + shape[0] - 1 + k, mid_c),
                "left": (mid_r, c0 - k), "right": (mid_r, c0 + shape[1] - 1 + k)}[side]
        occ[cell] = True
        g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
        got = clearance_field(g, r0, c0, shape, pad)
        ref = _reference(occ, r0, c0, shape, pad) * 0.1
        assert got.shape == shape
        assert np.allclose(got, ref, atol=1e-4), side
        # the window's cell next to that side is pad - 1 cells from the obstacle: seen
        near = {"below": (0, mid_c - c0), "above": (shape[0] - 1, mid_c - c0),
                "left": (mid_r - r0, 0), "right": (mid_r - r0, shape[1] - 1)}[side]
        assert got[near] == pytest.approx((pad - 1.5) * 0.1, abs=1e-4)


def test_the_clearance_field_with_nothing_in_sight_is_capped_at_pad_cells():
    g = OccupancyGrid(np.zeros((200, 200), bool), 0.05, (0.0, 0.0))
    got = clearance_field(g, 80, 80, (20, 20), pad=10)
    assert np.all(got == pytest.approx((10 - 0.5) * 0.05))  # not OpenCV's 9.2e17 for "no zero"
    # a wall 12 cells off: beyond the pad, so the cap; one 8 cells off: seen
    occ = np.zeros((200, 200), bool)
    occ[:, 80 - 12] = True
    far = clearance_field(OccupancyGrid(occ, 0.05, (0.0, 0.0)), 80, 80, (20, 20), pad=10)
    assert far.max() == pytest.approx(9.5 * 0.05) and far[:, 0] == pytest.approx(9.5 * 0.05)
    occ[:, 80 - 12] = False
    occ[:, 80 - 8] = True
    near = clearance_field(OccupancyGrid(occ, 0.05, (0.0, 0.0)), 80, 80, (20, 20), pad=10)
    assert near[:, 0] == pytest.approx(7.5 * 0.05) and near[:, 1] == pytest.approx(8.5 * 0.05)


def test_the_path_distance_field_of_a_path_outside_the_window_uses_both_coordinates():
    w = OccupancyGrid(np.zeros((4, 5), bool), 0.1, (2.0, 1.0))  # x in [2.0, 2.5), y in [1.0, 1.4)
    path = np.array([[0.3, 3.0], [4.0, 3.5], [3.0, 0.2]])  # north of the window, then south-east
    d = path_distance_field(w, path)
    rr, cc = np.mgrid[0:4, 0:5]
    centres = w.cell_to_world(rr.ravel(), cc.ravel())
    ref = np.array([min(np.hypot(x - px, y - py) for px, py in path) for x, y in centres])
    assert np.allclose(d.ravel(), ref, atol=1e-12)
    assert d[0, 4] == pytest.approx(np.hypot(3.0 - 2.45, 0.2 - 1.05))
