"""Passage widths at the edges: argument checks, empty inputs, the map's edge as a wall, the
default range, and blockage widths when every waypoint is explored."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.widths import DEFAULT_MAX_RANGE, blockage_widths, passage_widths, ray_distances


def _open() -> OccupancyGrid:
    return OccupancyGrid(np.zeros((100, 200), bool), 0.05, (0.0, 0.0))  # 10 x 5 m


def test_origins_and_angles_must_pair_up():
    with pytest.raises(ValueError, match=r"^2 origins but 1 angles$"):
        ray_distances(_open(), [[1.0, 1.0], [2.0, 2.0]], [0.0])


def test_no_rays_and_no_poses_give_empty_results():
    assert ray_distances(_open(), np.zeros((0, 2)), []).shape == (0,)
    assert passage_widths(_open(), np.zeros((0, 3))).shape == (0,)


@pytest.mark.parametrize("origin, angle, expect", [
    ((1.0, 1.0), math.pi, 1.0),  # west to x = 0
    ((1.0, 1.2), -math.pi / 2, 1.2),  # south to y = 0
    ((9.5, 2.0), 0.0, 0.5),  # east to x = 10
    ((3.0, 4.25), math.pi / 2, 0.75),  # north to y = 5
    ((1.0, 1.0), -3 * math.pi / 4, math.sqrt(2)),  # into the corner
])
def test_a_ray_stops_at_the_maps_edge(origin, angle, expect):
    assert ray_distances(_open(), [origin], [angle], max_range=2.0)[0] == pytest.approx(expect, abs=1e-9)


def test_a_ray_from_off_the_map_has_distance_zero():
    assert ray_distances(_open(), [[-1.0, 1.0]], [0.0])[0] == 0.0


def test_the_default_range_is_three_metres_a_side():
    assert DEFAULT_MAX_RANGE == 3.0
    assert ray_distances(_open(), [[5.0, 2.5]], [0.0])[0] == pytest.approx(3.0)
    assert passage_widths(_open(), [[5.0, 2.5, math.pi / 2]])[0] == pytest.approx(6.0)


def test_the_nearest_of_several_obstacles_on_a_ray_counts():
    occ = np.zeros((100, 200), bool)
    occ[:, 60] = occ[:, 40] = occ[:, 80] = True  # walls at x = 2.0, 3.0, 4.0
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    assert ray_distances(g, [[1.0, 2.0], [3.5, 2.0]], [0.0, math.pi])[0] == pytest.approx(1.0)
    assert ray_distances(g, [[1.0, 2.0], [3.5, 2.0]], [0.0, math.pi])[1] == pytest.approx(0.45)


def test_the_width_is_left_plus_right_across_the_heading():
    occ = np.zeros((100, 200), bool)
    occ[:20, :] = True  # y < 1.0
    occ[:, 150:] = True  # x >= 7.5
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    # heading east: left (north) to the map's edge 4.0 - 1.5 capped at 3.0 + right (south) 0.5
    assert passage_widths(g, [[2.0, 1.5, 0.0]])[0] == pytest.approx(3.0 + 0.5)
    # heading north: left (west) to x = 0, right (east) to the wall at 7.5
    assert passage_widths(g, [[6.0, 3.0, math.pi / 2]])[0] == pytest.approx(3.0 + 1.5)


def test_blockage_widths_are_empty_where_everything_is_explored():
    class Everything:
        def is_explored(self, pts):
            return np.ones(len(pts), bool)

    class Nothing:
        def is_explored(self, pts):
            return np.zeros(len(pts), int)  # a 0/1 answer counts like a bool one

    poses = [[2.0, 2.0, 0.0], [3.0, 2.0, 0.0]]
    assert blockage_widths(_open(), poses, Everything()).shape == (0,)
    assert np.allclose(blockage_widths(_open(), poses, Nothing(), max_range=1.0), [2.0, 2.0])
