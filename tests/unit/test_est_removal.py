"""Removal action uncertainty (paper eqs. 4-5)."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.stats import beta as beta_dist

from namo_bt.estimators import removal
from namo_bt.estimators.interval import Interval


def paper_eq5(t_mo, p, m, c_by):
    """Eq. 5 written literally."""
    s = sum(i * p * (1 - p) ** (i - 1) for i in range(1, m + 1))
    return t_mo * s + (m * t_mo + c_by) * (1 - p) ** m


def test_hand_values():
    # T=10 s, p=0.5, M=2, C_by=100 s: 10 (0.5 + 2·0.25) + (20 + 100)·0.25 = 40 s
    assert removal.expected_removal_cost(10.0, 0.5, 2, 100.0) == pytest.approx(40.0)
    # M=1: T p + (T + C_by)(1-p) = T + C_by (1-p)
    assert removal.expected_removal_cost(20.0, 0.8, 1, 50.0) == pytest.approx(20.0 + 50.0 * 0.2)
    # certain success: one attempt; certain failure: M attempts then the bypass
    assert removal.expected_removal_cost(20.0, 1.0, 5, 50.0) == 20.0
    assert removal.expected_removal_cost(20.0, 0.0, 5, 50.0) == 150.0
    assert removal.expected_attempts(0.0, 5) == 5.0
    assert removal.expected_attempts(0.5, 3) == pytest.approx(1.75)


@settings(max_examples=100, deadline=None)
@given(st.floats(0, 200), st.floats(0, 1), st.integers(1, 12), st.floats(0, 500))
def test_matches_literal_equation(t_mo, p, m, c_by):
    got = removal.expected_removal_cost(t_mo, p, m, c_by)
    assert got == pytest.approx(paper_eq5(t_mo, p, m, c_by), rel=1e-9, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.floats(0, 200), st.floats(0, 1), st.floats(0, 1), st.integers(1, 12), st.floats(0, 500))
def test_decreasing_in_p(t_mo, p1, p2, m, c_by):
    lo, hi = sorted((p1, p2))
    assert removal.expected_removal_cost(t_mo, hi, m, c_by) <= removal.expected_removal_cost(t_mo, lo, m, c_by) + 1e-9


def test_monte_carlo_agreement():
    rng = np.random.default_rng(7)
    t_mo, p, m, c_by, n = 12.0, 0.35, 5, 80.0, 40000
    first = rng.geometric(p, size=n)  # attempt of the first success
    cost = np.where(first <= m, first * t_mo, m * t_mo + c_by)
    se = cost.std(ddof=1) / math.sqrt(n)
    z = abs(cost.mean() - removal.expected_removal_cost(t_mo, p, m, c_by)) / se
    assert z < 4.5


def test_infinite_bypass_uses_give_up_cost():
    c = removal.expected_removal_cost(10.0, 0.5, 2, math.inf)
    assert c == pytest.approx(paper_eq5(10.0, 0.5, 2, 300.0))
    assert removal.expected_removal_cost(10.0, 0.5, 2, math.inf, give_up_cost=60.0) == pytest.approx(
        paper_eq5(10.0, 0.5, 2, 60.0)
    )
    assert removal.expected_removal_cost(10.0, 0.5, 2, math.inf, give_up_cost=None) == math.inf
    # certain success never pays the bypass, even an infinite one
    assert removal.expected_removal_cost(10.0, 1.0, 2, math.inf, give_up_cost=None) == 10.0
    assert removal.expected_removal_cost(math.inf, 0.5, 2, 10.0) == math.inf


def test_success_interval_is_beta_ppf():
    iv = removal.success_interval(7, 3, 0.95)
    assert iv.lo == pytest.approx(beta_dist.ppf(0.025, 7, 3), rel=1e-10)
    assert iv.hi == pytest.approx(beta_dist.ppf(0.975, 7, 3), rel=1e-10)
    assert 0.0 <= iv.lo < 0.7 < iv.hi <= 1.0
    narrow = removal.success_interval(70, 30, 0.95)
    assert narrow.width < iv.width


def test_removal_cost_interval_corners():
    p = removal.success_interval(7, 3, 0.95)
    iv = removal.removal_cost_interval(20.0, 7, 3, 5, 40.0)
    assert iv.lo == pytest.approx(paper_eq5(20.0, p.hi, 5, 40.0))
    assert iv.hi == pytest.approx(paper_eq5(20.0, p.lo, 5, 40.0))
    both = removal.removal_cost_interval(Interval(18.0, 26.0), 7, 3, 5, Interval(35.0, 48.0), 0.9)
    p9 = removal.success_interval(7, 3, 0.9)
    assert both.lo == pytest.approx(paper_eq5(18.0, p9.hi, 5, 35.0))
    assert both.hi == pytest.approx(paper_eq5(26.0, p9.lo, 5, 48.0))
    # no detour: finite through the give-up cost, infinite without it
    assert removal.removal_cost_interval(20.0, 7, 3, 5, math.inf).is_finite
    assert removal.removal_cost_interval(20.0, 7, 3, 5, Interval(40.0, math.inf), give_up_cost=None).hi == math.inf


pos = st.floats(0.05, 200)


@settings(max_examples=100, deadline=None)
@given(st.floats(0, 100), st.floats(0, 100), pos, pos, st.integers(1, 10), st.floats(0, 300), st.floats(0, 300), st.floats(0.01, 0.99))
def test_interval_ordered_and_brackets_point_cost(t1, t2, a, b, m, c1, c2, conf):
    t = Interval(min(t1, t2), max(t1, t2))
    c = Interval(min(c1, c2), max(c1, c2))
    iv = removal.removal_cost_interval(t, a, b, m, c, conf)
    assert 0.0 <= iv.lo <= iv.hi
    sr = removal.success_interval(a, b, conf)
    assume(sr.lo < sr.hi)
    for p in np.linspace(sr.lo, sr.hi, 5):
        point = removal.expected_removal_cost(t.mid, float(p), m, c.mid)
        assert iv.lo - 1e-7 * (1 + point) <= point <= iv.hi + 1e-7 * (1 + point)


@settings(max_examples=100, deadline=None)
@given(pos, pos, st.floats(0.01, 0.99))
def test_success_interval_is_probability(a, b, conf):
    iv = removal.success_interval(a, b, conf)
    assert 0.0 <= iv.lo <= iv.hi <= 1.0


def test_success_belief_update():
    prior = removal.SuccessBelief(7, 3)
    assert prior.mean == pytest.approx(0.7)
    snapshot = prior.copy()
    after = prior.update(True).update(False).update(False)
    assert after is prior  # in place, and returned for chaining
    assert (after.alpha, after.beta) == (8.0, 5.0)
    assert (snapshot.alpha, snapshot.beta) == (7.0, 3.0)
    assert after.interval(0.95) == removal.success_interval(8, 5, 0.95)
    with pytest.raises(ValueError, match="success"):
        prior.update(1)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: removal.expected_removal_cost(10, 1.5, 5, 10), "p_success"),
        (lambda: removal.expected_removal_cost(10, float("nan"), 5, 10), "p_success"),
        (lambda: removal.expected_removal_cost(-1, 0.5, 5, 10), "t_mo"),
        (lambda: removal.expected_removal_cost(10, 0.5, 0, 10), "max_attempts"),
        (lambda: removal.expected_removal_cost(10, 0.5, 2.5, 10), "max_attempts"),
        (lambda: removal.expected_removal_cost(10, 0.5, 5, -3), "c_bypass"),
        (lambda: removal.success_interval(0, 3), "alpha"),
        (lambda: removal.success_interval(3, -1), "beta"),
        (lambda: removal.success_interval(3, 3, 1.0), "confidence"),
        (lambda: removal.success_interval(3, 3, 0.0), "confidence"),
        (lambda: removal.removal_cost_interval(Interval(-1, 2), 3, 3, 5, 10), "t_mo"),
        (lambda: removal.removal_cost_interval(1, 3, 3, 5, float("nan")), "c_bypass"),
        (lambda: removal.SuccessBelief(float("nan"), 1), "alpha"),
    ],
)
def test_out_of_domain(call, name):
    with pytest.raises(ValueError, match=name):
        call()
