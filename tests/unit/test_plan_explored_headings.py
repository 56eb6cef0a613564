"""Explored map: the camera looks along its heading (north, south, the diagonals: the cells seen
lie in the field of view around it, not in its mirror image), and rays that leave a map one
cell high or one cell wide stop at its edge (the off-map samples index no cell)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.explored import ExploredMap
from namo_bt.planning.grid import OccupancyGrid


@pytest.mark.parametrize("heading", [math.pi / 2, -math.pi / 2, math.pi / 4, 3 * math.pi / 4, -2.5])
def test_the_cells_seen_lie_in_the_field_of_view_around_the_heading(heading):
    grid = OccupancyGrid(np.zeros((60, 60), bool), 0.1, (0.0, 0.0))
    m = ExploredMap(grid, math.radians(60), 2.0)
    x, y = 3.0, 3.0
    rows, cols = m.visible_cells((x, y, heading))
    centres = grid.cell_to_world(rows, cols)
    d = np.hypot(centres[:, 0] - x, centres[:, 1] - y)
    far = d > 0.3  # cells near the camera are crossed by rays of every direction in the fan
    off = np.angle(np.exp(1j * (np.arctan2(centres[far, 1] - y, centres[far, 0] - x) - heading)))
    assert far.sum() > 100 and np.abs(off).max() <= math.radians(30) + 0.1 / 0.3
    # straight ahead at 1.5 m is seen, and the mirror image of that point is not
    ahead = np.array([x + 1.5 * math.cos(heading), y + 1.5 * math.sin(heading)])
    m.update((x, y, heading))
    assert m.is_explored([ahead]).tolist() == [True]
    mirror = np.array([x + 1.5 * math.cos(heading), y - 1.5 * math.sin(heading)])
    assert m.is_explored([mirror]).tolist() == [False]


@pytest.mark.parametrize("shape, pose", [((1, 30), (0.5, 0.05, 0.0)), ((30, 1), (0.05, 0.5, math.pi / 2))])
def test_rays_leaving_a_map_one_cell_high_or_wide_stop_at_its_edge(shape, pose):
    grid = OccupancyGrid(np.zeros(shape, bool), 0.1, (0.0, 0.0))
    m = ExploredMap(grid, math.radians(90), 1.0)
    m.update(pose)
    seen = m.explored.ravel()
    # along the strip, from the camera's cell (5) to 1.0 m ahead (cell 15), and nothing behind
    assert seen[5:16].all() and not seen[:5].any() and not seen[16:].any()
