"""Bases of the mission leaves: context injection, path driving, and robot actions.

- :class:`MissionLeaf`: a py_trees behaviour with ports whose :class:`MissionContext` is
  injected by the node registry.
- :class:`DriveLeaf`: follows a path with :class:`namo_bt.control.PurePursuit`, sends
  ``cmd/vel`` each tick, fails when no progress is made for ``stuck_time`` of robot time (along
  the path, or in the turn in place at its end), and
  stops the robot when it ends or is interrupted. It never drives on stale sensing: while the
  pose or scan is older than ``robot.yaml`` ``sensing.max_pose_age`` / ``max_scan_age`` the
  robot stands and waits (the mission loop fails the mission at ``sensing.lost_after``).
- :class:`ActionLeaf`: the non-blocking action pattern: ``initialise`` sends the goal,
  ``update`` polls its status, ``terminate(INVALID)`` cancels it; a goal that never reports
  fails after ``timeout`` of robot time.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation, PortsMixin

from namo_bt.transport import protocol as P
from namo_bt.behaviours.context import MissionContext
from namo_bt.control import FollowCommand, PurePursuit, turn_remaining
from namo_bt.failures import Failure
from namo_bt.geometry import wrap_angle
from namo_bt.transport.link import GoalHandle, LinkError


class MissionLeaf(PortsMixin, py_trees.behaviour.Behaviour, register=False):
    """A leaf with ports and the mission context.

    Args:
        name: node name
        context: the mission's shared state (injected, not an XML attribute)
    """

    def __init__(self, name: str, context: MissionContext, behaviour_class_name: str | None = None):
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.ctx = context
        self._failure: tuple[Failure, str] | None = None

    def fail(self, code: Failure, message: str) -> Status:
        """FAILURE, saying why: ``message`` as the feedback, ``code`` as :attr:`failure` and on
        the blackboard's ``/failure`` (``{code, node, message}``)."""
        self.feedback_message = message
        self._failure = (code, message)
        py_trees.blackboard.Blackboard.set("/failure", {"code": code.value, "node": self.name, "message": message})
        return Status.FAILURE

    @property
    def failure(self) -> Failure | None:
        """The code of this leaf's latest failure, while its feedback is that failure's."""
        if self._failure is None or self._failure[1] != self.feedback_message:
            return None
        return self._failure[0]

    def emit(self, kind: str, **fields) -> None:
        """Record a mission event from this node."""
        self.ctx.emit(kind, node=self.name, **fields)

    def begin_leg(self) -> None:
        """Start timing a leg of a removal on the robot clock."""
        self.leg_started = self.ctx.clock

    def end_leg(self, leg: str, status: Status, plan, replanned: str = "",
                predicted: float | None = None, mo: int | None = None) -> Status:
        """Emit the ``leg`` event once ``status`` is final: its predicted interval [s] (from
        ``plan``, or the fixed duration ``predicted``) and the actual robot time; return
        ``status``."""
        if status in (Status.SUCCESS, Status.FAILURE):
            interval = plan.predicted.get(leg) if plan is not None else None
            pred = interval.to_list() if interval is not None else (
                None if predicted is None else [predicted, predicted])
            self.emit("leg", leg=leg, mo=plan.marker_id if plan is not None else mo,
                      predicted=pred, actual=round(self.ctx.clock - self.leg_started, 3),
                      ok=status == Status.SUCCESS, replanned=replanned)
        return status


class DriveLeaf(MissionLeaf):
    """Base of the leaves that drive along a path.

    Args:
        name: node name
        context: the mission context
    """

    FACE_TOLERANCE = 0.05  # [rad]
    PROGRESS_STEP = 0.05  # [m] progress that resets the stuck timer
    FACE_PROGRESS = 0.05  # [rad] of the turn in place to face the target that resets it

    @property
    def stuck_clock(self) -> float:
        """The stuck timer's clock [s]: the robot clock without the time the tree stood paused
        through link outages (``MissionContext.paused``: the robot stood meanwhile, stopped
        by its watchdog, which is not being stuck)."""
        return self.ctx.clock - self.ctx.paused

    def start_drive(self, waypoints: np.ndarray, choose_turn: Callable[[float], float] | None = None) -> None:
        """Begin following ``waypoints`` (N, 2) [m]; ``choose_turn`` picks the way round of each
        turn in place, the final one to face the target too (see :class:`PurePursuit`)."""
        self.follower = PurePursuit(np.asarray(waypoints, dtype=float), self.ctx.follower, choose_turn)
        self._choose_turn = choose_turn
        self._facing, self._face_way = False, 0.0
        self._arrived = False
        self._best = -1.0
        self._best_at = self.stuck_clock
        self._face_best = math.inf  # [rad] least turn left to face the target so far
        self._waiting_since: float | None = None

    def start_facing(self) -> None:
        """Begin with the robot already at the end of its path: only the turn is left."""
        self._choose_turn = None
        self._facing, self._face_way = False, 0.0
        self._arrived = True
        self._best, self._best_at = -1.0, self.stuck_clock
        self._face_best = math.inf
        self._waiting_since = None

    def start_manoeuvre(self) -> None:
        """Begin a drive of the leaf's own that follows no path (a straight back-out or nudge):
        the stuck timer and the stale-sensing wait start now."""
        self._best_at = self.stuck_clock
        self._waiting_since = None

    def progressed(self) -> None:
        """The drive made progress: the stuck timer starts again."""
        self._best_at = self.stuck_clock

    def stuck(self) -> bool:
        """True once the drive made no progress for ``base.stuck_time`` (a wait for fresh
        sensing does not count)."""
        return self.stuck_clock - self._best_at > self.ctx.robot.base.stuck_time

    def stale_sensing(self) -> bool:
        """True when this tick's pose or scan is too old to drive on: the robot is stopped,
        ``feedback_message`` says what is old, and the stuck timer does not run meanwhile.
        A ``sensing_stale`` event marks the start of each wait."""
        limits = self.ctx.robot.sensing
        pose_age, scan_age = self.ctx.sensing_ages()
        if pose_age <= limits.max_pose_age and scan_age <= limits.max_scan_age:
            if self._waiting_since is not None:
                self._best_at += self.stuck_clock - self._waiting_since  # waiting is not being stuck
                self._waiting_since = None
            return False
        self.ctx.link.stop()
        if self._waiting_since is None:
            self._waiting_since = self.stuck_clock
            self.emit("sensing_stale", pose_age=round(pose_age, 3), scan_age=round(scan_age, 3))
        old = P.POSE if pose_age > limits.max_pose_age else P.SCAN
        age = pose_age if old == P.POSE else scan_age
        limit = limits.max_pose_age if old == P.POSE else limits.max_scan_age
        self.feedback_message = f"stopped: waiting for fresh sensing ({old} {age:.2f} s old > {limit:.2f} s)"
        return True

    def drive(self) -> FollowCommand | None:
        """Send this tick's command; None when the robot made no progress for too long."""
        cmd = self.follower.command(self.ctx.pose_tuple(), self.ctx.dt)
        if cmd.progress > self._best + self.PROGRESS_STEP:
            self._best, self._best_at = cmd.progress, self.stuck_clock
        elif self.stuck_clock - self._best_at > self.ctx.robot.base.stuck_time:
            self.ctx.link.stop()
            return None
        self.ctx.link.cmd_vel(cmd.v, cmd.w)
        return cmd

    def drive_then_face(self, target_xy, *, stuck: str, driving: str, turning: str, done: str) -> Status:
        """One tick of following the path, then of turning in place to ``target_xy``.

        FAILURE when stuck (driving or turning), RUNNING while driving or turning (or standing
        while the sensing is stale), SUCCESS once facing the target; ``feedback_message`` is the
        matching text (``driving`` may use ``{remaining}`` [m])."""
        if self.stale_sensing():
            return Status.RUNNING
        if not self._arrived:
            cmd = self.drive()
            if cmd is None:
                return self.fail(Failure.STUCK, stuck)
            if not cmd.arrived:
                self.feedback_message = driving.format(remaining=cmd.remaining)
                return Status.RUNNING
            self._arrived = True
        facing = self.face(target_xy)
        if facing is None:
            return self.fail(Failure.STUCK, stuck)
        if facing:
            self.feedback_message = done
            return Status.SUCCESS
        self.feedback_message = turning
        return Status.RUNNING

    def face(self, target_xy) -> bool | None:
        """Turn in place towards ``target_xy``; True once facing it within tolerance, None
        (the robot stopped) when the turn gained less than ``FACE_PROGRESS`` for ``stuck_time``."""
        x, y, th = self.ctx.pose_tuple()
        err = wrap_angle(math.atan2(target_xy[1] - y, target_xy[0] - x) - th)
        if abs(err) <= self.FACE_TOLERANCE:
            self.ctx.link.stop()
            return True
        if not self._facing and self._choose_turn is not None:
            turn = self._choose_turn(err)
            self._face_way = math.copysign(1.0, turn) if turn * err < 0.0 else 0.0
        self._facing = True
        err = turn_remaining(err, self._face_way)
        base = self.ctx.robot.base
        if abs(err) < self._face_best - self.FACE_PROGRESS:
            self._face_best, self._best_at = abs(err), self.stuck_clock
        elif self.stuck_clock - self._best_at > base.stuck_time:
            self.ctx.link.stop()
            return None
        # proportional turn, slow enough to stop within one tick at the angular acceleration
        w = math.copysign(min(base.max_angular_speed, 1.5 * abs(err),
                              math.sqrt(2 * base.max_angular_accel * abs(err))), err)
        self.ctx.link.cmd_vel(0.0, w)
        return False

    def terminate(self, new_status: Status) -> None:
        """Stop the robot whenever driving ends or is interrupted."""
        self.ctx.link.stop()


#: the reason an action leaf gives a goal that did not finish within its timeout
TIMEOUT = "timeout"


class ActionLeaf(MissionLeaf):
    """Base of the leaves that run one robot action (load, unload).

    Args:
        name: node name
        context: the mission context
        timeout: robot-clock time after which a goal that never finished fails [s]
    """

    ACTION = ""
    FAILED = Failure.TREE_FAILED  # the code of a goal that failed or timed out (each action's own)

    def __init__(self, name: str, context: MissionContext, timeout: float = 30.0,
                 behaviour_class_name: str | None = None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        self.timeout = float(timeout)
        self.handle: GoalHandle | None = None
        self.refused = ""

    def send(self) -> GoalHandle:  # pragma: no cover - every subclass defines it
        """Send the goal; subclasses say which."""
        raise TypeError(f"{type(self).__name__} must define send()")

    def initialise(self) -> None:
        """Send the goal and start the robot-clock deadline."""
        self.ctx.link.stop()
        self.begin_leg()
        self.deadline = self.ctx.clock + self.timeout
        self.refused = ""
        try:
            self.handle = self.send()
        except (LinkError, ValueError) as exc:
            self.handle, self.refused = None, str(exc)
            return
        if not self.handle.accepted:
            self.refused = self.handle.reason or "refused"
        self.feedback_message = f"{self.ACTION} goal sent"

    def update(self) -> Status:
        """Poll the goal's status."""
        if self.handle is None or self.refused:
            self.finished(False, self.refused)
            return self.fail(Failure.GOAL_REFUSED, f"{self.ACTION} refused: {self.refused}")
        status = self.ctx.link.goal_status(self.handle)
        state = status["state"] if status else "pending"
        if state in ("pending", "running"):
            if self.ctx.clock >= self.deadline:
                self.ctx.link.cancel(self.handle)
                self.finished(False, TIMEOUT)
                return self.fail(self.FAILED, f"{self.ACTION} timed out after {self.timeout:.0f} s")
            self.feedback_message = f"{self.ACTION} {state}"
            return Status.RUNNING
        assert status is not None  # a final state was read from it
        ok = state == "succeeded"
        message = f"{self.ACTION} {state}: {status.get('reason', '')}".rstrip(": ")
        # a canceled goal is told to the hook as "canceled", whatever words the robot used
        # ("canceled by request"): it is no attempt (a lease that lapsed in an outage cancels it)
        done = self.finished(ok, "canceled" if state == "canceled" else status.get("reason", state))
        return self.fail(self.FAILED, message) if done == Status.FAILURE else self._said(message, done)

    def _said(self, message: str, status: Status) -> Status:
        self.feedback_message = message
        return status

    def finished(self, ok: bool, reason: str) -> Status:
        """Hook when the goal ended (subclasses record the outcome); returns the status."""
        return Status.SUCCESS if ok else Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        """Cancel a goal that is still running when the node is interrupted."""
        if new_status == Status.INVALID and self.handle is not None and self.handle.accepted:
            status = self.ctx.link.goal_status(self.handle)
            if status is None or status["state"] == "running":
                self.ctx.link.cancel(self.handle)
        self.handle = None


NO_PORTS: dict[str, PortInformation] = {}
