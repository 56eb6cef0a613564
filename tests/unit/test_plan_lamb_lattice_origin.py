"""LaMB's lattice on a map whose origin is not (0, 0): the visibility cells of world points,
discs, footprints and cones are found from the map's origin, and the cells just inside each
edge count while those just past it do not."""

from __future__ import annotations

import numpy as np

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import Lattice, from_bits

ORIGIN = (-1.3, 2.7)  # [m]


def _lattice() -> Lattice:
    grid = OccupancyGrid(np.zeros((40, 30), bool), 0.05, ORIGIN)  # 1.5 m x 2.0 m
    return Lattice(grid, grid, [], 0.3, 0.15, 1.2, 1.0)


def _cells(bits: int, lat: Lattice) -> set[tuple[int, int]]:
    return {divmod(int(f), lat.nb) for f in np.flatnonzero(from_bits(bits, lat.n_cells))}


def test_the_cells_of_points_are_counted_from_the_origin_and_stop_at_each_edge():
    lat = _lattice()
    assert (lat.na, lat.nb) == (10, 8)  # 30 columns of 0.05 m in cells of 0.2 m: the last one partly
    ox, oy = ORIGIN
    pts = np.array([
        [ox + 0.3, oy + 0.1],  # row 0, column 1
        [ox + 0.1, oy + 0.5],  # row 2, column 0
        [ox + 1.55, oy + 1.95],  # the last row and column
        [ox + 1.65, oy + 0.5],  # column 8: past the east edge
        [ox + 0.5, oy + 2.05],  # row 10: past the north edge
        [ox - 0.05, oy + 0.5],  # west of the map
        [ox + 0.5, oy - 0.05],  # south of it
    ])
    assert _cells(lat.cell_bits_of_points(pts), lat) == {(0, 1), (2, 0), (9, 7)}


def test_discs_footprints_and_cones_are_placed_from_the_origin():
    lat = _lattice()
    ox, oy = ORIGIN
    assert _cells(lat.disc(ox + 0.5, oy + 0.3, 0.05), lat) == {(1, 2)}
    x, y = lat.xy(4, 6)  # the fine cell (8, 12)'s centre
    assert (x, y) == (ox + 12.5 * 0.05, oy + 8.5 * 0.05)
    assert lat.footprint(lat.state(4, 6, 0)) == lat.disc(x, y, 0.15)
    cone = _cells(lat.cone_at(ox + 0.1, oy + 1.1, 0.0), lat)  # facing east along row 5
    assert {(5, 0), (5, 2), (5, 4)} <= cone and (5, 6) not in cone and all(2 <= a <= 8 for a, _ in cone)
    assert lat.nearest_free(ox + 0.62, oy + 0.43, 0.0) == lat.state(4, 6, 0)
