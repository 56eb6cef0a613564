"""The grid's cells counted from a map origin that is not (0, 0) (and not the same in x and y):
world points and coordinate arrays map to the cells of the module's convention, and a belief
region's mask is its cells on the map from any origin; a region whose box starts just beyond the
map's top or right edge has the empty mask."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.estimators.observation import Ellipse
from namo_bt.planning.grid import OccupancyGrid, region_mask

ORIGIN = (-1.3, 2.7)  # [m]


def test_world_points_and_coordinate_arrays_are_counted_from_the_origin():
    g = OccupancyGrid(np.zeros((40, 30), bool), 0.05, ORIGIN)
    ox, oy = ORIGIN
    pts = np.array([[ox + 0.01, oy + 0.01], [ox + 0.26, oy + 0.51], [ox + 1.49, oy + 1.99], [ox - 0.01, oy + 2.01]])
    rows, cols = g.world_to_cell(pts)
    assert rows.tolist() == [0, 10, 39, 40] and cols.tolist() == [0, 5, 29, -1]
    x = np.array([[ox + 0.26, ox + 0.76], [ox + 0.01, ox + 1.01]])  # a 2 x 2 fan of rays
    y = np.array([[oy + 0.51, oy + 0.11], [oy + 1.26, oy + 0.01]])
    r, c = g.cells_of(x, y)
    assert r.tolist() == [[10, 2], [25, 0]] and c.tolist() == [[5, 15], [0, 20]]
    assert r.dtype == np.int64 and c.dtype == np.int64
    centres = g.cell_to_world(r.ravel(), c.ravel())
    assert np.allclose(centres, [[ox + 0.275, oy + 0.525], [ox + 0.775, oy + 0.125],
                                 [ox + 0.025, oy + 1.275], [ox + 1.025, oy + 0.025]])


@pytest.mark.parametrize("origin", [ORIGIN, (2.1, -0.9), (-3.4, -2.2)])
@pytest.mark.parametrize("at", [(0.3, 0.2), (1.5, 1.2), (2.9, 2.4), (0.1, 2.3)])  # from the origin [m]
def test_a_region_mask_is_its_cells_on_the_map_from_any_origin(origin, at):
    g = OccupancyGrid(np.zeros((50, 60), bool), 0.05, origin)  # 3 m x 2.5 m
    e = Ellipse(np.array([origin[0] + at[0], origin[1] + at[1]]), (0.4, 0.15), 0.6)
    rs, cs, inside = region_mask(g, e, 0.2)
    placed = np.zeros(g.shape, bool)
    placed[rs, cs] = inside
    rr, cc = np.mgrid[0:50, 0:60]
    full = e.contains(g.cell_to_world(rr.ravel(), cc.ravel()), 0.2).reshape(g.shape)
    assert full.any() and np.array_equal(placed, full)


@pytest.mark.parametrize("centre", [
    (1.0, 2.91),  # its box starts at y = 2.56: one cell above the map's top (2.5 m), the window's first row is 50
    (3.66, 1.0),  # its box starts at x = 3.06: beyond the right edge (3.0 m), the first column 60
])
def test_a_region_just_beyond_the_top_or_right_edge_has_the_empty_mask(centre):
    g = OccupancyGrid(np.zeros((50, 60), bool), 0.05, (0.0, 0.0))
    rs, cs, inside = region_mask(g, Ellipse(np.array(centre), (0.4, 0.15), 0.0), 0.2)
    assert (rs.start, rs.stop, cs.start, cs.stop) == (0, 0, 0, 0) and inside.shape == (0, 0)
