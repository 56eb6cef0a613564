"""The Laplace decision rule (paper eq. 13) and the interval arithmetic it relies on, against
hand-computed numbers.

The option sets are built so that ordering by ``lo``, by ``hi`` and by the midpoint disagree:
a rule that decides on anything but the midpoint (or breaks ties differently) picks another
option and fails here.
"""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.estimators import decision
from namo_bt.estimators.interval import Interval, check_confidence, check_probability, check_real

INF = math.inf

# lo-order picks "optimist" (lo 0), hi-order picks "narrow" (hi 53), the midpoint picks "middle"
#   optimist [0, 102]  mid 51     middle [30, 66]  mid 48     narrow [49, 53]  mid 51
DISAGREE = {
    "optimist": Interval(0.0, 102.0),
    "middle": Interval(30.0, 66.0),
    "narrow": Interval(49.0, 53.0),
}


def test_midpoint_wins_where_lo_hi_and_mid_orders_disagree():
    assert min(DISAGREE, key=lambda n: DISAGREE[n].lo) == "optimist"
    assert min(DISAGREE, key=lambda n: DISAGREE[n].hi) == "narrow"
    assert decision.decide(DISAGREE) == "middle"
    assert decision.utilities(DISAGREE) == {"middle": 48.0, "narrow": 51.0, "optimist": 51.0}
    # equal midpoints (51): the smaller worst case first
    assert [name for name, _ in decision.rank(DISAGREE)] == ["middle", "narrow", "optimist"]


@pytest.mark.parametrize(
    "options, choice",
    [
        # bypass U = 50, removal U = 45 although its lo (10) and hi (80) are both more extreme
        ({"bypass": Interval(40.0, 60.0), "remove:3": Interval(10.0, 80.0)}, "remove:3"),
        # removal U = 52.5 > 50: the bypass, although the removal's lo is lower
        ({"bypass": Interval(40.0, 60.0), "remove:3": Interval(10.0, 95.0)}, "bypass"),
        # a narrow interval with the higher lo and the lower hi: U = 50.5 > 50
        ({"bypass": Interval(0.0, 100.0), "remove:3": Interval(49.0, 52.0)}, "bypass"),
        # the same with U = 49.5 < 50
        ({"bypass": Interval(0.0, 100.0), "remove:3": Interval(48.0, 51.0)}, "remove:3"),
    ],
)
def test_decide_on_hand_midpoints(options, choice):
    assert decision.decide(options) == choice


def test_midpoint_is_not_a_weighted_end():
    # the midpoint weighs both ends equally: 0.4 lo + 0.6 hi would rank [0, 100] (60) above [49, 52] (50.8)
    assert decision.laplace_utility(Interval(0.0, 100.0)) == 50.0
    assert decision.laplace_utility(Interval(49.0, 52.0)) == 50.5
    assert decision.laplace_utility(Interval(10.0, 10.0)) == 10.0
    assert decision.laplace_utility([2.0, 5.0]) == 3.5  # a (lo, hi) pair as in report.json


def test_ties_break_on_hi_then_name_in_any_insertion_order():
    tied = {"wide": Interval(0.0, 100.0), "tight": Interval(45.0, 55.0), "point": Interval(50.0, 50.0)}
    for order in (list(tied), list(reversed(list(tied))), ["tight", "wide", "point"]):
        opts = {k: tied[k] for k in order}
        assert decision.decide(opts) == "point"
        assert [n for n, _ in decision.rank(opts)] == ["point", "tight", "wide"]
    same = {"b": Interval(45.0, 55.0), "a": Interval(45.0, 55.0), "c": Interval(45.0, 55.0)}
    assert decision.decide(same) == "a"
    assert [n for n, _ in decision.rank(same)] == ["a", "b", "c"]


def test_infinite_options_lose_to_any_finite_one():
    # no detour: the bypass' low end is small but its high end is inf
    options = {"bypass": Interval(1.0, INF), "remove:7": Interval(200.0, 300.0)}
    assert decision.decide(options) == "remove:7"
    assert decision.utilities(options) == {"remove:7": 250.0, "bypass": INF}
    assert not decision.is_feasible(options["bypass"])
    assert decision.is_feasible(options["remove:7"])
    assert decision.is_feasible(Interval(0.0, 0.0))
    # every option infinite: deterministic (name order), and reported infeasible
    all_inf = {"remove:2": Interval(INF, INF), "bypass": Interval(5.0, INF), "remove:1": Interval(3.0, INF)}
    choice = decision.decide(all_inf)
    assert choice == "bypass"
    assert not decision.is_feasible(all_inf[choice])
    assert decision.laplace_utility(Interval(INF, INF)) == INF


def test_rank_reports_midpoints_best_first():
    options = {"c": Interval(0.0, 10.0), "a": Interval(6.0, 8.0), "b": Interval(1.0, 2.0)}
    assert decision.rank(options) == [("b", 1.5), ("c", 5.0), ("a", 7.0)]
    assert decision.rank({"x": (4.0, 6.0)}) == [("x", 5.0)]


@pytest.mark.parametrize("bad", [{}, {"a": 3.0}, {"a": (1.0,)}, {"a": "abc"}, {1: Interval(0.0, 1.0)}, [("a", Interval(0.0, 1.0))]])
def test_decide_rejects_what_is_not_options(bad):
    with pytest.raises(ValueError, match="options"):
        decision.decide(bad)


def test_utility_rejects_non_intervals():
    with pytest.raises(ValueError, match="interval"):
        decision.laplace_utility(7.0)
    with pytest.raises(ValueError, match="interval"):
        decision.is_feasible("x")


# --------------------------------------------------------------------- Interval arithmetic


def test_interval_midpoint_width_and_ends():
    assert Interval(2.0, 6.0).mid == 4.0
    assert Interval(-4.0, 2.0).mid == -1.0
    assert Interval(1e308, 1.7e308).mid == pytest.approx(1.35e308)  # no overflow in lo + hi
    assert Interval(3.0, INF).mid == INF
    assert Interval(-INF, 3.0).mid == -INF
    assert Interval(INF, INF).mid == INF
    assert Interval(-INF, -INF).mid == -INF
    with pytest.raises(ValueError, match="undefined"):
        _ = Interval(-INF, INF).mid
    assert Interval(2.0, 6.0).width == 4.0
    assert Interval(3.0, 3.0).width == 0.0
    assert Interval(INF, INF).width == 0.0
    assert Interval(1.0, INF).width == INF
    assert Interval(1.0, 2.0).is_finite
    assert not Interval(1.0, INF).is_finite
    assert not Interval(-INF, 1.0).is_finite
    assert Interval.point(4.5) == Interval(4.5, 4.5)


def test_interval_construction_checks():
    # order and NaN: tests/test_est_interval.py
    with pytest.raises(ValueError, match="hi must be >= lo"):
        Interval(2.0, 1.0)
    with pytest.raises(ValueError, match="lo"):
        Interval(True, 1.0)
    iv = Interval(1, 2)
    assert type(iv.lo) is float and type(iv.hi) is float
    with pytest.raises(AttributeError):
        iv.lo = 0.0  # type: ignore[misc]


def test_interval_sum_and_shift():
    assert Interval(1.0, 2.0) + Interval(10.0, 30.0) == Interval(11.0, 32.0)
    assert Interval(1.0, 2.0) + 5.0 == Interval(6.0, 7.0)
    assert 5.0 + Interval(1.0, 2.0) == Interval(6.0, 7.0)
    assert sum([Interval(1.0, 2.0), Interval(3.0, 5.0)], 0.0) == Interval(4.0, 7.0)
    assert Interval(1.0, 2.0) + INF == Interval(INF, INF)
    assert Interval(1.0, 2.0) + Interval(0.0, INF) == Interval(1.0, INF)
    with pytest.raises(TypeError):
        Interval(1.0, 2.0) + True  # type: ignore[operator]
    with pytest.raises(TypeError):
        Interval(1.0, 2.0) + "3"  # type: ignore[operator]
    with pytest.raises(ValueError, match="other"):
        Interval(1.0, 2.0) + float("nan")


def test_interval_scaling():
    assert Interval(10.0, 20.0) * 0.25 == Interval(2.5, 5.0)
    assert 0.25 * Interval(10.0, 20.0) == Interval(2.5, 5.0)
    assert Interval(10.0, INF) * 0.0 == Interval(0.0, 0.0)  # 0 x inf = 0
    assert Interval(10.0, INF) * 0.5 == Interval(5.0, INF)
    assert Interval(10.0, 20.0) * 1 == Interval(10.0, 20.0)
    with pytest.raises(ValueError, match="k"):
        Interval(10.0, 20.0) * -0.5
    with pytest.raises(ValueError, match="k"):
        Interval(10.0, 20.0) * float("nan")
    with pytest.raises(TypeError):
        Interval(1.0, 2.0) * Interval(1.0, 2.0)  # type: ignore[operator]
    with pytest.raises(TypeError):
        Interval(1.0, 2.0) * True  # type: ignore[operator]


def test_interval_membership_unpacking_and_json_form():
    iv = Interval(1.0, 3.0)
    assert 1.0 in iv and 3.0 in iv and 2 in iv
    assert 0.999 not in iv and 3.001 not in iv and "2" not in iv
    lo, hi = iv
    assert (lo, hi) == (1.0, 3.0)
    assert iv.to_list() == [1.0, 3.0]
    assert repr(iv) == "Interval(1.0, 3.0)"


def test_argument_checks_name_the_argument_and_bound():
    assert check_real("x", 3) == 3.0
    with pytest.raises(ValueError, match=r"x must be >= 0"):
        check_real("x", -1.0, lo=0.0)
    with pytest.raises(ValueError, match=r"x must be > 0"):
        check_real("x", 0.0, lo=0.0, lo_open=True)
    assert check_real("x", 0.0, lo=0.0) == 0.0
    with pytest.raises(ValueError, match=r"x must be <= 1"):
        check_real("x", 1.5, hi=1.0)
    with pytest.raises(ValueError, match=r"x must be < 1"):
        check_real("x", 1.0, hi=1.0, hi_open=True)
    assert check_real("x", 1.0, hi=1.0) == 1.0
    with pytest.raises(ValueError, match="finite"):
        check_real("x", INF)
    assert check_real("x", INF, allow_inf=True) == INF
    with pytest.raises(ValueError, match="real number"):
        check_real("x", "1")
    assert check_probability("p", 0.0) == 0.0 and check_probability("p", 1.0) == 1.0
    with pytest.raises(ValueError, match="p"):
        check_probability("p", 1.0000001)
    with pytest.raises(ValueError, match="c"):
        check_confidence("c", 1.0)
    with pytest.raises(ValueError, match="c"):
        check_confidence("c", 0.0)
    assert check_confidence("c", 0.5) == 0.5


# --------------------------------------------------------------------- properties (seeded)

ends = st.floats(0.0, 1e4, allow_nan=False)
intervals = st.tuples(ends, ends).map(lambda t: Interval(min(t), max(t)))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(intervals, min_size=1, max_size=6))
def test_decide_equals_the_midpoint_argmin(ivs):
    options = {f"o{i}": iv for i, iv in enumerate(ivs)}
    choice = decision.decide(options)
    best = min(iv.lo / 2 + iv.hi / 2 for iv in ivs)
    assert options[choice].mid == pytest.approx(best, rel=1e-12, abs=1e-12)
    # shifting one option by a constant moves its utility by the same constant
    shifted = dict(options, **{choice: options[choice] + 1.0})
    assert decision.utilities(shifted)[choice] == pytest.approx(options[choice].mid + 1.0)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(intervals, intervals, st.floats(0.0, 1.0))
def test_sums_and_scaling_contain_the_pointwise_values(a, b, k):
    for x in (a.lo, a.mid, a.hi):
        for y in (b.lo, b.mid, b.hi):
            assert (x + y) in (a + b) or math.isclose(x + y, (a + b).hi) or math.isclose(x + y, (a + b).lo)
        assert (k * a).lo <= k * x * (1 + 1e-12) + 1e-12 and k * x <= (k * a).hi * (1 + 1e-12) + 1e-12
    assert (a + b).mid == pytest.approx(a.mid + b.mid, rel=1e-9, abs=1e-9)
    assert (a * k).mid == pytest.approx(k * a.mid, rel=1e-9, abs=1e-9)
