"""Collision checks at a grid vertex: a long segment that passes micrometres beside a vertex
crosses the corner of the cell there, and that cell counts; one through the vertex itself does
not touch the two cells that only share it."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.collision import crossed_cells, segments_free
from namo_bt.planning.grid import OccupancyGrid


@pytest.mark.parametrize("d", [3e-6, 1e-5])
def test_a_long_segment_grazing_an_occupied_corner_is_not_free(d):
    # y = x + d from (0, d) to (3, 3 + d): 30 cells long; it crosses y = 1.0 at x = 1 - d, just
    # before x = 1.0, so it runs d * sqrt(2) through the corner of cell (10, 9)
    occ = np.zeros((40, 40), bool)
    occ[10, 9] = True
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    a, b = [[0.0, d]], [[3.0, 3.0 + d]]
    seg, rows, cols = crossed_cells(g, a, b)
    assert (10, 9) in set(zip(rows.tolist(), cols.tolist(), strict=True))
    assert not segments_free(g, a, b)[0]


def test_a_segment_through_the_vertex_itself_misses_the_cells_that_only_share_it():
    occ = np.zeros((40, 40), bool)
    occ[10, 9] = occ[9, 10] = True
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    assert segments_free(g, [[0.05, 0.05]], [[3.05, 3.05]])[0]
