"""LaMB's cone against its definition, one ray sample at a time: the cells the samples of the
lattice heading's ray fan fall in, each ray up to and including its first occluding cell and
stopping where it leaves the map. The code finds the same cells from per-phase cell offsets,
compressed and cached; this checks that they are the samples' cells for poses at every phase of
a visibility cell (row and column phases apart), on the map's edges, with a static block and an
MO occluding, and that a heading given by the caller picks the fan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import HEADINGS, Lattice, from_bits, heading_index

# binary fractions, so that a pose at a phase of k/8 of a visibility cell is exact in floats
RES = 0.0625  # [m] fine cell; a visibility cell is 4 of them, 0.25 m
ORIGIN = (-0.5, 0.25)  # [m]


def _lattice(static: np.ndarray | None = None, mos=(), fov: float = 0.9, view_range: float = 1.5) -> Lattice:
    occ = np.zeros((48, 40), bool) if static is None else static  # 3.0 m x 2.5 m: 12 x 10 cells
    grid = OccupancyGrid(occ, RES, ORIGIN)
    return Lattice(grid, grid, mos, 0.2, 0.15, fov, view_range, xy_resolution=0.125, vision_resolution=0.25)


def _cells(bits: int, lat: Lattice) -> set[tuple[int, int]]:
    return {divmod(int(f), lat.nb) for f in np.flatnonzero(from_bits(bits, lat.n_cells))}


def _by_samples(lat: Lattice, x: float, y: float, k: int) -> set[tuple[int, int]]:
    """The cells of heading ``k``'s ray samples from (x, y), a ray at a time, sample by sample."""
    dx, dy = lat._rays[k]
    ox, oy = lat.static.origin
    seen: set[tuple[int, int]] = set()
    for rx, ry in zip(dx, dy, strict=True):
        for sx, sy in zip(rx, ry, strict=True):
            # a sample on a cell boundary belongs to the cell above (the code's 1e-9)
            a = math.floor((y - oy) / lat.vres + sy / lat.vres + 1e-9)
            b = math.floor((x - ox) / lat.vres + sx / lat.vres + 1e-9)
            if not (0 <= a < lat.na and 0 <= b < lat.nb):
                break  # off the map: the ray ends
            seen.add((a, b))
            if lat.occluder[a, b]:
                break  # the first occluding cell is seen, nothing behind it
    return seen


POSES = [  # (x, y) [m] on the visibility cells' phases: k/8 of a cell, rows and columns apart
    (0.5 + 3 / 32, 1.0 + 5 / 32),  # phases (5/8, 3/8)
    (0.5 + 7 / 32, 1.0 + 1 / 32),  # (1/8, 7/8)
    (0.25, 1.25 + 6 / 32),  # (6/8, 0)
    (0.75 + 2 / 32, 1.0),  # (0, 2/8)
    (0.5 + 4 / 32, 1.0 + 4 / 32),  # (4/8, 4/8)
]


@pytest.mark.parametrize("x, y", POSES)
@pytest.mark.parametrize("k", [0, 1, 3, 4, 6, 9, 12, 14])
def test_a_cone_is_the_cells_of_its_rays_samples_in_the_open(x, y, k):
    lat = _lattice()
    assert _cells(lat.cone_at(x, y, float(HEADINGS[k])), lat) == _by_samples(lat, x, y, k)


@pytest.mark.parametrize("x, y", POSES)
@pytest.mark.parametrize("k", [0, 2, 7, 13])
def test_a_cone_stops_at_the_first_occluding_cell_of_each_ray(x, y, k):
    static = np.zeros((48, 40), bool)
    static[8:16, 24:28] = True  # a block of cells (2..3, 6) east of the poses
    static[28:36, 8:12] = True  # and cells (7..8, 2) to the north-west
    lat = _lattice(static, mos=[(0.5 + 0.125, 0.25 + 0.625)])  # an MO on cell (2, 4)'s centre
    assert lat.occluder[2, 6] and lat.occluder[7, 2] and lat.occluder[2, 4]
    got = _cells(lat.cone_at(x, y, float(HEADINGS[k])), lat)
    assert got == _by_samples(lat, x, y, k)


@pytest.mark.parametrize("x, y, k", [
    (-0.5 + 1 / 32, 0.25 + 1 / 32, 0),  # in cell (0, 0), along the bottom row
    (-0.5 + 1 / 32, 0.25 + 1 / 32, 4),  # up the first column
    (1.0, 0.25 + 3 / 32, 8),  # along the bottom row, westwards to the edge
    (-0.5 + 3 / 32, 2.0, 12),  # down the first column to the edge
    (2.0 - 1 / 32, 3.25 - 1 / 32, 10),  # from the last cell (11, 9), south-west
])
def test_a_cone_sees_the_cells_along_each_edge_of_the_map(x, y, k):
    lat = _lattice(fov=0.6, view_range=1.0)
    got = _cells(lat.cone_at(x, y, float(HEADINGS[k])), lat)
    assert got == _by_samples(lat, x, y, k)
    a0, b0 = math.floor((y - ORIGIN[1]) / lat.vres), math.floor((x - ORIGIN[0]) / lat.vres)
    assert (a0, b0) in got  # the camera's own cell, also on the first row or column


def test_a_given_heading_picks_the_fan_whatever_the_angle():
    lat = _lattice()
    x, y = POSES[0]
    north = lat.cone_at(x, y, math.pi / 2)
    assert heading_index(0.0) == 0 and heading_index(math.pi / 2) == 4
    assert lat.cone_at(x, y, 0.0, heading=4) == north != lat.cone_at(x, y, 0.0)
    assert lat.cone_at(x, y, math.pi / 2, heading=0) == lat.cone_at(x, y, 0.0)
