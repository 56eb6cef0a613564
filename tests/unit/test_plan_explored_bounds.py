"""Explored map: a point off the map is never explored, even when every cell of the map is
(off-map cell indices must not wrap round to the far side of the array or fall past its end)."""

from __future__ import annotations

import math

import numpy as np

from namo_bt.planning.explored import ExploredMap
from namo_bt.planning.grid import OccupancyGrid


def test_points_off_a_fully_explored_map_are_not_explored():
    grid = OccupancyGrid(np.zeros((20, 30), bool), 0.1, (1.0, 2.0))
    m = ExploredMap(grid, 2 * math.pi, 10.0)
    m.update((2.5, 3.0, 0.0))
    assert m.explored.all()
    off = np.array([[0.95, 2.5], [2.0, 1.95], [0.5, 1.5], [4.05, 3.0], [2.0, 4.05], [9.0, 9.0]])
    assert m.is_explored(off).tolist() == [False] * 6
    on = np.array([[1.05, 2.05], [3.95, 3.95], [2.5, 3.0]])
    assert m.is_explored(np.vstack([off[:2], on])).tolist() == [False, False, True, True, True]
