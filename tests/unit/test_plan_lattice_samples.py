"""LaMB's lattice, the cells a forward move checks and the cells that need seeing: a move checks
the fine cells on its segment, on the grid's first and last rows and columns too, and not those
beside it or past its end; a visibility cell with any free space in it needs seeing, however
little."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import Lattice, from_bits

RES = 0.05  # [m] fine cells; the lattice step is 2 of them, a visibility cell 4


def _lattice(occ: np.ndarray, static: np.ndarray | None = None) -> Lattice:
    grid = OccupancyGrid(occ, RES, (0.0, 0.0))
    st = grid if static is None else OccupancyGrid(static, RES, (0.0, 0.0))
    return Lattice(grid, st, [], 0.3, 0.15, 1.2, 1.0)


@pytest.mark.parametrize("shape, cell, k, start", [
    ((40, 40), (0, 7), 0, (0, 3)),  # east along the first fine row, over fine column 7
    ((40, 40), (7, 0), 4, (3, 0)),  # north along the first fine column
    ((41, 41), (40, 7), 0, (20, 3)),  # east along the last fine row of a 41-cell grid
    ((41, 41), (7, 40), 4, (3, 20)),  # north along its last fine column
])
def test_a_move_along_the_grids_edge_over_an_occupied_cell_is_not_free(shape, cell, k, start):
    occ = np.zeros(shape, bool)
    occ[cell] = True
    lat = _lattice(occ)
    assert not lat.move_ok[k, start[0], start[1]]
    assert lat.move_ok[k, start[0], start[1]] != _lattice(np.zeros(shape, bool)).move_ok[k, start[0], start[1]]


def test_a_cell_beside_a_move_or_past_its_end_does_not_block_it():
    occ = np.zeros((40, 40), bool)
    occ[11, 9] = True  # west of the move north from (5, 5) (fine column 10) to (6, 5)
    occ[10, 13] = True  # past the end of the move east from (5, 5) to (5, 6) (fine column 12)
    lat = _lattice(occ)
    assert lat.move_ok[4, 5, 5] and lat.move_ok[0, 5, 5]
    assert not lat.move_ok[0, 5, 6]  # the move east from (5, 6) crosses it


def test_a_cell_with_any_free_space_needs_seeing():
    static = np.zeros((40, 40), bool)
    static[0:4, 0:4] = True
    static[3, 3] = False  # one free fine cell of visibility cell (0, 0)'s sixteen
    static[0:4, 4:8] = True  # cell (0, 1): none free
    lat = _lattice(np.zeros((40, 40), bool), static)
    assert lat.has_free[0, 0] and not lat.has_free[0, 1]
    assert from_bits(lat.no_need, lat.n_cells)[:2].tolist() == [False, True]
    explored = np.zeros((40, 40), bool)
    explored[3, 3] = True
    assert from_bits(lat.seen_from(explored), lat.n_cells)[0]
    assert not from_bits(lat.seen_from(np.zeros((40, 40), bool)), lat.n_cells)[0]
