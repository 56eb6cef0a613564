"""The tick loop around the tree: stepping the robot clock, sensing, ticking, and ending.

The robot here is a small stand-in clock (the loop's own logic is what is tested; whole
missions over Zenoh are in ``test_mission_scenarios``): each ``step`` advances its clock by the
tick and the snapshot reports it, with a pose, until it is told to die or hang.
"""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge, settings
from namo_bt.transport import protocol as P
from namo_bt.behaviours.context import MissionContext
from namo_bt.transport.link import LinkError, Sensing
from namo_bt.mission import TickLoop
from namo_bt.perception import Perception
from namo_bt.observe.recording import ReportBuilder, SnapshotLog


class ClockRobot:
    """A lockstep robot that only keeps time; ``lost_at`` makes its step fail from then on."""

    def __init__(self, lost_at: float | None = None, alive: bool = True):
        self.t = 0.0
        self.lost_at = lost_at
        self.is_alive = alive
        self.steps = 0
        self.stops = 0

    @property
    def alive(self) -> bool:
        return self.is_alive

    def step(self, dt: float) -> None:
        if self.lost_at is not None and self.t >= self.lost_at - 1e-9:
            raise LinkError("no reply to sim/step")
        self.steps += 1
        self.t = round(self.t + dt, 6)

    def snapshot(self) -> Sensing:
        return Sensing(self.t, P.Pose(self.t, self.steps, 0.1 * self.t, 0.0, 0.0), None, (),
                       self.is_alive)

    def clock(self) -> float:
        return self.t

    def wait_alive(self, timeout: float) -> bool:
        return self.is_alive

    def stop(self) -> None:
        self.stops += 1


class Publisher:
    def __init__(self):
        self.sent = []

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)


class SucceedAt(py_trees.behaviour.Behaviour):
    """RUNNING until robot time ``t`` [s], then SUCCESS (FAILURE with ``fail``)."""

    def __init__(self, ctx, t: float, fail: bool = False):
        super().__init__(name="until")
        self.ctx, self.t, self.fail = ctx, t, fail

    def update(self) -> Status:
        if self.ctx.clock < self.t:
            self.feedback_message = "waiting"
            return Status.RUNNING
        self.feedback_message = "done"
        return Status.FAILURE if self.fail else Status.SUCCESS


def _loop(tmp_path, robot, t_end: float, fail: bool = False, time_limit: float = 300.0):
    k = knowledge(corridor_grid(4.0, 2.0))
    ctx = MissionContext(robot, k, [3.0, 1.0], 0.3, k.robot, k.estimators, settings(k),  # type: ignore[arg-type]
                         lambda kind, **f: None, None)  # type: ignore[arg-type]
    root = py_trees.composites.Sequence("mission", memory=True, children=[SucceedAt(ctx, t_end, fail)])
    bt = py_trees.trees.BehaviourTree(root)
    pub = Publisher()
    report = ReportBuilder()
    with SnapshotLog(tmp_path / "snapshots.txt", pub) as snaps:
        loop = TickLoop(bt, ctx, robot, Perception(k, 0.5, lambda kind, **f: None), snaps, report, lockstep=True, rtf=1.0, time_limit=time_limit)
        started = []
        loop.run(on_start=lambda: started.append(ctx.clock))
    return loop, started, pub, report


def test_the_loop_ends_when_the_tree_succeeds_and_stops_the_robot(tmp_path):
    robot = ClockRobot()
    loop, started, pub, report = _loop(tmp_path, robot, t_end=2.0)
    assert loop.success and loop.reason == "goal reached"
    assert started == [pytest.approx(0.1)]
    assert loop.mission_time == pytest.approx(1.9)  # from the first pose at 0.1 s to 2.0 s
    assert loop.ticks == 20 and robot.steps == 20
    assert robot.stops >= 1
    assert len(pub.sent) == 2  # RUNNING once, then SUCCESS: only ticks that changed a status
    assert (tmp_path / "snapshots.txt").read_text().count("--- tick") == 2
    assert report.phases == [(pytest.approx(0.1), "until"), (pytest.approx(2.0), "")]


def test_a_failed_tree_gives_the_failed_leafs_feedback_as_the_reason(tmp_path):
    loop, *_ = _loop(tmp_path, ClockRobot(), t_end=1.0, fail=True)
    assert not loop.success
    assert loop.reason.endswith("until: done")


def test_the_time_limit_is_on_the_robot_clock(tmp_path):
    loop, *_ = _loop(tmp_path, ClockRobot(), t_end=1e9, time_limit=5.0)
    assert loop.reason == "time limit"
    assert loop.mission_time == pytest.approx(5.0)


def test_a_robot_that_stops_answering_ends_the_mission_as_lost(tmp_path):
    robot = ClockRobot(lost_at=1.5)
    loop, *_ = _loop(tmp_path, robot, t_end=1e9)
    assert loop.reason.startswith("robot lost") and "sim/step" in loop.reason
    assert loop.ticks == 15


def test_a_robot_without_its_token_is_lost_at_once(tmp_path, monkeypatch):
    monkeypatch.setattr("namo_bt.mission.TOKEN_TIMEOUT", 0.05)
    loop, started, *_ = _loop(tmp_path, ClockRobot(alive=False), t_end=1e9)
    assert loop.reason == "robot lost" and started == [] and loop.ticks == 0
