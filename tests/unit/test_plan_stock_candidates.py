"""Stock search, every candidate: with an ``accept`` that turns each one down, a spacing of 0
and no limit, the search asks each candidate once, best first (ties in cell order), and the
candidates are exactly the cells a brute-force reading of the module's rules gives (near the MO,
free, reachable, off the path, clear of the static map, wide enough); the defaults of
``max_rejected``, ``rejected_spacing`` and ``min_width``; each bar is "at least"."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from namo_bt.planning.collision import crossed_cells
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.stock import find_stock_pose

ROBOT_R, MO_R, RES = 0.3, 0.25, 0.1
MO, APPROACH = np.array([4.55, 4.05]), np.array([3.95, 4.05])
PATH = np.array([[0.55, 5.55], [8.55, 5.55]])
SR, WALL = 1.5, 1.5  # search radius, wall clearance [m]


def _static():
    occ = np.zeros((80, 90), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    # a wall 0.6 m below the searched window (rows 20..60), within WALL of its lowest candidates
    occ[12:14, 30:60] = True
    return OccupancyGrid(occ, RES, (0.0, 0.0))


def _all(static, grid, **kw):
    """Every candidate the search asks ``accept`` about, in order."""
    asked = []
    kw.setdefault("rejected_spacing", 0.0)
    kw.setdefault("max_rejected", 10**6)
    found = find_stock_pose(grid, static, MO, APPROACH, PATH, MO_R, ROBOT_R, search_radius=SR,
                            wall_clearance=WALL, accept=lambda s: asked.append(s) or False, **kw)
    assert found is None
    return asked


def _octile_from(free, start):
    """Dijkstra over 8-connected free cells, unit cost a side [cells]."""
    dist = np.full(free.shape, np.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr or dc) and 0 <= rr < free.shape[0] and 0 <= cc < free.shape[1] and free[rr, cc]:
                    nd = d + (math.sqrt(2) if dr and dc else 1.0)
                    if nd < dist[rr, cc]:
                        dist[rr, cc] = nd
                        heapq.heappush(heap, (nd, (rr, cc)))
    return dist


def _reference(static, grid, path_clearance):
    """Cells (row, col) -> (carry [m], path distance [m], clearance [m]) by the module's rules,
    computed by brute force, and the cells too near a bar to call (within 1e-6 m of it)."""
    win = (slice(20, 61), slice(25, 66))  # the window: 2.0 m (20 cells) around the MO's cell (40, 45)
    free = ~grid.occupied[win]
    carry = _octile_from(free, (40 - 20, 39 - 25)) * RES
    _, pr, pc = crossed_cells(grid, PATH[:-1], PATH[1:])
    obst = np.vstack([np.argwhere(static.occupied),
                      [(r, c) for r in range(-1, 81) for c in (-1, 90)],
                      [(r, c) for r in (-1, 80) for c in range(90)]])
    out, unsure = {}, set()
    for r in range(20, 61):
        for c in range(25, 66):
            x, y = (c + 0.5) * RES, (r + 0.5) * RES
            if math.hypot(x - MO[0], y - MO[1]) > SR or grid.occupied[r, c] or not math.isfinite(carry[r - 20, c - 25]):
                continue
            to_path = float(np.hypot(pr - r, pc - c).min()) * RES
            clear = (float(np.hypot(obst[:, 0] - r, obst[:, 1] - c).min()) - 0.5) * RES
            if abs(to_path - path_clearance) < 1e-6 or abs(clear - WALL) < 1e-6:
                unsure.add((r, c))
            elif to_path >= path_clearance and clear >= WALL:
                out[(r, c)] = (float(carry[r - 20, c - 25]), to_path, clear)
    return out, unsure


def test_every_candidate_is_asked_once_best_first_and_they_are_the_rule_s_cells():
    static = _static()
    grid = static.inflate(ROBOT_R)
    asked = _all(static, grid)
    cells = [tuple(int(v) for v in np.floor(s.xy / RES)[::-1]) for s in asked]
    assert len(set(cells)) == len(cells)  # once each
    ref, unsure = _reference(static, grid, MO_R + ROBOT_R + 0.15)
    assert len(ref) > 300
    assert set(cells) - unsure == set(ref)
    for s, cell in zip(asked, cells, strict=True):
        if cell in ref:
            carry, to_path, clear = ref[cell]
            assert s.carry_distance == pytest.approx(carry, abs=1e-9)
            assert s.path_distance == pytest.approx(to_path, abs=1e-5)
            # seen up to pad cells beyond the window (ceil(WALL / RES) + 2), and capped there
            assert s.clearance == pytest.approx(min(clear, (17 - 0.5) * RES), abs=1e-5)
        assert s.width >= 2 * MO_R + 4 * ROBOT_R - 1e-9
    # best first, and equal scores in cell order (row, then column)
    keys = [(s.carry_distance + s.path_distance, cell) for s, cell in zip(asked, cells, strict=True)]
    assert keys == sorted(keys)
    assert sum(a[0] == b[0] for a, b in zip(keys, keys[1:], strict=False)) > 10  # the room's symmetry gives ties


def test_candidates_within_the_spacing_of_one_turned_down_are_not_asked():
    static = _static()
    grid = static.inflate(ROBOT_R)
    every = _all(static, grid)
    spacing = 0.35
    expected = []  # greedy over the full order: skip what is nearer than the spacing to one asked
    for s in every:
        if all(math.dist(s.xy, t.xy) >= spacing for t in expected):
            expected.append(s)
    got = _all(static, grid, rejected_spacing=spacing)
    assert [s.xy.tolist() for s in got] == [s.xy.tolist() for s in expected]
    assert any(abs(s.x - t.x) < spacing <= math.dist(s.xy, t.xy) for s in got for t in got)
    assert any(abs(s.y - t.y) < spacing <= math.dist(s.xy, t.xy) for s in got for t in got)


def test_the_defaults_turn_down_16_and_skip_within_25_cm():
    static = _static()
    grid = static.inflate(ROBOT_R)
    every = _all(static, grid)
    asked = []
    assert find_stock_pose(grid, static, MO, APPROACH, PATH, MO_R, ROBOT_R, search_radius=SR, wall_clearance=WALL,
                           accept=lambda s: asked.append(s) or False) is None
    assert len(asked) == 16
    expected = []
    for s in every:
        if all(math.dist(s.xy, t.xy) >= 0.25 for t in expected):
            expected.append(s)
    assert [s.xy.tolist() for s in asked] == [s.xy.tolist() for s in expected[:16]]


def test_a_candidate_exactly_at_each_bar_is_taken():
    # a 0.25 m grid: cell centres, their distances and the chords are exact in binary
    occ = np.zeros((24, 24), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    static = OccupancyGrid(occ, 0.25, (0.0, 0.0))
    grid = static.inflate(0.25)
    mo, approach, path = np.array([3.125, 3.125]), np.array([2.625, 3.125]), np.array([[0.375, 5.625], [5.625, 5.625]])

    def in_order(**kw):
        seen = []
        kw.setdefault("rejected_spacing", 0.0)
        find_stock_pose(grid, static, mo, approach, path, 0.25, 0.25, max_rejected=10**6,
                        accept=lambda s: seen.append(s) or False, **kw)
        return seen

    def asked(**kw):
        return {(s.x, s.y): s for s in in_order(**kw)}

    bars = dict(search_radius=1.0, path_clearance=0.5, wall_clearance=1.5, min_width=1.0)
    base = asked(**bars)
    assert (4.125, 3.125) in base and (4.375, 3.125) not in base  # 1.0 m from the MO, not 1.25
    # each bar set to a candidate's own value keeps it
    s = max(base.values(), key=lambda s: s.path_distance)
    assert (s.x, s.y) in asked(**{**bars, "path_clearance": s.path_distance})
    s = min(base.values(), key=lambda s: s.clearance)
    assert s.clearance == 1.625  # 7 cells from the top wall's centres, seen (not the cap)
    assert (s.x, s.y) in asked(**{**bars, "wall_clearance": s.clearance})
    s = min(base.values(), key=lambda s: s.width)
    assert (s.x, s.y) in asked(**{**bars, "min_width": s.width})
    # a candidate exactly the spacing (0.5 m, two cells) from one turned down is asked
    every = in_order(**bars)
    expected = []
    for s in every:
        if all(np.hypot(s.x - t.x, s.y - t.y) >= 0.5 for t in expected):
            expected.append(s)
    got = in_order(**{**bars, "rejected_spacing": 0.5})
    assert [s.xy.tolist() for s in got] == [s.xy.tolist() for s in expected]
    assert any(np.hypot(s.x - t.x, s.y - t.y) == 0.5 for s in got for t in got)


def test_the_default_width_bar_is_the_mo_s_diameter_and_four_robot_radii():
    # a 1.4 m corridor along x: its chords are 1.4 m, at least 2 x 0.25 + 4 x 0.2 = 1.3 m
    occ = np.zeros((40, 120), bool)
    occ[:12] = occ[26:] = True  # free rows 12..25: y in [1.2, 2.6)
    occ[:, 0] = occ[:, -1] = True
    static = OccupancyGrid(occ, RES, (0.0, 0.0))
    grid = static.inflate(0.2)
    kw = dict(path_clearance=0.0, wall_clearance=0.0, max_rejected=10**6, rejected_spacing=0.0)
    seen = []
    find_stock_pose(grid, static, [6.05, 1.95], [5.05, 1.95], [[0.5, 1.95], [0.6, 1.95]], 0.25, 0.2,
                    accept=lambda s: seen.append(s) or False, **kw)
    assert seen and max(s.width for s in seen) == pytest.approx(1.4)
    again = []
    find_stock_pose(grid, static, [6.05, 1.95], [5.05, 1.95], [[0.5, 1.95], [0.6, 1.95]], 0.25, 0.2,
                    accept=lambda s: again.append(s) or False, min_width=1.4 + 1e-6, **kw)
    assert again == []  # the bar binds: a wider one takes none
    exact = []
    find_stock_pose(grid, static, [6.05, 1.95], [5.05, 1.95], [[0.5, 1.95], [0.6, 1.95]], 0.25, 0.2,
                    accept=lambda s: exact.append(s) or False, min_width=max(s.width for s in seen), **kw)
    assert exact  # at least the bar: a chord of just the bar's width is wide enough


def test_two_grids_of_another_geometry_are_refused_with_the_whole_message():
    static = _static()
    shifted = OccupancyGrid(static.occupied, RES, (0.1, 0.0))
    with pytest.raises(ValueError, match=r"^grid and static_grid must have the same geometry$"):
        find_stock_pose(static.inflate(ROBOT_R), shifted, MO, APPROACH, PATH, MO_R, ROBOT_R)
