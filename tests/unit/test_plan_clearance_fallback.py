"""``keep_clear`` keeps the Douglas-Peucker simplification of the pushed samples only if it is
still free on the grid: where a 1 cm chord cuts an occupied cell, the samples themselves are
returned (module docstring, step 3)."""

from __future__ import annotations

import numpy as np

from namo_bt.planning.clearance import SIMPLIFY_TOLERANCE, keep_clear, simplify
from namo_bt.planning.collision import polyline_free
from namo_bt.planning.grid import OccupancyGrid

RES = 0.05  # [m]


def _blocks() -> OccupancyGrid:
    """Three blocks a path bends between (found by a random search over block maps: the
    pushed samples pass one block's corner closer than the simplification's 1 cm)."""
    occ = np.zeros((40, 60), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[15:18, 43:50] = True  # x 2.15 .. 2.5 m, y 0.75 .. 0.9 m
    occ[19:25, 31:37] = True  # x 1.55 .. 1.85 m, y 0.95 .. 1.25 m
    occ[13:16, 30:37] = True  # x 1.5 .. 1.85 m, y 0.65 .. 0.8 m
    return OccupancyGrid(occ, RES)


def test_a_simplification_that_cuts_an_obstacle_is_not_kept():
    g = _blocks()
    path = np.array([[2.225, 0.725], [0.775, 1.175], [2.325, 1.575]])
    assert polyline_free(g, path)
    out = keep_clear(g, path, band=0.03)
    assert polyline_free(g, out)  # the returned path never leaves the free space
    assert not np.array_equal(out, path)  # it was moved
    # it is the dense samples: their own simplification cuts a block, so it was not taken
    assert not polyline_free(g, simplify(out, SIMPLIFY_TOLERANCE))
    assert len(out) > 40
