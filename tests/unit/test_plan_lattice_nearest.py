"""LaMB's nearest free lattice state: every free lattice point within the radius is a candidate,
in each direction up to the radius (not only the points of a smaller square round the query),
and the first row and column of the lattice are candidates too."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import Lattice

RES = 0.05  # [m] fine cells; the lattice step is 2 of them (0.1 m)


def _lattice(occ: np.ndarray) -> Lattice:
    grid = OccupancyGrid(occ, RES, (0.0, 0.0))
    return Lattice(grid, grid, [], 0.3, 0.15, 1.2, 1.0)


def _only_free(i: int, j: int) -> Lattice:
    """A 2 m x 2 m map occupied everywhere but lattice point (i, j)'s fine cell."""
    occ = np.ones((40, 40), bool)
    occ[2 * i, 2 * j] = False
    return _lattice(occ)


@pytest.mark.parametrize("query, target", [
    ((1.045, 1.045), (10, 14)),  # 4 lattice steps east, 0.38 m
    ((1.045, 1.045), (14, 10)),  # 4 steps north
    ((0.955, 0.955), (10, 6)),  # 4 steps west, 0.33 m
    ((0.955, 0.955), (6, 10)),  # 4 steps south
])
def test_a_free_point_four_steps_away_within_the_radius_is_found(query, target):
    lat = _only_free(*target)
    x, y = query
    tx, ty = lat.xy(*target)
    assert math.hypot(tx - x, ty - y) <= 0.39  # within the radius asked for
    s = lat.nearest_free(x, y, 0.0, radius=0.39)
    assert s is not None and lat.ijk(s) == (*target, 0)
    d = math.hypot(tx - x, ty - y)
    assert lat.ijk(lat.nearest_free(x, y, 0.0, radius=d)) == (*target, 0)  # at the radius: within it
    assert lat.nearest_free(x, y, 0.0, radius=d - 1e-6) is None  # just beyond


def test_the_first_row_and_column_of_the_lattice_are_candidates():
    lat = _lattice(np.zeros((40, 40), bool))
    assert lat.ijk(lat.nearest_free(0.325, 0.03, 0.0)) == (0, 3, 0)  # lattice point (0, 3) at 0.005 m
    assert lat.ijk(lat.nearest_free(0.03, 0.325, 0.0)) == (3, 0, 0)
    assert lat.ijk(lat.nearest_free(0.01, 0.01, 0.0)) == (0, 0, 0)
