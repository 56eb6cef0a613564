"""The robot's manipulation actions: ``load {marker_id}`` and ``unload {x, y[, theta]}``.

:class:`ActionServer` (bookkeeping) and :class:`LoadOutcomes` (the seeded outcome stream) need
no PyBullet; :class:`Manipulator` checks goals against the true poses, runs them on the robot
clock and does the physical attach / place.

Rules (all distances between footprint centres, in the map frame):

- ``load``: accepted when no goal is running, nothing is carried, and the MO with that marker
  is within ``base.load_reach`` of the robot centre and within ``base.load_bearing_tolerance``
  of its heading. The attempt takes ``base.load_duration`` seconds of robot time, during which
  the base is held still; it then succeeds with the MO's TRUE success rate: outcome
  ``u < success_rate`` with ``u`` the next draw of ``numpy.random.default_rng([seed, 13])``
  (one draw per completed attempt). On success the MO is attached to the robot by a fixed
  constraint and lifted by ``base.lift_travel`` onto the top of the base (centre at
  ``base.carry_offset`` = -0.08 m along x,
  i.e. behind the base centre), where it hides neither the camera nor the lidar plane.
- ``unload``: accepted when something is carried and the target centre is between
  ``base.radius + size/2`` and ``base.load_reach + size/2`` from the robot centre, keeps
  ``size/2`` from every static box and does not overlap another MO. It takes
  ``base.unload_duration``; the MO is then placed on the floor at (x, y) with yaw ``theta``
  (default: the robot's heading).
- ``cancel`` ends the running goal as ``canceled`` without any effect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt.config import RobotConfig
from namo_bt.geometry import wrap_angle
from namo_bt.world import World

from .base import JOINT_FORCE, Base
from .physics import BulletClient
from .world_builder import Scene

LOAD_STREAM = 13
CARRY_GAP = 0.03  # [m] between the top of the base and a carried MO (before lifting)
CARRY_X = -0.08  # [m] a carried MO's centre along base_link x (robot.yaml base.carry_offset)
BASE_TOP = 0.27  # [m] top of the base's collision cylinder
CARRY_FORCE = 20000  # [N] the carry constraint's bound


class LoadOutcomes:
    """The seeded load-outcome stream: one uniform draw per completed load attempt."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng([int(seed), LOAD_STREAM])
        self.draws = 0

    def draw(self, success_rate: float) -> bool:
        """The outcome of one completed attempt on an MO of true ``success_rate`` in [0, 1]."""
        self.draws += 1
        return bool(self.rng.random() < success_rate)


@dataclass
class Goal:
    """One action goal: ``params`` as decoded, ``start`` / ``end`` [s robot clock], state
    running / succeeded / failed / canceled with its reason."""

    goal_id: str
    action: str
    params: dict
    start: float
    end: float
    state: str = "running"
    reason: str = ""


@dataclass
class ActionServer:
    """At most one goal runs at a time (load and unload share the lift)."""

    counter: int = 0
    current: Goal | None = None
    history: list = field(default_factory=list)

    def busy(self) -> bool:
        """True while a goal runs."""
        return self.current is not None

    def start(self, action: str, params: dict, now: float, duration: float) -> Goal:
        """Start a goal at ``now`` [s] lasting ``duration`` [s]; ids are ``<action>-<n>``."""
        self.counter += 1
        g = Goal(f"{action}-{self.counter}", action, params, now, now + duration)
        self.current = g
        return g

    def due(self, now: float) -> Goal | None:
        """The running goal if its duration has elapsed at ``now``."""
        g = self.current
        if g is not None and now >= g.end - 1e-9:
            return g
        return None

    def finish(self, state: str, reason: str) -> Goal:
        """End the running goal with ``state`` and ``reason``."""
        g = self.current
        assert g is not None
        g.state, g.reason = state, reason
        self.history.append(g)
        self.current = None
        return g

    def cancel(self, goal_id: str | None) -> tuple[bool, str | None, str]:
        """Cancel the running goal (any, when ``goal_id`` is None): ``(ok, goal_id, reason)``."""
        g = self.current
        if g is None:
            return False, goal_id, "no goal running"
        if goal_id is not None and goal_id != g.goal_id:
            return False, goal_id, f"goal {goal_id} is not running (running: {g.goal_id})"
        self.finish("canceled", "canceled by request")
        return True, g.goal_id, ""


class Manipulator:
    """The lift: checks, runs and executes ``load`` and ``unload`` goals, one at a time.

    Args:
        pb: the physics client
        cfg: robot.yaml (reach, bearing tolerance, durations, lift travel)
        world: the world file (static clearance and bounds for unload poses)
        scene: the built bodies
        base: the robot base (true pose; held still while a goal runs)
        seed: the scenario seed (load outcomes)
        report: called with every status change of a goal
        hung: a hung manipulator (``--faults mute-actions``): goals are accepted but never
            finish and report no ``running`` status; a cancel still ends them
    """

    def __init__(self, pb: BulletClient, cfg: RobotConfig, world: World, scene: Scene, base: Base,
                 seed: int, report: Callable[[Goal], None], hung: bool = False):
        self.pb, self.cfg, self.world, self.scene, self.base = pb, cfg, world, scene, base
        self.report, self.hung = report, hung
        self.outcomes = LoadOutcomes(seed)
        self.server = ActionServer()
        self.carried: int | None = None  # marker id
        self.carry_constraint: int | None = None

    def busy(self) -> bool:
        """True while a goal runs (the base is then held still)."""
        return self.server.busy()

    def carried_body(self) -> int | None:
        """Body id of the carried MO, if any."""
        return self.scene.mos[self.carried].body if self.carried is not None else None

    def _status(self, g: Goal) -> None:
        if self.hung and g.state == "running":
            return
        self.report(g)

    def goal(self, action: str, payload: bytes, now: float, counts: dict[str, int]) -> bytes:
        """Handle an ``actions/<action>/goal`` request at ``now`` [s]; returns the reply
        payload ``{accepted, goal_id, reason}``. ``counts``: the goal counters to update."""
        try:
            params = P.decode_goal(action, payload)
        except P.DecodeError as exc:
            counts[exc.kind] = counts.get(exc.kind, 0) + 1
            return P.encode_goal_reply(False, None, f"bad goal: {exc.reason}")
        reason = self.check(action, params)
        if reason:
            counts["rejected"] += 1
            return P.encode_goal_reply(False, None, reason)
        dur = self.cfg.base.load_duration if action == "load" else self.cfg.base.unload_duration
        g = self.server.start(action, params, now, dur)
        counts["accepted"] += 1
        self._status(g)
        if dur <= 0:
            self.update(now)
        return P.encode_goal_reply(True, g.goal_id, "")

    def cancel(self, action: str, goal_id: str | None) -> tuple[bool, str | None, str]:
        """Cancel the running goal of ``action``: ``(ok, goal_id, reason)``."""
        g = self.server.current
        if g is not None and g.action != action:
            return False, goal_id, f"running goal {g.goal_id} is not a {action}"
        ok, gid, reason = self.server.cancel(goal_id)
        if ok:
            self._status(self.server.history[-1])
        return ok, gid, reason

    def check(self, action: str, params: dict) -> str:
        """Why a goal cannot start now (empty when it can), from the true poses."""
        if self.server.busy():
            assert self.server.current is not None
            return f"busy: goal {self.server.current.goal_id} is running"
        if action == "load":
            return self._check_load(params["marker_id"])
        return self._check_unload(params["x"], params["y"])

    def _check_load(self, mid: int) -> str:
        b = self.cfg.base
        if self.carried is not None:
            return f"already carrying marker {self.carried}"
        if mid not in self.scene.mos:
            return f"marker {mid} is not within reach"
        x, y, th = self.base.pose()
        mx, my, _, _ = self.scene.mo_pose(self.pb, mid)
        d = math.hypot(mx - x, my - y)
        bearing = wrap_angle(math.atan2(my - y, mx - x) - th)
        if d > b.load_reach:
            return f"marker {mid} is not within reach: {d:.2f} m > load_reach {b.load_reach} m"
        if abs(bearing) > b.load_bearing_tolerance:
            return (f"marker {mid} is not in front: bearing {bearing:.2f} rad, tolerance "
                    f"{b.load_bearing_tolerance} rad")
        return ""

    def _check_unload(self, ux: float, uy: float) -> str:
        b = self.cfg.base
        if self.carried is None:
            return "nothing carried"
        size = self.scene.mos[self.carried].size
        x, y, _ = self.base.pose()
        d = math.hypot(ux - x, uy - y)
        if d < b.radius + size / 2:
            return f"unload pose overlaps the robot: {d:.2f} m < {b.radius + size / 2:.2f} m"
        if d > b.load_reach + size / 2:
            return f"unload pose out of reach: {d:.2f} m > {b.load_reach + size / 2:.2f} m"
        clear = float(self.world.clearance(np.array([[ux, uy]]))[0])
        if clear < size / 2:
            return f"unload pose too close to a static obstacle: clearance {clear:.2f} m < {size / 2:.2f} m"
        b2 = self.world.bounds
        if not (b2.x_min < ux < b2.x_max and b2.y_min < uy < b2.y_max):
            return "unload pose outside the world"
        for mid, mo in self.scene.mos.items():
            if mid == self.carried:
                continue
            mx, my, _, _ = self.scene.mo_pose(self.pb, mid)
            if math.hypot(mx - ux, my - uy) < (mo.size + size) / 2 * math.sqrt(2):
                return f"unload pose overlaps marker {mid}"
        return ""

    def update(self, now: float) -> None:
        """At every tick: finish the running goal when its duration has elapsed at ``now`` [s]
        (a load succeeds with the MO's true success rate)."""
        if self.hung:  # a hung manipulator never finishes a goal
            return
        g = self.server.due(now)
        if g is None:
            return
        if g.action == "load":
            mid = g.params["marker_id"]
            if self.outcomes.draw(self.scene.mos[mid].truth.success_rate):
                self._attach(mid)
                self.server.finish("succeeded", "")
            else:
                self.server.finish("failed", "load attempt failed (MO slipped)")
        else:
            self._place(g.params)
            self.server.finish("succeeded", "")
        self._status(g)

    def carry_offset(self, size: float) -> list[float]:
        """A carried MO's centre in base_link [m]: on the lift above the base, raised by
        lift_travel, a little behind the centre so that it hides neither the forward camera
        nor the lidar plane."""
        b = self.cfg.base
        return [getattr(b, "carry_offset", CARRY_X), 0.0, BASE_TOP + CARRY_GAP + b.lift_travel + size / 2]

    def _attach(self, mid: int) -> None:
        pb, robot = self.pb, self.base.body
        mo = self.scene.mos[mid]
        off = self.carry_offset(mo.size)
        x, y, th = self.base.pose()
        c, s = math.cos(th), math.sin(th)
        pos = [x + c * off[0] - s * off[1], y + s * off[0] + c * off[1], off[2]]
        pb.resetBasePositionAndOrientation(mo.body, pos, pb.getQuaternionFromEuler([0, 0, th]))
        pb.resetBaseVelocity(mo.body, [0, 0, 0], [0, 0, 0])
        pb.setCollisionFilterPair(robot, mo.body, -1, -1, 0)
        pb.setCollisionFilterPair(robot, mo.body, 0, -1, 0)
        self.carry_constraint = pb.createConstraint(robot, -1, mo.body, -1, pb.JOINT_FIXED, [0, 0, 0],
                                                    [off[0], off[1], off[2] - self.base.com_z], [0, 0, 0])
        pb.changeConstraint(self.carry_constraint, maxForce=CARRY_FORCE)
        pb.setJointMotorControl2(robot, self.base.lift_joint, pb.POSITION_CONTROL,
                                 targetPosition=self.cfg.base.lift_travel, force=JOINT_FORCE)
        self.carried = mid

    def _place(self, params: dict) -> None:
        pb, robot = self.pb, self.base.body
        assert self.carried is not None and self.carry_constraint is not None
        mo = self.scene.mos[self.carried]
        pb.removeConstraint(self.carry_constraint)
        self.carry_constraint = None
        th = params.get("theta", self.base.pose()[2])
        pb.resetBasePositionAndOrientation(mo.body, [params["x"], params["y"], mo.size / 2 + 1e-4],
                                           pb.getQuaternionFromEuler([0, 0, th]))
        pb.resetBaseVelocity(mo.body, [0, 0, 0], [0, 0, 0])
        pb.setCollisionFilterPair(robot, mo.body, -1, -1, 1)
        pb.setCollisionFilterPair(robot, mo.body, 0, -1, 1)
        pb.setJointMotorControl2(robot, self.base.lift_joint, pb.POSITION_CONTROL, targetPosition=0.0,
                                 force=JOINT_FORCE)
        self.carried = None
