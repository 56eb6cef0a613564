"""Blockage widths keep exactly the waypoints the explored map calls unexplored, in order, for
any 0/1 answer of ``is_explored``."""

from __future__ import annotations

import numpy as np

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.widths import blockage_widths, passage_widths


class _Answer:
    def __init__(self, seen):
        self.seen = seen

    def is_explored(self, pts):
        assert len(pts) == len(self.seen)
        return np.asarray(self.seen, dtype=int)


def _same(got, expected):
    assert got.shape == expected.shape and np.allclose(got, expected)


def test_blockage_widths_are_the_passage_widths_of_the_unexplored_waypoints_in_order():
    occ = np.zeros((100, 200), bool)
    occ[:20, :] = True  # y < 1.0
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    poses = np.array([[2.0, 1.5, 0.0], [3.0, 2.0, 0.0], [4.0, 2.5, 0.0]])  # 0.5, 1.0, 1.5 m off the wall
    each = passage_widths(g, poses, max_range=1.0)
    assert np.allclose(each, [1.5, 2.0, 2.0])
    _same(blockage_widths(g, poses, _Answer([0, 0, 0]), max_range=1.0), each)
    _same(blockage_widths(g, poses, _Answer([0, 1, 1]), max_range=1.0), each[:1])
    _same(blockage_widths(g, poses, _Answer([1, 0, 1]), max_range=1.0), each[1:2])
