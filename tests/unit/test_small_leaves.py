"""The small leaves and helpers whose records the larger tests do not read: ``PlanRemoval``'s
replan event and feedback, ``AtGoal`` at its tolerance, ``FollowPath``'s feedback, the
deliberation stopwatch, and the sensing ages of a snapshot with or without a pose or scan.

Leaves run in one-node trees built by py_trees' XML parser on the removal world of
``test_removal_leaves``.
"""

from __future__ import annotations

import dataclasses
import math
import time

from py_trees.common import Status

from fixtures_world import context, place
from namo_bt.behaviours.context import Stopwatch
from namo_bt.failures import Failure
from namo_bt.transport.link import Sensing
from safety_fakes import REMOVAL_GOAL, REMOVAL_MO, REMOVAL_START, removal_world, FakeRobot, build, mission_context, run

START, GOAL, MO = REMOVAL_START, REMOVAL_GOAL, REMOVAL_MO
PLAN_XML = '<PlanRemoval name="plan" target="{target_mo}" plans="{removal_plans}" plan="{removal_plan}"/>'



def _of(events, kind):
    return [f for k, f in events if k == kind]


# ----------------------------------------------------------------------------- PlanRemoval


def test_plan_removal_says_where_the_robot_will_stand_and_put_the_mo(tmp_path):
    k, plan = removal_world()
    ctx, _ = context(k, START, GOAL)
    leaf = build(tmp_path, ctx, PLAN_XML, {"/target_mo": 1, "/removal_plans": {1: plan}})
    leaf.tick_once()
    assert leaf.feedback_message == (f"remove MO 1: stand ({plan.approach[0]:.2f}, {plan.approach[1]:.2f}), "
                                     f"stock ({plan.stock.x:.2f}, {plan.stock.y:.2f})")


def test_plan_removal_without_a_priced_plan_makes_one_and_says_so(tmp_path):
    k, _ = removal_world()
    ctx, events = context(k, START, GOAL)
    leaf = build(tmp_path, ctx, PLAN_XML, {"/target_mo": 1, "/removal_plans": {}})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert _of(events, "replan") == [{"node": "plan", "mo": 1, "leg": "all",
                                      "reason": "no priced plan for this MO", "ok": True}]


def test_plan_removal_of_an_mo_that_cannot_be_removed_fails_as_not_removable(tmp_path):
    k, plan = removal_world()
    infeasible = dataclasses.replace(plan, stock=None)
    assert not infeasible.feasible
    ctx, events = context(k, START, GOAL)
    leaf = build(tmp_path, ctx, PLAN_XML, {"/target_mo": 1, "/removal_plans": {1: infeasible}})
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "MO 1 cannot be removed (no path or no stock region)"
    assert leaf.failure == Failure.NOT_REMOVABLE
    assert _of(events, "replan") == []


def test_plan_removal_that_finds_no_way_records_it_as_not_ok(tmp_path):
    k, _ = removal_world()
    k.unknown[:] = True  # the lidar sees obstacles everywhere: no stand, no stock region
    ctx, events = context(k, START, GOAL)
    leaf = build(tmp_path, ctx, PLAN_XML, {"/target_mo": 1, "/removal_plans": {}})
    leaf.tick_once()
    assert leaf.status == Status.FAILURE and leaf.failure == Failure.NOT_REMOVABLE
    assert [(r["leg"], r["ok"]) for r in _of(events, "replan")] == [("all", False)]


# ---------------------------------------------------------------------------------- AtGoal


def test_at_goal_succeeds_within_the_tolerance_saying_how_far(tmp_path):
    k, _ = removal_world()
    ctx, _ = context(k, (8.8, 0.7, 0.0), GOAL)  # 0.2 m off; the fixture's tolerance is 0.3 m
    leaf = build(tmp_path, ctx, '<AtGoal name="at_goal"/>')
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and leaf.feedback_message == "at the goal (0.20 m)"


def test_at_goal_exactly_at_the_tolerance_is_there(tmp_path):
    k, _ = removal_world()
    ctx, _ = context(k, (GOAL[0] - 0.25, GOAL[1], 0.0), GOAL)
    ctx.goal_tolerance = 0.25
    leaf = build(tmp_path, ctx, '<AtGoal name="at_goal"/>')
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS


def test_at_goal_fails_beyond_the_tolerance_saying_how_far(tmp_path):
    k, _ = removal_world()
    ctx, _ = context(k, (8.0, 0.7, 0.0), GOAL)
    leaf = build(tmp_path, ctx, '<AtGoal name="at_goal"/>')
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "1.00 m from the goal" and leaf.failure == Failure.NOT_AT_GOAL


# ------------------------------------------------------------------------------- FollowPath


def test_follow_path_says_how_far_is_left_and_when_it_is_at_the_end(tmp_path):
    k, plan = removal_world()
    robot = FakeRobot(START)
    ctx, _ = mission_context(k, robot, GOAL)
    leaf = build(tmp_path, ctx, '<FollowPath name="follow" path="{path}"/>', {"/path": plan.to_mo})
    leaf.tick_once()
    assert leaf.feedback_message == f"{plan.to_mo.length:.1f} m to go"
    assert run(leaf, ctx, robot, 60.0) == Status.SUCCESS
    assert leaf.feedback_message == "reached the end of the path"


# ------------------------------------------------------------------ the stopwatch, the ages


def test_the_stopwatch_adds_up_each_stretch_of_deliberation():
    watch = Stopwatch()
    with watch.lap() as first:
        time.sleep(0.02)
    with watch.lap() as second:
        time.sleep(0.01)
    assert 0.02 <= first.elapsed < 0.5 and 0.01 <= second.elapsed < 0.5
    assert watch.total == first.elapsed + second.elapsed


def test_a_lap_not_yet_over_has_taken_no_time():
    watch = Stopwatch()
    assert watch.lap().elapsed == 0.0


def test_the_sensing_ages_are_inf_for_what_never_came(tmp_path):
    k, _ = removal_world()
    ctx, _ = context(k, START, GOAL)
    place(ctx, START, 3.0)
    pose, scan = ctx.sensing.pose, ctx.sensing.scan
    assert ctx.sensing_ages() == (0.0, 0.0)
    ctx.sensing = Sensing(3.5, pose, None, (), True)
    assert ctx.sensing_ages() == (0.5, math.inf)
    ctx.sensing = Sensing(3.5, None, scan, (), True)
    assert ctx.sensing_ages() == (math.inf, 0.5)
    ctx.sensing = None
    assert ctx.sensing_ages() == (math.inf, math.inf)
