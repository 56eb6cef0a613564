"""LaMB's cone covers its field of view: in the open, every visibility cell whose centre lies
within the camera's field of view and (by half a cell) within its range is seen, and a cell
reached exactly at the range is seen too; the known MOs occlude the cells whose centre is within
their radius, counted from the map's origin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import HEADINGS, Lattice, from_bits


def _cells(bits: int, lat: Lattice) -> set[tuple[int, int]]:
    return {divmod(int(f), lat.nb) for f in np.flatnonzero(from_bits(bits, lat.n_cells))}


@pytest.mark.parametrize("fov, view_range", [(1.2, 1.0), (2.0, 1.5), (0.6, 1.8)])
@pytest.mark.parametrize("x, y, k", [(1.025, 1.025, 0), (1.025, 1.125, 3), (1.175, 0.925, 6), (1.125, 1.325, 11)])
def test_every_cell_centre_within_the_field_of_view_and_range_is_seen(fov, view_range, x, y, k):
    grid = OccupancyGrid(np.zeros((50, 50), bool), 0.05, (0.0, 0.0))  # 2.5 m, cells of 0.2 m
    lat = Lattice(grid, grid, [], 0.3, 0.15, fov, view_range)
    got = _cells(lat.cone_at(x, y, float(HEADINGS[k])), lat)
    th = float(HEADINGS[k])
    for a in range(lat.na):
        for b in range(lat.nb):
            cx, cy = (b + 0.5) * lat.vres, (a + 0.5) * lat.vres
            d = math.hypot(cx - x, cy - y)
            off = abs(math.remainder(math.atan2(cy - y, cx - x) - th, 2 * math.pi))
            if d <= view_range - 0.5 * lat.vres and off <= 0.5 * fov - 0.02:
                assert (a, b) in got, (a, b, d, off)
            if d > view_range + 0.75 * lat.vres:
                assert (a, b) not in got  # beyond the range (and the cell's half diagonal)


def test_the_cell_at_exactly_the_range_is_seen():
    grid = OccupancyGrid(np.zeros((40, 40), bool), 0.05, (0.0, 0.0))
    lat = Lattice(grid, grid, [], 0.3, 0.15, 0.4, 1.0)
    cells = _cells(lat.cone_at(0.05, 1.1, 0.0), lat)  # facing east: 1.0 m on is x = 1.05, cell (5, 5)
    assert (5, 5) in cells and (5, 6) not in cells


def test_mos_occlude_the_cells_within_their_radius_from_the_maps_origin():
    origin = (-1.25, 2.75)  # binary fractions: the distances below are exact
    grid = OccupancyGrid(np.zeros((32, 32), bool), 0.0625, origin)  # cells of 0.25 m
    x, y = origin[0] + 5.5 * 0.25, origin[1] + 2.5 * 0.25  # the centre of cell (2, 5)
    lat = Lattice(grid, grid, [(x, y)], 0.25, 0.15, 1.2, 1.0, xy_resolution=0.125, vision_resolution=0.25)
    want = {(2, 5), (1, 5), (3, 5), (2, 4), (2, 6)}  # the four neighbours' centres at exactly 0.25 m
    assert {(int(a), int(b)) for a, b in np.argwhere(lat.occluder)} == want
