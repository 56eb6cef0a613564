"""Interval arithmetic of the cost intervals (paper section 4, the [ ] notation)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.estimators.interval import Interval

finite = st.floats(-1e6, 1e6, allow_nan=False)


def test_construction_mid_width():
    iv = Interval(2, 6)
    assert (iv.lo, iv.hi) == (2.0, 6.0)
    assert isinstance(iv.lo, float)
    assert iv.mid == 4.0 and iv.width == 4.0
    lo, hi = iv
    assert (lo, hi) == (2.0, 6.0)
    assert 3.0 in iv and 7.0 not in iv
    assert iv.to_list() == [2.0, 6.0]
    assert Interval.point(3.0) == Interval(3.0, 3.0)


def test_frozen():
    iv = Interval(1.0, 2.0)
    with pytest.raises(AttributeError):
        iv.lo = 0.0  # type: ignore[misc]


def test_order_and_nan_rejected_naming_argument():
    with pytest.raises(ValueError, match="hi"):
        Interval(2.0, 1.0)
    with pytest.raises(ValueError, match="lo"):
        Interval(float("nan"), 1.0)
    with pytest.raises(ValueError, match="hi"):
        Interval(0.0, float("nan"))
    with pytest.raises(ValueError, match="lo"):
        Interval("a", 1.0)  # type: ignore[arg-type]


def test_infinite_ends():
    iv = Interval(10.0, math.inf)
    assert iv.mid == math.inf and not iv.is_finite
    assert Interval(math.inf, math.inf).mid == math.inf
    assert (iv + 5.0) == Interval(15.0, math.inf)
    with pytest.raises(ValueError, match="undefined"):
        _ = Interval(-math.inf, math.inf).mid


def test_add_interval_and_number():
    assert Interval(1, 2) + Interval(10, 20) == Interval(11, 22)
    assert Interval(1, 2) + 3 == Interval(4, 5)
    assert 3 + Interval(1, 2) == Interval(4, 5)
    assert sum([Interval(1, 2), Interval(3, 4)], 0.0) == Interval(4, 6)
    with pytest.raises(ValueError):
        Interval(1, 2) + float("nan")


def test_scaling_by_probability():
    assert 0.5 * Interval(10, 20) == Interval(5, 10)
    assert Interval(10, 20) * 2 == Interval(20, 40)
    assert 0.0 * Interval(10, math.inf) == Interval(0, 0)  # 0 × inf = 0
    with pytest.raises(ValueError, match="k"):
        -1.0 * Interval(1, 2)
    with pytest.raises(ValueError, match="k"):
        Interval(1, 2) * float("nan")
    with pytest.raises(TypeError):
        Interval(1, 2) * Interval(1, 2)  # type: ignore[operator]


@settings(max_examples=100, deadline=None)
@given(finite, finite, finite, finite, st.floats(0, 1e3))
def test_arithmetic_keeps_lo_le_hi(a, b, c, d, k):
    x = Interval(min(a, b), max(a, b))
    y = Interval(min(c, d), max(c, d))
    s = x + y
    assert s.lo <= s.hi
    z = k * x
    assert z.lo <= z.hi
    assert x.lo <= x.mid <= x.hi
