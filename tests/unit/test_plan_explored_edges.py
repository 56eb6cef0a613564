"""Explored map at its edges: the arguments it refuses, how many rays it casts, what a camera
at or off the map's edge sees, and what counts in the explored fraction."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from namo_bt.planning.explored import ExploredMap
from namo_bt.planning.grid import OccupancyGrid


def _open(rows=40, cols=60, res=0.05) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((rows, cols), bool), res, (0.0, 0.0))


@pytest.mark.parametrize("fov", [0.0, -0.1, 2 * math.pi + 1e-6, math.nan])
def test_a_field_of_view_outside_zero_to_a_full_turn_is_refused(fov):
    with pytest.raises(ValueError, match=r"^horizontal_fov must be in \(0, 2 pi\], got"):
        ExploredMap(_open(), fov, 1.0)


@pytest.mark.parametrize("rng", [0.0, -1.0, math.nan])
def test_a_range_that_is_not_positive_is_refused(rng):
    with pytest.raises(ValueError, match=r"^range_max must be > 0, got"):
        ExploredMap(_open(), 1.0, rng)


def test_a_full_turn_field_of_view_sees_all_round():
    m = ExploredMap(_open(), 2 * math.pi, 0.8)
    m.update((1.5, 1.0, 0.0))
    assert m.horizontal_fov == 2 * math.pi
    assert m.is_explored([[2.2, 1.0], [0.8, 1.0], [1.5, 1.7], [1.5, 0.3], [1.0, 0.5]]).all()


@pytest.mark.parametrize("fov, rng, res", [(1.2, 6.0, 0.05), (0.5, 1.0, 0.1), (2 * math.pi, 3.0, 0.05)])
def test_the_default_ray_count_is_the_fewest_that_are_half_a_cell_apart_at_range(fov, rng, res):
    n = ExploredMap(_open(res=res), fov, rng).n_rays
    assert fov * rng / (n - 1) <= 0.5 * res + 1e-12  # neighbouring rays half a cell apart
    assert fov * rng / (n - 2) > 0.5 * res  # and one fewer would not be


def test_a_given_ray_count_is_kept_but_never_below_two():
    assert ExploredMap(_open(), 1.0, 1.0, n_rays=7).n_rays == 7
    assert ExploredMap(_open(), 1.0, 1.0, n_rays=1).n_rays == 2
    # two rays: the two edges of the field of view
    m = ExploredMap(_open(), 1.0, 1.0, n_rays=2)
    m.update((0.5, 1.0, 0.0))
    d = 0.8
    assert m.is_explored([[0.5 + d * math.cos(0.5), 1.0 + d * math.sin(0.5)],
                          [0.5 + d * math.cos(0.5), 1.0 - d * math.sin(0.5)]]).all()
    assert not m.is_explored([[0.5 + d, 1.0]])[0]  # nothing in between


def test_the_range_reaches_exactly_range_max():
    # samples every half cell from the camera up to range_max itself
    m = ExploredMap(_open(res=0.1), 0.2, 1.0)
    assert m._s[0] == 0.0 and m._s[-1] == pytest.approx(1.0) and np.allclose(np.diff(m._s), 0.05)
    m.update((0.05, 1.05, 0.0))
    assert m.is_explored([[1.04, 1.05]])[0]  # the cell of the last sample, at 1.0 m
    assert not m.is_explored([[1.16, 1.05]])[0]  # the cell beyond the range


def test_a_camera_off_the_map_sees_nothing_on_it():
    # beyond the map's edge is unknown, and unknown occludes: nothing is seen through it
    m = ExploredMap(_open(), 1.2, 6.0)
    m.update((-0.5, 1.0, 0.0))
    assert not m.explored.any()


def test_occluders_block_like_walls_and_their_first_cell_is_seen():
    g = _open()
    mo = np.zeros(g.shape, bool)
    mo[:, 30] = True  # a line of MO cells at x = 1.5 .. 1.55
    m = ExploredMap(g, 1.0, 2.5)
    m.update((0.5, 1.0, 0.0), occluders=mo)
    assert m.is_explored([[1.4, 1.0], [1.52, 1.0]]).all()
    assert not m.is_explored([[1.7, 1.0]])[0]
    # occluders are only for that update: without them the cells behind are seen
    m.update((0.5, 1.0, 0.0))
    assert m.is_explored([[1.7, 1.0]])[0]


def test_the_explored_fraction_counts_free_cells_only():
    occ = np.zeros((10, 10), bool)
    occ[:, 5:] = True  # the east half is a wall
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    m = ExploredMap(g, 2 * math.pi, 5.0)
    m.update((0.25, 0.5, 0.0))
    assert m.is_explored([[0.55, 0.5]])[0]  # the wall's face is seen
    assert m.explored_fraction() == pytest.approx(1.0)  # but only the 50 free cells count
    m.explored[:] = False
    m.explored[0, 0] = True
    assert m.explored_fraction() == pytest.approx(1 / 50)
    full = ExploredMap(OccupancyGrid(np.ones((3, 3), bool), 0.1), 1.0, 1.0)
    assert full.explored_fraction() == 0.0


def test_from_config_reads_the_given_cameras_fov_and_range():
    cfg = SimpleNamespace(camera=SimpleNamespace(horizontal_fov=0.7, range_max=2.5))
    m = ExploredMap.from_config(_open(), cfg)
    assert (m.horizontal_fov, m.range_max) == (0.7, 2.5)
