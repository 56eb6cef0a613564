"""Occupancy grid at its edges: windows clipped to the map, the planning map's defaults, the
grid's extents and free area, and the checks of its arguments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid, inflate, planning_grid


def _tall() -> OccupancyGrid:
    """7 rows x 4 columns at 0.1 m, origin (1, -1): x in [1, 1.4), y in [-1, -0.3); each cell
    marked by its index so that a window shows which cells it holds."""
    occ = np.zeros((7, 4), bool)
    occ[::2, 1] = True
    occ[3, 3] = True
    return OccupancyGrid(occ, 0.1, (1.0, -1.0))


def _check_window(g, w, r0, c0):
    rows, cols = w.shape
    assert np.array_equal(w.occupied, g.occupied[r0 : r0 + rows, c0 : c0 + cols])
    assert w.resolution == g.resolution
    assert np.allclose(w.cell_to_world([0, rows - 1], [0, cols - 1]),
                       g.cell_to_world([r0, r0 + rows - 1], [c0, c0 + cols - 1]))


@pytest.mark.parametrize("centre, half, cells", [
    # a window inside the map: 2 cells each side of the centre's cell (3, 2)
    ((1.25, -0.65), 0.2, (slice(1, 6), slice(0, 4))),
    # one overlapping the top-right corner keeps the cells that are on the map
    ((1.45, -0.25), 0.2, (slice(5, 7), slice(2, 4))),
    # one overlapping the bottom-left corner
    ((0.95, -1.05), 0.15, (slice(0, 2), slice(0, 2))),
])
def test_a_window_holds_the_map_cells_within_half_size_of_its_centre(centre, half, cells):
    g = _tall()
    w, r0, c0 = g.window(centre, half)
    assert (r0, c0) == (cells[0].start, cells[1].start)
    assert w.shape == (cells[0].stop - cells[0].start, cells[1].stop - cells[1].start)
    _check_window(g, w, r0, c0)


@pytest.mark.parametrize("centre, edge", [
    ((5.0, 5.0), (6, 3)),  # far above and right: the top-right cell
    ((-5.0, -5.0), (0, 0)),  # far below and left: the bottom-left cell
    ((1.25, 5.0), (6, None)),  # far above: the top row
    ((5.0, -0.65), (None, 3)),  # far right: the right column
])
def test_a_window_centred_off_the_map_is_the_nearest_edge_not_empty(centre, edge):
    # a grid cannot be empty: with no cell within half_size, the window is the map's nearest edge
    g = _tall()
    w, r0, c0 = g.window(centre, 0.2)
    r_edge, c_edge = edge
    if r_edge is not None:
        assert r0 == r_edge and w.shape[0] == 1
    if c_edge is not None:
        assert c0 == c_edge and w.shape[1] == 1
    _check_window(g, w, r0, c0)


def test_extents_free_area_and_free_points():
    g = _tall()
    assert g.shape == (7, 4)
    assert g.width == pytest.approx(0.4) and g.height == pytest.approx(0.7)
    n_free = 28 - 4 - 1
    assert g.free_area == pytest.approx(n_free * 0.01)
    pts = g.cell_to_world([0, 0, 3], [0, 1, 3])
    assert g.is_free(pts).tolist() == [True, False, False]
    assert not g.is_free([[0.0, 0.0]])[0]  # off the map


@pytest.mark.parametrize("occ", [np.zeros((0, 3), bool), np.zeros((3, 0), bool), np.zeros(4, bool),
                                 np.zeros((2, 2, 2), bool)])
def test_a_grid_must_be_a_non_empty_2d_array(occ):
    with pytest.raises(ValueError, match=r"^occupied must be a non-empty 2-D array, got shape"):
        OccupancyGrid(occ, 0.1)


@pytest.mark.parametrize("res", [0.0, -0.1, math.inf, math.nan])
def test_a_grid_needs_a_finite_positive_resolution(res):
    with pytest.raises(ValueError, match=r"^resolution must be > 0, got"):
        OccupancyGrid(np.zeros((2, 2), bool), res)


def test_a_grid_holds_bools_floats_and_a_float_origin():
    g = OccupancyGrid([[0, 2], [1, 0]], 1, (1, 2))
    assert g.occupied.dtype == bool and g.occupied.tolist() == [[False, True], [True, False]]
    assert type(g.resolution) is float and g.origin == (1.0, 2.0) and type(g.origin[0]) is float


@pytest.mark.parametrize("radius", [-0.01, math.inf, math.nan])
def test_inflate_refuses_a_negative_or_infinite_radius(radius):
    with pytest.raises(ValueError, match=r"^radius must be finite and >= 0"):
        inflate(OccupancyGrid(np.zeros((3, 3), bool), 0.1), radius)


def test_inflating_by_less_than_a_cell_is_a_copy_not_the_same_array():
    g = _tall()
    out = inflate(g, 0.04)
    assert np.array_equal(out.occupied, g.occupied) and out.occupied is not g.occupied
    assert out.resolution == g.resolution and out.origin == g.origin


class _Disc:
    def __init__(self, c):
        self.c = np.asarray(c, float)

    def contains(self, pts, margin=0.0):
        return np.hypot(*(np.asarray(pts) - self.c).T) <= margin


def test_the_planning_map_dilates_regions_by_the_robot_radius_when_no_mo_radius_is_given():
    static = OccupancyGrid(np.zeros((40, 40), bool), 0.1)
    g = planning_grid(static, 0.3, [_Disc([2.0, 2.0])])
    assert g.is_occupied([[2.0, 2.25]])[0] and not g.is_occupied([[2.0, 2.45]])[0]
    # with an MO radius, the two add up
    g = planning_grid(static, 0.3, [_Disc([2.0, 2.0])], mo_radius=0.2)
    assert g.is_occupied([[2.0, 2.45]])[0] and not g.is_occupied([[2.0, 2.65]])[0]


def test_the_planning_map_is_the_given_inflated_grid_when_there_are_no_regions():
    static = _tall()
    inflated = static.inflate(0.1)
    assert planning_grid(static, 0.1, inflated=inflated) is inflated
    # and the regions are drawn on it, not on a new inflation
    g = planning_grid(static, 0.1, [_Disc([1.2, -0.5])], inflated=inflated)
    assert np.array_equal(g.occupied & inflated.occupied, inflated.occupied)
    assert g.grown_from[0] is inflated
