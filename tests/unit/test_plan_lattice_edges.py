"""LaMB's lattice at its edges and defaults: the defaults of the lattice step, the visibility cell
and the turn cost; a lattice point on the grid's last fine row or column (a grid of an odd
number of cells) is free or not as that row's cell is; forward moves into the lattice's first
row and column are free; a disc touching a cell at one point does not overlap it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import MOVES, Lattice, from_bits


def _lattice(occ: np.ndarray, res: float = 0.05, **kw) -> Lattice:
    grid = OccupancyGrid(occ, res, (0.0, 0.0))
    return Lattice(grid, grid, [], 0.3, 0.15, 1.2, 1.0, **kw)


def _cells(bits: int, lat: Lattice) -> set[tuple[int, int]]:
    return {divmod(int(f), lat.nb) for f in np.flatnonzero(from_bits(bits, lat.n_cells))}


def test_the_defaults_are_a_01_m_lattice_02_m_cells_and_001_m_per_rad_turns():
    lat = _lattice(np.zeros((40, 40), bool))
    assert (lat.L, lat.V) == (2, 4) and lat.res == pytest.approx(0.1) and lat.vres == pytest.approx(0.2)
    assert lat.turn_step == pytest.approx(0.01 * 2 * math.pi / 16)  # [m] per heading step


def test_a_lattice_point_on_the_last_fine_row_and_column_reads_that_cell():
    occ = np.zeros((41, 41), bool)  # 41 cells: lattice rows and columns 0..20 at fine 0, 2, .., 40
    occ[40, 6] = True  # lattice point (20, 3), on the grid's last row
    occ[8, 40] = True  # lattice point (4, 20), on its last column
    occ[39, 10] = True  # the row below the last lattice row, at lattice column 5: no point on it
    occ[12, 39] = True  # the column left of the last lattice column, at lattice row 6
    lat = _lattice(occ)
    assert (lat.ni, lat.nj) == (21, 21)
    assert not lat.free[20, 3] and not lat.free[4, 20]
    assert lat.free[20, 5] and lat.free[6, 20] and lat.free.sum() == 21 * 21 - 2


@pytest.mark.parametrize("k, i, j", [
    (12, 1, 3),  # south (0, -1) into row 0
    (8, 3, 1),  # west (-1, 0) into column 0
    (10, 1, 1),  # south-west into (0, 0)
    (11, 2, 4),  # (-1, -2) into row 0
    (9, 4, 2),  # (-2, -1) into column 0
])
def test_forward_moves_into_the_first_row_and_column_are_free(k, i, j):
    lat = _lattice(np.zeros((40, 40), bool))
    dx, dy = MOVES[k]
    assert min(i + dy, j + dx) == 0
    assert lat.move_ok[k, i, j]
    assert lat.successors(lat.state(i, j, k))[2] == (lat.state(i + dy, j + dx, k), pytest.approx(lat.step_len[k]), True)


def test_a_disc_touching_a_cell_at_its_edge_does_not_overlap_it():
    # binary fractions: visibility cells of 0.25 m, the disc's edge exactly on cell edges
    lat = _lattice(np.zeros((32, 32), bool), res=0.0625, xy_resolution=0.125, vision_resolution=0.25)
    assert _cells(lat.disc(0.375, 0.375, 0.125), lat) == {(1, 1)}  # touches (0, 1), (1, 0), (1, 2), (2, 1)
    assert _cells(lat.disc(0.375, 0.375, 0.125 + 1e-6), lat) == {(1, 1), (0, 1), (1, 0), (1, 2), (2, 1)}
