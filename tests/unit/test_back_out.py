"""``BackOut``: with the MO on the lift the robot reverses straight, at the loaded reverse speed,
for the plan's back-out distance, says how far it went, and ends the ``backout`` leg against the
plan's interval; with its back to a wall it does not reverse ("no room behind"); a base that does
not move fails as stuck, ending the leg as failed.

The leaf runs alone in a one-node tree built by py_trees' XML parser on the removal world of
``test_removal_leaves`` (a 0.5 m back-out), with the stand-in robot of :mod:`safety_fakes`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from py_trees.common import Status

from namo_bt.failures import Failure
from namo_bt.knowledge import CARRIED
from safety_fakes import removal_world, REMOVAL_GOAL, REMOVAL_MO, REMOVAL_START, FakeRobot, build, mission_context, moving, run

START, GOAL, MO = REMOVAL_START, REMOVAL_GOAL, REMOVAL_MO


def _back_out(tmp_path, pose=None, **robot_args):
    k, plan = removal_world()
    away = (plan.approach - plan.mo) / np.hypot(*(plan.approach - plan.mo))
    plan = dataclasses.replace(plan, backout=plan.approach + 0.5 * away)
    k.tracks[1].state = CARRIED
    heading = math.atan2(-away[1], -away[0])  # facing the MO
    robot = FakeRobot(pose or (*plan.approach, heading), **robot_args)
    ctx, events = mission_context(k, robot, GOAL)
    leaf = build(tmp_path, ctx, '<BackOut name="backout" plan="{removal_plan}"/>', {"/removal_plan": plan})
    return leaf, ctx, robot, events, plan


def _legs(events):
    return [f for kind, f in events if kind == "leg"]


def test_the_robot_reverses_straight_for_the_plans_distance_and_ends_the_leg(tmp_path):
    leaf, ctx, robot, events, plan = _back_out(tmp_path)
    leaf.tick_once()
    assert leaf.feedback_message == "backing out with MO 1: 0.00 m"
    assert run(leaf, ctx, robot, 30.0) == Status.SUCCESS
    drives = moving(robot)
    assert drives and all(v == -ctx.robot.base.reverse_speed and w == 0.0 for _, v, w in drives)
    x0, y0 = robot.trail[0][1:3]
    x1, y1 = robot.trail[-1][1:3]
    moved = math.hypot(x1 - x0, y1 - y0)
    assert 0.5 <= moved < 0.5 + ctx.robot.base.reverse_speed * ctx.dt + 1e-6
    assert leaf.feedback_message == f"backed out {moved:.2f} m with MO 1"
    [leg] = _legs(events)
    assert leg["leg"] == "backout" and leg["ok"] is True and leg["mo"] == 1
    assert leg["predicted"] == plan.predicted["backout"].to_list()
    assert leg["actual"] == round(robot.t, 3)


def test_it_says_the_distance_it_will_back_out_when_it_starts(tmp_path):
    leaf, ctx, robot, _, plan = _back_out(tmp_path)
    leaf.initialise()
    assert leaf.feedback_message == "backing out 0.50 m with MO 1"


def test_with_its_back_to_a_wall_it_does_not_reverse(tmp_path):
    k_radius = 0.3
    leaf, ctx, robot, events, _ = _back_out(tmp_path, pose=(0.05 + k_radius + 0.03, 0.7, 0.0))
    assert run(leaf, ctx, robot, 5.0) == Status.SUCCESS
    assert moving(robot) == []
    assert leaf.feedback_message == "backed out 0.00 m with MO 1: no room behind"
    assert [leg["ok"] for leg in _legs(events)] == [True]


def test_a_base_that_does_not_move_fails_as_stuck_and_ends_the_leg_failed(tmp_path):
    leaf, ctx, robot, events, plan = _back_out(tmp_path, stalled=True)
    assert run(leaf, ctx, robot, ctx.robot.base.stuck_time + 5.0) == Status.FAILURE
    assert leaf.feedback_message == "stuck backing out with MO 1"
    assert leaf.failure == Failure.STUCK
    [leg] = _legs(events)
    assert leg["leg"] == "backout" and leg["ok"] is False
    assert leg["predicted"] == plan.predicted["backout"].to_list()
    assert robot.stops[-1] == robot.t
