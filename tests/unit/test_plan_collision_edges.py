"""Collision checks at their edges: one answer per segment (a bool each), a polyline of one
point or of one segment, and segments that leave the map."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.collision import polyline_free, segments_free
from namo_bt.planning.grid import OccupancyGrid


def _wall() -> OccupancyGrid:
    occ = np.zeros((10, 10), bool)
    occ[:, 5] = True  # a wall at x = 0.5 .. 0.6
    return OccupancyGrid(occ, 0.1, (0.0, 0.0))


def test_segments_free_answers_one_bool_per_segment():
    p0 = [[0.1, 0.1], [0.1, 0.1], [0.7, 0.2]]
    p1 = [[0.4, 0.8], [0.8, 0.1], [0.9, 0.9]]
    free = segments_free(_wall(), p0, p1)
    assert free.dtype == bool and free.shape == (3,)
    assert free.tolist() == [True, False, True]  # west of the wall, through it, east of it


def test_a_segment_leaving_the_map_is_not_free():
    assert segments_free(_wall(), [[0.1, 0.1]], [[0.1, 1.2]]).tolist() == [False]
    assert segments_free(_wall(), [[0.1, 0.1]], [[0.1, 0.99]]).tolist() == [True]


@pytest.mark.parametrize("point, free", [((0.25, 0.25), True), ((0.55, 0.25), False), ((-0.1, 0.5), False)])
def test_a_one_point_polyline_is_free_where_its_point_is(point, free):
    assert polyline_free(_wall(), [point]) is free


@pytest.mark.parametrize("points, free", [
    ([(0.1, 0.1), (0.4, 0.9)], True),
    ([(0.1, 0.1), (0.9, 0.1)], False),  # both ends free, the segment crosses the wall
    ([(0.1, 0.1), (0.4, 0.9), (0.45, 0.2)], True),
    ([(0.1, 0.1), (0.4, 0.9), (0.8, 0.9)], False),  # only its last segment crosses
])
def test_a_polyline_is_free_when_every_segment_is(points, free):
    assert polyline_free(_wall(), points) is free
