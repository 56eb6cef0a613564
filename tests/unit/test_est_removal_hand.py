"""Removal action uncertainty (paper eqs. 4-5) on hand-computed numbers for M = 1, 2, 5.

``C_MO = T Σ_{i<M} q^i + C_by q^M`` with ``q = 1 - p``. The Beta intervals use shapes whose
quantiles have closed forms: Beta(1, 1) is uniform (ppf(u) = u), Beta(2, 1) has cdf x² (ppf
sqrt(u)), Beta(1, 2) has cdf 1 - (1 - x)² (ppf 1 - sqrt(1 - u)).
"""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.estimators import removal
from namo_bt.estimators.interval import Interval

INF = math.inf


@pytest.mark.parametrize(
    "t_mo, p, m, c_by, expected",
    [
        # M = 1: T + C_by q
        (10.0, 0.6, 1, 50.0, 10.0 + 50.0 * 0.4),  # 30
        (10.0, 0.0, 1, 50.0, 60.0),
        (10.0, 1.0, 1, 50.0, 10.0),
        # M = 2: T (1 + q) + C_by q²
        (10.0, 0.6, 2, 50.0, 10.0 * 1.4 + 50.0 * 0.16),  # 22
        (4.0, 0.5, 2, 100.0, 4.0 * 1.5 + 100.0 * 0.25),  # 31
        # M = 5: T (1 + q + q² + q³ + q⁴) + C_by q⁵
        (10.0, 0.5, 5, 64.0, 10.0 * 1.9375 + 64.0 / 32.0),  # 21.375
        (10.0, 0.0, 5, 64.0, 50.0 + 64.0),  # every attempt fails, then the bypass
        (10.0, 1.0, 5, 64.0, 10.0),  # the first attempt succeeds
        (0.0, 0.5, 5, 64.0, 2.0),  # free attempts: only the failure term
        (10.0, 0.5, 5, 0.0, 19.375),  # free bypass: only the attempts
    ],
)
def test_expected_removal_cost_hand(t_mo, p, m, c_by, expected):
    assert removal.expected_removal_cost(t_mo, p, m, c_by) == pytest.approx(expected, rel=1e-12)


def test_expected_attempts_hand():
    assert removal.expected_attempts(0.6, 1) == 1.0
    assert removal.expected_attempts(0.6, 2) == pytest.approx(1.4)
    assert removal.expected_attempts(0.5, 5) == pytest.approx(1.9375)
    assert removal.expected_attempts(0.0, 5) == 5.0
    assert removal.expected_attempts(1.0, 5) == 1.0
    with pytest.raises(ValueError, match="max_attempts"):
        removal.expected_attempts(0.5, 0)
    with pytest.raises(ValueError, match="max_attempts"):
        removal.expected_attempts(0.5, True)
    with pytest.raises(ValueError, match="p_success"):
        removal.expected_attempts(-0.1, 2)


def test_infinite_bypass_uses_the_give_up_cost():
    assert removal.GIVE_UP_COST == 300.0
    # M = 1, p = 0.6: T + 300 q = 10 + 120
    assert removal.expected_removal_cost(10.0, 0.6, 1, INF) == pytest.approx(130.0)
    # M = 2: 10 * 1.4 + 300 * 0.16 = 62
    assert removal.expected_removal_cost(10.0, 0.6, 2, INF) == pytest.approx(62.0)
    assert removal.expected_removal_cost(10.0, 0.6, 1, INF, give_up_cost=60.0) == pytest.approx(34.0)
    assert removal.expected_removal_cost(10.0, 0.6, 1, INF, give_up_cost=None) == INF
    # a finite bypass is used as it is, whatever the give-up cost
    assert removal.expected_removal_cost(10.0, 0.6, 1, 50.0, give_up_cost=1000.0) == pytest.approx(30.0)
    # certain success pays no failure term, not even an infinite one (0 x inf = 0)
    assert removal.expected_removal_cost(10.0, 1.0, 3, INF, give_up_cost=None) == 10.0
    # no stock region: infinite, even for free bypasses
    assert removal.expected_removal_cost(INF, 0.6, 2, 0.0) == INF
    # zero-time attempts cost nothing even with M = 5 and certain failure before the bypass
    assert removal.expected_removal_cost(0.0, 0.0, 5, INF, give_up_cost=None) == INF
    assert removal.expected_removal_cost(0.0, 1.0, 5, 20.0) == 0.0
    with pytest.raises(ValueError, match="give_up_cost"):
        removal.expected_removal_cost(10.0, 0.6, 1, INF, give_up_cost=-1.0)


@pytest.mark.parametrize(
    "alpha, beta, confidence, lo, hi",
    [
        (1.0, 1.0, 0.95, 0.025, 0.975),
        (1.0, 1.0, 0.90, 0.05, 0.95),
        (2.0, 1.0, 0.95, math.sqrt(0.025), math.sqrt(0.975)),
        (1.0, 2.0, 0.95, 1.0 - math.sqrt(0.975), 1.0 - math.sqrt(0.025)),
        (3.0, 1.0, 0.50, 0.25 ** (1 / 3), 0.75 ** (1 / 3)),
    ],
)
def test_success_interval_closed_form_quantiles(alpha, beta, confidence, lo, hi):
    iv = removal.success_interval(alpha, beta, confidence)
    assert iv.lo == pytest.approx(lo, rel=1e-9)
    assert iv.hi == pytest.approx(hi, rel=1e-9)


def test_success_interval_default_confidence_is_95():
    assert removal.success_interval(2.0, 1.0) == removal.success_interval(2.0, 1.0, 0.95)
    assert removal.SuccessBelief(2.0, 1.0).interval() == removal.success_interval(2.0, 1.0, 0.95)


# Beta(1, 1) at 90%: p in [0.05, 0.95]; the low end of C_MO uses p_hi = 0.95 (q = 0.05), the high
# end p_lo = 0.05 (q = 0.95)
@pytest.mark.parametrize(
    "m, lo, hi",
    [
        (1, 10.0 + 100.0 * 0.05, 10.0 + 100.0 * 0.95),  # [15, 105]
        (2, 10.0 * 1.05 + 100.0 * 0.05**2, 10.0 * 1.95 + 100.0 * 0.95**2),  # [10.75, 109.75]
        (5, 10.0 * 1.05263125 + 100.0 * 0.05**5, 10.0 * 4.52438125 + 100.0 * 0.95**5),
    ],
)
def test_removal_cost_interval_hand(m, lo, hi):
    iv = removal.removal_cost_interval(10.0, 1.0, 1.0, m, 100.0, 0.9)
    assert iv.lo == pytest.approx(lo, rel=1e-9)
    assert iv.hi == pytest.approx(hi, rel=1e-9)


def test_removal_cost_interval_low_end_takes_high_sr_and_low_times():
    # T in [8, 12], C_by in [50, 100], p in [0.05, 0.95], M = 1:
    # lo = 8 + 50 * 0.05 = 10.5 (fast removal, cheap bypass, likely success)
    # hi = 12 + 100 * 0.95 = 107
    iv = removal.removal_cost_interval(Interval(8.0, 12.0), 1.0, 1.0, 1, Interval(50.0, 100.0), 0.9)
    assert iv.lo == pytest.approx(10.5)
    assert iv.hi == pytest.approx(107.0)
    # M = 2: lo = 8 * 1.05 + 50 * 0.0025 = 8.525; hi = 12 * 1.95 + 100 * 0.9025 = 113.65
    iv2 = removal.removal_cost_interval(Interval(8.0, 12.0), 1.0, 1.0, 2, Interval(50.0, 100.0), 0.9)
    assert iv2.lo == pytest.approx(8.525)
    assert iv2.hi == pytest.approx(113.65)


def test_removal_cost_interval_failure_term_uses_bypass_then_give_up():
    # the failure term is C_by q^M with C_by the bypass (a finite detour)
    with_detour = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, 40.0, 0.9)
    assert with_detour.lo == pytest.approx(10.0 + 40.0 * 0.05)  # 12
    assert with_detour.hi == pytest.approx(10.0 + 40.0 * 0.95)  # 48
    # no detour: the give-up cost (300 s) stands in for C_by
    no_detour = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, INF, 0.9)
    assert no_detour.lo == pytest.approx(10.0 + 300.0 * 0.05)  # 25
    assert no_detour.hi == pytest.approx(10.0 + 300.0 * 0.95)  # 295
    half = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, Interval(40.0, INF), 0.9)
    assert half.lo == pytest.approx(12.0) and half.hi == pytest.approx(295.0)
    own = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, INF, 0.9, give_up_cost=100.0)
    assert own.lo == pytest.approx(15.0) and own.hi == pytest.approx(105.0)
    kept = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, Interval(40.0, INF), 0.9, give_up_cost=None)
    assert kept.lo == pytest.approx(12.0) and kept.hi == INF
    # removal infeasible (no stock region): infinite
    assert removal.removal_cost_interval(INF, 1.0, 1.0, 1, 40.0, 0.9).lo == INF


def test_removal_cost_interval_default_confidence_is_95():
    # Beta(1, 1), 95%: p in [0.025, 0.975]; M = 1: [10 + 100 * 0.025, 10 + 100 * 0.975]
    iv = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, 100.0)
    assert iv.lo == pytest.approx(12.5) and iv.hi == pytest.approx(107.5)


def test_removal_cost_interval_checks_arguments():
    with pytest.raises(ValueError, match="c_bypass"):
        removal.removal_cost_interval(10.0, 1.0, 1.0, 1, Interval(-1.0, 2.0))
    with pytest.raises(ValueError, match="alpha"):
        removal.removal_cost_interval(10.0, 0.0, 1.0, 1, 5.0)
    with pytest.raises(ValueError, match="beta"):
        removal.removal_cost_interval(10.0, 1.0, 0.0, 1, 5.0)
    with pytest.raises(ValueError, match="max_attempts"):
        removal.removal_cost_interval(10.0, 1.0, 1.0, 0, 5.0)
    with pytest.raises(ValueError, match="confidence"):
        removal.removal_cost_interval(10.0, 1.0, 1.0, 1, 5.0, 1.0)
    with pytest.raises(ValueError, match="give_up_cost"):
        removal.removal_cost_interval(10.0, 1.0, 1.0, 1, 5.0, give_up_cost=float("nan"))


def test_success_moves_alpha_failure_moves_beta():
    b = removal.SuccessBelief(1.0, 1.0)
    assert b.update(True) is b
    assert (b.alpha, b.beta) == (2.0, 1.0)
    # Beta(2, 1) at 95%: [sqrt(0.025), sqrt(0.975)]
    assert b.interval(0.95).lo == pytest.approx(math.sqrt(0.025))
    assert b.interval(0.95).hi == pytest.approx(math.sqrt(0.975))
    assert b.mean == pytest.approx(2.0 / 3.0)
    f = removal.SuccessBelief(1.0, 1.0)
    f.update(False)
    assert (f.alpha, f.beta) == (1.0, 2.0)
    assert f.interval(0.95).hi == pytest.approx(1.0 - math.sqrt(0.025))
    assert f.mean == pytest.approx(1.0 / 3.0)
    assert removal.SuccessBelief(7.0, 3.0).update(False).mean == pytest.approx(7.0 / 11.0)
    import numpy as np

    n = removal.SuccessBelief(1.0, 1.0).update(np.bool_(True))
    assert (n.alpha, n.beta) == (2.0, 1.0)
    c = n.copy()
    c.update(False)
    assert (n.alpha, n.beta) == (2.0, 1.0) and (c.alpha, c.beta) == (2.0, 2.0)
    with pytest.raises(ValueError, match="alpha"):
        removal.SuccessBelief(0.0, 1.0)
    with pytest.raises(ValueError, match="beta"):
        removal.SuccessBelief(1.0, -1.0)


def test_failed_loads_raise_the_removal_cost_until_the_bypass_wins():
    # the decision after each failure of a removal priced at T = 20 s (M = 5) against a bypass of
    # [40, 60] s (U = 50; also the C_by of the failure term): U(C_MO) is 36.2 s with the prior
    # Beta(7, 3), 47.6 s after 3 failures, 50.8 s after 4
    belief = removal.SuccessBelief(7.0, 3.0)
    bypass = Interval(40.0, 60.0)
    choices, mids = [], []
    for _ in range(6):
        iv = removal.removal_cost_interval(20.0, belief.alpha, belief.beta, 5, bypass)
        mids.append(iv.mid)
        choices.append("remove" if iv.mid < bypass.mid else "bypass")
        belief.update(False)
    assert mids == sorted(mids) and mids[0] < mids[-1]  # each failure costs
    assert choices == ["remove", "remove", "remove", "remove", "bypass", "bypass"]
    # successes make it cheaper again
    before = removal.removal_cost_interval(20.0, belief.alpha, belief.beta, 5, bypass).mid
    belief.update(True)
    assert removal.removal_cost_interval(20.0, belief.alpha, belief.beta, 5, bypass).mid < before


# --------------------------------------------------------------------- properties (seeded)

counts = st.floats(0.5, 50.0)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(counts, counts, st.integers(1, 8), st.floats(0.0, 60.0), st.floats(0.0, 300.0))
def test_success_lowers_failure_raises_the_interval(a, b, m, t_mo, c_by):
    base = removal.removal_cost_interval(t_mo, a, b, m, c_by)
    up = removal.removal_cost_interval(t_mo, a + 1.0, b, m, c_by)
    down = removal.removal_cost_interval(t_mo, a, b + 1.0, m, c_by)
    tol = 1e-9 * (1.0 + base.hi)
    assert up.lo <= base.lo + tol and up.hi <= base.hi + tol
    assert down.lo >= base.lo - tol and down.hi >= base.hi - tol
    sr, sr_up = removal.success_interval(a, b), removal.success_interval(a + 1.0, b)
    assert sr_up.lo >= sr.lo - 1e-12 and sr_up.hi >= sr.hi - 1e-12


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.floats(0.0, 60.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.integers(1, 8), st.floats(0.0, 300.0))
def test_cost_is_decreasing_in_p_and_bounded_by_its_extremes(t_mo, p1, p2, m, c_by):
    lo_p, hi_p = sorted((p1, p2))
    c_hi_p = removal.expected_removal_cost(t_mo, hi_p, m, c_by)
    c_lo_p = removal.expected_removal_cost(t_mo, lo_p, m, c_by)
    assert c_hi_p <= c_lo_p + 1e-9
    # between one attempt (certain success) and M attempts plus the bypass (certain failure)
    assert t_mo - 1e-9 <= c_hi_p <= m * t_mo + c_by + 1e-9
