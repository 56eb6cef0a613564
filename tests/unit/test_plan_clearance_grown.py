"""A grid grown from another by a few obstacles gets its parent's field updated around them
(the module docstring), for a fraction of the map: the distance transforms it runs are of
windows around the new obstacles, not of the whole map, unless the windows would cover most
of it. The numbers are the whole map's either way (``test_plan_clearance.py``); these tests
are about which cells get computed."""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy import ndimage

from namo_bt.planning import clearance
from namo_bt.planning.clearance import clearance_field
from namo_bt.planning.grid import OccupancyGrid, with_added

N = 50  # [cells] the map is N x N
RES = 0.05  # [m]


def _pillars() -> OccupancyGrid:
    """A walled room with a one-cell pillar every 6 cells: no free cell is more than about
    4.2 cells from an obstacle, so a new obstacle reaches only a few cells around itself."""
    occ = np.zeros((N, N), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[3::6, 3::6] = True
    return OccupancyGrid(occ, RES)


def _transforms_of(grid: OccupancyGrid, monkeypatch) -> list[tuple[int, int]]:
    """The shapes of the distance transforms computing ``grid``'s field runs (the real SciPy
    transform, recorded on the way)."""
    shapes: list[tuple[int, int]] = []

    def recorded(mask, *args, **kwargs):
        shapes.append(mask.shape)
        return ndimage.distance_transform_edt(mask, *args, **kwargs)

    monkeypatch.setattr(clearance, "ndimage", types.SimpleNamespace(
        distance_transform_edt=recorded, gaussian_filter=ndimage.gaussian_filter))
    clearance_field(grid)
    monkeypatch.undo()
    return shapes


def _grown(parent: OccupancyGrid, box: tuple[slice, slice]) -> OccupancyGrid:
    occ = parent.occupied.copy()
    occ[box] = True
    return with_added(parent, occ, [box])


def _whole(grid: OccupancyGrid):
    dist = ndimage.distance_transform_edt(~grid.occupied) * grid.resolution
    d_rows, d_cols = np.gradient(ndimage.gaussian_filter(dist, clearance.SMOOTHING), grid.resolution)
    return dist, d_cols, d_rows


SMALL_CHANGES = {
    "a block mid-floor": (slice(24, 26), slice(24, 26)),
    "a wide bar along the bottom": (slice(44, 46), slice(5, 45)),
    "a wide bar along the top": (slice(4, 6), slice(5, 45)),
    "a tall bar on the right": (slice(5, 45), slice(42, 44)),
    "a thick band across": (slice(26, 40), slice(2, 48)),  # its window: 20 x 48 cells, 38 % of the map
}


@pytest.mark.parametrize("box", SMALL_CHANGES.values(), ids=SMALL_CHANGES.keys())
def test_a_few_new_obstacles_update_the_parents_field_in_windows_around_them(box, monkeypatch):
    parent = _pillars()
    clearance_field(parent)  # the parent's own transform, whole, before the grown grid asks
    grown = _grown(parent, box)
    shapes = _transforms_of(grown, monkeypatch)
    assert shapes, "the new obstacles' distances were not computed"
    assert all(r * c <= N * N // 2 for r, c in shapes), f"a transform of {shapes} for {box}"
    assert all(np.array_equal(a, b) for a, b in zip(clearance_field(grown), _whole(grown), strict=True))


def test_a_grown_grid_computes_its_parents_field_first_and_caches_it():
    parent = _pillars()
    assert getattr(parent, "_clearance_field", None) is None
    grown = _grown(parent, (slice(24, 26), slice(24, 26)))
    clearance_field(grown)
    assert getattr(parent, "_clearance_field", None) is not None  # derived from the parent's
    assert clearance_field(parent)[0] is clearance.clearance_field(parent)[0]


def test_new_obstacles_reaching_most_of_the_map_get_the_whole_map_computed_once(monkeypatch):
    parent = _pillars()
    clearance_field(parent)
    grown = _grown(parent, (slice(8, 40), slice(8, 40)))  # its window: 38 x 38 of 50 x 50 cells
    assert _transforms_of(grown, monkeypatch) == [(N, N)]  # one transform, not windows adding up to more
    assert all(np.array_equal(a, b) for a, b in zip(clearance_field(grown), _whole(grown), strict=True))


def test_a_grown_grid_without_new_obstacles_has_its_parents_field():
    parent = _pillars()
    same = with_added(parent, parent.occupied.copy(), [(slice(10, 20), slice(10, 20))])
    assert all(a is b for a, b in zip(clearance_field(same), clearance_field(parent), strict=True))
