"""The one ``[T - 2σ, T + 2σ]`` helper of the bypass-time intervals (paper eq. 4)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from namo_bt.estimators import blockage
from namo_bt.estimators.interval import N_SIGMA, Interval, duration_interval


def test_two_sigma_either_side_of_the_mean():
    assert N_SIGMA == 2.0
    assert duration_interval(10.0, 1.5) == Interval(7.0, 13.0)
    assert duration_interval(10.0, 1.5, n_sigma=1.0) == Interval(8.5, 11.5)


def test_a_duration_is_never_negative_at_either_end():
    assert duration_interval(1.0, 2.0) == Interval(0.0, 5.0)
    assert duration_interval(-5.0, 1.0) == Interval(0.0, 0.0)


def test_a_negative_number_of_sigmas_is_refused_by_name():
    with pytest.raises(ValueError, match="^n_sigma must be >= 0"):
        duration_interval(10.0, 1.0, n_sigma=-0.5)
    assert duration_interval(10.0, 1.0, n_sigma=0.0) == Interval(10.0, 10.0)


def test_a_negative_removal_cost_is_refused_by_name():
    with pytest.raises(ValueError, match="^c_mo must be >= 0"):
        blockage.blockage_cost(0.5, -1.0)


@given(st.floats(0.0, 1e3), st.floats(0.0, 1e2), st.floats(0.0, 5.0))
def test_the_interval_holds_the_mean_and_widens_with_sigma(mean, std, k):
    iv = duration_interval(mean, std, k)
    assert iv.lo <= mean <= iv.hi
    assert duration_interval(mean, std, k + 1.0).width >= iv.width - 1e-9
