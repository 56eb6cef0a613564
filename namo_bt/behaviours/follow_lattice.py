"""FollowLattice: execute a LaMB plan, stopping when the next step enters unseen space.

XML::

    <FollowLattice name="follow_plan" plan="{lattice_path}" lookahead="0.25"/>
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import DriveLeaf
from namo_bt.geometry import wrap_angle


class FollowLattice(DriveLeaf, register=False):
    """Drive the plan's segments (a drive along the lattice path, then a turn in place where
    the plan looks around) and stop as LaMB's execution does: FAIL (the robot stopped) when the
    robot's footprint at the plan's next lattice position (within ``lookahead``) enters a cell the camera
    has not seen (each move checked once the robot heads along it, after the turns in place
    that look before it), or when an MO the plan did not know appears. SUCCESS at the plan's end.

    Args:
        name: node name
        context: the mission context
        lookahead: the next step is checked once it is this near [m]
    """

    ALIGNED = 0.45  # [rad] the follower turns in place before driving while further off its heading

    INPUT_PORTS = {"plan": PortInformation(object, required=True,
                                           description="lamb_plan.LatticePath to execute")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, context, lookahead: float = 0.25, behaviour_class_name=None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        self.lookahead = float(lookahead)

    def initialise(self) -> None:
        """Start the first segment; remember the MOs known now."""
        self.plan = self.get_input("plan")
        self.known = set(self.ctx.knowledge.tracks)
        self.seg, self.idx = 0, 0
        self._begin()

    def _begin(self) -> None:
        seg = self.plan.segments[self.seg]
        if len(seg.vertices) > 1:
            self.start_drive(seg.vertices)
        else:
            self.start_facing()
        end = seg.vertices[-1]
        self.target = None if seg.face is None else (end[0] + math.cos(seg.face), end[1] + math.sin(seg.face))

    def unseen_ahead(self) -> bool:
        """Whether the footprint at the plan's next lattice position (LaMB's next step) meets a
        cell the camera has not seen, once the robot heads along the move to it."""
        lat, pts, states = self.plan.lattice, self.plan.points, self.plan.states
        k = self.ctx.knowledge
        x, y, th = self.ctx.pose_tuple()
        window = pts[self.idx:self.idx + 40]
        d = np.hypot(window[:, 0] - x, window[:, 1] - y)
        self.idx += int(np.argmin(d))
        k.look(self.ctx.pose)  # what the camera sees from here, now (perception marks it every 0.1 m)
        seen = lat.seen_from(k.explored.explored) | self.plan.extra_seen
        for j in range(self.idx + 1, len(states)):
            if math.hypot(pts[j, 0] - x, pts[j, 1] - y) > self.lookahead + lat.res:
                break
            if states[j] // 16 == states[j - 1] // 16:
                continue  # a turn in place: what it sees comes before the move that needs it
            # a move: checked once the robot heads along it (after the turns before it)
            if abs(wrap_angle(th - lat.pose(states[j - 1])[2])) > self.ALIGNED:
                break
            if lat.footprint(states[j]) & ~seen:
                return True
            break  # the next step only: the ones after it count on what the robot sees on the way
        return False

    def update(self) -> Status:
        """Check the next step, then drive or turn; next segment when one is done."""
        if self.stale_sensing():
            return Status.RUNNING
        new = set(self.ctx.knowledge.tracks) - self.known
        if new:
            self.ctx.link.stop()
            self.emit("lamb_stop", reason="new_mo", mo=sorted(new))
            return self.fail(Failure.BLOCKED, f"MO {sorted(new)[0]} appeared: replan")
        if self.unseen_ahead():
            self.ctx.link.stop()
            self.emit("lamb_stop", reason="unseen", index=self.idx)
            return self.fail(Failure.BLOCKED, "the next step enters unseen space: replan")
        if self.target is None:
            cmd = self.drive()
            if cmd is None:
                return self.fail(Failure.STUCK, "stuck: no progress")
            done = cmd.arrived
            self.feedback_message = f"segment {self.seg + 1}/{len(self.plan.segments)}: {cmd.remaining:.1f} m to go"
        else:
            status = self.drive_then_face(self.target, stuck="stuck: no progress", driving="driving: {remaining:.1f} m",
                                          turning="turning to look", done="looked")
            if status == Status.FAILURE:
                return status
            done = status == Status.SUCCESS
            self.feedback_message = f"segment {self.seg + 1}/{len(self.plan.segments)}: {self.feedback_message}"
        if not done:
            return Status.RUNNING
        self.seg += 1
        if self.seg >= len(self.plan.segments):
            self.ctx.link.stop()
            self.feedback_message = f"end of the {self.plan.kind} plan"
            return Status.SUCCESS
        self._begin()
        return Status.RUNNING
