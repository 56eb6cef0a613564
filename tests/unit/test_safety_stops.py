"""The robot stops: for an obstacle only its lidar sees, on stale sensing, and when it is stuck.

These are the behaviours that keep the robot off what it cannot see properly; no mission of the
experiment grid exercises them on purpose, so each has a fast test here that fails when the
behaviour is broken by one line (issue 30; the faults are listed in ``docs/mutation.md``). The
leaves, the shipped tree files, the world model, the planner and the tick loop are the real
ones, on a small corridor; only the robot is a stand-in (:mod:`safety_fakes`).
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge, settings
from namo_bt.transport import protocol as P
from namo_bt.pricing.costs import removal_option
from namo_bt.pricing.options import estimate_options
from safety_fakes import FakeRobot, build, mission_context, mission_loop, moving, run, sense, shipped

# the empty corridor: 10 x 5 m, the robot on its centre line facing the goal
START, GOAL = (1.0, 2.5, 0.0), (9.0, 2.5)
NAVIGATE = '<Sequence name="s"><PlanPath name="plan" path="{path}" static_only="true"/>' + shipped("namounc", "navigate") + "</Sequence>"
DETECT = ('<Sequence name="s"><PlanPath name="plan" path="{path}" static_only="true"/>'
          '<DetectMOs name="detect" path="{path}" blocking_mo="{blocking_mo}"/></Sequence>')
# the removal world of tests/test_removal_leaves.py: an MO in a corridor beside a block
R_START, R_GOAL, R_MO = (1.0, 0.7, 0.0), (9.0, 0.7), (3.6, 0.7)


def _corridor():
    return knowledge(corridor_grid(10.0, 5.0))


def _removal_world():
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: R_MO})
    plan = estimate_options(k, R_START, R_GOAL, 1, settings(k))[removal_option(1)].removal
    return k, plan


def _facing_mo(plan) -> float:
    return math.atan2(R_MO[1] - plan.approach[1], R_MO[0] - plan.approach[0])


# --------------------------------------------------------------- the lidar-only obstacle stop


def test_an_obstacle_only_the_lidar_sees_on_the_path_ahead_stops_the_robot(tmp_path):
    # a box 0.75 m ahead whose marker the camera has not read: not in the map, no MO track
    robot = FakeRobot(START, obstacles=[(2.0, 2.5, 0.25)])
    ctx, events = mission_context(_corridor(), robot, GOAL)
    root = build(tmp_path, ctx, DETECT)
    root.tick_once()
    detect = root.children[1]
    assert detect.status == Status.FAILURE, detect.feedback_message
    assert "lidar" in detect.feedback_message
    assert robot.stops, "the detector stops the robot"
    assert py_trees.blackboard.Blackboard.get("/blocking_mo") == -1  # no MO to price: bypass it
    assert [f for kind, f in events if kind == "blockage"] == [
        {"node": detect.name, "mo": -1, "stamp": 0.0, "unknown": True}]


def test_the_robot_driving_on_stops_short_of_an_obstacle_only_the_lidar_sees(tmp_path):
    # the shipped tree's navigate branch (follow the path while detecting) on the corridor
    box = (3.5, 2.5, 0.25)
    robot = FakeRobot(START, obstacles=[box])
    ctx, _ = mission_context(_corridor(), robot, GOAL)
    root = build(tmp_path, ctx, NAVIGATE)
    assert run(root, ctx, robot, 30.0) == Status.FAILURE
    trail = np.array(robot.trail)
    gap = np.hypot(trail[:, 1] - box[0], trail[:, 2] - box[1]) - box[2] - ctx.knowledge.robot_radius
    assert gap.min() > 0.3, f"came within {gap.min():.2f} m of the box"
    assert robot.x > START[0] + 0.3  # it drove on while the box was farther than the horizon
    assert moving(robot, after=robot.stops[-1]) == []


# ------------------------------------------------------------------- stale sensing: the drives


def _drive(kind: str, tmp_path, **robot_args):
    """A drive leaf of the removal world with its robot: following the approach leg, the
    approach, a retried approach (at the stand, facing away: it only turns), or the shipped
    tree's carry with the MO on the lift: backing out 0.5 m (its BackOut leaf is the tip), or
    nudging ahead before its first turn, a post behind on either side (NudgeForTurn)."""
    import dataclasses

    k, plan = _removal_world()
    if kind == "FollowPath":
        robot = FakeRobot(R_START, **robot_args)
        ctx, events = mission_context(k, robot, R_GOAL)
        root = build(tmp_path, ctx, '<FollowPath name="follow" path="{path}"/>', {"/path": plan.to_mo})
    elif kind == "ApproachMO":
        robot = FakeRobot(R_START, **robot_args)
        ctx, events = mission_context(k, robot, R_GOAL)
        root = build(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>', {"/removal_plan": plan})
    elif kind == "ApproachMO-retry":
        robot = FakeRobot((*plan.approach, _facing_mo(plan) + 2.5), **robot_args)
        ctx, events = mission_context(k, robot, R_GOAL)
        root = build(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>', {"/removal_plan": plan})
    elif kind == "NudgeForTurn":  # a post behind on either side: the carry nudges ahead first
        k.tracks[1].state = "carried"
        heading = _facing_mo(plan)
        posts = [(plan.approach[0] + 0.38 * math.cos(heading + a), plan.approach[1] + 0.38 * math.sin(heading + a), 0.02)
                 for a in (math.radians(-110.0), math.radians(110.0))]
        robot = FakeRobot((*plan.approach, heading), obstacles=posts, **robot_args)
        ctx, events = mission_context(k, robot, R_GOAL)
        root = build(tmp_path, ctx, shipped("namounc", "carry"), {"/removal_plan": plan})
    else:
        away = (plan.approach - plan.mo) / np.hypot(*(plan.approach - plan.mo))
        plan = dataclasses.replace(plan, backout=plan.approach + 0.5 * away)
        k.tracks[1].state = "carried"
        robot = FakeRobot((*plan.approach, _facing_mo(plan)), **robot_args)
        ctx, events = mission_context(k, robot, R_GOAL)
        root = build(tmp_path, ctx, shipped("namounc", "carry"), {"/removal_plan": plan})
    return root, ctx, robot, events


DRIVES = ["FollowPath", "ApproachMO", "BackOut", "NudgeForTurn"]


@pytest.mark.parametrize("kind", DRIVES)
def test_a_drive_never_commands_motion_once_the_pose_is_older_than_max_pose_age(tmp_path, kind):
    root, ctx, robot, events = _drive(kind, tmp_path, pose_until=0.5)
    limit = ctx.robot.sensing.max_pose_age
    assert run(root, ctx, robot, 3.0) == Status.RUNNING  # it waits for fresh sensing
    assert moving(robot), "it drove while the pose was fresh"
    assert moving(robot, after=0.5 + limit) == [], "it drove on a stale pose"
    assert robot.stops and robot.stops[0] <= 0.5 + limit + ctx.dt + 1e-9
    assert "waiting for fresh sensing" in root.tip().feedback_message and P.POSE in root.tip().feedback_message
    assert [kind for kind, _ in events].count("sensing_stale") == 1


@pytest.mark.parametrize("kind", DRIVES)
def test_a_drive_never_commands_motion_once_the_scan_is_older_than_max_scan_age(tmp_path, kind):
    root, ctx, robot, events = _drive(kind, tmp_path, scan_until=0.5)
    limit = ctx.robot.sensing.max_scan_age
    assert run(root, ctx, robot, 3.0) == Status.RUNNING
    assert moving(robot, after=0.5 + limit) == [], "it drove on a stale scan"
    assert robot.stops and robot.stops[0] <= 0.5 + limit + ctx.dt + 1e-9
    assert P.SCAN in root.tip().feedback_message
    assert [kind for kind, _ in events].count("sensing_stale") == 1


def test_a_drive_goes_on_when_the_sensing_is_fresh_again(tmp_path):
    root, ctx, robot, _ = _drive("FollowPath", tmp_path, pose_until=0.5)
    run(root, ctx, robot, 2.0)
    robot.pose_until = math.inf
    run(root, ctx, robot, 3.0)
    assert moving(robot, after=2.0)


# --------------------------------------------------------------- stale sensing: the detector


def test_a_scan_taken_away_from_the_pose_marks_no_obstacle(tmp_path):
    # at t = 0 the robot faced north and saw a box 0.75 m away, off the path; it now faces east
    # along the path and no scan came since: drawn from this pose, that scan would put the box
    # on the path ahead
    robot = FakeRobot((1.0, 2.5, math.pi / 2), obstacles=[(1.0, 3.5, 0.25)], scan_until=0.0)
    robot.th = 0.0
    for _ in range(4):
        robot.step(0.1)
    ctx, events = mission_context(_corridor(), robot, GOAL)
    assert ctx.pose.stamp - ctx.sensing.scan.stamp > ctx.robot.sensing.max_pose_age
    root = build(tmp_path, ctx, DETECT)
    root.tick_once()
    assert root.children[1].status == Status.RUNNING, root.children[1].feedback_message
    assert not ctx.knowledge.unknown.any()
    assert [kind for kind, _ in events if kind == "blockage"] == []


def test_a_marker_seen_away_from_the_pose_is_not_fused(tmp_path):
    robot = FakeRobot(START)
    for _ in range(5):
        robot.step(0.1)
    ctx, events = mission_context(_corridor(), robot, GOAL)
    cov = [[1e-4, 0.0], [0.0, 1e-4]]
    old = P.Markers(robot.t - 2 * ctx.robot.sensing.max_pose_age, 1, [P.Detection(7, 1.0, 0.0, cov)])
    fresh = P.Markers(robot.t, 2, [P.Detection(8, 1.5, 0.0, cov)])
    robot.deliver(old)
    robot.deliver(fresh)
    sense(ctx)
    root = build(tmp_path, ctx, DETECT)
    root.tick_once()
    assert sorted(ctx.knowledge.tracks) == [8]
    assert [f["mo"] for kind, f in events if kind == "mo_seen"] == [8]


# --------------------------------------------------------- stale sensing: the mission's end


@pytest.mark.parametrize("until", ["pose_until", "scan_until"])
def test_the_mission_ends_as_sensing_lost_once_the_pose_or_scan_is_older_than_lost_after(tmp_path, until):
    robot = FakeRobot(START, **{until: 2.0})
    loop = mission_loop(tmp_path, _corridor(), robot, GOAL)
    lost_after = loop.ctx.robot.sensing.lost_after
    name = P.POSE if until == "pose_until" else P.SCAN
    assert loop.reason.startswith(f"sensing lost (no {name} for"), loop.reason
    assert not loop.success
    assert 2.0 + lost_after < robot.t <= 2.0 + lost_after + 0.1 + 1e-9
    limit = loop.ctx.robot.sensing.max_pose_age if until == "pose_until" else loop.ctx.robot.sensing.max_scan_age
    assert moving(robot), "the mission drove while the sensing was fresh"
    assert moving(robot, after=2.0 + limit) == []
    assert robot.stops[-1] == robot.t  # stopped at the end


# ------------------------------------------------------------------------ the stuck timer


@pytest.mark.parametrize("kind, why", [
    ("FollowPath", "stuck: no progress"),
    ("ApproachMO", "stuck on the way to the MO"),
    ("ApproachMO-retry", "stuck on the way to the MO"),  # the turn in place to face the MO
    ("BackOut", "stuck backing out with MO 1"),
])
def test_a_drive_that_makes_no_progress_for_stuck_time_stops_and_fails(tmp_path, kind, why):
    root, ctx, robot, _ = _drive(kind, tmp_path, stalled=True)
    stuck_time = ctx.robot.base.stuck_time
    assert run(root, ctx, robot, stuck_time - 0.5) == Status.RUNNING  # not before
    assert moving(robot), "it tried"
    assert run(root, ctx, robot, stuck_time + 5.0) == Status.FAILURE
    assert root.tip().feedback_message == why
    assert stuck_time < robot.t <= stuck_time + 0.2 + 1e-9
    assert robot.stops and robot.stops[-1] == robot.t
    assert moving(robot, after=robot.t - 1e-6) == []


def test_waiting_for_fresh_sensing_is_not_being_stuck(tmp_path):
    root, ctx, robot, _ = _drive("FollowPath", tmp_path, stalled=True, pose_until=0.0)
    stuck_time = ctx.robot.base.stuck_time
    back = stuck_time + 5.0
    assert run(root, ctx, robot, back) == Status.RUNNING
    robot.pose_until = math.inf  # the pose is back, the base still does not move
    assert run(root, ctx, robot, back + stuck_time + 5.0) == Status.FAILURE
    # the stuck time runs again from where the wait began, 0.3 s after the drive started
    assert back + stuck_time - 0.3 < robot.t <= back + stuck_time + 0.1 + 1e-9
