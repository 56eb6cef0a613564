"""Grid planner: optimal (vs scipy Dijkstra), collision-free, smoothed, resampled, snapping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.clearance import DEFAULT_BAND, clearance_at
from namo_bt.planning.collision import crossed_cells, polyline_free, segments_free
from namo_bt.planning.paths import GridPlanner, path_length, plan_path, resample, snap_to_free

RES = 0.05


def traversed_cells(grid, p0, p1):
    """Reference for :func:`crossed_cells`, made another way: every segment's grid-line
    crossings sorted along it, each piece between two named by its midpoint's cell (pieces
    shorter than 1e-9 of the segment dropped; a zero-length segment keeps its own cell).
    Returns (segment index, rows, cols)."""
    a = np.asarray(p0, dtype=float).reshape(-1, 2)
    b = np.asarray(p1, dtype=float).reshape(-1, 2)
    m = len(a)
    res = grid.resolution
    u0 = (a - grid.origin) / res  # continuous cell coordinates (x -> col, y -> row)
    du = (b - a) / res
    ts = [np.zeros(m), np.ones(m)]
    ids = [np.arange(m), np.arange(m)]
    for axis in (0, 1):
        lo = np.minimum(u0[:, axis], u0[:, axis] + du[:, axis])
        hi = np.maximum(u0[:, axis], u0[:, axis] + du[:, axis])
        kmin = np.floor(lo) + 1.0
        n = np.maximum(np.ceil(hi) - kmin, 0).astype(np.int64)
        n[np.abs(du[:, axis]) < 1e-12] = 0
        seg = np.repeat(np.arange(m), n)
        k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        ts.append((kmin[seg] + k - u0[seg, axis]) / du[seg, axis])
        ids.append(seg)
    t = np.concatenate(ts)
    sid = np.concatenate(ids)
    order = np.argsort(sid * 2.0 + t, kind="stable")  # by segment, then t in [0, 1]
    t, sid = t[order], sid[order]
    ok = (sid[1:] == sid[:-1]) & (t[1:] - t[:-1] > 1e-9)
    # a zero-length segment still occupies its cell
    zero = np.flatnonzero(np.hypot(du[:, 0], du[:, 1]) < 1e-12)
    mid = 0.5 * (t[1:] + t[:-1])[ok]
    seg = np.concatenate([sid[1:][ok], zero])
    mid = np.concatenate([mid, np.zeros(len(zero))])
    pts = u0[seg] + mid[:, None] * du[seg]
    return seg, np.floor(pts[:, 1]).astype(np.int64), np.floor(pts[:, 0]).astype(np.int64)


def _random_grid(seed: int, shape=(60, 80), density=0.25) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    occ = rng.random(shape) < density * 0.1
    g = OccupancyGrid(occ, RES, (-1.0, 0.5))
    # blobs of obstacles: inflate random seeds a little, then a few walls
    g = g.inflate(RES * rng.uniform(1.0, 3.0))
    occ = g.occupied.copy()
    for _ in range(3):
        r = rng.integers(0, shape[0])
        c0, c1 = sorted(rng.integers(0, shape[1], 2))
        occ[r, c0:c1] = True
    return OccupancyGrid(occ, RES, (-1.0, 0.5))


def _reference_dijkstra(occ: np.ndarray, start: tuple[int, int], res: float) -> np.ndarray:
    """Octile distances [m] from ``start`` on the 8-connected graph of free cells."""
    h, w = occ.shape
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, wts = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = idx[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)]
        b = idx[max(0, dr) : h - max(0, -dr) + (0 if dr >= 0 else 0), max(0, dc) : w - max(0, -dc)]
        fa = ~occ.ravel()[a.ravel()]
        fb = ~occ.ravel()[b.ravel()]
        ok = fa & fb
        rows.append(a.ravel()[ok])
        cols.append(b.ravel()[ok])
        wts.append(np.full(ok.sum(), math.hypot(dr, dc) * res))
    g = coo_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w))
    d = dijkstra(g.tocsr(), directed=False, indices=idx[start])
    return d.reshape(h, w)


@pytest.mark.parametrize("seed", range(12))
def test_paths_optimal_collision_free_and_smoothed(seed):
    rng = np.random.default_rng(100 + seed)
    grid = _random_grid(seed)
    planner = GridPlanner(grid, spacing=0.25, band=0.0)  # the shortest path, tangent to corners
    banded = GridPlanner(grid, spacing=0.25)
    free = np.argwhere(~grid.occupied)
    labels, _ = ndimage.label(~grid.occupied, structure=np.ones((3, 3)))
    big = np.bincount(labels[~grid.occupied]).argmax()
    main = free[labels[tuple(free.T)] == big]
    s_cell = main[rng.integers(len(main))]
    ref = _reference_dijkstra(grid.occupied, tuple(s_cell), RES)
    reach = np.isfinite(ref[tuple(free.T)])
    goals = list(free[reach][rng.choice(reach.sum(), 4, replace=False)])
    if (~reach).any():
        goals.append(free[~reach][rng.integers((~reach).sum())])
    start = grid.cell_to_world([s_cell[0]], [s_cell[1]])[0]
    n_found = 0
    for g_cell in goals:
        goal = grid.cell_to_world([g_cell[0]], [g_cell[1]])[0]
        path = planner.plan(start, goal)
        expect = ref[tuple(g_cell)]
        if not math.isfinite(expect):
            assert path is None
            continue
        n_found += 1
        assert path is not None
        # as short as the reference Dijkstra (octile-exact)
        assert path.grid_length == pytest.approx(expect, rel=1e-9, abs=1e-9)
        # smoothing only shortens, never below the straight line
        assert path.length <= path.grid_length + 1e-9
        assert path.length >= math.dist(start, goal) - 1e-9
        # the clearance band moves the path off the edges, free and a little longer at most
        kept = banded.plan(start, goal)
        assert kept.grid_length == path.grid_length
        assert polyline_free(grid, kept.vertices)
        assert kept.length <= 1.2 * path.length + 0.1  # random clutter: up to ~15% in narrow gaps
        assert kept.vertices[0] == pytest.approx(path.vertices[0])
        assert kept.vertices[-1] == pytest.approx(path.vertices[-1])
        # collision-free on the grid (exact cell traversal) and densely sampled
        assert polyline_free(grid, path.vertices)
        assert grid.is_free(path.waypoints).all()
        dense = resample(path.vertices, RES / 10)
        assert grid.is_free(dense).all()
        # fixed spacing, end points exact
        gaps = np.hypot(*np.diff(path.waypoints, axis=0).T)
        assert gaps.max() <= 0.25 + 1e-9
        assert len(path.waypoints) == math.ceil(path.length / 0.25 - 1e-9) + 1
        assert np.allclose(path.waypoints[0], start) and np.allclose(path.waypoints[-1], goal)
        assert path.poses.shape == (len(path.waypoints), 3)
    assert n_found == 4


def test_straight_line_in_open_space_and_tie_breaking_independent():
    g = OccupancyGrid(np.zeros((100, 100), bool), RES, (0.0, 0.0))
    # many octile paths of equal length exist; after smoothing it is the straight line
    p = plan_path(g, (0.3, 0.4), (4.1, 2.2))
    assert p.length == pytest.approx(math.dist((0.3, 0.4), (4.1, 2.2)), rel=1e-9)
    assert len(p.vertices) == 2
    # headings along the path
    assert np.allclose(p.poses[:, 2], math.atan2(1.8, 3.8))
    # mirror symmetry: the transposed problem gives the same length
    q = plan_path(g, (0.4, 0.3), (2.2, 4.1))
    assert q.length == pytest.approx(p.length)


def test_detour_around_wall_hugs_corner_without_a_band_and_keeps_the_band_with_one():
    occ = np.zeros((80, 80), bool)
    occ[0:60, 40] = True
    g = OccupancyGrid(occ, RES, (0.0, 0.0))
    kept = plan_path(g, (1.0, 1.0), (3.0, 1.0))
    inner = resample(kept.vertices, RES / 5)[10:-10]
    assert clearance_at(g, inner).min() >= DEFAULT_BAND - RES / 2  # off the corner by the band
    assert polyline_free(g, kept.vertices)
    p = plan_path(g, (1.0, 1.0), (3.0, 1.0), band=0.0)
    assert clearance_at(g, resample(p.vertices, RES / 5)[10:-10]).min() < RES  # tangent to it
    assert kept.length <= p.length + 3 * DEFAULT_BAND  # over the wall and back down: twice the band
    # the wall's top is at y = 3.0; the corner cell centre (2.025, 2.975): shortest via it
    corner = np.array([2.0, 3.0])
    expect = math.dist((1.0, 1.0), corner) + math.dist(corner, (3.0, 1.0))
    assert p.length == pytest.approx(expect, abs=2 * RES)
    assert polyline_free(g, p.vertices)
    # the heading turns once around the corner: from up-right to down-right
    assert p.poses[0, 2] > 0 and p.poses[-1, 2] < 0


def test_unreachable_and_blocked_endpoints():
    occ = np.zeros((40, 40), bool)
    occ[:, 20] = True
    g = OccupancyGrid(occ, RES, (0.0, 0.0))
    assert plan_path(g, (0.5, 0.5), (1.5, 0.5)) is None  # other side of a full wall
    # goal deep in an obstacle block: no free cell within the snap radius
    occ2 = np.zeros((60, 60), bool)
    occ2[20:50, 20:50] = True
    g2 = OccupancyGrid(occ2, RES, (0.0, 0.0))
    assert plan_path(g2, (0.2, 0.2), (1.75, 1.75), snap_radius=0.3) is None
    # a start just inside the obstacle is snapped to the nearest free cell
    p = plan_path(g2, (1.02, 1.51), (0.2, 0.2), snap_radius=0.3)
    assert p is not None and p.start_snapped and not p.goal_snapped
    assert g2.is_free(p.start[None])[0] and np.allclose(p.start, [0.975, 1.525])
    assert polyline_free(g2, p.vertices)
    # outside the map entirely
    assert plan_path(g2, (-5.0, -5.0), (0.2, 0.2)) is None


def test_snap_to_free():
    occ = np.zeros((20, 20), bool)
    occ[5:15, 5:15] = True
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    assert np.allclose(snap_to_free(g, (0.3, 0.3), 0.2), (0.3, 0.3))
    assert np.allclose(snap_to_free(g, (0.55, 1.01), 0.2), (0.45, 1.05))
    assert snap_to_free(g, (1.0, 1.0), 0.2) is None


@pytest.mark.parametrize("seed", range(5))
def test_crossed_cells_match_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    g = OccupancyGrid(np.zeros((30, 30), bool), 0.1, (-0.5, 0.2))
    p0 = rng.uniform([-0.5, 0.2], [2.5, 3.2], (40, 2))
    p1 = rng.uniform([-0.5, 0.2], [2.5, 3.2], (40, 2))
    p1[:5] = p0[:5] + [[0.3, 0.0]] * 5  # axis-aligned
    p1[5] = p0[5]  # zero length
    seg, rows, cols = crossed_cells(g, p0, p1)
    for i in range(len(p0)):
        got = set(zip(rows[seg == i].tolist(), cols[seg == i].tolist(), strict=True))
        t = np.linspace(0.0, 1.0, 20001)
        pts = p0[i] + t[:, None] * (p1[i] - p0[i])
        r, c = g.world_to_cell(pts)
        assert got == set(zip(r.tolist(), c.tolist(), strict=True)), i


def test_segments_free_through_vertex_between_diagonal_obstacles():
    occ = np.zeros((4, 4), bool)
    occ[0, 1] = occ[1, 0] = True
    g = OccupancyGrid(occ, 1.0, (0.0, 0.0))
    # the diagonal from (0.5, 0.5) to (1.5, 1.5) only touches the vertex (1, 1)
    assert segments_free(g, [[0.5, 0.5]], [[1.5, 1.5]])[0]
    assert not segments_free(g, [[0.5, 0.5]], [[1.6, 1.5]])[0]


def test_resample_spacing_and_length():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.6]])
    r = resample(pts, 0.25)
    assert len(r) == 8 and np.allclose(r[-1], [1.0, 0.6])
    assert path_length(r) <= path_length(pts) + 1e-12
    assert np.allclose(resample(pts[:1], 0.25), pts[:1])


def test_warehouse_corner_to_corner():
    world = pytest.importorskip("namo_bt.world")
    grid = world.rasterise("warehouse", 0.05).inflate(0.3)
    free = np.argwhere(~grid.occupied)
    s = free[np.argmin(free.sum(axis=1))]
    g = free[np.argmax(free.sum(axis=1))]
    start = grid.cell_to_world([s[0]], [s[1]])[0]
    goal = grid.cell_to_world([g[0]], [g[1]])[0]
    p = plan_path(grid, start, goal)
    assert p is not None and polyline_free(grid, p.vertices)
    ref = _reference_dijkstra(grid.occupied, tuple(s), 0.05)[tuple(g)]
    assert p.grid_length == pytest.approx(ref, rel=1e-9)


def test_bypass_avoids_dilated_belief_region():
    from namo_bt.estimators.observation import belief_ellipse
    from namo_bt.planning.grid import planning_grid

    occ = np.zeros((80, 160), bool)
    occ[:8, :] = occ[72:, :] = True  # walls: a 3.2 m wide hall along x
    static = OccupancyGrid(occ, RES, (0.0, 0.0))
    e = belief_ellipse([4.0, 2.0], [[0.04, 0.0], [0.0, 0.01]])
    grid = planning_grid(static, 0.3, [e], 0.25)
    p = plan_path(grid, (1.0, 2.0), (7.0, 2.0))
    assert p is not None and polyline_free(grid, p.vertices)
    dense = resample(p.vertices, RES / 5)
    assert e.distance(dense).min() >= 0.55 - RES  # Minkowski margin mo_r + robot_r, within a cell
    assert p.length > 6.0 + 0.3  # a real detour
    # without the region the path is the straight line
    free = plan_path(planning_grid(static, 0.3), (1.0, 2.0), (7.0, 2.0))
    assert free.length == pytest.approx(6.0)
    assert static.free_area == pytest.approx((~occ).sum() * RES**2)


@pytest.mark.parametrize("seed", range(4))
def test_smoothed_length_independent_of_orientation(seed):
    # transposing the problem changes the planner's tie-breaking, not the smoothed path much
    grid = _random_grid(seed, shape=(70, 70))
    rng = np.random.default_rng(seed)
    free = np.argwhere(~grid.occupied)
    for _ in range(3):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        pa, pb = grid.cell_to_world([a[0]], [a[1]])[0], grid.cell_to_world([b[0]], [b[1]])[0]
        p = plan_path(grid, pa, pb)
        gt = OccupancyGrid(grid.occupied.T, RES, (grid.origin[1], grid.origin[0]))
        q = plan_path(gt, pa[::-1], pb[::-1])
        assert (p is None) == (q is None)
        if p is not None:
            assert p.grid_length == pytest.approx(q.grid_length)
            assert abs(p.length - q.length) <= 0.03 * p.length + 2 * RES


def test_same_cell_and_off_centre_endpoints_stay_collision_free():
    g = OccupancyGrid(np.zeros((10, 10), bool), 0.1, (0.0, 0.0))
    p = plan_path(g, (0.31, 0.32), (0.38, 0.36))
    assert np.allclose(p.waypoints[[0, -1]], [[0.31, 0.32], [0.38, 0.36]])
    assert p.length == pytest.approx(math.dist((0.31, 0.32), (0.38, 0.36)))
    # start in the corner of its cell, next to an obstacle cell diagonal to the path
    occ = np.zeros((10, 10), bool)
    occ[3, 4] = True  # cell x 0.4..0.5, y 0.3..0.4
    g2 = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    for start in [(0.301, 0.399), (0.399, 0.301), (0.35, 0.35)]:
        q = plan_path(g2, start, (0.95, 0.95))
        assert q is not None and polyline_free(g2, q.vertices), start
        q = plan_path(g2, (0.95, 0.95), start)
        assert q is not None and polyline_free(g2, q.vertices), start


_PROP_GRID = OccupancyGrid(np.random.default_rng(9).random((20, 20)) < 0.15, 0.1, (0.0, 0.0))


def _prop_segments():
    from hypothesis import strategies as st

    coord = st.floats(0.0, 1.999, allow_nan=False)
    return st.tuples(coord, coord, coord, coord)


try:
    from hypothesis import given, settings

    @settings(max_examples=60, deadline=None)
    @given(_prop_segments())
    def test_segments_free_symmetric_and_conservative(seg):
        a, b = np.array(seg[:2]), np.array(seg[2:])
        f_ab = segments_free(_PROP_GRID, [a], [b])[0]
        assert f_ab == segments_free(_PROP_GRID, [b], [a])[0]
        if f_ab:  # no dense sample of a free segment is in an occupied cell
            t = np.linspace(0.0, 1.0, 4001)
            pts = a + t[:, None] * (b - a)
            # samples on a grid line are ambiguous (a segment through a vertex touches the
            # diagonal cells with zero length; the planner's 8-connected graph allows that)
            u = pts / _PROP_GRID.resolution
            on_line = (np.abs(u - np.round(u)) < 1e-9).any(axis=1)
            assert _PROP_GRID.is_free(pts[~on_line]).all()
except ImportError:  # pragma: no cover - hypothesis is a test extra
    pass


try:
    from hypothesis import assume, given, settings, strategies as st

    _on_lines = st.integers(-10, 70).map(lambda i: i * 0.05)  # cell centres and grid lines

    @settings(max_examples=80, deadline=None)
    @given(st.lists(st.tuples(st.one_of(st.floats(-0.5, 3.5), _on_lines),
                              st.one_of(st.floats(-0.5, 3.5), _on_lines)), min_size=2, max_size=12))
    def test_crossed_cells_are_the_traversed_cells(points):
        g = OccupancyGrid(np.zeros((30, 30), bool), 0.1, (0.0, 0.0))
        p = np.array(points, dtype=float)
        # the two may differ on pieces shorter than crossed_cells' nudge off a grid vertex (1e-7
        # cell along the segment): a point within 1e-4 cell of a grid line, not on it, can make
        # one (docs/mutation.md, planning: (0, 2.0) -> (2.0, 1.19e-7) clips a corner by 6 nm)
        off = np.abs(p / g.resolution - np.round(p / g.resolution))
        assume(not ((off > 0) & (off < 1e-4)).any())
        s1, r1, c1 = traversed_cells(g, p[:-1], p[1:])
        s2, r2, c2 = crossed_cells(g, p[:-1], p[1:])
        for i in range(len(p) - 1):
            assert set(zip(r1[s1 == i].tolist(), c1[s1 == i].tolist(), strict=True)) == \
                set(zip(r2[s2 == i].tolist(), c2[s2 == i].tolist(), strict=True)), i
except ImportError:  # pragma: no cover - hypothesis is a test extra
    pass


@pytest.mark.parametrize("seed", range(8))
def test_reaches_is_whether_plan_finds_a_path(seed):
    """The way-on test asks only whether a way exists: ``reaches`` must say what ``plan`` does,
    for reachable, walled-off and snapped-or-unsnappable end points alike."""
    g = _random_grid(seed)
    occ = g.occupied.copy()
    occ[:, 40] = True  # a full wall: about half the pairs are cut off
    g = OccupancyGrid(occ, RES, g.origin)
    planner = GridPlanner(g, snap_radius=0.1)
    rng = np.random.default_rng(seed)
    lo = np.array(g.origin)
    hi = lo + [g.width, g.height]
    answers = []
    for _ in range(25):
        s, t = rng.uniform(lo, hi), rng.uniform(lo, hi)
        expected = planner.plan(s, t) is not None
        assert planner.reaches(s, t) == expected
        answers.append(expected)
    assert any(answers) and not all(answers)
