"""The limits that end what cannot succeed, and the loaded turn's clearance.

- at most M load attempts (``estimators.yaml`` ``max_attempts``) and three unload attempts, as
  the shipped trees' ``RetryUntilSuccessful`` nodes say, then the removal fails;
- the mission time limit, on the robot clock, ends the mission with the robot stopped;
- the goal counts as reached only within the goal tolerance;
- a turn in place with an MO on the lift goes the way round that keeps the MO off what the
  lidar sees.

No mission of the experiment grid exercises these on purpose, so each has a fast test that
fails when the behaviour is broken by one line (issue 30; the faults are in
``docs/mutation.md``). The leaves, the shipped tree files, the world model, the planner and
the tick loop are the real ones; only the robot is a stand-in (:mod:`safety_fakes`).
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge, settings
from namo_bt.pricing.costs import removal_option
from namo_bt.pricing.options import estimate_options
from safety_fakes import FakeRobot, build, mission_context, mission_loop, moving, run, sense, shipped

START, GOAL = (1.0, 2.5, 0.0), (9.0, 2.5)  # the empty corridor
R_START, R_GOAL, R_MO = (1.0, 0.7, 0.0), (9.0, 0.7), (3.6, 0.7)  # tests/test_removal_leaves.py's
REMOVING = ["informed", "namounc", "namounc_expected", "priority_removal", "random_choice"]
UNLOAD_ATTEMPTS = 3  # the shipped trees' unload_attempts
TURN_KEEP = 0.05  # [m] a loaded turn keeps this off what the lidar sees, where one way round does


def _removal_world():
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: R_MO})
    plan = estimate_options(k, R_START, R_GOAL, 1, settings(k))[removal_option(1)].removal
    return k, plan


def _facing(here, there) -> float:
    return math.atan2(there[1] - here[1], there[0] - here[0])


# --------------------------------------------------------------------- the retry limits


@pytest.mark.parametrize("tree", REMOVING)
def test_an_mo_that_never_loads_gets_m_attempts_then_the_removal_fails(tmp_path, tree):
    k, plan = _removal_world()
    m = k.estimators.max_attempts
    robot = FakeRobot((*plan.approach, _facing(plan.approach, R_MO)))  # every load fails
    ctx, events = mission_context(k, robot, R_GOAL)
    root = build(tmp_path, ctx, shipped(tree, "load_attempts"),
                 {"/removal_plan": plan, "/target_mo": 1, "/max_attempts": m})
    assert run(root, ctx, robot, 120.0) == Status.FAILURE
    assert [action for action, _ in robot.goals] == ["load"] * m
    assert root.feedback_message == f"all {m} attempts failed"
    assert k.tracks[1].attempts == m
    assert [f["success"] for kind, f in events if kind == "load"] == [False] * m


@pytest.mark.parametrize("tree", REMOVING)
def test_an_mo_that_never_unloads_gets_three_attempts_then_the_removal_fails(tmp_path, tree):
    k, plan = _removal_world()
    k.tracks[1].state = "carried"
    robot = FakeRobot((*plan.stand, _facing(plan.stand, plan.stock.xy)))  # every unload fails
    ctx, events = mission_context(k, robot, R_GOAL)
    root = build(tmp_path, ctx, shipped(tree, "unload_attempts"), {"/target_mo": 1, "/stock": plan.stock})
    assert run(root, ctx, robot, 120.0) == Status.FAILURE
    assert [action for action, _ in robot.goals] == ["unload"] * UNLOAD_ATTEMPTS
    assert root.feedback_message == f"all {UNLOAD_ATTEMPTS} attempts failed"
    assert k.tracks[1].state == "carried"


def test_a_load_that_succeeds_is_not_tried_again(tmp_path):
    k, plan = _removal_world()
    robot = FakeRobot((*plan.approach, _facing(plan.approach, R_MO)), goals_succeed=True)
    ctx, _ = mission_context(k, robot, R_GOAL)
    root = build(tmp_path, ctx, shipped("namounc", "load_attempts"),
                 {"/removal_plan": plan, "/target_mo": 1, "/max_attempts": k.estimators.max_attempts})
    assert run(root, ctx, robot, 120.0) == Status.SUCCESS
    assert [action for action, _ in robot.goals] == ["load"]


# ----------------------------------------------------------------------- the time limit


def test_the_time_limit_ends_the_mission_on_the_robot_clock_with_the_robot_stopped(tmp_path):
    robot = FakeRobot(START)
    loop = mission_loop(tmp_path, knowledge(corridor_grid(10.0, 5.0)), robot, GOAL, time_limit=3.0)
    assert loop.reason == "time limit" and not loop.success
    assert loop.mission_time == pytest.approx(3.0)
    assert moving(robot), "the mission drove until then"
    assert (robot.v, robot.w) == (0.0, 0.0) and robot.stops[-1] == robot.t
    assert robot.x < GOAL[0] - 1.0  # far from the goal: the limit, not the goal, ended it


def test_the_same_mission_without_the_limit_reaches_the_goal(tmp_path):
    robot = FakeRobot(START)
    loop = mission_loop(tmp_path, knowledge(corridor_grid(10.0, 5.0)), robot, GOAL, time_limit=60.0)
    assert loop.reason == "goal reached" and loop.success
    assert loop.mission_time < 60.0


# ---------------------------------------------------------------------- the goal tolerance


@pytest.mark.parametrize("tolerance", [0.3, 0.1])
def test_the_goal_is_reached_within_its_tolerance_and_not_beyond(tmp_path, tolerance):
    k = knowledge(corridor_grid(10.0, 5.0))
    for offset, expected in ((tolerance - 0.01, Status.SUCCESS), (tolerance + 0.01, Status.FAILURE)):
        robot = FakeRobot((GOAL[0] - offset * 0.6, GOAL[1] + offset * 0.8, 0.0))
        ctx, _ = mission_context(k, robot, GOAL, tolerance=tolerance)
        root = build(tmp_path, ctx, shipped("namounc", "goal_reached"))
        root.tick_once()
        assert root.status == expected, (offset, root.feedback_message)


def test_a_mission_ends_as_goal_reached_only_within_the_tolerance(tmp_path):
    robot = FakeRobot(START)
    loop = mission_loop(tmp_path, knowledge(corridor_grid(10.0, 5.0)), robot, GOAL)
    assert loop.success
    assert math.hypot(robot.x - GOAL[0], robot.y - GOAL[1]) <= loop.ctx.goal_tolerance


# ----------------------------------------------------------- the loaded turn's clearance


def _footprint_clearance(trail, post, robot_radius: float, offset: float, half: float) -> float:
    """The least distance [m] between the disc ``post`` (x, y, r) and the loaded footprint
    (the base disc and the carried MO's square ``half`` [m] centred ``offset`` [m] along x)
    over the robot's true poses ``trail`` (t, x, y, theta), ten poses between two ticks."""
    t = np.array(trail)[:, 1:]
    th = np.unwrap(t[:, 2])
    s = np.linspace(0.0, 1.0, 11)[:-1]
    x = np.concatenate([t[i, 0] + s * (t[i + 1, 0] - t[i, 0]) for i in range(len(t) - 1)])
    y = np.concatenate([t[i, 1] + s * (t[i + 1, 1] - t[i, 1]) for i in range(len(t) - 1)])
    a = np.concatenate([th[i] + s * (th[i + 1] - th[i]) for i in range(len(t) - 1)])
    dx, dy = post[0] - x, post[1] - y
    bx, by = np.cos(a) * dx + np.sin(a) * dy, -np.sin(a) * dx + np.cos(a) * dy  # in base_link
    disc = np.hypot(bx, by) - robot_radius
    qx, qy = np.abs(bx - offset) - half, np.abs(by) - half
    square = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)
    return float(np.minimum(disc, square).min() - post[2])


@pytest.mark.parametrize("post_at", [0.375, 0.42])
def test_a_loaded_turn_goes_the_way_round_that_keeps_the_mo_off_what_the_lidar_sees(tmp_path, post_at):
    k, plan = _removal_world()
    k.tracks[1].state = "carried"
    heading = _facing(plan.approach, R_MO)  # as loaded; the carry leg starts with a left turn of 140 deg
    # a thin post behind on the right, ``post_at`` [m] from the robot's centre: the short way
    # (left) swings the MO's rear corner into it (0.375 m) or within 2 cm of it (0.42 m), the
    # long way (right) keeps the 5 cm the executive keeps (behaviours/loaded.py TURN_CLEARANCE)
    bearing = heading - math.radians(110.0)
    post = (plan.approach[0] + post_at * math.cos(bearing), plan.approach[1] + post_at * math.sin(bearing), 0.02)
    robot = FakeRobot((*plan.approach, heading), obstacles=[post])
    ctx, events = mission_context(k, robot, R_GOAL)
    root = build(tmp_path, ctx, shipped("namounc", "carry"), {"/removal_plan": plan})
    assert run(root, ctx, robot, 30.0) == Status.SUCCESS
    clearance = _footprint_clearance(robot.trail, post, k.robot_radius, k.robot.base.carry_offset,
                                     0.5 * k.estimators.mo_size.mu)
    assert clearance >= TURN_KEEP, f"the carried MO came within {clearance:.3f} m of the post"
    turns = [f for kind, f in events if kind == "turn"]
    assert len(turns) == 1 and turns[0]["turn"] < -math.pi  # the long way round, clockwise
    [turn] = turns
    assert turn["node"].rsplit(".", 1)[-1] == "to_stand" and turn["mo"] == 1
    assert turn["short_clearance"] < TURN_KEEP <= turn["long_clearance"]
    for key in ("turn", "short_clearance", "long_clearance"):  # to the millimetre (milliradian)
        assert turn[key] == round(turn[key], 3)
    carry = [f for kind, f in events if kind == "leg" and f["leg"] == "carry"]
    assert len(carry) == 1 and carry[0]["ok"] is True and carry[0]["mo"] == 1 and carry[0]["replanned"] == ""
    first = next(w for _, v, w in robot.commands if w != 0.0)
    assert first < 0.0


@pytest.mark.parametrize("case", ["backout", "nudge"])
def test_the_carry_times_its_back_out_and_then_the_rest_of_the_carry_as_one_leg(tmp_path, case):
    # the shipped carry subtree: BackOut ends the backout leg; TakeStock starts the carry leg
    # ({carry_started}), which runs through the nudge to facing the drop point (CarryToStand).
    # "backout": the plan backs out 0.5 m; "nudge": no back-out, and a post behind on either
    # side, 0.38 m away, so that neither way round the first loaded turn keeps 5 cm at first
    import dataclasses

    k, plan = _removal_world()
    k.tracks[1].state = "carried"
    heading = _facing(plan.approach, R_MO)
    posts = []
    if case == "backout":
        away = (plan.approach - plan.mo) / np.hypot(*(plan.approach - plan.mo))
        plan = dataclasses.replace(plan, backout=plan.approach + 0.5 * away)
    else:
        posts = [(plan.approach[0] + 0.38 * math.cos(heading + a), plan.approach[1] + 0.38 * math.sin(heading + a), 0.02)
                 for a in (math.radians(-110.0), math.radians(110.0))]
    robot = FakeRobot((*plan.approach, heading), obstacles=posts)
    ctx, events = mission_context(k, robot, R_GOAL)
    root = build(tmp_path, ctx, shipped("namounc", "carry"), {"/removal_plan": plan})
    assert [c.name.rsplit(".", 1)[-1] for c in root.children] == ["backout", "take_stock", "nudge", "to_stand"]
    ran = []  # the running leaf at each tick
    root.tick_once()
    while root.status == Status.RUNNING and robot.t < 60.0:
        ran.append(root.tip().name.rsplit(".", 1)[-1])
        robot.step(ctx.dt)
        sense(ctx)
        root.tick_once()
    assert root.status == Status.SUCCESS
    assert ran[-1] == "to_stand", ran
    legs = [f for kind, f in events if kind == "leg"]
    assert [f["leg"] for f in legs] == ["backout", "carry"] and all(f["ok"] for f in legs)
    started = py_trees.blackboard.Blackboard.get("/carry_started")
    assert legs[0]["actual"] == pytest.approx(started, abs=1e-3)
    assert legs[1]["actual"] == pytest.approx(robot.t - started, abs=1e-3)
    if case == "backout":
        assert ran[0] == "backout" and started > 1.0
    else:
        nudges = [f for kind, f in events if kind == "nudge"]
        assert len(nudges) == 1 and nudges[0]["distance"] > 0.0
        assert ran[0] == "nudge" and ran.count("nudge") >= 3 and started == 0.0  # the nudge is in the carry leg
