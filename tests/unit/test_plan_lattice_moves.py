"""LaMB's forward moves at the lattice's edges and along its columns: a move into an occupied
point of the first or last row or column is not free (the end point is read where it is), and a
move north or south over an occupied fine cell between two lattice points is not free either."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import Lattice

RES = 0.05  # [m] fine cells; the lattice step is 2 of them


def _lattice(occ: np.ndarray) -> Lattice:
    grid = OccupancyGrid(occ, RES, (0.0, 0.0))
    return Lattice(grid, grid, [], 0.3, 0.15, 1.2, 1.0)


@pytest.mark.parametrize("point, k, start", [
    ((0, 3), 12, (1, 3)),  # south into the first row
    ((19, 3), 4, (18, 3)),  # north into the last row
    ((3, 0), 8, (3, 1)),  # west into the first column
    ((3, 19), 0, (3, 18)),  # east into the last column
    ((0, 5), 11, (2, 6)),  # (-1, -2) into the first row
    ((19, 5), 5, (17, 6)),  # (-1, 2) into the last row
])
def test_a_move_into_an_occupied_edge_point_is_not_free(point, k, start):
    occ = np.zeros((40, 40), bool)
    occ[2 * point[0], 2 * point[1]] = True  # that lattice point's fine cell only
    lat = _lattice(occ)
    assert not lat.free[point] and lat.free[start]
    assert not lat.move_ok[k, start[0], start[1]]
    assert _lattice(np.zeros((40, 40), bool)).move_ok[k, start[0], start[1]]  # free without it


def test_a_move_along_a_column_over_an_occupied_cell_between_points_is_not_free():
    occ = np.zeros((40, 40), bool)
    occ[13, 10] = True  # between lattice points (6, 5) and (7, 5), fine rows 12 and 14
    lat = _lattice(occ)
    assert lat.free[6, 5] and lat.free[7, 5]
    assert not lat.move_ok[4, 6, 5] and not lat.move_ok[12, 7, 5]  # north, and south back
    assert lat.move_ok[4, 5, 5] and lat.move_ok[4, 7, 5] and lat.move_ok[0, 6, 5]


@pytest.mark.parametrize("beside, k, start, end", [
    ((18, 4), 3, (17, 3), (19, 4)),  # (1, 2) into the last row; (18, 4) is off its segment
    ((4, 18), 1, (3, 17), (4, 19)),  # (2, 1) into the last column; (4, 18) likewise
])
def test_a_move_into_a_free_edge_point_is_free_beside_an_occupied_one(beside, k, start, end):
    occ = np.zeros((40, 40), bool)
    occ[2 * beside[0], 2 * beside[1]] = True
    lat = _lattice(occ)
    assert not lat.free[beside] and lat.free[start] and lat.free[end]
    assert lat.move_ok[k, start[0], start[1]]
    assert lat.successors(lat.state(*start, k))[2][0] == lat.state(*end, k)
