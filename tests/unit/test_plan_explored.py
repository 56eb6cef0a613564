"""Explored map: field of view, range, occlusion by the static map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.explored import ExploredMap
from namo_bt.planning.grid import OccupancyGrid


def _room(wall: bool) -> OccupancyGrid:
    occ = np.zeros((120, 200), bool)  # 10 x 6 m at 0.05 m
    if wall:
        occ[40:80, 80:82] = True  # a wall at x = 4.0 .. 4.1, y = 2 .. 4
    return OccupancyGrid(occ, 0.05, (0.0, 0.0))


def test_fov_and_range():
    m = ExploredMap(_room(False), horizontal_fov=1.2, range_max=6.0)
    assert not m.is_explored([[2.0, 3.0]])[0]
    m.update((1.0, 3.0, 0.0))
    # ahead within range, inside the FOV
    assert m.is_explored([[3.0, 3.0], [6.5, 3.0], [4.0, 4.5]]).all()
    # behind, beyond range, outside the +-0.6 rad cone
    assert not m.is_explored([[0.5, 3.0], [7.2, 3.0], [2.0, 5.0]]).any()
    # every free cell of the cone (apart from the 2 cells nearest the apex) is marked
    rr, cc = np.mgrid[0:120, 0:200]
    xy = m.grid.cell_to_world(rr.ravel(), cc.ravel())
    d = np.hypot(xy[:, 0] - 1.0, xy[:, 1] - 3.0)
    bearing = np.abs(np.arctan2(xy[:, 1] - 3.0, xy[:, 0] - 1.0))
    cone = (d <= 5.9) & (d > 0.1) & (bearing <= 0.58)
    assert m.is_explored(xy[cone]).mean() > 0.995
    # cells partly inside the cone are seen: "outside" is farther than half a cell diagonal
    half_diag = 0.05 / math.sqrt(2)
    off_cone = (bearing > 0.6) & (d * np.sin(np.minimum(bearing - 0.6, math.pi / 2)) > half_diag)
    outside = (d > 6.0 + half_diag) | off_cone
    assert not m.is_explored(xy[outside]).any()


def test_occlusion_by_static_map():
    m = ExploredMap(_room(True), horizontal_fov=1.2, range_max=6.0)
    m.update((1.0, 3.0, 0.0))
    assert m.is_explored([[3.5, 3.0]])[0]  # in front of the wall
    assert m.is_explored([[4.02, 3.0]])[0]  # the wall's face is seen
    assert not m.is_explored([[5.0, 3.0], [6.5, 2.5], [6.5, 3.5]]).any()  # its shadow
    assert m.is_explored([[6.0, 1.0]])[0]  # beside the shadow
    # the same map without the wall sees the shadow region
    m2 = ExploredMap(_room(False), horizontal_fov=1.2, range_max=6.0)
    m2.update((1.0, 3.0, 0.0))
    assert m2.is_explored([[5.0, 3.0], [6.5, 2.5]]).all()


def test_extra_occluders_and_accumulation():
    g = _room(False)
    mo = np.zeros(g.shape, bool)
    mo[55:65, 60:70] = True  # a box at x 3.0..3.5, y 2.75..3.25
    m = ExploredMap(g, 1.2, 6.0)
    m.update((1.0, 3.0, 0.0), occluders=mo)
    assert not m.is_explored([[5.0, 3.0]])[0]
    m.update((9.0, 3.0, math.pi))  # from the other side, no occluder
    assert m.is_explored([[5.0, 3.0], [1.5, 3.0]]).all()
    before = m.explored_fraction()
    m.update((5.0, 0.5, math.pi / 2))
    assert m.explored_fraction() > before
    assert not m.is_explored([[-1.0, 0.0]])[0]  # outside the map
    m.reset()
    assert m.explored_fraction() == 0.0


def test_from_robot_config():
    m = ExploredMap.from_config(_room(False))
    assert m.horizontal_fov == pytest.approx(1.2) and m.range_max == pytest.approx(6.0)
