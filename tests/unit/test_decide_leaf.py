"""The ``Decide`` leaf: each rule (NAMOUnc's Laplace midpoint, NAMOUnc-E's expected time, and
the random, priority-removal and priority-bypass baselines), the inputs each needs, the forced
decisions of ``namo-bench calibration``, and the record it leaves.

The leaf runs in a one-node tree built by py_trees' XML parser, its ports on the blackboard as
in the shipped trees; the blocking MO is marker 7, so a rule that forgets which MO blocks
(``remove:None``, ``remove:1``) is seen.
"""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import context, corridor_grid, knowledge
from namo_bt.behaviours.decide import STRATEGIES, Decide
from namo_bt.estimators.interval import Interval
from namo_bt.failures import Failure
from safety_fakes import build

BLOCKING = 7
OPTIONS = {"bypass": Interval(20.0, 30.0), "remove:7": Interval(22.0, 26.0)}  # mids 25, 24


def _decide(tmp_path, strategy: str | None, blackboard: dict, rng_seed: int = 0):
    k = knowledge(corridor_grid(10.0, 5.0), {BLOCKING: (5.0, 2.5)})
    ctx, events = context(k, (1.0, 2.5, 0.0), (9.0, 2.5))
    ctx.rng = np.random.default_rng(rng_seed)
    strat = "" if strategy is None else f' strategy="{strategy}"'
    xml = (f'<Decide name="decide" options="{{options}}" utilities="{{utilities}}" forced="{{forced}}" '
           f'blocking_mo="{{blocking_mo}}" choice="{{choice}}"{strat}/>')
    board = {"/blocking_mo": BLOCKING, "/options": {}, "/utilities": {}, "/forced": {}}
    board.update(blackboard)
    return build(tmp_path, ctx, xml, board), ctx, events


def _choice() -> str:
    return py_trees.blackboard.Blackboard.get("/choice")


def _decisions(events):
    return [f for kind, f in events if kind == "decision"]


# ----------------------------------------------------------------------------- the rules


def test_laplace_is_the_default_rule_and_takes_the_smallest_midpoint(tmp_path):
    leaf, ctx, events = _decide(tmp_path, None, {"/options": OPTIONS})
    assert leaf.strategy == "laplace"
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and _choice() == "remove:7"
    assert leaf.feedback_message == "remove:7 (bypass: U=25.0, remove:7: U=24.0)"
    [d] = _decisions(events)
    assert d == {"node": "decide", "stamp": ctx.clock, "mo": BLOCKING,
                 "options": {"bypass": [20.0, 30.0], "remove:7": [22.0, 26.0]},
                 "utilities": {"bypass": 25.0, "remove:7": 24.0}, "choice": "remove:7",
                 "strategy": "laplace", "forced": False}


def test_expected_takes_the_smallest_expected_time_not_the_midpoint(tmp_path):
    utilities = {"bypass": 23.0, "remove:7": 24.5, "remove:9": 1.0}  # remove:9 is no option here
    leaf, _, events = _decide(tmp_path, "expected", {"/options": OPTIONS, "/utilities": utilities})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and _choice() == "bypass"
    [d] = _decisions(events)
    assert d["utilities"] == {"bypass": 23.0, "remove:7": 24.5}  # only the options' own
    assert d["strategy"] == "expected"
    assert leaf.feedback_message == "bypass (bypass: U=23.0, remove:7: U=24.5)"


def test_expected_breaks_a_tie_by_name(tmp_path):
    utilities = {"remove:7": 24.0, "bypass": 24.0}
    leaf, _, _ = _decide(tmp_path, "expected", {"/options": OPTIONS, "/utilities": utilities})
    leaf.tick_once()
    assert _choice() == "bypass"


def test_expected_without_an_expected_time_for_an_option_fails_naming_it(tmp_path):
    leaf, _, events = _decide(tmp_path, "expected", {"/options": OPTIONS, "/utilities": {"bypass": 3.0}})
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "no expected time for ['remove:7']"
    assert leaf.failure == Failure.BAD_INPUT
    assert _decisions(events) == []


@pytest.mark.parametrize("strategy", ["laplace", "expected"])
def test_a_rule_that_compares_options_fails_with_no_way_when_there_are_none(tmp_path, strategy):
    leaf, _, events = _decide(tmp_path, strategy, {})
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "no options to decide between"
    assert leaf.failure == Failure.NO_WAY
    assert _decisions(events) == []


@pytest.mark.parametrize("strategy, choice", [("remove_blocking", "remove:7"), ("bypass", "bypass")])
def test_the_priority_baselines_need_no_options(tmp_path, strategy, choice):
    leaf, _, events = _decide(tmp_path, strategy, {})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and _choice() == choice
    [d] = _decisions(events)
    assert d["choice"] == choice and d["mo"] == BLOCKING and d["options"] == {} and d["utilities"] == {}


@pytest.mark.parametrize("strategy, choice", [("remove_blocking", "remove:7"), ("bypass", "bypass")])
def test_the_priority_baselines_ignore_the_intervals(tmp_path, strategy, choice):
    options = {"bypass": Interval(1.0, 2.0), "remove:7": Interval(100.0, 200.0)}
    if strategy == "bypass":
        options = {"bypass": Interval(100.0, 200.0), "remove:7": Interval(1.0, 2.0)}
    leaf, _, _ = _decide(tmp_path, strategy, {"/options": options})
    leaf.tick_once()
    assert _choice() == choice


def test_random_tosses_the_missions_seeded_coin_each_decision(tmp_path):
    leaf, _, events = _decide(tmp_path, "random", {"/options": OPTIONS}, rng_seed=3)
    coin = np.random.default_rng(3)
    expected = ["bypass" if coin.random() < 0.5 else "remove:7" for _ in range(40)]
    got = []
    for _ in range(40):
        leaf.tick_once()
        assert leaf.status == Status.SUCCESS
        got.append(_choice())
    assert got == expected
    assert set(got) == {"bypass", "remove:7"}
    assert [d["choice"] for d in _decisions(events)] == expected


def test_random_decides_without_options_too(tmp_path):
    leaf, _, _ = _decide(tmp_path, "random", {})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and _choice() in ("bypass", "remove:7")


def test_an_unknown_rule_is_refused_naming_the_node_the_rule_and_the_known_ones(tmp_path):
    k = knowledge(corridor_grid(10.0, 5.0))
    ctx, _ = context(k, (1.0, 2.5, 0.0), (9.0, 2.5))
    with pytest.raises(ValueError) as err:
        Decide("pick", ctx, strategy="coin")
    assert str(err.value) == f"Decide 'pick': strategy='coin'; known: {list(STRATEGIES)}"


@pytest.mark.parametrize("attributes, needed", [
    ({}, {"blocking_mo", "options"}),
    ({"strategy": "laplace"}, {"blocking_mo", "options"}),
    ({"strategy": "expected"}, {"blocking_mo", "options", "utilities"}),
    ({"strategy": "random"}, {"blocking_mo"}),
    ({"strategy": "remove_blocking"}, {"blocking_mo"}),
    ({"strategy": "bypass"}, {"blocking_mo"}),
])
def test_each_rule_requires_the_inputs_it_reads(attributes, needed):
    assert Decide.required_inputs(attributes) == needed


# --------------------------------------------------------------------- forced decisions


def test_a_forced_decision_overrides_only_the_decision_it_names(tmp_path):
    leaf, _, events = _decide(tmp_path, "laplace", {"/options": OPTIONS, "/forced": {"1": "bypass"}})
    for _ in range(3):
        leaf.tick_once()
    assert [d["choice"] for d in _decisions(events)] == ["remove:7", "bypass", "remove:7"]
    assert [d["forced"] for d in _decisions(events)] == [False, True, False]
    # the utilities recorded are the rule's, whatever was forced
    assert _decisions(events)[1]["utilities"] == {"bypass": 25.0, "remove:7": 24.0}
    assert leaf.decisions == 3


def test_a_forced_option_that_is_not_an_option_fails_as_bad_input(tmp_path):
    leaf, _, events = _decide(tmp_path, "laplace", {"/options": OPTIONS, "/forced": {"0": "remove:3"}})
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "forced option remove:3 is not an option here: ['bypass', 'remove:7']"
    assert leaf.failure == Failure.BAD_INPUT
    assert _decisions(events) == []
