"""``ApproachMO``'s record of what it did: the ``replan`` event (which leg, why, whether a leg was
found), the ``approach`` leg event with the plan's predicted interval, the feedback on each
branch, and failing with no way when no leg is left.

The leaf runs in a one-node tree built by py_trees' XML parser on the removal world of
``test_removal_leaves``, with the stand-in robot of :mod:`safety_fakes`.
"""

from __future__ import annotations

import math

from py_trees.common import Status

from namo_bt.estimators.removal import SuccessBelief
from namo_bt.failures import Failure
from namo_bt.knowledge import MoTrack
from safety_fakes import removal_world, REMOVAL_GOAL, REMOVAL_MO, REMOVAL_START, FakeRobot, build, mission_context, run

import numpy as np

START, GOAL, MO = REMOVAL_START, REMOVAL_GOAL, REMOVAL_MO


def _approach(tmp_path, pose, edit=None):
    k, plan = removal_world()
    if edit is not None:
        edit(k, plan)
    robot = FakeRobot(pose(plan) if callable(pose) else pose)
    ctx, events = mission_context(k, robot, GOAL)
    leaf = build(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>', {"/removal_plan": plan})
    return leaf, ctx, robot, events, plan


def _of(events, kind):
    return [f for k, f in events if k == kind]


def test_the_priced_leg_is_driven_and_timed_against_its_interval(tmp_path):
    leaf, ctx, robot, events, plan = _approach(tmp_path, START)
    leaf.tick_once()
    assert leaf.feedback_message.endswith(" m to MO 1")
    assert run(leaf, ctx, robot, 60.0) == Status.SUCCESS
    assert leaf.feedback_message == "in front of MO 1"
    assert _of(events, "replan") == []
    [leg] = _of(events, "leg")
    assert leg == {"node": "approach", "leg": "approach", "mo": 1, "predicted": plan.predicted["approach"].to_list(),
                   "actual": round(robot.t, 3), "ok": True, "replanned": ""}


def test_a_retry_at_the_stand_turns_to_the_mo_saying_so(tmp_path):
    def facing_away(plan):
        away = math.atan2(plan.mo[1] - plan.approach[1], plan.mo[0] - plan.approach[0]) + 2.0
        return (*plan.approach, away)

    leaf, ctx, robot, events, _ = _approach(tmp_path, facing_away)
    leaf.tick_once()
    assert leaf.status == Status.RUNNING and leaf.feedback_message == "turning to MO 1"
    assert all(v == 0.0 for _, v, _ in robot.commands)
    assert run(leaf, ctx, robot, 30.0) == Status.SUCCESS
    assert _of(events, "replan") == []


def test_from_elsewhere_the_leg_is_replanned_and_the_event_says_why(tmp_path):
    leaf, ctx, robot, events, _ = _approach(tmp_path, (1.5, 3.0, 0.0))
    leaf.tick_once()
    why = "the robot is not where the plan starts"
    assert _of(events, "replan") == [{"node": "approach", "mo": 1, "leg": "approach", "reason": why, "ok": True}]
    assert run(leaf, ctx, robot, 90.0) == Status.SUCCESS
    [leg] = _of(events, "leg")
    assert leg["replanned"] == why and leg["ok"] is True


def test_an_obstacle_on_the_priced_leg_replans_it(tmp_path):
    def block(k, plan):
        v = np.asarray(plan.to_mo.vertices, dtype=float)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(v, axis=0).T))])
        at = cum[-1] / 2
        k.tracks[2] = MoTrack(2, np.array([np.interp(at, cum, v[:, 0]), np.interp(at, cum, v[:, 1])]),
                              np.eye(2) * 4e-4, SuccessBelief(7.0, 3.0))

    leaf, _, _, events, _ = _approach(tmp_path, START, block)
    leaf.tick_once()
    [replan] = _of(events, "replan")
    assert replan["reason"] == "an obstacle on the approach leg" and replan["leg"] == "approach"


def test_with_no_leg_left_the_approach_fails_with_no_way_and_ends_its_leg(tmp_path):
    def walled_in(k, plan):
        k.unknown[:] = True  # the lidar sees obstacles everywhere

    leaf, _, robot, events, plan = _approach(tmp_path, (1.5, 3.0, 0.0), walled_in)
    leaf.tick_once()
    why = "the robot is not where the plan starts"
    assert _of(events, "replan") == [{"node": "approach", "mo": 1, "leg": "approach", "reason": why, "ok": False}]
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "no path to MO 1"
    assert leaf.failure == Failure.NO_WAY
    [leg] = _of(events, "leg")
    assert leg["leg"] == "approach" and leg["ok"] is False and leg["replanned"] == why
    assert leg["predicted"] == plan.predicted["approach"].to_list()
    assert robot.commands == []
