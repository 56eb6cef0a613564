"""LaMB's lattice on small hand-made grids: block reductions, bit sets, the lattice's sizes and
states, which forward moves are free, the nearest free state, successors, the visibility cells
of points and discs (against the disc's definition), footprints, cones (range, field of view,
occlusion, looked states) and the cells seen from an explored map."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import (
    HEADINGS,
    MOVES,
    N_HEADINGS,
    Lattice,
    _compress,
    block_reduce,
    from_bits,
    to_bits,
)

RES = 0.05  # [m] fine cells; the lattice step is 2 of them, a visibility cell 4


def _lattice(occ=None, static=None, mos=(), mo_radius=0.3, robot_radius=0.15, fov=1.2, view_range=1.0,
             **kw) -> Lattice:
    occ = np.zeros((40, 40), bool) if occ is None else occ
    grid = OccupancyGrid(occ, RES, (0.0, 0.0))
    st_grid = grid if static is None else OccupancyGrid(static, RES, (0.0, 0.0))
    return Lattice(grid, st_grid, mos, mo_radius, robot_radius, fov, view_range, **kw)


def _cells(bits: int, lat: Lattice) -> set[tuple[int, int]]:
    return {divmod(int(f), lat.nb) for f in np.flatnonzero(from_bits(bits, lat.n_cells))}


# ---------------------------------------------------------------------- helpers


def test_block_reduce_any_all_and_half():
    m = np.zeros((5, 5), bool)
    m[0, 0] = True  # one of block (0, 0)'s four
    m[0:2, 2:4] = True  # all of block (0, 1)
    m[2:4, 0] = True  # half of block (1, 0)
    m[4, 4] = True  # the lone cell of the padded corner block
    assert block_reduce(m, 2, "any").tolist() == [[True, True, False], [True, False, False], [False, False, True]]
    assert block_reduce(m, 2, "all").tolist() == [[False, True, False], [False, False, False], [False, False, False]]
    assert block_reduce(m, 2, "half").tolist() == [[False, True, False], [True, False, False], [False, False, False]]
    assert block_reduce(np.ones((3, 3), bool), 2, "all").tolist() == [[True, False], [False, False]]  # padded False
    assert block_reduce(m, 1, "any").tolist() == m.tolist()


def test_bit_sets_of_cells():
    assert to_bits(np.zeros(0, np.int64), 10) == 0
    assert to_bits(np.array([0, 9]), 10) == 1 | 1 << 9
    assert to_bits(np.array([3, 3]), 10) == 1 << 3
    assert from_bits(0b101, 5).tolist() == [True, False, True, False, False]
    assert from_bits(1 << 9, 10).tolist() == [False] * 9 + [True]
    assert from_bits(0, 3).tolist() == [False] * 3


def test_compressed_rays_drop_repeats_and_merge_identical_rays():
    da = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [0, 1, 1, 2]])
    db = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 1]])
    a, b = _compress(da, db)
    rays = {tuple(zip(ra.tolist(), rb.tolist(), strict=True)) for ra, rb in zip(a, b, strict=True)}
    # ray 0 (= ray 1): cells (0, 0), (1, 0), padded with its last; ray 2: (0, 0), (1, 0), (1, 1), (2, 1)
    assert rays == {((0, 0), (1, 0), (1, 0), (1, 0)), ((0, 0), (1, 0), (1, 1), (2, 1))}
    assert a.shape == (2, 4)


# ---------------------------------------------------------------------- the lattice


def test_the_lattice_sizes_and_states():
    lat = _lattice(np.zeros((41, 39), bool), xy_resolution=0.1, vision_resolution=0.2, turn_cost=0.02)
    assert (lat.L, lat.V) == (2, 4) and lat.res == pytest.approx(0.1) and lat.vres == pytest.approx(0.2)
    assert (lat.ni, lat.nj) == (21, 20) and (lat.na, lat.nb) == (11, 10) and lat.n_cells == 110
    assert lat.size == 21 * 20 * 16 and N_HEADINGS == 16
    assert lat.turn_step == pytest.approx(0.02 * 2 * math.pi / 16)
    assert np.allclose(lat.step_len, [math.hypot(dx, dy) * 0.1 for dx, dy in MOVES])
    s = lat.state(3, 5, 7)
    assert s == (3 * 20 + 5) * 16 + 7 and lat.ijk(s) == (3, 5, 7)
    assert lat.xy(3, 5) == pytest.approx((0.525, 0.325))  # the fine cell (6, 10)'s centre
    assert lat.pose(s) == pytest.approx((0.525, 0.325, HEADINGS[7]))
    coarse = _lattice(xy_resolution=0.01, vision_resolution=0.01)  # finer than a cell: one cell
    assert (coarse.L, coarse.V) == (1, 1)


def test_the_headings_are_the_moves_directions():
    assert np.allclose(HEADINGS, [math.atan2(dy, dx) for dx, dy in MOVES])
    assert np.allclose(np.diff(np.unwrap(HEADINGS)), 2 * math.pi / 16, atol=math.radians(4.1) * 2)


def test_a_free_lattice_point_is_a_free_fine_cell():
    occ = np.zeros((40, 40), bool)
    occ[10, 12] = True  # lattice point (5, 6)
    occ[11, 11] = True  # between lattice points: no point on it
    lat = _lattice(occ)
    assert not lat.free[5, 6] and lat.free.sum() == 20 * 20 - 1


def test_a_forward_move_is_free_when_its_ends_and_the_cells_between_are():
    occ = np.zeros((40, 40), bool)
    occ[10, 11] = True  # between lattice points (5, 5) and (5, 6)
    occ[13, 12] = True  # the middle of the move (2, 1) from (6, 5) to (7, 7)
    lat = _lattice(occ)
    assert not lat.move_ok[0, 5, 5] and not lat.move_ok[8, 5, 6]  # east from (5, 5), west back
    assert lat.move_ok[0, 6, 5] and lat.move_ok[0, 5, 6] and lat.move_ok[4, 5, 5]  # beside it
    assert not lat.move_ok[1, 6, 5] and not lat.move_ok[9, 7, 7]  # (2, 1) and its reverse (-2, -1)
    assert lat.move_ok[1, 7, 5] and lat.move_ok[1, 3, 3]
    # a move off the lattice is not free
    assert not lat.move_ok[0, 3, lat.nj - 1] and not lat.move_ok[4, lat.ni - 1, 3]
    assert not lat.move_ok[8, 3, 0] and not lat.move_ok[12, 0, 3]
    assert not lat.move_ok[1, 3, lat.nj - 2] and lat.move_ok[0, 3, lat.nj - 2]
    # from or into an occupied point
    occ2 = np.zeros((40, 40), bool)
    occ2[10, 12] = True
    lat2 = _lattice(occ2)
    assert not lat2.move_ok[0, 5, 5] and not lat2.move_ok[:, 5, 6].any()
    assert lat2.move_ok.sum() > 0.8 * lat2.move_ok.size


def test_successors_are_the_two_turns_and_the_free_forward_move():
    occ = np.zeros((40, 40), bool)
    occ[10, 11] = True
    lat = _lattice(occ)
    s = lat.state(5, 5, 0)
    out = lat.successors(s)
    assert out == [(lat.state(5, 5, 1), lat.turn_step, False), (lat.state(5, 5, 15), lat.turn_step, False)]
    s = lat.state(7, 5, 1)
    out = lat.successors(s)
    assert out[2] == (lat.state(8, 7, 1), pytest.approx(math.hypot(2, 1) * 0.1), True)
    assert out[0][0] == lat.state(7, 5, 2) and out[1][0] == lat.state(7, 5, 0) and len(out) == 3
    assert lat.successors(lat.state(5, 5, 15))[0][0] == lat.state(5, 5, 0)  # the turn wraps


def test_the_nearest_free_state_within_the_radius_with_the_nearest_heading():
    occ = np.zeros((40, 40), bool)
    occ[8:13, 8:13] = True  # lattice points (4..6, 4..6) occupied
    lat = _lattice(occ)
    s = lat.nearest_free(0.52, 0.27, 0.1)  # beside lattice point (2, 5) at (0.525, 0.275)
    assert lat.ijk(s) == (2, 5, 0)
    assert lat.ijk(lat.nearest_free(0.52, 0.27, math.pi / 2 + 0.1))[2] == 4
    # inside the block: the nearest free point outside it
    i, j, _ = lat.ijk(lat.nearest_free(0.49, 0.425, 0.0))  # (3, 5) at 0.106 m, (4, 3) at 0.165 m
    assert (i, j) == (3, 5)
    assert lat.nearest_free(0.525, 0.525, 0.0, radius=0.15) is None  # (5, 5): all within 0.15 m occupied
    assert lat.nearest_free(0.525, 0.525, 0.0, radius=0.25) is not None
    assert lat.nearest_free(5.0, 5.0, 0.0) is None  # far off the lattice
    # the nearest of several, not the first found
    assert lat.ijk(lat.nearest_free(0.1, 0.13, 0.0))[:2] == (1, 1)  # 6 cm, (1, 0) is 9 cm


# ---------------------------------------------------------------------- visibility


def test_the_cells_of_points_drop_those_off_the_map():
    lat = _lattice()
    bits = lat.cell_bits_of_points(np.array([[0.1, 0.3], [1.9, 1.9], [-0.1, 0.5], [0.5, 2.1], [0.1, 0.3]]))
    assert _cells(bits, lat) == {(1, 0), (9, 9)}
    assert lat.cell_bits_of_points(np.zeros((0, 2))) == 0


@settings(max_examples=120, deadline=None)
@given(st.floats(-1.5, 3.5), st.floats(-1.5, 3.5), st.floats(0.01, 0.7))
def test_a_disc_overlaps_the_cells_nearer_to_its_centre_than_its_radius(x, y, r):
    # centres on and off the 2 m map: a disc wholly off it overlaps no cell
    lat = _lattice()
    got = _cells(lat.disc(x, y, r), lat)
    want = set()
    for a in range(lat.na):
        for b in range(lat.nb):
            nx = min(max(x, b * lat.vres), (b + 1) * lat.vres)
            ny = min(max(y, a * lat.vres), (a + 1) * lat.vres)
            if math.hypot(nx - x, ny - y) < r - 1e-9:
                want.add((a, b))
            elif math.hypot(nx - x, ny - y) <= r + 1e-9:
                got.discard((a, b))  # touching within round-off: either way
    assert got == want


def test_the_footprint_is_the_robots_disc_at_the_lattice_point_for_every_heading():
    lat = _lattice(robot_radius=0.15)
    s = lat.state(5, 5, 3)
    assert lat.footprint(s) == lat.disc(*lat.xy(5, 5), 0.15)
    assert lat.footprint(lat.state(5, 5, 11)) == lat.footprint(s)
    assert lat.footprint(lat.state(5, 6, 3)) == lat.disc(*lat.xy(5, 6), 0.15) != lat.footprint(s)
    # at (0.525, 0.525): the 3 x 3 cells round it but (1, 1), whose corner is 0.177 m away
    assert _cells(lat.footprint(s), lat) == {(a, b) for a in (1, 2, 3) for b in (1, 2, 3)} - {(1, 1)}


def test_a_cone_sees_ahead_within_its_range_and_field_of_view():
    lat = _lattice(fov=1.0, view_range=1.0)
    cells = _cells(lat.cone_at(0.1, 1.0, 0.0), lat)  # at the west edge, facing east
    assert {(5, 0), (5, 1), (5, 3), (5, 5)} <= cells  # ahead, up to 1 m
    assert (5, 6) not in cells  # beyond the range
    assert (9, 2) not in cells and (1, 2) not in cells  # outside +-0.5 rad
    # the nearest lattice heading is used, and the cone of a state is that of its pose
    assert lat.cone_at(0.1, 1.0, 0.05) == lat.cone_at(0.1, 1.0, 0.0, heading=0)
    s = lat.state(9, 1, 4)  # facing north
    assert lat.cone(s) == lat.cone_at(*lat.pose(s))
    north = _cells(lat.cone(s), lat)
    assert all(a >= 4 for a, _ in north) and (8, 0) in north


def test_a_cone_is_occluded_by_the_static_map_and_the_known_mos():
    static = np.zeros((40, 40), bool)
    static[16:24, 16:20] = True  # a 0.4 x 0.2 m block: cells (4..5, 4)
    lat = _lattice(static=static, fov=0.6, view_range=1.8)
    cells = _cells(lat.cone_at(0.1, 1.0, 0.0), lat)
    assert (5, 4) in cells  # the first occluding cell is seen
    assert (5, 6) not in cells and (5, 8) not in cells  # its shadow
    open_ = _cells(_lattice(fov=0.6, view_range=1.8).cone_at(0.1, 1.0, 0.0), lat)
    assert {(5, 6), (5, 8)} <= open_
    with_mo = _lattice(mos=[(1.3, 1.1)], mo_radius=0.12, fov=0.6, view_range=1.8)
    assert with_mo.occluder[5, 6] and with_mo.occluder.sum() == 1  # the cell whose centre is within the MO's radius
    cells = _cells(with_mo.cone_at(0.1, 1.0, 0.0), with_mo)
    assert (5, 6) in cells and (5, 8) not in cells


def test_a_looked_state_adds_nothing_and_cones_are_kept():
    lat = _lattice()
    s = lat.state(5, 5, 0)
    first = lat.cone(s)
    assert first != 0 and lat._cones[s] == first
    lat.looked.add(s)
    assert lat.cone(s) == 0
    assert lat.cone(lat.state(5, 5, 1)) != 0


def test_cells_are_seen_once_the_explored_map_entered_their_free_space():
    static = np.zeros((40, 40), bool)
    static[0:4, 0:4] = True  # visibility cell (0, 0) has no free space: it needs no seeing
    lat = _lattice(static=static)
    assert lat.no_need == 1
    explored = np.zeros((40, 40), bool)
    explored[10, 10] = True  # cell (2, 2)
    explored[2, 6] = True  # cell (0, 1)
    explored[1, 1] = True  # inside the wall of cell (0, 0): not free space
    assert _cells(lat.seen_from(explored), lat) == {(0, 0), (0, 1), (2, 2)}
    assert lat.seen_from(np.zeros((40, 40), bool)) == lat.no_need
    half = np.zeros((40, 40), bool)
    half[0:2, 0:4] = True  # half of cell (0, 0): an occluder, but it has free space
    lat2 = _lattice(static=half)
    assert lat2.no_need == 0 and lat2.occluder[0, 0] and lat2.occluder.sum() == 1
    quarter = np.zeros((40, 40), bool)
    quarter[0:1, 0:4] = True  # a quarter: neither
    assert not _lattice(static=quarter).occluder.any()


def test_a_disc_wholly_off_the_map_overlaps_no_cell():
    lat = _lattice()
    assert lat.disc(-1.0, 1.0, 0.3) == lat.disc(1.0, 3.0, 0.5) == lat.disc(-1.0, -1.0, 0.2) == 0
    assert lat.disc(-0.1, 1.0, 0.3) != 0  # reaching onto the map: the cells it overlaps
