"""A stand-in robot and tree helpers for the fast safety tests (``tests/unit/test_safety_*.py``).

The leaves, the world model, the planner and the tick loop are the real ones; only the robot
around them is a fake: :class:`FakeRobot` moves as a unicycle by the last ``cmd/vel`` it was
given, publishes a pose and a lidar scan of obstacles that only it knows (discs, unseen by the
map and the camera) every tick, answers load / unload goals with a failure one tick later,
passes on the marker messages it is handed, and can stop publishing its pose or scan (a sensing outage) or stand still whatever it is told
(a base pushing against something). It records every command with the robot time it came at.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import py_trees
from py_trees.common import Status
from py_trees.parsers import behaviour_tree_xml

from fixtures_world import corridor_grid, knowledge, settings
from namo_bt.transport import protocol as P
from namo_bt import trees
from namo_bt.behaviours.context import MissionContext
from namo_bt.behaviours.registry import mission_leaves
from namo_bt.transport.link import GoalHandle, Sensing
from namo_bt.mission import TickLoop
from namo_bt.perception import Perception
from namo_bt.pricing.costs import removal_option
from namo_bt.pricing.options import estimate_options
from namo_bt.observe.recording import ReportBuilder, SnapshotLog
from namo_bt.resources import trees_dir

RAYS = 360


class FakeRobot:
    """A lockstep robot of a few lines (see the module docstring).

    Args:
        pose: start pose (x [m], y [m], theta [rad])
        obstacles: discs ``(x, y, radius)`` [m] the lidar sees
        pose_until: robot time [s] after which no new pose is published (inf: never stops)
        scan_until: the same for the scan
        stalled: the base does not move, whatever it is told
        goals_succeed: load / unload goals succeed (else they fail with "slipped")
    """

    def __init__(self, pose, obstacles=(), pose_until: float = math.inf, scan_until: float = math.inf,
                 stalled: bool = False, goals_succeed: bool = False):
        self.t = 0.0
        self.x, self.y, self.th = (float(c) for c in pose)
        self.obstacles = [tuple(map(float, o)) for o in obstacles]
        self.pose_until, self.scan_until = pose_until, scan_until
        self.stalled, self.goals_succeed = stalled, goals_succeed
        self.v = self.w = 0.0
        self.commands: list[tuple[float, float, float]] = []  # (robot time, v, w)
        self.stops: list[float] = []  # robot times of stop()
        self.goals: list[tuple[str, tuple]] = []  # (action, arguments)
        self.statuses: dict[str, dict] = {}
        self.trail: list[tuple[float, float, float, float]] = []  # (t, x, y, theta), true
        self.alive = True
        self._pending: list[str] = []
        self._markers: list = []  # marker messages for the next snapshot
        self._pose = self._scan = None
        self._publish()

    # ------------------------------------------------------------ the link's interface

    def cmd_vel(self, v: float, w: float) -> None:
        self.v, self.w = float(v), float(w)
        self.commands.append((self.t, self.v, self.w))

    def stop(self) -> None:
        self.v = self.w = 0.0
        self.stops.append(self.t)

    def clock(self) -> float:
        return self.t

    def wait_alive(self, timeout: float) -> bool:  # the transport Link's wait for the robot (main's)
        return self.alive

    def step(self, dt: float) -> float:
        if not self.stalled:
            mid = self.th + 0.5 * self.w * dt
            self.x += self.v * math.cos(mid) * dt
            self.y += self.v * math.sin(mid) * dt
            self.th = math.remainder(self.th + self.w * dt, 2 * math.pi)
        self.t = round(self.t + dt, 9)
        for goal_id in self._pending:
            state, reason = ("succeeded", "") if self.goals_succeed else ("failed", "slipped")
            self.statuses[goal_id] = {"state": state, "reason": reason, "stamp": self.t}
        self._pending = []
        self._publish()
        return self.t

    def snapshot(self) -> Sensing:
        markers, self._markers = tuple(self._markers), []
        return Sensing(self.t, self._pose, self._scan, markers, self.alive)

    def load(self, marker_id: int) -> GoalHandle:
        return self._goal("load", (marker_id,))

    def unload(self, x: float, y: float, theta: float | None = None) -> GoalHandle:
        return self._goal("unload", (x, y))

    def goal_status(self, handle: GoalHandle) -> dict | None:
        return self.statuses.get(handle.goal_id) if handle.goal_id is not None else None

    def cancel(self, handle: GoalHandle) -> None:
        self._pending = [g for g in self._pending if g != handle.goal_id]

    def deliver(self, markers: P.Markers) -> None:
        """Hand ``markers`` to the next snapshot (a camera message that arrives now)."""
        self._markers.append(markers)

    # ------------------------------------------------------------------------ inside

    def _goal(self, action: str, args: tuple) -> GoalHandle:
        self.goals.append((action, args))
        goal_id = f"{action}-{len(self.goals)}"
        self._pending.append(goal_id)
        return GoalHandle(action, goal_id, True)

    def _publish(self) -> None:
        self.trail.append((self.t, self.x, self.y, self.th))
        seq = len(self.trail)
        if self.t <= self.pose_until + 1e-9:
            self._pose = P.Pose(self.t, seq, self.x, self.y, self.th, np.diag([1e-4, 1e-4, 1e-4]).tolist())
        if self.t <= self.scan_until + 1e-9:
            self._scan = P.Scan(self.t, seq, -math.pi, 2 * math.pi / RAYS, 0.1, 10.0, self.ranges())

    def ranges(self) -> np.ndarray:
        """The lidar's ranges [m] from the true pose: the nearest disc along each ray, else inf."""
        a = self.th - math.pi + 2 * math.pi / RAYS * np.arange(RAYS)
        d = np.stack([np.cos(a), np.sin(a)], axis=1)
        r = np.full(RAYS, np.inf)
        for ox, oy, rad in self.obstacles:
            c = np.array([ox - self.x, oy - self.y])
            b = d @ c
            disc = b * b - (c @ c - rad * rad)
            t = b - np.sqrt(np.maximum(disc, 0.0))
            hit = (disc >= 0.0) & (t > 0.0)
            r = np.where(hit, np.minimum(r, t), r)
        return r


#: the removal world of the leaf tests: a corridor 10 x 5 m with a block (3-7 m, 1.4-3.6 m), the
#: robot west of MO 1 in the passage south of the block, the goal east of it
REMOVAL_START, REMOVAL_GOAL, REMOVAL_MO = (1.0, 0.7, 0.0), (9.0, 0.7), (3.6, 0.7)


def removal_world():
    """The removal world's model and MO 1's priced removal plan from the start."""
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: REMOVAL_MO})
    plan = estimate_options(k, REMOVAL_START, REMOVAL_GOAL, 1, settings(k))[removal_option(1)].removal
    return k, plan


def mission_context(k, robot: FakeRobot, goal=(9.0, 2.5), tolerance: float = 0.3):
    """A mission context around world model ``k`` and ``robot``, with this tick's sensing taken;
    returns it and the list its events go to."""
    events: list = []
    ctx = MissionContext(robot, k, np.array(goal, dtype=float), tolerance, k.robot, k.estimators,
                         settings(k), lambda kind, **f: events.append((kind, f)), np.random.default_rng(0))
    # the mission's perception, outside the tree as the tick loop runs it
    ctx.perception = Perception(k, k.robot.sensing.max_pose_age, ctx.emit)  # type: ignore[attr-defined]
    sense(ctx)
    return ctx, events


def sense(ctx) -> None:
    """Take this tick's sensing and fuse it into the world model, as the tick loop does
    before each tick."""
    ctx.perception.update(ctx.refresh())


def shipped(tree: str, node: str) -> str:
    """The XML of the node named ``node`` in the shipped ``trees/<tree>.xml``."""
    root = ET.parse(trees_dir() / f"{tree}.xml").getroot()
    found = [e for e in root.iter() if e.get("name") == node]
    assert len(found) == 1, f"{tree}.xml has {len(found)} nodes named {node!r}"
    return ET.tostring(found[0], encoding="unicode")


def build(tmp_path: Path, ctx, xml: str, blackboard: dict | None = None):
    """A tree of ``xml`` (one node and its children) built by py_trees' XML parser with the
    mission's node registry, the blackboard cleared and then given ``blackboard``."""
    path = tmp_path / "tree.xml"
    path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
                    f'{xml}</BehaviorTree></root>')
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(lambda: ctx.clock, mission_leaves(ctx))
    root = behaviour_tree_xml.parse_behaviour_tree_xml(str(path), node_registry=registry)
    for key, value in (blackboard or {}).items():
        py_trees.blackboard.Blackboard.set(key, value)
    return root


def run(root, ctx, robot: FakeRobot, seconds: float) -> Status:
    """Tick ``root`` once a tick of robot time (step, sense, tick) until it ends or ``seconds``
    of robot time passed; its last status."""
    root.tick_once()
    while root.status == Status.RUNNING and robot.t < seconds - 1e-9:
        robot.step(ctx.dt)
        sense(ctx)
        root.tick_once()
    return root.status


def moving(robot: FakeRobot, after: float = -math.inf) -> list[tuple[float, float, float]]:
    """The commands that asked for motion at robot time > ``after`` [s]."""
    return [c for c in robot.commands if c[0] > after + 1e-9 and (c[1] != 0.0 or c[2] != 0.0)]


class _Quiet:
    """The ``bt/snapshot`` publisher nobody listens to."""

    def put(self, payload: bytes) -> None:
        pass


def mission_loop(tmp_path: Path, k, robot: FakeRobot, goal, time_limit: float = 60.0,
                 tree: str = "namounc") -> TickLoop:
    """The shipped ``trees/<tree>.xml`` on ``robot`` in world model ``k``, ticked by the real
    tick loop (the blackboard set as the mission sets it) until the mission ends; the loop."""
    ctx, _ = mission_context(k, robot, goal)
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(lambda: ctx.clock, mission_leaves(ctx))
    root = trees.load_tree(trees_dir() / f"{tree}.xml", registry)
    py_trees.blackboard.Blackboard.set("/max_attempts", k.estimators.max_attempts)
    py_trees.blackboard.Blackboard.set("/max_decisions", k.estimators.mission.max_decisions)
    py_trees.blackboard.Blackboard.set("/forced_choices", {})
    with SnapshotLog(tmp_path / "snapshots.txt", _Quiet()) as snaps:
        loop = TickLoop(py_trees.trees.BehaviourTree(root), ctx, robot, ctx.perception, snaps, ReportBuilder(),
                        lockstep=True, rtf=1.0, time_limit=time_limit)
        loop.run(on_start=lambda: None)
    return loop
