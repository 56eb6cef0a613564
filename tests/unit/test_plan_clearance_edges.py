"""``keep_clear`` returns ``vertices`` itself when nothing is moved (whatever the band's
samples are: no band, an empty path, a path with room to spare whose vertices Douglas-Peucker
would thin), and ``simplify`` keeps the points skimage's
``approximate_polygon`` keeps at the edges of its arguments (no tolerance, three points)."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.measure import approximate_polygon

from namo_bt.planning.clearance import keep_clear, simplify
from namo_bt.planning.grid import OccupancyGrid

RES = 0.05  # [m]


def _wall() -> OccupancyGrid:
    occ = np.zeros((40, 100), bool)
    occ[0:10, :] = True  # the floor's edge at y = 0.5
    return OccupancyGrid(occ, RES)


def test_no_band_leaves_even_a_path_into_an_obstacle_as_it_is():
    # the vertex at y = 0.49 is in the wall: a band of any width would push the samples there
    dip = np.array([[0.3, 0.6], [2.0, 0.49], [4.0, 0.6]])
    assert np.array_equal(keep_clear(_wall(), dip, band=0.0), dip)
    assert not np.array_equal(keep_clear(_wall(), dip, band=0.01), dip)  # (it would move)


def test_an_empty_path_is_returned_empty():
    out = keep_clear(_wall(), np.zeros((0, 2)))
    assert out.shape == (0, 2)


def test_a_path_with_room_keeps_all_its_vertices_even_straight_ones():
    # 1 m off the wall: nothing is moved, so the vertices come back as given, not simplified
    straight = np.array([[0.3, 1.5], [1.0, 1.5], [2.0, 1.5], [4.0, 1.5]])
    assert np.array_equal(keep_clear(_wall(), straight), straight)


@pytest.mark.parametrize("tolerance", [0.0, -0.01])
def test_simplify_without_a_tolerance_keeps_every_point(tolerance):
    line = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]])
    assert np.array_equal(simplify(line, tolerance), line)
    assert np.array_equal(simplify(line, tolerance), approximate_polygon(line, tolerance=tolerance))


@pytest.mark.parametrize("middle", [[1.0, 0.0], [1.0, 0.005], [1.0, 0.02]])
def test_simplify_of_three_points_drops_the_middle_one_within_the_tolerance(middle):
    pts = np.array([[0.0, 0.0], middle, [2.0, 0.0]])
    got = simplify(pts, 0.01)
    assert np.array_equal(got, approximate_polygon(pts, tolerance=0.01))
    assert len(got) == (2 if middle[1] <= 0.01 else 3)
