"""Blockage uncertainty (paper eqs. 7-10) at hand points.

W = 2 m, r = 0.3 m: the piecewise formula's breakpoints are W - 4r = 0.8 m and W - 2r = 1.4 m,
and ``clip(4r/(W - l) - 1, 0, 1)`` gives 1.2/(2 - l) - 1 between them.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from namo_bt.estimators import blockage
from namo_bt.estimators.interval import Interval

R = 0.3
W = 2.0


@pytest.mark.parametrize(
    "l_mo, p",
    [
        (0.0, 0.0),
        (0.5, 0.0),  # 1.2/1.5 - 1 < 0: both sides leave 2r
        (0.8, 0.0),  # W - 4r: exactly 0
        (1.0, 0.2),  # 1.2/1.0 - 1
        (1.1, 1.2 / 0.9 - 1.0),
        (1.2, 0.5),  # 1.2/0.8 - 1
        (1.4, 1.0),  # W - 2r: exactly 1
        (1.7, 1.0),  # 1.2/0.3 - 1 = 3, clipped
        (1.999, 1.0),
        (2.0, 0.0),  # as wide as the passage: not in it
        (2.5, 0.0),
    ],
)
def test_given_size_piecewise_hand_points(l_mo, p):
    assert blockage.blockage_given_size(l_mo, W, R) == pytest.approx(p, abs=1e-12)


def test_given_size_other_robot_and_width():
    # r = 0.1, W = 1: breakpoints 0.6 and 0.8; l = 0.7: 0.4/0.3 - 1
    assert blockage.blockage_given_size(0.7, 1.0, 0.1) == pytest.approx(1.0 / 3.0)
    assert blockage.blockage_given_size(0.5, 1.0, 0.1) == 0.0
    assert blockage.blockage_given_size(0.85, 1.0, 0.1) == 1.0
    # a point robot is never blocked by an MO narrower than the passage
    assert blockage.blockage_given_size(1.9, 2.0, 0.0) == 0.0


def test_given_size_is_vectorised_and_broadcasts():
    out = blockage.blockage_given_size(np.array([0.5, 1.0, 1.2, 1.7, 2.5]), W, R)
    assert isinstance(out, np.ndarray) and out.shape == (5,)
    assert out == pytest.approx([0.0, 0.2, 0.5, 1.0, 0.0])
    grid = blockage.blockage_given_size(np.array([[1.0], [1.2]]), np.array([2.0, 1.5]), R)
    # l = 1.0: W = 2 -> 0.2, W = 1.5 -> 1.2/0.5 - 1 = 1.4 -> 1;  l = 1.2: W = 2 -> 0.5, W = 1.5 -> 1
    assert grid.shape == (2, 2)
    np.testing.assert_allclose(grid, [[0.2, 1.0], [0.5, 1.0]], atol=1e-12)
    assert isinstance(blockage.blockage_given_size(1.0, 2.0, R), float)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(0.0, 4.0), st.floats(0.0, 4.0), st.floats(0.0, 1.0))
def test_given_size_is_the_clipped_closed_form(l_mo, width, r):
    expect = min(max(4 * r / (width - l_mo) - 1.0, 0.0), 1.0) if l_mo < width else 0.0
    assert blockage.blockage_given_size(l_mo, width, r) == pytest.approx(expect, abs=1e-12)


def test_corridor_fixed_size_and_hand_gaussian():
    # sigma = 0: eq. 7 at l = mu
    assert blockage.corridor_blockage(W, R, 1.2, 0.0) == pytest.approx(0.5)
    assert blockage.corridor_blockage(W, R, 1.7, 0.0) == 1.0
    # l ~ N(1.7, 0.01) lies in (W - 2r, W) = (1.4, 2.0) with probability ~1: blocked
    assert blockage.corridor_blockage(W, R, 1.7, 0.01) == pytest.approx(1.0, abs=1e-12)
    # l ~ N(0.3, 0.05) lies below W - 4r = 0.8 (10 sigma): never blocks
    assert blockage.corridor_blockage(W, R, 0.3, 0.05) == pytest.approx(0.0, abs=1e-12)
    # centred on W - 2r = 1.4 with sigma small: half the mass has p = 1, the other half p ~ 1
    # just below: between 0.5 and 1, close to 1 for a narrow Gaussian
    p = blockage.corridor_blockage(W, R, 1.4, 0.001)
    assert 0.99 < p <= 1.0
    # centred on W: half the mass is wider than the passage (p = 0), the other half blocks
    assert blockage.corridor_blockage(W, R, 2.0, 0.01) == pytest.approx(0.5, abs=1e-9)
    # no wall in range
    assert blockage.corridor_blockage(math.inf, R, 1.2, 0.05) == 0.0
    out = blockage.corridor_blockage(np.array([W, math.inf]), R, 1.2, 0.0)
    assert out == pytest.approx([0.5, 0.0])


def test_corridor_closed_form_pieces():
    # mu = 1.1, sigma = 0.1 on W = 2, r = 0.3: constant part Φ(9) - Φ(3); smooth part by a dense sum
    mu, sigma = 1.1, 0.1
    const = norm.cdf((2.0 - mu) / sigma) - norm.cdf((1.4 - mu) / sigma)
    ls = np.linspace(0.8, 1.4, 600001)
    f = (1.2 / (2.0 - ls) - 1.0) * norm.pdf(ls, mu, sigma)
    smooth = float(np.sum((f[1:] + f[:-1]) / 2.0) * (ls[1] - ls[0]))
    assert blockage.corridor_blockage(W, R, mu, sigma) == pytest.approx(const + smooth, abs=1e-7)
    # sampling reference agrees (seeded)
    mc = blockage.corridor_blockage(W, R, mu, sigma, rng=np.random.default_rng(3), n_samples=200_000)
    assert mc == pytest.approx(const + smooth, abs=0.005)


def test_corridor_mass_below_zero_counts_as_a_point_mo():
    # mu = 0 with a wide sigma: half the mass is a zero-size MO, which blocks only a passage
    # narrower than 2r (where p(0) = clip(4r/W - 1, 0, 1))
    narrow = 0.5  # 4r/W - 1 = 1.4 -> 1
    p = blockage.corridor_blockage(narrow, R, 0.0, 0.2)
    # the positive half: l in (0, 0.5) blocks (W - 2r < 0), l > 0.5 does not
    expect = 0.5 + (norm.cdf(0.5, 0.0, 0.2) - 0.5)
    assert p == pytest.approx(expect, abs=1e-9)


@pytest.mark.parametrize(
    "widths, k, area, expected",
    [
        ([W], 1.0, 10.0, 0.5 * 0.2),  # p_b = 0.5, p(pt) = W K / A = 0.2
        ([W, W], 1.0, 10.0, 1.0 - 0.9**2),  # 0.19
        ([W, W, math.inf], 1.0, 10.0, 0.19),  # open space contributes 0
        ([W, W, 1.0], 1.0, 10.0, 0.19),  # the MO (l = 1.2) is wider than a 1 m passage
        ([W, W], 2.0, 10.0, 1.0 - 0.8**2),  # K doubles p(pt): 0.36
        ([W, W], 2.0, 20.0, 0.19),  # and A halves it again
        ([W], 100.0, 10.0, 0.5),  # p(pt) clipped to 1
        ([W, W], 0.0, 10.0, 0.0),  # K = 0: nothing appears
        ([], 1.0, 10.0, 0.0),  # no waypoint in unexplored space
    ],
)
def test_trajectory_blockage_hand(widths, k, area, expected):
    # fixed MO size l = 1.2 m (sigma = 0) so that p(b | W = 2) = 0.5 exactly
    p = blockage.trajectory_blockage(np.array(widths, dtype=float), R, 1.2, 0.0, k, area)
    assert p == pytest.approx(expected, abs=1e-12)
    assert isinstance(p, float)


def test_trajectory_blockage_with_mixed_widths():
    # W = 2 (p_b 0.5, p_pt 0.2) and W = 1.8 (p_b = 1.2/0.6 - 1 = 1, p_pt = 0.18): 1 - 0.9 * 0.82
    p = blockage.trajectory_blockage([2.0, 1.8], R, 1.2, 0.0, 1.0, 10.0)
    assert p == pytest.approx(1.0 - 0.9 * 0.82)
    # a certain block: p_b = 1 (W = 1.7: 1.2/0.5 - 1 clipped) and p(pt) = 1 (clipped)
    assert blockage.trajectory_blockage([1.7], R, 1.2, 0.0, 10.0, 1.0) == 1.0
    # sampling reference (seeded) agrees with the closed form
    mc = blockage.trajectory_blockage([2.0, 1.8], R, 1.2, 0.05, 1.0, 10.0, rng=np.random.default_rng(1))
    cf = blockage.trajectory_blockage([2.0, 1.8], R, 1.2, 0.05, 1.0, 10.0)
    assert mc == pytest.approx(cf, abs=0.01)


def test_blockage_cost_is_p_times_removal_cost():
    iv = blockage.blockage_cost(0.19, Interval(100.0, 200.0))
    assert iv.lo == pytest.approx(19.0) and iv.hi == pytest.approx(38.0)
    assert blockage.blockage_cost(0.5, 30.0) == Interval(15.0, 15.0)
    assert blockage.blockage_cost(0.0, Interval(10.0, math.inf)) == Interval(0.0, 0.0)
    assert blockage.blockage_cost(1.0, Interval(10.0, 20.0)) == Interval(10.0, 20.0)
    assert blockage.blockage_cost(0.5, Interval(10.0, math.inf)) == Interval(5.0, math.inf)
    with pytest.raises(ValueError, match="p_block"):
        blockage.blockage_cost(1.5, Interval(1.0, 2.0))
    with pytest.raises(ValueError, match="c_mo"):
        blockage.blockage_cost(0.5, Interval(-1.0, 2.0))
    with pytest.raises(ValueError, match="c_mo"):
        blockage.blockage_cost(0.5, -1.0)


def test_blockage_term_changes_a_decision():
    # bypass through unexplored space: [60, 70] + p [C_MO]; removal [75, 85] (U = 80)
    c_mo = Interval(100.0, 200.0)
    p = blockage.trajectory_blockage([W, W], R, 1.2, 0.0, 1.0, 10.0)  # 0.19
    bypass = Interval(60.0, 70.0) + blockage.blockage_cost(p, c_mo)  # [79, 108], U = 93.5
    options = {"bypass": bypass, "remove:1": Interval(75.0, 85.0)}
    from namo_bt.estimators import decision

    assert decision.decide(options) == "remove:1"
    assert decision.decide({"bypass": Interval(60.0, 70.0), "remove:1": Interval(75.0, 85.0)}) == "bypass"


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: blockage.blockage_given_size(-0.1, 2.0, R), "l_mo"),
        (lambda: blockage.blockage_given_size(0.1, float("nan"), R), "width"),
        (lambda: blockage.blockage_given_size(0.1, math.inf, R), "width"),
        (lambda: blockage.blockage_given_size(0.1, 2.0, -R), "robot_radius"),
        (lambda: blockage.corridor_blockage(2.0, R, -0.1, 0.05), "mu"),
        (lambda: blockage.corridor_blockage(2.0, R, 0.4, -0.05), "sigma"),
        (lambda: blockage.corridor_blockage(2.0, R, 0.4, 0.05, rng=np.random.default_rng(0), n_samples=0), "n_samples"),
        (lambda: blockage.trajectory_blockage([2.0], R, 0.4, 0.05, -1.0, 10.0), "k"),
        (lambda: blockage.trajectory_blockage([2.0], R, 0.4, 0.05, 1.0, 0.0), "free_area"),
        (lambda: blockage.trajectory_blockage([-2.0], R, 0.4, 0.05, 1.0, 1.0), "widths"),
    ],
)
def test_out_of_domain_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


# --------------------------------------------------------------------- properties (seeded)

widths = st.lists(st.one_of(st.floats(0.0, 4.0), st.just(math.inf)), min_size=0, max_size=12)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(widths, st.floats(0.0, 5.0), st.floats(0.0, 5.0), st.floats(1.0, 100.0))
def test_trajectory_blockage_monotone_in_k_and_waypoints(ws, k1, k2, area):
    lo_k, hi_k = sorted((k1, k2))
    p_lo = blockage.trajectory_blockage(ws, R, 0.45, 0.05, lo_k, area)
    p_hi = blockage.trajectory_blockage(ws, R, 0.45, 0.05, hi_k, area)
    assert 0.0 <= p_lo <= p_hi + 1e-12 <= 1.0 + 1e-12
    more = blockage.trajectory_blockage(ws + [1.0], R, 0.45, 0.05, hi_k, area)
    assert more >= p_hi - 1e-12
    # the product form, term by term
    terms = [
        blockage.corridor_blockage(w, R, 0.45, 0.05) * min(w * hi_k / area, 1.0) if math.isfinite(w) else 0.0
        for w in ws
    ]
    assert p_hi == pytest.approx(1.0 - float(np.prod([1.0 - t for t in terms])), abs=1e-9)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 500.0), st.floats(0.0, 500.0))
def test_blockage_cost_monotone_in_p_and_contains_pointwise(p1, p2, c1, c2):
    c = Interval(min(c1, c2), max(c1, c2))
    lo_p, hi_p = sorted((p1, p2))
    a, b = blockage.blockage_cost(lo_p, c), blockage.blockage_cost(hi_p, c)
    assert a.lo <= b.lo and a.hi <= b.hi
    for x in (c.lo, c.mid, c.hi):
        assert b.lo - 1e-9 <= hi_p * x <= b.hi + 1e-9
