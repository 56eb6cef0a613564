"""The tick loop's pause through a link outage (issue 29) does not fool the clocks: on a realtime
robot the robot clock runs on through the outage, so the mission's time limit counts it; the
robot stood meanwhile (its watchdog stopped it), so the drive leaves' stuck timers do not.

The real tick loop, ride-out and drive leaf; only the robot is a stand-in (:mod:`safety_fakes`)
whose liveliness token goes at a stated robot time and comes back ``outage`` seconds of robot
time later (its clock jumps by that much, as a realtime robot's does while nobody hears it).
"""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge
from namo_bt.behaviours.base import NO_PORTS, DriveLeaf
from namo_bt.failures import Failure
from namo_bt.mission import TickLoop
from namo_bt.observe.recording import ReportBuilder, SnapshotLog
from safety_fakes import FakeRobot, _Quiet, mission_context


class Drive(DriveLeaf):
    """Follow ``waypoints`` to their end.

    Args:
        name: node name
        context: the mission context
        waypoints: the path (N, 2) [m]
    """

    INPUT_PORTS = NO_PORTS
    OUTPUT_PORTS = NO_PORTS

    def __init__(self, name, context, waypoints):
        super().__init__(name, context)
        self.waypoints = waypoints

    def initialise(self) -> None:
        """Start the drive."""
        self.start_drive(np.asarray(self.waypoints, dtype=float))

    def update(self) -> Status:
        """Drive on."""
        return self.drive_then_face(self.waypoints[-1], stuck="stuck", driving="driving",
                                    turning="turning", done="there")


class RealtimeOutageRobot(FakeRobot):
    """A :class:`FakeRobot` on a realtime clock (one tick of robot time passes at each
    snapshot) whose token goes at robot time ``down_at`` [s] for ``outage`` [s] of robot time."""

    can_rejoin = True

    def __init__(self, *args, down_at: float, outage: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.down_at, self.outage = down_at, outage
        self.lost = False
        self.outages = 0

    def snapshot(self):
        self.step(0.1)
        if self.outages == 0 and self.t >= self.down_at - 1e-9:
            self.alive, self.lost = False, True
        return super().snapshot()

    def dead(self) -> str:
        return ""

    def down_for(self) -> float:
        return 0.0

    def wait_back(self, timeout: float) -> bool:
        """The outage passes: the robot clock ran on, the robot stood (its watchdog)."""
        self.v = self.w = 0.0
        for _ in range(int(round(self.outage / 0.1))):
            self.step(0.1)
        return True

    def rejoin(self, timeout: float | None = None) -> float:
        self.alive, self.lost = True, False
        self.outages += 1
        return self.outage

    def wait_pose_after(self, stamp: float, timeout: float) -> bool:
        return True


def _run(tmp_path, robot, time_limit: float = 120.0):
    k = knowledge(corridor_grid(10.0, 5.0))
    ctx, events = mission_context(k, robot, (9.0, 2.5))
    leaf = Drive("drive", ctx, [(1.0, 2.5), (8.0, 2.5)])
    with SnapshotLog(tmp_path / "snapshots.txt", _Quiet()) as snaps:
        loop = TickLoop(py_trees.trees.BehaviourTree(leaf), ctx, robot, ctx.perception, snaps, ReportBuilder(),
                        lockstep=False, rtf=1000.0, time_limit=time_limit, grace=3.0)
        loop.run(on_start=lambda: None)
    return loop, leaf, ctx, events


def test_an_outage_is_not_counted_as_being_stuck(tmp_path):
    # a base that cannot move: the stuck timer runs from the drive's start; 3 s of outage at 10 s
    robot = RealtimeOutageRobot((1.0, 2.5, 0.0), stalled=True, down_at=10.0, outage=3.0)
    loop, leaf, ctx, events = _run(tmp_path, robot)
    assert loop.failure == Failure.STUCK, loop.reason
    up = [f for kind, f in events if kind == "link_up"]
    assert len(up) == 1 and up[0]["paused"] == pytest.approx(3.0, abs=0.11), up
    stuck_time = ctx.robot.base.stuck_time
    started = loop.start_clock
    # stuck after stuck_time of driving, plus the outage: the pause is skipped
    assert robot.t - started == pytest.approx(stuck_time + 3.0, abs=0.35), (robot.t, started)


def test_the_time_limit_counts_the_outage(tmp_path):
    # a drive that makes progress (it would need about 25 s): the 12 s time limit ends it, and
    # the 5 s of outage count towards those 12 s (the robot clock ran on)
    robot = RealtimeOutageRobot((1.0, 2.5, 0.0), down_at=4.0, outage=5.0)
    loop, leaf, ctx, events = _run(tmp_path, robot, time_limit=12.0)
    assert loop.failure == Failure.TIME_LIMIT, loop.reason
    assert loop.mission_time == pytest.approx(12.0, abs=0.15)
    ticked = loop.ticks * ctx.dt
    assert ticked == pytest.approx(12.0 - 5.0, abs=0.35), loop.ticks  # the tree stood 5 s
