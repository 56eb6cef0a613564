"""The clearance band's pieces are the formulas the module docstring states, computed faster."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from namo_bt.estimators.observation import Ellipse
from namo_bt.planning.clearance import TAPER, clearance_field, tapered
from namo_bt.planning.grid import OccupancyGrid, with_added


def dense_tapered(need: np.ndarray, s: np.ndarray, taper: float) -> np.ndarray:
    """The taper as the docstring states it: every pair of samples, weighted by arc length."""
    weight = np.clip(1.0 - np.abs(s[:, None] - s[None, :]) / taper, 0.0, None)
    return (weight * need[None, :]).max(axis=1)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0.001, 0.3), st.floats(0.0, 0.06)), min_size=1, max_size=120),
       st.floats(0.05, 1.0))
def test_tapered_is_the_largest_weighted_need_of_every_pair(steps, taper):
    gaps, need = (np.array(v) for v in zip(*steps, strict=True))
    need[np.arange(len(need)) % 3 == 0] = 0.0  # most samples need no push
    s = np.cumsum(gaps)
    assert np.array_equal(tapered(need, s, taper), dense_tapered(need, s, taper))


def test_a_lone_push_fades_out_over_the_taper():
    s = np.arange(0.0, 2.0, 0.05)
    need = np.zeros_like(s)
    need[20] = 0.06
    push = tapered(need, s, TAPER)
    assert push[20] == 0.06
    assert push[24] == np.float64(0.06) * (1.0 - abs(s[24] - s[20]) / TAPER)
    assert push[11] == 0.0 and push[29] == 0.0  # more than 0.4 m away: no push


# ---------------------------------------------------------------- the field of a grown grid

def full_field(grid: OccupancyGrid):
    """The field as the docstring states it, over the whole map."""
    dist = ndimage.distance_transform_edt(~grid.occupied) * grid.resolution
    d_rows, d_cols = np.gradient(ndimage.gaussian_filter(dist, 1.0), grid.resolution)
    return dist, d_cols, d_rows


def assert_same_field(grid: OccupancyGrid) -> None:
    for got, want, name in zip(clearance_field(grid), full_field(grid), ("distance", "d/dx", "d/dy"), strict=True):
        assert np.array_equal(got, want), f"{name} differs in {np.count_nonzero(got != want)} cells"


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 4), st.booleans())
def test_a_grown_grid_has_the_field_of_its_whole_map(seed, n_regions, chained):
    """Regions drawn on a map (anywhere: mid-floor, against a wall, over the map's edge, one
    inside another) give the same distance and gradient, to the last bit, as the whole map's
    transform: the update is an optimisation, not an approximation."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((70, 90), dtype=bool)
    occ[0, :] = occ[:, 0] = True
    occ[30:34, 20 : 20 + int(rng.integers(5, 60))] = True  # a shelf
    static = OccupancyGrid(occ, 0.05, (-0.5, 0.25))
    grid = static.inflate(0.2)
    lo, hi = np.array(grid.origin), np.array(grid.origin) + [grid.width, grid.height]
    regions = [Ellipse(rng.uniform(lo - 0.2, hi + 0.2), tuple(sorted(rng.uniform(0.0, 0.3, 2))[::-1]),
                       float(rng.uniform(-1.5, 1.5))) for _ in range(n_regions)]
    margins = rng.uniform(0.05, 0.6, n_regions)
    grown = grid.with_regions(regions, margins)
    if chained:  # a grid grown from a grown grid (the approach grid: the planning grid plus a disc)
        clearance_field(grown)
        grown = grown.with_regions([Ellipse(rng.uniform(lo, hi), (0.0, 0.0), 0.0)], 0.4)
    assert_same_field(grown)


def test_the_planning_grid_has_the_field_of_its_whole_map():
    """Through the world model: MOs' belief regions and the lidar's unexplained returns."""
    from fixtures_world import knowledge
    from namo_bt.world import load_world, rasterise
    from namo_bt.pricing.removal_plan import approach_grid, carry_grid

    k = knowledge(rasterise(load_world("warehouse"), 0.05), {1: (3.0, 2.0), 2: (6.5, 4.1)})
    k.unknown[60:63, 100:104] = True  # something the camera has not seen
    k._grown.clear()
    for grid in (k.planning_grid(), k.planning_grid(exclude=[1]), carry_grid(k, 2), approach_grid(k, k.tracks[1])):
        assert getattr(grid, "grown_from", None) is not None  # the fast way is the one tested
        assert_same_field(grid)


def test_a_grid_that_is_not_what_it_says_gets_the_whole_map_computed():
    occ = np.zeros((40, 200), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    parent = OccupancyGrid(occ, 0.05)
    wrong = occ.copy()
    wrong[5, 5] = wrong[30, 150] = True
    lying = with_added(parent, wrong, [(slice(0, 10), slice(0, 10))])  # (30, 150) is outside
    assert_same_field(lying)
    fewer = occ.copy()
    fewer[0, 50:60] = False  # an obstacle gone: not grown at all
    assert_same_field(with_added(parent, fewer, [(slice(0, 10), slice(0, 10))]))
