"""Expected time with recourse (namounc_expected): the Beta-geometric loads, the first unseen MO
on a path, the Gaussian-mixture time and its predictive interval."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import beta as beta_fn
from scipy.stats import norm

from namo_bt.pricing.recourse_costs import along_path, loads_then
from namo_bt.estimators import blockage, removal
from namo_bt.estimators.recourse import TimeDistribution, first_blockage, load_outcomes

counts = st.floats(0.2, 40.0)


@settings(max_examples=100, deadline=None)
@given(counts, counts, st.integers(1, 10))
def test_load_outcomes_are_the_beta_geometric_law(a, b, m):
    p_first, p_fail = load_outcomes(a, b, m)
    # P(first success at attempt i) = E[(1-p)^(i-1) p] = B(a + 1, b + i - 1) / B(a, b)
    literal = [beta_fn(a + 1, b + i) / beta_fn(a, b) for i in range(m)]
    assert p_first == pytest.approx(literal, rel=1e-9, abs=1e-12)
    assert p_fail == pytest.approx(beta_fn(a, b + m) / beta_fn(a, b), rel=1e-9, abs=1e-12)
    assert float(p_first.sum()) + p_fail == pytest.approx(1.0, abs=1e-12)


def test_learning_between_attempts_makes_failing_all_more_likely_than_a_fixed_rate():
    # Beta(7, 3): mean 0.7; with a fixed 0.7 all five fail with 0.3^5 = 0.0024, but each failure
    # lowers the belief, so the Beta-geometric chance is larger: 3·4·5·6·7 / (10·11·12·13·14)
    _, p_fail = load_outcomes(7.0, 3.0, 5)
    assert p_fail == pytest.approx(3 * 4 * 5 * 6 * 7 / (10 * 11 * 12 * 13 * 14))
    assert p_fail > 0.3 ** 5


def test_a_failed_load_costs_one_more_load_not_a_whole_removal():
    # T_load = 4 s, after the load 20 s: E = E[attempts]·4 + P(success)·20 + P(fail)·100
    on, fail = TimeDistribution.gaussian(20.0), TimeDistribution.gaussian(100.0)
    d, terms = loads_then(7.0, 3.0, 5, 4.0, on, fail)
    p_first, p_fail = load_outcomes(7.0, 3.0, 5)
    attempts = sum((i + 1) * p for i, p in enumerate(p_first)) + 5 * p_fail
    assert terms["expected_attempts"] == pytest.approx(attempts)
    assert d.mean == pytest.approx(4.0 * attempts + (1 - p_fail) * 20.0 + p_fail * 100.0)
    # the paper's eq. 4 charges the whole T_MO = 24 s at every attempt
    paper = removal.expected_removal_cost(24.0, 0.7, 5, 100.0)
    assert d.mean < paper


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=0, max_size=40))
def test_first_blockage_is_a_distribution_and_its_complement_is_eq_9(hazards):
    p_first, p_clear = first_blockage(hazards)
    assert float(p_first.sum()) + p_clear == pytest.approx(1.0, abs=1e-9)
    assert np.all(p_first >= 0.0)
    assert 1.0 - p_clear == pytest.approx(1.0 - float(np.prod(1.0 - np.asarray(hazards))), abs=1e-12)


def test_the_hazards_multiply_to_the_papers_trajectory_blockage():
    widths = np.array([1.0, 1.1, 0.9, np.inf, 1.5, 2.5])
    h = blockage.waypoint_blockage(widths, 0.3, 0.45, 0.05, 3.0, 80.0)
    assert h[3] == 0.0
    _, p_clear = first_blockage(h)
    assert 1.0 - p_clear == pytest.approx(blockage.trajectory_blockage(widths, 0.3, 0.45, 0.05, 3.0, 80.0))


def test_first_blockage_rejects_what_is_not_a_probability():
    with pytest.raises(ValueError):
        first_blockage([0.2, 1.5])
    with pytest.raises(ValueError):
        first_blockage([float("nan")])


@settings(max_examples=60, deadline=None)
@given(st.floats(0, 100), st.floats(0.01, 10), st.floats(0, 100), st.floats(0.01, 10))
def test_a_sum_of_times_has_the_summed_mean_and_variance(m1, s1, m2, s2):
    d = TimeDistribution.gaussian(m1, s1).then(TimeDistribution.gaussian(m2, s2))
    assert d.mean == pytest.approx(m1 + m2)
    assert d.quantile(0.95) == pytest.approx(norm.ppf(0.95, m1 + m2, math.hypot(s1, s2)), rel=1e-6, abs=1e-6)


def test_a_sum_of_mixtures_weighs_each_pair_of_outcomes_by_their_product():
    a = TimeDistribution.mixture([(0.2, TimeDistribution.gaussian(0.0)), (0.8, TimeDistribution.gaussian(10.0))])
    b = TimeDistribution.mixture([(0.5, TimeDistribution.gaussian(0.0)), (0.5, TimeDistribution.gaussian(100.0))])
    d = a.then(b)
    assert d.mean == pytest.approx(8.0 + 50.0)
    assert d.cdf(5.0) == pytest.approx(0.2 * 0.5)  # both at 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.05, 1.0), st.floats(0, 200), st.floats(0.0, 20)), min_size=1, max_size=8),
       st.floats(0.02, 0.98))
def test_quantile_inverts_the_mixture_cdf(parts, q):
    d = TimeDistribution.mixture([(w, TimeDistribution.gaussian(m, s)) for w, m, s in parts])
    t = d.quantile(q)
    # a mixture with point masses has jumps: the quantile is where the cdf first reaches q
    assert d.cdf(t + 1e-6) >= q - 1e-9
    assert d.cdf(t - 1e-3) <= q + 1e-9
    weights = np.array([w for w, _, _ in parts])
    assert d.mean == pytest.approx(float(np.dot(weights / weights.sum(), [m for _, m, _ in parts])))


def test_predictive_interval_of_one_gaussian_is_its_5_to_95_percent():
    iv = TimeDistribution.gaussian(30.0, 2.0).interval()
    assert iv.lo == pytest.approx(30.0 - 1.6449 * 2.0, abs=1e-3)
    assert iv.hi == pytest.approx(30.0 + 1.6449 * 2.0, abs=1e-3)
    assert not TimeDistribution.gaussian(math.inf).interval().is_finite


def test_collapsed_keeps_mean_and_variance():
    d = TimeDistribution.mixture([(0.5, TimeDistribution.gaussian(10.0, 1.0)),
                                  (0.5, TimeDistribution.gaussian(20.0, 1.0))])
    c = d.collapsed()
    assert c.mean == pytest.approx(15.0)
    assert c.stds[0] == pytest.approx(math.sqrt(1.0 + 25.0))


class _Line:
    length = 10.0


def test_an_unseen_mo_is_removed_where_it_is_met_or_the_robot_turns_back():
    nav = TimeDistribution.gaussian(20.0, 1.0)
    hazards = np.zeros(41)
    hazards[40] = 0.5  # at the path's end (10 m); the robot stops 2 m before: 8 m, 80% of it
    cheap_removal = TimeDistribution.gaussian(10.0)
    d, terms = along_path(nav, _Line(), hazards, 2.0, cheap_removal, TimeDistribution.gaussian(60.0))
    assert terms["p_block"] == pytest.approx(0.5)
    assert terms["p_removed_there"] == pytest.approx(0.5)
    assert d.mean == pytest.approx(20.0 + 0.5 * 10.0)
    # a removal dearer than driving back (2 · 0.8 · 20 s) plus the other option: turn back
    d, terms = along_path(nav, _Line(), hazards, 2.0, TimeDistribution.gaussian(100.0),
                          TimeDistribution.gaussian(10.0))
    assert terms["p_removed_there"] == 0.0
    assert d.mean == pytest.approx(0.5 * 20.0 + 0.5 * (2 * 0.8 * 20.0 + 10.0))
    # the predictive interval reaches the blocked outcome when it is likely
    assert d.interval().hi > 40.0


def test_an_explored_path_costs_its_drive():
    nav = TimeDistribution.gaussian(20.0, 1.0)
    d, terms = along_path(nav, _Line(), np.zeros(41), 2.0, TimeDistribution.gaussian(10.0), None)
    assert d.mean == 20.0 and terms["p_block"] == 0.0
