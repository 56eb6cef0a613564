"""Blockage uncertainty (paper eqs. 6-10)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.stats import norm

from namo_bt.estimators import blockage
from namo_bt.estimators.interval import Interval

R = 0.3


def marginalise_offset(l_mo, width, r, n=200001):
    """The paper's integral over the MO offset d ~ U(l/2, W - l/2), on a dense grid."""
    if l_mo >= width:
        return 0.0
    d = np.linspace(l_mo / 2, width - l_mo / 2, n)
    blocked = 2 * r > np.maximum(d - l_mo / 2, width - d - l_mo / 2)
    return float(blocked.mean())


@settings(max_examples=100, deadline=None)
@given(st.floats(0, 5), st.floats(0, 5), st.floats(0, 2))
def test_given_size_is_a_probability(l_mo, width, r):
    p = blockage.blockage_given_size(l_mo, width, r)
    assert 0.0 <= p <= 1.0
    assert 0.0 <= blockage.corridor_blockage(width, r, 0.45, 0.05) <= 1.0


def test_given_size_hand_values():
    # W = 2 m, r = 0.3 m: 4r = 1.2, 2r = 0.6
    assert blockage.blockage_given_size(0.5, 2.0, R) == 0.0  # gap 1.5 > 4r
    assert blockage.blockage_given_size(1.0, 2.0, R) == pytest.approx(1.2 / 1.0 - 1)  # 0.2
    assert blockage.blockage_given_size(1.5, 2.0, R) == 1.0  # gap 0.5 < 2r
    assert blockage.blockage_given_size(2.5, 2.0, R) == 0.0  # wider than the passage
    assert blockage.blockage_given_size(0.4, 2.0, 0.0) == 0.0  # a point robot passes
    out = blockage.blockage_given_size(np.array([0.5, 1.0, 1.5, 2.5]), 2.0, R)
    assert out == pytest.approx([0.0, 0.2, 1.0, 0.0])


@pytest.mark.parametrize("l_mo", [0.1, 0.45, 0.8, 1.0, 1.3, 1.45, 1.7, 1.99])
def test_given_size_is_the_marginal_over_the_offset(l_mo):
    assert blockage.blockage_given_size(l_mo, 2.0, R) == pytest.approx(marginalise_offset(l_mo, 2.0, R), abs=1e-4)


def reference_corridor(w, r, mu, sigma):
    def f(size: float) -> float:
        return float(blockage.blockage_given_size(max(size, 0.0), w, r)) * norm.pdf(size, mu, sigma)

    lo, hi = mu - 12 * sigma, mu + 12 * sigma
    pts = [x for x in (w - 4 * r, w - 2 * r, w) if lo < x < hi]
    return quad(f, lo, hi, points=pts or None, limit=400, epsabs=1e-12)[0]


@pytest.mark.parametrize("mu, sigma", [(0.45, 0.05), (0.45, 0.002), (0.8, 0.3), (1.5, 0.5)])
def test_corridor_matches_adaptive_quadrature(mu, sigma):
    widths = np.linspace(0.0, 3.5, 36)
    got = blockage.corridor_blockage(widths, R, mu, sigma)
    ref = [reference_corridor(w, R, mu, sigma) for w in widths]
    assert got == pytest.approx(ref, abs=1e-8)


def test_corridor_special_cases():
    assert blockage.corridor_blockage(1.0, R, 0.45, 0.0) == blockage.blockage_given_size(0.45, 1.0, R)
    assert blockage.corridor_blockage(math.inf, R, 0.45, 0.05) == 0.0
    assert blockage.corridor_blockage(1.0, 0.0, 0.45, 0.05) == pytest.approx(0.0, abs=1e-15)
    # a corridor narrower than the robot with an MO that fits: certain blockage
    assert blockage.corridor_blockage(0.55, R, 0.30, 0.01) == pytest.approx(1.0, abs=1e-9)
    assert isinstance(blockage.corridor_blockage(1.0, R, 0.45, 0.05), float)
    assert blockage.corridor_blockage(np.ones((2, 3)), R, 0.45, 0.05).shape == (2, 3)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 4.0), st.floats(0.05, 0.6), st.floats(0.1, 1.5), st.floats(0.01, 0.5), st.integers(0, 2**31))
def test_closed_form_agrees_with_monte_carlo(width, r, mu, sigma, seed):
    n = 20000
    closed = blockage.corridor_blockage(width, r, mu, sigma)
    mc = blockage.corridor_blockage(width, r, mu, sigma, rng=np.random.default_rng(seed), n_samples=n)
    assert 0.0 <= closed <= 1.0
    # Bernoulli-like bound on a [0, 1] variable: var <= p (1 - p), with a floor for p near 0 or 1
    se = math.sqrt(max(closed * (1 - closed), 1e-4) / n)
    assert abs(closed - mc) <= 5 * se


def test_trajectory_hand_values():
    w, k, area = 1.0, 2.0, 100.0
    p_b = blockage.corridor_blockage(w, R, 0.45, 0.05)
    p_pt = w * k / area
    one = blockage.trajectory_blockage([w], R, 0.45, 0.05, k, area)
    assert one == pytest.approx(p_b * p_pt)
    two = blockage.trajectory_blockage([w, 2.0], R, 0.45, 0.05, k, area)
    p2 = blockage.corridor_blockage(2.0, R, 0.45, 0.05) * 2.0 * k / area
    assert two == pytest.approx(1 - (1 - p_b * p_pt) * (1 - p2))
    assert blockage.trajectory_blockage([], R, 0.45, 0.05, k, area) == 0.0
    assert blockage.trajectory_blockage([w, math.inf], R, 0.45, 0.05, k, area) == pytest.approx(one)
    # p(pt_i) clipped at 1: a huge K makes p = p(b|W) per waypoint
    assert blockage.trajectory_blockage([w], R, 0.45, 0.05, 1e9, area) == pytest.approx(p_b)


def test_trajectory_monte_carlo_reference():
    widths = np.linspace(0.6, 1.6, 10)
    closed = blockage.trajectory_blockage(widths, R, 0.45, 0.05, 1.0, 20.0)
    mc = blockage.trajectory_blockage(widths, R, 0.45, 0.05, 1.0, 20.0, rng=np.random.default_rng(3))
    assert mc == pytest.approx(closed, abs=0.02)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.0, 20.0), max_size=60),
    st.floats(0.0, 1.0),
    st.floats(0.0, 50.0),
    st.floats(1.0, 1e4),
)
def test_trajectory_probability_and_monotone(widths, r, k, area):
    p = blockage.trajectory_blockage(widths, r, 0.45, 0.05, k, area)
    assert 0.0 <= p <= 1.0
    assert blockage.trajectory_blockage(widths, r, 0.45, 0.05, 2 * k, area) >= p - 1e-12
    assert blockage.trajectory_blockage(widths + [1.0], r, 0.45, 0.05, k, area) >= p - 1e-12


def test_blockage_cost():
    assert blockage.blockage_cost(0.25, Interval(40.0, 80.0)) == Interval(10.0, 20.0)
    assert blockage.blockage_cost(0.0, Interval(40.0, math.inf)) == Interval(0.0, 0.0)
    assert blockage.blockage_cost(0.5, 30.0) == Interval(15.0, 15.0)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: blockage.blockage_given_size(0.4, -1.0, R), "width"),
        (lambda: blockage.blockage_given_size(-0.4, 1.0, R), "l_mo"),
        (lambda: blockage.blockage_given_size(0.4, 1.0, -R), "robot_radius"),
        (lambda: blockage.corridor_blockage(float("nan"), R, 0.45, 0.05), "width"),
        (lambda: blockage.corridor_blockage(1.0, R, 0.45, -0.05), "sigma"),
        (lambda: blockage.corridor_blockage(1.0, R, float("nan"), 0.05), "mu"),
        (lambda: blockage.trajectory_blockage([1.0, -2.0], R, 0.45, 0.05, 1.0, 10.0), "widths"),
        (lambda: blockage.trajectory_blockage([1.0], R, 0.45, 0.05, -1.0, 10.0), "k"),
        (lambda: blockage.trajectory_blockage([1.0], R, 0.45, 0.05, 1.0, 0.0), "free_area"),
        (lambda: blockage.blockage_cost(1.2, Interval(1.0, 2.0)), "p_block"),
        (lambda: blockage.blockage_cost(0.5, Interval(-1.0, 2.0)), "c_mo"),
    ],
)
def test_out_of_domain(call, name):
    with pytest.raises(ValueError, match=name):
        call()
