"""Belief regions on the grid: the bounding box of a dilated ellipse is tight, the mask of a
region near or off the map's edge is the region's cells on the map, the boxes of drawn regions
are recorded, and the disc kernel holds exactly the cells within its radius."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from namo_bt.estimators.observation import Ellipse
from namo_bt.planning.grid import (
    OccupancyGrid,
    disc_kernel,
    draw_regions,
    occupied_box,
    region_bbox,
    region_mask,
    with_added,
)


def _boundary(e: Ellipse, margin: float, n: int = 20001) -> np.ndarray:
    """Points of the ellipse's boundary moved out by ``margin`` along the normal (the
    boundary of the Minkowski sum with a disc)."""
    a, b = e.semi_axes
    t = np.linspace(0.0, 2 * math.pi, n)
    x, y = a * np.cos(t), b * np.sin(t)
    nx, ny = b * np.cos(t), a * np.sin(t)  # outward normal of (a cos t, b sin t)
    norm = np.hypot(nx, ny)
    x, y = x + margin * nx / norm, y + margin * ny / norm
    c, s = math.cos(e.angle), math.sin(e.angle)
    return np.column_stack([e.center[0] + c * x - s * y, e.center[1] + s * x + c * y])


@settings(max_examples=60, deadline=None)
@given(a=st.floats(0.01, 2.0), ratio=st.floats(0.05, 1.0), angle=st.floats(-1.5, 1.57),
       margin=st.floats(0.0, 1.0), cx=st.floats(-5, 5), cy=st.floats(-5, 5))
def test_the_bounding_box_of_a_dilated_ellipse_is_tight(a, ratio, angle, margin, cx, cy):
    e = Ellipse(np.array([cx, cy]), (a, a * ratio), angle)
    xmin, ymin, xmax, ymax = region_bbox(e, margin)
    pts = _boundary(e, margin)
    tol = 1e-6 * (1 + a + margin)
    assert xmin <= pts[:, 0].min() + tol and pts[:, 0].max() - tol <= xmax
    assert ymin <= pts[:, 1].min() + tol and pts[:, 1].max() - tol <= ymax
    # tight: the dense boundary reaches each side to within its sampling error
    slack = 1e-3 * (a + margin) + tol
    assert pts[:, 0].min() <= xmin + slack and pts[:, 0].max() >= xmax - slack
    assert pts[:, 1].min() <= ymin + slack and pts[:, 1].max() >= ymax - slack


def test_an_axis_aligned_ellipse_box_by_hand():
    e = Ellipse(np.array([1.0, 2.0]), (0.5, 0.2), math.pi / 2)  # major axis along y
    assert region_bbox(e, 0.1) == pytest.approx((1.0 - 0.3, 2.0 - 0.6, 1.0 + 0.3, 2.0 + 0.6))
    e = Ellipse(np.array([1.0, 2.0]), (0.5, 0.2), 0.0)
    assert region_bbox(e, 0.0) == pytest.approx((0.5, 1.8, 1.5, 2.2))


@pytest.mark.parametrize("broken", ["center", "semi_axes", "angle"])
def test_a_region_without_ellipse_attributes_has_no_box(broken):
    class Region:
        center, semi_axes, angle = np.array([1.0, 1.0]), (0.5, 0.2), 0.3

    r = Region()
    setattr(r, broken, "not a number")
    assert region_bbox(r, 0.1) is None


def _full_mask(g: OccupancyGrid, region, margin):
    rr, cc = np.mgrid[0 : g.shape[0], 0 : g.shape[1]]
    return region.contains(g.cell_to_world(rr.ravel(), cc.ravel()), margin).reshape(g.shape)


@pytest.mark.parametrize("centre", [(0.0, 0.0), (2.0, 0.05), (-0.2, 1.5), (3.05, 2.45), (1.5, 1.2)])
@pytest.mark.parametrize("angle", [0.0, 0.7, -1.2])
def test_a_region_mask_is_the_regions_cells_on_the_map(centre, angle):
    # regions over each edge and corner of a 3 x 2.5 m map, and one inside: the mask, placed at
    # its window, is exactly the map cells whose centres the dilated region holds
    g = OccupancyGrid(np.zeros((50, 60), bool), 0.05, (0.0, 0.0))
    e = Ellipse(np.array(centre), (0.4, 0.15), angle)
    rs, cs, inside = region_mask(g, e, 0.2)
    placed = np.zeros(g.shape, bool)
    placed[rs, cs] = inside
    full = _full_mask(g, e, 0.2)
    assert full.any() and np.array_equal(placed, full)
    assert inside.shape == (rs.stop - rs.start, cs.stop - cs.start)


@pytest.mark.parametrize("centre", [(-3.0, 1.0), (6.0, 1.0), (1.0, -3.0), (1.0, 6.0), (-3.0, -3.0)])
def test_a_region_off_the_map_has_an_empty_mask(centre):
    g = OccupancyGrid(np.zeros((50, 60), bool), 0.05, (0.0, 0.0))
    rs, cs, inside = region_mask(g, Ellipse(np.array(centre), (0.4, 0.15), 0.3), 0.2)
    assert inside.shape == (0, 0) and inside.dtype == bool
    assert (rs.start, rs.stop, cs.start, cs.stop) == (0, 0, 0, 0)
    assert np.array_equal(draw_regions(g, [Ellipse(np.array(centre), (0.4, 0.15), 0.3)], 0.2).occupied,
                          g.occupied)


def test_a_region_without_a_box_is_evaluated_on_the_whole_map():
    class Disc:
        def contains(self, pts, margin=0.0):
            return np.hypot(*(np.asarray(pts) - [0.1, 0.1]).T) <= margin

    g = OccupancyGrid(np.zeros((4, 5), bool), 0.1, (0.0, 0.0))
    rs, cs, inside = region_mask(g, Disc(), 0.15)
    assert (rs, cs) == (slice(0, 4), slice(0, 5))
    assert inside.tolist() == [[True, True, False, False, False],
                               [True, True, False, False, False],
                               [False] * 5, [False] * 5]


def test_drawn_regions_record_their_parent_and_windows():
    g = OccupancyGrid(np.zeros((50, 60), bool), 0.05, (0.0, 0.0))
    e1 = Ellipse(np.array([1.0, 1.0]), (0.3, 0.1), 0.0)
    e2 = Ellipse(np.array([2.0, 1.8]), (0.2, 0.2), 0.0)
    out = draw_regions(g, [e1, e2], [0.1, 0.3])
    parent, boxes = out.grown_from
    assert parent is g and len(boxes) == 2
    assert boxes == tuple(region_mask(g, e, m)[:2] for e, m in ((e1, 0.1), (e2, 0.3)))
    # every new obstacle lies in a recorded box, and each region got its own margin
    covered = np.zeros(g.shape, bool)
    for rs, cs in boxes:
        covered[rs, cs] = True
    assert out.occupied.any() and not (out.occupied & ~covered).any()
    assert np.array_equal(out.occupied, _full_mask(g, e1, 0.1) | _full_mask(g, e2, 0.3))
    # one scalar margin is every region's
    same = draw_regions(g, [e1, e2], 0.3).occupied
    assert np.array_equal(same, _full_mask(g, e1, 0.3) | _full_mask(g, e2, 0.3))


def test_with_added_keeps_the_geometry_and_says_what_it_grew_from():
    g = OccupancyGrid(np.zeros((3, 4), bool), 0.1, (1.0, 2.0))
    occ = g.occupied.copy()
    occ[1, 2] = True
    box = (slice(1, 2), slice(2, 3))
    out = with_added(g, occ, [box])
    assert out.grown_from == (g, (box,))
    assert out.resolution == 0.1 and out.origin == (1.0, 2.0) and out.occupied.tolist()[1] == [False, False, True, False]


@pytest.mark.parametrize("cells, box", [
    ([], None),
    ([(2, 3)], (slice(2, 3), slice(3, 4))),
    ([(0, 4), (3, 1)], (slice(0, 4), slice(1, 5))),
    ([(1, 0), (1, 5), (2, 2)], (slice(1, 3), slice(0, 6))),
])
def test_the_occupied_box_is_the_smallest_window_holding_every_true_cell(cells, box):
    mask = np.zeros((4, 6), bool)
    for r, c in cells:
        mask[r, c] = True
    assert occupied_box(mask) == box


def _brute_kernel(r: float) -> np.ndarray:
    k = max(int(math.ceil(r - 1e-9)), 0)
    i, j = np.mgrid[-k : k + 1, -k : k + 1]
    return (np.hypot(i, j) <= r + 1e-9).astype(np.uint8)


@pytest.mark.parametrize("r", [0.0, 0.5, 1.0, 1.2, 1.5, 2.0, math.sqrt(2), math.sqrt(5), 3.7, 6.0])
def test_the_disc_kernel_holds_the_cells_within_its_radius_and_no_wider_square(r):
    k = disc_kernel(r)
    assert k.dtype == np.uint8
    assert np.array_equal(k, _brute_kernel(r))
    assert k.shape == (2 * math.ceil(r - 1e-9) + 1,) * 2


def test_a_negative_radius_kernel_is_the_centre_cell():
    assert disc_kernel(-1.0).tolist() == [[1]]
