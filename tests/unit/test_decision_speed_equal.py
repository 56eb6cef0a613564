"""The decision cycle's faster pieces give the same numbers, bit for bit, as the computations
they replace: the shortcut's batches, the Douglas-Peucker of the clearance band, the mixture's
cdf, and the static routes' trace memory of one decision."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import ndtr
from skimage.measure import approximate_polygon

from namo_bt import world as W
from namo_bt.estimators.recourse import TimeDistribution
from namo_bt.planning.clearance import simplify
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner, _turns, shortcut
from namo_bt.planning.routes import routes_to

RES = 0.05  # [m]


def _blob_grid(seed: int, shape=(70, 90)) -> OccupancyGrid:
    """Random blobs and walls: paths between them bend often (many shortcut anchors)."""
    rng = np.random.default_rng(seed)
    g = OccupancyGrid(rng.random(shape) < 0.02, RES, (0.0, 0.0)).inflate(RES * rng.uniform(1.0, 3.0))
    occ = g.occupied.copy()
    for _ in range(4):
        r = rng.integers(0, shape[0])
        c0, c1 = sorted(rng.integers(0, shape[1], 2))
        occ[r, c0:c1] = True
    return OccupancyGrid(occ, RES, (0.0, 0.0))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 12), st.integers(1, 64))
def test_the_shortcut_keeps_the_same_points_whatever_its_batches(seed, first, chunk):
    """The reference is the greedy one candidate at a time (first = chunk = 1)."""
    grid = _blob_grid(seed)
    rng = np.random.default_rng(seed + 1)
    rows, cols = np.nonzero(~grid.occupied)
    a, b = rng.integers(len(rows), size=2)
    found = GridPlanner(grid).cell_path((int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b])))
    if found is None:
        return
    cells = found[0][_turns(found[0])]
    pts = grid.cell_to_world(cells[:, 0], cells[:, 1])
    assert np.array_equal(shortcut(grid, pts, chunk=chunk, first=first), shortcut(grid, pts, chunk=1, first=1))


chains = st.tuples(st.integers(0, 10_000), st.integers(1, 400), st.sampled_from([0.001, 0.01, 0.05]),
                   st.sampled_from(["walk", "rounded", "wave"]))


@settings(max_examples=300, deadline=None)
@given(chains)
def test_simplify_keeps_the_points_skimage_keeps(case):
    seed, n, tolerance, kind = case
    rng = np.random.default_rng(seed)
    if kind == "wave":  # a pushed band: long, nearly straight, many points kept
        t = np.linspace(0.0, 3.0, n)
        pts = np.column_stack([t, 0.02 * np.sin(5.0 * t + rng.uniform(0, 6))])
    else:
        pts = np.cumsum(rng.normal(0.0, 0.05, (n, 2)), axis=0)
        if kind == "rounded":  # equal distances: the first of the farthest points is split at
            pts = np.round(pts, 2)
    assert np.array_equal(simplify(pts, tolerance), approximate_polygon(pts, tolerance=tolerance))


def _cdf_written_out(d: TimeDistribution, t: np.ndarray) -> np.ndarray:
    """The mixture's cdf as one expression over all components (the form it had)."""
    t_arr = np.asarray(t, dtype=float)[..., None]
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        z = np.where(d.stds > 0.0, (t_arr - d.means) / np.where(d.stds > 0.0, d.stds, 1.0),
                     np.where(t_arr >= d.means, np.inf, -np.inf))
    return ndtr(z) @ d.weights


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.01, 1.0), st.floats(0.0, 200.0), st.sampled_from([0.0, 0.5, 3.0, 20.0])),
                min_size=1, max_size=12))
def test_the_cdf_of_a_mixture_with_fixed_times_is_the_written_out_formula(parts):
    d = TimeDistribution.mixture([(w, TimeDistribution.gaussian(m, s)) for w, m, s in parts])
    t = np.linspace(float(d.means.min()) - 10.0, float(d.means.max()) + 10.0, 130).reshape(2, 65)
    t[0, :3] = d.means[:3] if len(d.means) >= 3 else t[0, :3]  # at a fixed time: the step itself
    assert np.array_equal(d.cdf(t), _cdf_written_out(d, t))
    assert d.quantiles([0.05, 0.95]).shape == (2,)


def test_a_decision_s_trace_memory_answers_like_the_routes_and_stays_its_own():
    grid = W.rasterise("warehouse").inflate(0.3)
    rows, cols = np.nonzero(~grid.occupied)
    free = grid.cell_to_world(rows, cols)
    rng = np.random.default_rng(3)
    kept = routes_to(GridPlanner(grid), free[rng.integers(len(free))], remember=False)
    assert kept is not None
    one = kept.remembering()
    for start in free[rng.integers(len(free), size=6)]:
        for _ in range(2):  # the second query reads the memory
            a, b = kept.route(start), one.route(start)
            assert (a is None) == (b is None)
            if a is not None:
                assert np.array_equal(a[1], b[1]) and a[2] == b[2]
    assert kept._traces is None  # the mission's routes remember nothing
    assert one._traces and kept.remembering()._traces == {}  # each decision has a memory of its own
