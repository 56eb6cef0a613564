"""The small leaves of the blockage branch, each ticked on the fixtures' world model: what they
write on the blackboard, what they change in the world model, and how they fail (with a code).

``EstimateOptions`` prices the corridor's blocking MO (a bypass and a removal, plans for the
removal leaves, an ``estimate`` event); ``IsRemoval`` names the MO a ``remove:<id>`` choice
removes; ``MarkBypassed`` marks only a seen MO; ``RevealTruth`` gives the informed tree the
truth, and fails without it.
"""

from __future__ import annotations

from types import SimpleNamespace

import py_trees
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge
from namo_bt.failures import Failure
from namo_bt.knowledge import BYPASSED, CARRIED, SEEN
from namo_bt.pricing.costs import removal_option
from safety_fakes import FakeRobot, build, mission_context

# the removal world of tests/test_removal_leaves.py: an MO in a corridor beside a block
START, GOAL, MO = (1.0, 0.7, 0.0), (9.0, 0.7), (3.6, 0.7)


def _world():
    return knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO})


def _leaf(tmp_path, ctx, xml: str, blackboard: dict | None = None):
    root = build(tmp_path, ctx, xml, blackboard)
    root.tick_once()
    return root


def test_estimate_options_prices_the_bypass_and_the_removal_and_hands_over_the_plan(tmp_path):
    ctx, events = mission_context(_world(), FakeRobot(START), GOAL)
    leaf = _leaf(tmp_path, ctx, '<EstimateOptions name="estimate" blocking_mo="{blocking_mo}" '
                                'options="{options}" utilities="{utilities}" plans="{plans}"/>',
                 {"/blocking_mo": 1})
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    options = py_trees.blackboard.Blackboard.get("/options")
    assert set(options) == {"bypass", removal_option(1)}
    assert all(iv.is_finite and 0.0 < iv.lo <= iv.hi for iv in options.values())
    utilities = py_trees.blackboard.Blackboard.get("/utilities")
    assert all(options[n].lo <= u <= options[n].hi for n, u in utilities.items())  # Laplace midpoints
    plans = py_trees.blackboard.Blackboard.get("/plans")
    assert list(plans) == [1] and plans[1].marker_id == 1
    estimate = [f for kind, f in events if kind == "estimate"]
    assert len(estimate) == 1 and estimate[0]["mo"] == 1 and set(estimate[0]["options"]) == set(options)
    assert ctx.link.stops == [0.0]  # the robot stands while it estimates


def test_estimate_options_fails_with_no_way_when_every_option_costs_inf(tmp_path):
    # the goal walled off: no way round, and no removal opens one
    k = knowledge(corridor_grid(10.0, 5.0, wall=(6.0, 6.4, 0.0, 5.0)), {1: MO})
    ctx, _ = mission_context(k, FakeRobot(START), GOAL)
    leaf = _leaf(tmp_path, ctx, '<EstimateOptions name="estimate" blocking_mo="{blocking_mo}" '
                                'options="{options}"/>', {"/blocking_mo": 1})
    assert leaf.status == Status.FAILURE
    assert leaf.failure == Failure.NO_WAY and "no way" in leaf.feedback_message
    assert py_trees.blackboard.Blackboard.get("/failure")["code"] == "NO_WAY"


def test_is_removal_names_the_mo_of_a_removal_and_refuses_the_rest(tmp_path):
    ctx, _ = mission_context(_world(), FakeRobot(START), GOAL)
    xml = '<IsRemoval name="removal_chosen" choice="{choice}" target="{target_mo}"/>'
    leaf = _leaf(tmp_path, ctx, xml, {"/choice": removal_option(1), "/target_mo": -1})
    assert leaf.status == Status.SUCCESS and py_trees.blackboard.Blackboard.get("/target_mo") == 1
    for choice in ("bypass", removal_option(9)):  # a bypass; an MO the world model does not know
        leaf = _leaf(tmp_path, ctx, xml, {"/choice": choice, "/target_mo": -1})
        assert leaf.status == Status.FAILURE and leaf.failure == Failure.NOT_CHOSEN, choice
        assert py_trees.blackboard.Blackboard.get("/target_mo") == -1


def test_mark_bypassed_marks_a_seen_mo_only(tmp_path):
    k = _world()
    ctx, _ = mission_context(k, FakeRobot(START), GOAL)
    xml = '<MarkBypassed name="mark_bypassed" mo="{blocking_mo}"/>'
    assert k.tracks[1].state == SEEN
    assert _leaf(tmp_path, ctx, xml, {"/blocking_mo": 1}).status == Status.SUCCESS
    assert k.tracks[1].state == BYPASSED
    k.tracks[1].state = CARRIED  # an MO on the lift is not bypassed
    leaf = _leaf(tmp_path, ctx, xml, {"/blocking_mo": 1})
    assert leaf.status == Status.SUCCESS and k.tracks[1].state == CARRIED
    leaf = _leaf(tmp_path, ctx, xml, {"/blocking_mo": -1})  # the lidar's obstacle: nothing to mark
    assert leaf.status == Status.SUCCESS and "nothing" in leaf.feedback_message


def test_reveal_truth_gives_the_true_mos_and_fails_without_them(tmp_path):
    k = knowledge(corridor_grid(10.0, 5.0))
    ctx, events = mission_context(k, FakeRobot(START), GOAL)
    leaf = _leaf(tmp_path, ctx, '<RevealTruth name="reveal_truth"/>')
    assert leaf.status == Status.FAILURE and leaf.failure == Failure.BAD_INPUT
    ctx.truth = [SimpleNamespace(marker_id=4, x=5.0, y=2.5, success_rate=0.8)]
    leaf = _leaf(tmp_path, ctx, '<RevealTruth name="reveal_truth"/>')
    assert leaf.status == Status.SUCCESS
    track = k.tracks[4]
    assert track.mean.tolist() == [5.0, 2.5] and track.cov.max() < 1e-5
    assert abs(track.belief.mean - 0.8) < 1e-3  # pinned to the true success rate
    assert k.explored.explored.all()
    assert [f["mos"] for kind, f in events if kind == "informed"] == [[4]]
