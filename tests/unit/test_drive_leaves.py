"""The drive base of the leaves (``DriveLeaf``): the turn in place to face a target, the way
round it takes, the feedback of a drive, the stale-sensing stop and what it says, and the stuck
timer across a wait.

The leaf under test is a small ``DriveLeaf`` of the test's own (a path, then a turn to face a
target), since what is tested is the base every drive shares; it runs on the real world model,
follower and perception, with the stand-in robot of :mod:`safety_fakes`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge
from namo_bt.behaviours.base import NO_PORTS, DriveLeaf
from namo_bt.transport import protocol as P
from safety_fakes import FakeRobot, mission_context, moving, run, sense


class DriveAndFace(DriveLeaf):
    """Follow ``waypoints``, then face ``target``; ``way`` picks the way round of the final turn.

    Args:
        name: node name
        context: the mission context
        waypoints: the path (N, 2) [m]
        target: the point to face [m]
        way: the choose_turn of :meth:`DriveLeaf.start_drive`, or None for the shorter way
    """

    INPUT_PORTS = NO_PORTS
    OUTPUT_PORTS = NO_PORTS

    def __init__(self, name, context, waypoints, target, way=None):
        super().__init__(name, context)
        self.waypoints, self.target, self.way = waypoints, target, way

    def initialise(self) -> None:
        """Start the drive."""
        self.start_drive(np.asarray(self.waypoints, dtype=float), self.way)

    def update(self) -> Status:
        """Drive, then face the target."""
        return self.drive_then_face(self.target, stuck="stuck", driving="{remaining:.1f} m to go",
                                    turning="turning", done="facing")


class StaleWindow(FakeRobot):
    """A :class:`FakeRobot` that publishes no pose (``what="pose"``) or no scan (``"scan"``)
    from robot time ``start`` to ``end`` [s]."""

    def __init__(self, *args, what: str, start: float, end: float, **kwargs):
        self.what, self.start, self.end = what, start, end
        super().__init__(*args, **kwargs)

    def _publish(self) -> None:
        pose, scan = self._pose, self._scan
        super()._publish()
        if self.start <= self.t < self.end:
            if self.what == "pose":
                self._pose = pose
            else:
                self._scan = scan


def _world():
    return knowledge(corridor_grid(10.0, 5.0))


def _leaf(robot, waypoints, target, way=None):
    ctx, events = mission_context(_world(), robot, (9.0, 2.5))
    leaf = DriveAndFace("drive", ctx, waypoints, target, way)
    return leaf, ctx, events


# ------------------------------------------------------------------------ facing


@pytest.mark.parametrize("side, sign", [(+1.0, +1.0), (-1.0, -1.0)])
def test_the_turn_in_place_goes_the_shorter_way_towards_a_target_off_the_origin(side, sign):
    # standing at the end of its path, at (6, 2.5) facing east; the target is abeam
    robot = FakeRobot((6.0, 2.5, 0.0))
    leaf, ctx, _ = _leaf(robot, [(6.0, 2.5), (6.0, 2.5)], (6.0, 2.5 + side * 1.5))
    leaf.tick_once()
    v, w = robot.commands[-1][1:]
    base = ctx.robot.base
    err = math.pi / 2
    assert v == 0.0
    assert w == pytest.approx(sign * min(base.max_angular_speed, 1.5 * err,
                                         math.sqrt(2 * base.max_angular_accel * err)))
    assert leaf.feedback_message == "turning"


def test_a_turn_in_place_slows_down_as_it_closes_on_the_heading():
    robot = FakeRobot((6.0, 2.5, 0.3))  # 0.3 rad left of the target due east
    leaf, ctx, _ = _leaf(robot, [(6.0, 2.5), (6.0, 2.5)], (8.0, 2.5))
    leaf.tick_once()
    w = robot.commands[-1][2]
    base = ctx.robot.base
    assert w == pytest.approx(-min(base.max_angular_speed, 1.5 * 0.3, math.sqrt(2 * base.max_angular_accel * 0.3)))
    assert abs(w) < base.max_angular_speed


def test_facing_within_the_tolerance_stops_and_succeeds():
    robot = FakeRobot((6.0, 2.5, 0.04))  # 0.04 rad off: within the 0.05 rad tolerance
    leaf, ctx, _ = _leaf(robot, [(6.0, 2.5), (6.0, 2.5)], (8.0, 2.5))
    assert run(leaf, ctx, robot, 1.0) == Status.SUCCESS
    assert leaf.feedback_message == "facing"
    assert moving(robot) == [] and robot.stops


def test_a_chosen_way_round_is_kept_for_the_whole_turn():
    # a quarter turn to the left, asked to go clockwise (the long way, 3/2 pi)
    robot = FakeRobot((6.0, 2.5, 0.0))
    leaf, ctx, _ = _leaf(robot, [(6.0, 2.5), (6.0, 2.5)], (6.0, 4.0), way=lambda err: -1.0)
    assert run(leaf, ctx, robot, 20.0) == Status.SUCCESS
    turns = [w for _, v, w in moving(robot)]
    assert turns and all(w < 0.0 for w in turns)
    swept = sum(-w * ctx.dt for w in turns)
    assert swept == pytest.approx(1.5 * math.pi, abs=0.15)


def test_a_way_round_that_agrees_with_the_shorter_one_is_the_shorter_one():
    robot = FakeRobot((6.0, 2.5, 0.0))
    leaf, ctx, _ = _leaf(robot, [(6.0, 2.5), (6.0, 2.5)], (6.0, 4.0), way=lambda err: +1.0)
    assert run(leaf, ctx, robot, 20.0) == Status.SUCCESS
    turns = [w for _, v, w in moving(robot)]
    assert all(w > 0.0 for w in turns)
    assert sum(w * ctx.dt for w in turns) == pytest.approx(0.5 * math.pi, abs=0.15)


def test_a_drive_says_how_far_it_has_to_go_then_turns_then_faces():
    robot = FakeRobot((1.0, 2.5, 0.0))
    leaf, ctx, _ = _leaf(robot, [(1.0, 2.5), (3.0, 2.5)], (3.0, 4.5))
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    assert leaf.feedback_message.endswith(" m to go")
    assert float(leaf.feedback_message.split()[0]) == pytest.approx(2.0, abs=0.15)
    said = set()
    while leaf.status == Status.RUNNING and robot.t < 30.0:
        robot.step(ctx.dt)
        sense(ctx)
        leaf.tick_once()
        said.add(leaf.feedback_message.split()[-1])
    assert leaf.status == Status.SUCCESS and leaf.feedback_message == "facing"
    assert "turning" in said
    x, y, th = robot.trail[-1][1:]
    assert math.hypot(x - 3.0, y - 2.5) < 0.35
    assert abs(math.remainder(th - math.atan2(4.5 - y, 3.0 - x), 2 * math.pi)) <= 0.1


def test_once_arrived_the_leaf_only_turns_and_never_drives_the_path_again():
    robot = FakeRobot((1.0, 2.5, 0.0))
    leaf, ctx, _ = _leaf(robot, [(1.0, 2.5), (3.0, 2.5)], (1.0, 2.5))  # face back where it came from
    assert run(leaf, ctx, robot, 40.0) == Status.SUCCESS
    turning = [i for i, (_, v, w) in enumerate(robot.commands) if v == 0.0 and w != 0.0]
    assert turning
    assert all(v == 0.0 for _, v, _ in robot.commands[turning[0]:])


# ------------------------------------------------------------------------ stale sensing


@pytest.mark.parametrize("what, topic", [("pose", P.POSE), ("scan", P.SCAN)])
def test_a_stale_pose_or_scan_stops_the_robot_naming_which_and_how_old(what, topic):
    robot = StaleWindow((1.0, 2.5, 0.0), what=what, start=0.5, end=math.inf)
    leaf, ctx, events = _leaf(robot, [(1.0, 2.5), (8.0, 2.5)], (8.0, 2.5))
    limits = ctx.robot.sensing
    limit = limits.max_pose_age if what == "pose" else limits.max_scan_age
    assert run(leaf, ctx, robot, 0.5 + limit + 0.3) == Status.RUNNING
    age = robot.t - 0.4  # the last one published at 0.4 s
    assert leaf.feedback_message == f"stopped: waiting for fresh sensing ({topic} {age:.2f} s old > {limit:.2f} s)"
    [stale] = [f for kind, f in events if kind == "sensing_stale"]
    t = 0.4  # the robot clock as FakeRobot counts it, to the first tick past the limit
    while t - 0.4 <= limit:
        t = round(t + ctx.dt, 9)
    ages = (stale["pose_age"], stale["scan_age"])
    assert ages[0 if what == "pose" else 1] == round(t - 0.4, 3)  # the one that is old ...
    assert ages[1 if what == "pose" else 0] == 0.0  # ... and the other, fresh
    assert robot.stops[-1] == robot.t


def test_with_both_stale_the_pose_is_named():
    robot = FakeRobot((1.0, 2.5, 0.0), pose_until=0.2, scan_until=0.2)
    leaf, ctx, events = _leaf(robot, [(1.0, 2.5), (8.0, 2.5)], (8.0, 2.5))
    assert run(leaf, ctx, robot, 1.5) == Status.RUNNING
    assert f"({P.POSE} 1.30 s old > {ctx.robot.sensing.max_pose_age:.2f} s)" in leaf.feedback_message
    [stale] = [f for kind, f in events if kind == "sensing_stale"]
    assert stale["pose_age"] == stale["scan_age"] == 0.3  # both stopped at 0.2 s


def test_the_event_gives_the_ages_to_the_millisecond():
    robot = FakeRobot((1.0, 2.5, 0.0), pose_until=0.2)
    leaf, ctx, events = _leaf(robot, [(1.0, 2.5), (8.0, 2.5)], (8.0, 2.5))
    run(leaf, ctx, robot, 1.0)
    [stale] = [f for kind, f in events if kind == "sensing_stale"]
    assert stale["pose_age"] == 0.3 and stale["scan_age"] == 0.0  # the first tick past 0.25 s


def test_the_stuck_timer_skips_a_wait_for_sensing_in_a_drive_that_started_late():
    # the drive starts at 10 s of robot time; a stalled base, and no pose from 12 s to 20 s
    robot = StaleWindow((1.0, 2.5, 0.0), what="pose", start=12.0, end=20.0, stalled=True)
    robot.t = 10.0
    robot._publish()
    leaf, ctx, _ = _leaf(robot, [(1.0, 2.5), (8.0, 2.5)], (8.0, 2.5))
    stuck_time = ctx.robot.base.stuck_time
    assert run(leaf, ctx, robot, 60.0) == Status.FAILURE
    waited = 20.0 - (12.0 - 0.1 + ctx.robot.sensing.max_pose_age)  # from the first stale tick
    assert robot.t == pytest.approx(10.0 + stuck_time + waited, abs=0.25)


def test_the_way_round_is_asked_once_for_the_final_turn():
    asked = []

    def long_way(err):
        asked.append(err)
        return -1.0

    robot = FakeRobot((6.0, 2.5, 0.0))
    leaf, ctx, _ = _leaf(robot, [(6.0, 2.5), (6.0, 2.5)], (6.0, 4.0), way=long_way)
    assert run(leaf, ctx, robot, 20.0) == Status.SUCCESS
    assert len(asked) == 1 and asked[0] == pytest.approx(math.pi / 2)
