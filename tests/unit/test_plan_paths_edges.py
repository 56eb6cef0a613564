"""Paths at their edges: polyline length, resampling's stations and refusals, unwrapped
headings, the greedy shortcut against a one-pair-at-a-time reference, the cells kept for it,
snapping at the map's edge and beyond the radius, the planner's distance field, its Path
fields and the reasons it logs for no path."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from namo_bt.planning.collision import segments_free
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import (
    GridPlanner,
    _turns,
    headings,
    path_length,
    plan_path,
    poses_from_points,
    resample,
    shortcut,
    snap_to_free,
)

RES = 0.1  # [m]


def _grid(occ: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(occ, RES, (0.0, 0.0))


def _octile(dr, dc):
    dr, dc = np.abs(dr), np.abs(dc)
    return np.maximum(dr, dc) - np.minimum(dr, dc) + math.sqrt(2) * np.minimum(dr, dc)


# ---------------------------------------------------------------------- polylines


def test_the_length_of_a_polyline_is_the_sum_of_its_segments():
    assert path_length([[0.0, 0.0], [3.0, 4.0], [3.0, 5.5]]) == pytest.approx(6.5)
    assert path_length([[1.0, 2.0]]) == 0.0
    assert path_length(np.zeros((0, 2))) == 0.0
    assert path_length([1.0, 2.0, 4.0, 2.0]) == pytest.approx(3.0)  # flat (x, y, x, y)


@pytest.mark.parametrize("spacing", [0.0, -0.25, math.nan])
def test_resampling_refuses_a_spacing_that_is_not_positive(spacing):
    with pytest.raises(ValueError, match=r"^spacing must be > 0, got"):
        resample([[0.0, 0.0], [1.0, 0.0]], spacing)


def test_resampling_refuses_an_empty_polyline():
    with pytest.raises(ValueError, match="^empty polyline$"):
        resample(np.zeros((0, 2)), 0.25)


def test_resampled_stations_are_every_spacing_and_the_end():
    # 1.1 m: stations 0, 0.25, ..., 1.0 and the end, the last gap shorter
    r = resample([[0.0, 0.0], [1.1, 0.0]], 0.25)
    assert np.allclose(r[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0, 1.1]) and np.allclose(r[:, 1], 0.0)
    # an exact multiple: the end is the last station, not added twice
    r = resample([[0.0, 0.0], [1.0, 0.0]], 0.25)
    assert np.allclose(r[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    # a tail shorter than 1e-9 of the length is not a station of its own: the last one moves
    r = resample([[0.0, 0.0], [1.0 + 1e-12, 0.0]], 0.25)
    assert len(r) == 5 and r[-1, 0] == 1.0 + 1e-12
    r = resample([[0.0, 0.0], [0.0, 1000.0 + 1e-7]], 250.0)  # 1e-7 m on 1 km: merged too
    assert len(r) == 5 and r[-1, 1] == 1000.0 + 1e-7
    r = resample([[0.0, 0.0], [0.0, 1.0 + 1e-8]], 0.25)  # 1e-8 m on 1 m: a station
    assert len(r) == 6 and r[-1, 1] == 1.0 + 1e-8


def test_resampling_follows_the_corners_and_skips_repeated_points():
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.5, 0.5]])
    r = resample(pts, 0.2)
    assert np.allclose(r, [[0.0, 0.0], [0.2, 0.0], [0.4, 0.0], [0.5, 0.1], [0.5, 0.3], [0.5, 0.5]])
    assert np.allclose(resample(pts[[0, 1, 3]], 0.2), r)
    # a polyline of one repeated point is that point
    same = resample([[0.3, 0.4], [0.3, 0.4], [0.3, 0.4]], 0.2)
    assert same.tolist() == [[0.3, 0.4]]


def test_headings_point_to_the_next_point_unwrapped():
    p = np.array([[0.0, 0.0], [-1.0, 0.01], [-2.0, -0.01], [-2.0, -1.0]])
    h = headings(p)
    assert h[0] == pytest.approx(math.atan2(0.01, -1.0))
    # across the -pi/pi seam the heading keeps growing instead of jumping a full turn
    assert h[1] == pytest.approx(2 * math.pi + math.atan2(-0.02, -1.0))
    assert h[2] == pytest.approx(1.5 * math.pi)  # south, a quarter turn left of west
    assert h[3] == h[2]  # the last repeats
    assert np.abs(np.diff(h)).max() < math.pi
    assert headings([[1.0, 1.0]]).tolist() == [0.0]
    assert headings(np.zeros((0, 2))).shape == (0,)
    poses = poses_from_points(p)
    assert poses.shape == (4, 3) and np.array_equal(poses[:, :2], p) and np.array_equal(poses[:, 2], h)


# ---------------------------------------------------------------------- shortcut


def _greedy(grid: OccupancyGrid, p: np.ndarray) -> np.ndarray:
    """The shortcut's rule one pair at a time: from each anchor, the point before the first
    one not visible from it (at least the next point; the last when all are visible)."""
    n = len(p)
    if n <= 2:
        return p
    keep, i = [0], 0
    while i < n - 1:
        j = n - 1
        for k in range(i + 1, n):
            if not segments_free(grid, p[i : i + 1], p[k : k + 1])[0]:
                j = max(k - 1, i + 1)
                break
        keep.append(j)
        i = j
    return p[keep]


_MAZE = np.zeros((30, 40), bool)
_MAZE[0:20, 10] = True
_MAZE[10:30, 20] = True
_MAZE[0:18, 30] = True
_MAZE[5, 12:18] = True


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([1, 2, 3, 48]))
def test_the_shortcut_keeps_the_farthest_visible_point_from_each_anchor(seed, chunk):
    grid = _grid(_MAZE)
    planner = GridPlanner(grid)
    rng = np.random.default_rng(seed)
    rows, cols = np.nonzero(~_MAZE)
    a, b = rng.choice(len(rows), 2, replace=False)
    found = planner.cell_path((int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b])))
    assert found is not None  # the maze is connected
    cells = found[0]
    p = grid.cell_to_world(cells[:, 0], cells[:, 1])
    got = shortcut(grid, p, chunk=chunk)
    assert np.array_equal(got, _greedy(grid, p))
    assert np.array_equal(got[0], p[0]) and np.array_equal(got[-1], p[-1])


def test_the_shortcut_steps_to_the_next_point_when_even_that_is_not_visible():
    occ = np.zeros((10, 10), bool)
    occ[:, 5] = True
    grid = _grid(occ)
    p = np.array([[0.25, 0.25], [0.85, 0.25], [0.85, 0.85], [0.95, 0.95]])  # the first step crosses the wall
    assert np.array_equal(shortcut(grid, p), p[[0, 1, 3]])


def test_a_short_polyline_is_its_own_shortcut_as_a_copy():
    grid = _grid(np.zeros((10, 10), bool))
    p = np.array([[0.15, 0.15], [0.85, 0.65]])
    out = shortcut(grid, p)
    assert np.array_equal(out, p) and not np.shares_memory(out, p)
    long_free = np.column_stack([np.linspace(0.05, 0.95, 200), np.full(200, 0.45)])
    assert np.array_equal(shortcut(grid, long_free), long_free[[0, -1]])


def test_the_cells_kept_for_the_shortcut_are_the_ends_the_turns_and_every_third():
    straight = np.column_stack([np.full(8, 2), np.arange(8)])
    assert _turns(straight).tolist() == [0, 3, 6, 7]
    assert _turns(straight, every=2).tolist() == [0, 2, 4, 6, 7]
    bent = np.array([[0, 0], [0, 1], [1, 2], [2, 3], [2, 4]])  # east, north-east twice, east
    assert _turns(bent).tolist() == [0, 1, 3, 4]
    assert _turns(bent[:2]).tolist() == [0, 1]
    assert _turns(bent[:1]).tolist() == [0]


# ---------------------------------------------------------------------- snapping


def test_snapping_at_the_maps_edge_and_beyond_the_radius():
    occ = np.zeros((10, 10), bool)
    occ[:, 0:3] = True
    grid = _grid(occ)
    # off the map beside a free edge cell: the nearest free centre within the radius
    assert snap_to_free(grid, (0.55, 1.02), 0.2).tolist() == pytest.approx([0.55, 0.95])
    # farther off the map than the search square: nothing
    assert snap_to_free(grid, (5.0, 5.0), 0.3) is None
    assert snap_to_free(grid, (-0.5, 0.5), 0.3) is None
    # a free centre inside the search square but beyond the radius does not count
    assert snap_to_free(grid, (0.15, 0.55), 0.1) is None
    assert snap_to_free(grid, (0.15, 0.55), 0.25).tolist() == pytest.approx([0.35, 0.55])
    # the nearest, not the first found
    assert snap_to_free(grid, (0.29, 0.57), 0.5).tolist() == pytest.approx([0.35, 0.55])


# ---------------------------------------------------------------------- the planner


def test_the_planner_keeps_its_settings_and_costs():
    occ = np.zeros((6, 8), bool)
    occ[2, 3] = True
    p = GridPlanner(_grid(occ), spacing=1, snap_radius=0.4, band=0)
    assert (p.spacing, p.snap_radius, p.band) == (1.0, 0.4, 0.0)
    assert all(isinstance(v, float) for v in (p.spacing, p.snap_radius, p.band))
    assert np.isinf(p.costs[2, 3]) and (p.costs[~occ] == 1.0).all()


def test_the_distance_field_is_the_octile_distance_from_the_snapped_start():
    occ = np.zeros((12, 16), bool)
    occ[:, 8] = True
    p = GridPlanner(_grid(occ))
    d = p.distances_from((0.35, 0.55))  # cell (5, 3)
    rr, cc = np.mgrid[0:12, 0:8]
    assert np.allclose(d[:, :8], _octile(rr - 5, cc - 3) * RES)
    assert np.isinf(d[:, 8:]).all()  # the wall and beyond it
    snapped = p.distances_from((0.82, 0.55))  # in the wall: from column 7's centre
    assert snapped[5, 7] == 0.0 and np.isinf(snapped[:, 8:]).all()
    wide = np.zeros((12, 16), bool)
    wide[:, 4:12] = True
    assert GridPlanner(_grid(wide)).distances_from((0.8, 0.55)) is None


def test_a_cell_path_is_the_cells_from_start_to_goal_and_their_octile_length():
    p = GridPlanner(_grid(np.zeros((10, 10), bool)))
    cells, cost = p.cell_path((1, 1), (4, 7))
    assert tuple(cells[0]) == (1, 1) and tuple(cells[-1]) == (4, 7)
    assert cost == pytest.approx(_octile(3, 6)) and len(cells) == 7
    occ = np.zeros((10, 10), bool)
    occ[:, 5] = True
    assert GridPlanner(_grid(occ)).cell_path((1, 1), (4, 7)) is None


def test_a_plan_has_its_waypoints_poses_lengths_and_ends():
    occ = np.zeros((20, 30), bool)
    occ[0:14, 15] = True
    grid = _grid(occ)
    straight = plan_path(grid, (0.55, 1.65), (2.55, 1.65), spacing=0.3)  # above the wall
    assert np.allclose(straight.waypoints[:, 0], [0.55, 0.85, 1.15, 1.45, 1.75, 2.05, 2.35, 2.55])
    assert np.allclose(plan_path(grid, (0.55, 1.65), (2.55, 1.65)).waypoints[:, 0], 0.55 + np.r_[0:2:0.25, 2.0])
    path = plan_path(grid, (0.55, 0.55), (2.55, 0.55), spacing=0.3)
    assert np.allclose(path.waypoints, resample(path.vertices, 0.3))
    assert np.array_equal(path.poses[:, :2], path.waypoints)
    assert np.array_equal(path.poses[:, 2], headings(path.waypoints))
    assert path.length == pytest.approx(path_length(path.vertices))
    planner = GridPlanner(grid)
    (sr,), (sc,) = grid.world_to_cell([0.55, 0.55])
    (gr,), (gc,) = grid.world_to_cell([2.55, 0.55])
    assert path.grid_length == pytest.approx(planner.cell_path((sr, sc), (gr, gc))[1] * RES)
    assert path.grid_length >= path.length
    assert path.start.tolist() == [0.55, 0.55] and path.goal.tolist() == [2.55, 0.55]
    assert not path.start_snapped and not path.goal_snapped
    # a tighter snap radius refuses what the default (0.3 m) snaps
    assert plan_path(grid, (1.54, 0.55), (2.55, 0.55)) is not None
    assert plan_path(grid, (1.54, 0.55), (2.55, 0.55), snap_radius=0.05) is None


def test_no_path_says_why_at_debug_level(caplog):
    occ = np.zeros((20, 30), bool)
    occ[:, 10:20] = True
    p = GridPlanner(_grid(occ))
    with caplog.at_level(logging.DEBUG, logger="namo_bt.planning.paths"):
        assert p.plan((1.5, 0.55), (2.55, 0.55)) is None
        assert p.plan((0.55, 0.55), (1.5, 0.55)) is None
        assert p.plan((0.55, 0.55), (2.55, 0.55)) is None
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == 3 and all(r.levelno == logging.DEBUG for r in caplog.records)
    assert msgs[0].startswith("no path: start [1.5  0.55] is occupied with no free cell within 0.30 m")
    assert msgs[1].startswith("no path: goal [1.5  0.55] is occupied with no free cell within 0.30 m")
    assert msgs[2].startswith("no path: goal [2.55 0.55] unreachable from start [0.55 0.55]")
    assert not p.reaches((1.5, 0.55), (2.55, 0.55)) and not p.reaches((0.55, 0.55), (1.5, 0.55))
    assert not p.reaches((0.55, 0.55), (2.55, 0.55)) and p.reaches((0.55, 0.55), (0.95, 1.85))
