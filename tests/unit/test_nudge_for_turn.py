"""``NudgeForTurn``: with the MO on the lift and posts behind on either side (where no way round
the carry leg's first turn keeps clear), the robot drives straight ahead, at the loaded reverse
speed, just as far as the turn needs, says so in a ``nudge`` event, and succeeds; it never fails,
gives up after the distance's time plus ``NUDGE_SLACK`` when the base does not move, and needs no
nudge in the open.

The leaf runs alone in a one-node tree built by py_trees' XML parser, on the removal world of
``test_removal_leaves``, with the stand-in robot of :mod:`safety_fakes` (its lidar sees the posts).
"""

from __future__ import annotations

import math

import pytest
from py_trees.common import Status

from namo_bt.behaviours.loaded import NUDGE_MAX, TURN_CLEARANCE
from namo_bt.behaviours.nudge_for_turn import NUDGE_SLACK, NUDGE_STEP
from namo_bt.knowledge import CARRIED
from safety_fakes import removal_world, REMOVAL_GOAL, REMOVAL_MO, REMOVAL_START, FakeRobot, build, mission_context, moving, run

START, GOAL, MO = REMOVAL_START, REMOVAL_GOAL, REMOVAL_MO


def _nudge(tmp_path, posts: bool = True, **robot_args):
    k, plan = removal_world()
    k.tracks[1].state = CARRIED
    heading = math.atan2(plan.mo[1] - plan.approach[1], plan.mo[0] - plan.approach[0])
    around = [(plan.approach[0] + 0.38 * math.cos(heading + a), plan.approach[1] + 0.38 * math.sin(heading + a), 0.02)
              for a in (math.radians(-110.0), math.radians(110.0))]
    robot = FakeRobot((*plan.approach, heading), obstacles=around if posts else (), **robot_args)
    ctx, events = mission_context(k, robot, GOAL)
    leaf = build(tmp_path, ctx, '<NudgeForTurn name="nudge" plan="{carry_plan}"/>', {"/carry_plan": plan})
    return leaf, ctx, robot, events, heading


def _nudges(events):
    return [f for kind, f in events if kind == "nudge"]


def test_posts_behind_make_the_robot_drive_ahead_just_as_far_as_the_turn_needs(tmp_path):
    leaf, ctx, robot, events, heading = _nudge(tmp_path)
    assert run(leaf, ctx, robot, 20.0) == Status.SUCCESS
    [nudge] = _nudges(events)
    assert nudge["mo"] == 1
    assert 0.0 < nudge["distance"] <= NUDGE_MAX
    assert nudge["distance"] / NUDGE_STEP == pytest.approx(round(nudge["distance"] / NUDGE_STEP), abs=1e-6)
    assert nudge["clearance"] < TURN_CLEARANCE <= nudge["clearance_after"]
    drives = moving(robot)
    assert drives and all(v == ctx.robot.base.reverse_speed and w == 0.0 for _, v, w in drives)
    x0, y0 = robot.trail[0][1:3]
    x1, y1 = robot.trail[-1][1:3]
    moved = math.hypot(x1 - x0, y1 - y0)
    assert nudge["distance"] <= moved < nudge["distance"] + ctx.robot.base.reverse_speed * ctx.dt + 1e-9
    assert math.atan2(y1 - y0, x1 - x0) == pytest.approx(heading, abs=1e-6)  # straight ahead
    assert leaf.feedback_message == f"moved ahead {moved:.2f} m with MO 1"


def test_while_it_drives_ahead_it_says_how_far_is_left(tmp_path):
    leaf, ctx, robot, events, _ = _nudge(tmp_path)
    leaf.tick_once()
    d = _nudges(events)[0]["distance"]
    assert leaf.status == Status.RUNNING
    assert leaf.feedback_message == f"moving ahead {d:.2f} m to turn with MO 1 clear"


def test_a_base_that_does_not_move_ends_the_nudge_after_its_time_without_failing(tmp_path):
    leaf, ctx, robot, events, _ = _nudge(tmp_path, stalled=True)
    assert run(leaf, ctx, robot, 60.0) == Status.SUCCESS
    d = _nudges(events)[0]["distance"]
    allowed = d / ctx.robot.base.reverse_speed + NUDGE_SLACK
    assert allowed - ctx.dt - 1e-9 <= robot.t <= allowed + ctx.dt + 1e-9
    assert leaf.feedback_message == "moved ahead 0.00 m with MO 1"
    assert robot.stops and robot.stops[-1] == robot.t  # stopped when it ended


def test_in_the_open_no_nudge_is_needed_and_nothing_moves(tmp_path):
    leaf, ctx, robot, events, _ = _nudge(tmp_path, posts=False)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert leaf.feedback_message == "no nudge needed: the first turn with MO 1 keeps clear"
    assert _nudges(events) == [] and robot.commands == []


def test_an_interrupted_nudge_stops_the_robot(tmp_path):
    leaf, ctx, robot, _, _ = _nudge(tmp_path)
    leaf.tick_once()
    n = len(robot.stops)
    leaf.stop(Status.INVALID)
    assert len(robot.stops) == n + 1

