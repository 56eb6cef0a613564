"""LaMB's discs on maps whose origin is anywhere: a disc overlaps the visibility cells whose
nearest point is nearer to its centre than its radius, counted from the map's own origin (the
rows and columns searched follow the origin's x and y, each its own), against the definition."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import Lattice, from_bits

RES = 0.05  # [m]; visibility cells of 0.2 m on a 2 m x 2 m map


def _lattice(origin: tuple[float, float]) -> Lattice:
    grid = OccupancyGrid(np.zeros((40, 40), bool), RES, origin)
    return Lattice(grid, grid, [], 0.3, 0.15, 1.2, 1.0)


def _cells(bits: int, lat: Lattice) -> set[tuple[int, int]]:
    return {divmod(int(f), lat.nb) for f in np.flatnonzero(from_bits(bits, lat.n_cells))}


@settings(max_examples=150, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-0.5, 2.5), st.floats(-0.5, 2.5), st.floats(0.01, 0.7))
def test_a_disc_overlaps_the_cells_nearer_than_its_radius_from_any_origin(ox, oy, u, v, r):
    lat = _lattice((ox, oy))
    x, y = ox + u, oy + v  # the centre, placed on (or just off) the map from its origin
    got = _cells(lat.disc(x, y, r), lat)
    want = set()
    for a in range(lat.na):
        for b in range(lat.nb):
            lx, ly = ox + b * lat.vres, oy + a * lat.vres  # the cell's lower-left corner
            d = math.hypot(min(max(x, lx), lx + lat.vres) - x, min(max(y, ly), ly + lat.vres) - y)
            if d < r - 1e-9:
                want.add((a, b))
            elif d <= r + 1e-9:
                got.discard((a, b))  # touching within round-off: either way
    assert got == want


def test_a_small_disc_far_from_the_origin_is_its_own_cell():
    for origin in [(-1.3, -0.7), (2.1, 0.9), (-0.6, 1.7), (1.9, -2.3)]:
        lat = _lattice(origin)
        x, y = origin[0] + 1.1, origin[1] + 1.5  # the middle of cell (7, 5)
        assert _cells(lat.disc(x, y, 0.05), lat) == {(7, 5)}
        assert _cells(lat.disc(x + 0.08, y, 0.05), lat) == {(7, 5), (7, 6)}  # reaching east
        assert _cells(lat.disc(x, y - 0.08, 0.05), lat) == {(7, 5), (6, 5)}  # reaching south
