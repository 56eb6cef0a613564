"""Laplace criterion (paper eq. 13) and the decision."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.estimators import decision
from namo_bt.estimators.interval import Interval


def test_laplace_utility_is_midpoint():
    assert decision.laplace_utility(Interval(10.0, 30.0)) == 20.0
    assert decision.laplace_utility((10.0, 30.0)) == 20.0
    assert decision.laplace_utility(Interval(5.0, math.inf)) == math.inf


def test_decide_smallest_utility():
    # bypass [40, 60] (U = 50) against removal [30, 80] (U = 55)
    options = {"bypass": Interval(40.0, 60.0), "remove:7": Interval(30.0, 80.0)}
    assert decision.decide(options) == "bypass"
    options["remove:7"] = Interval(30.0, 60.0)
    assert decision.decide(options) == "remove:7"


def test_tie_break_smaller_hi_then_name():
    # equal utility 50: the smaller worst case wins
    assert decision.decide({"a": Interval(0.0, 100.0), "b": Interval(40.0, 60.0)}) == "b"
    # equal utility and hi: name order
    assert decision.decide({"z": Interval(40.0, 60.0), "m": Interval(40.0, 60.0)}) == "m"
    # all infinite: deterministic, name order
    assert decision.decide({"y": Interval(math.inf, math.inf), "x": Interval(1.0, math.inf)}) == "x"
    assert not decision.is_feasible(Interval(1.0, math.inf))


def test_decide_rejects_empty_and_bad_values():
    with pytest.raises(ValueError, match="options"):
        decision.decide({})
    with pytest.raises(ValueError, match="options"):
        decision.decide({"a": "not an interval"})  # type: ignore[dict-item]


def test_utilities_and_rank():
    options = {"b": Interval(1.0, 3.0), "a": Interval(4.0, 4.0)}
    assert decision.utilities(options) == {"b": 2.0, "a": 4.0}
    assert [n for n, _ in decision.rank(options)] == ["b", "a"]


intervals = st.tuples(st.floats(0, 1e4), st.floats(0, 1e4)).map(lambda t: Interval(min(t), max(t)))


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=5), intervals, min_size=1, max_size=6))
def test_decide_is_minimum_and_order_independent(options):
    choice = decision.decide(options)
    u = decision.laplace_utility(options[choice])
    assert all(u <= decision.laplace_utility(iv) for iv in options.values())
    reversed_options = dict(reversed(list(options.items())))
    assert decision.decide(reversed_options) == choice
