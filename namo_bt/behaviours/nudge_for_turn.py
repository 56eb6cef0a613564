"""NudgeForTurn: drive straight ahead with the loaded MO until its first turn in place keeps clear.

XML::

    <NudgeForTurn name="nudge" plan="{carry_plan}"/>
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import DriveLeaf
from namo_bt.behaviours.loaded import NUDGE_MAX, TURN_CLEARANCE, footprint, scan_near
from namo_bt.control import PurePursuit
from namo_bt.geometry import wrap_angle
from namo_bt.planning.turn_sweep import nudge_for_turn
from namo_bt.pricing.removal_plan import RemovalPlan

#: the nudge is searched in steps of NUDGE_STEP up to loaded.NUDGE_MAX [m], the footprint
#: keeping NUDGE_KEEP [m] off what the lidar sees on the way
NUDGE_STEP, NUDGE_KEEP = 0.05, 0.02
#: the nudge ends this long [s] after it should have driven its distance, moved or not
NUDGE_SLACK = 3.0


class NudgeForTurn(DriveLeaf, register=False):
    """Before the carry leg's first turn in place, drive straight ahead until one way round
    keeps the MO ``TURN_CLEARANCE`` off what the lidar sees.

    The pose estimate can put a wall 10 cm off, so the turn is checked on the latest scan
    (:func:`namo_bt.planning.turn_sweep.nudge_for_turn`). When neither way round keeps the
    clearance, the robot drives ahead (where it came from backing out, and where the MO stood)
    in steps of ``NUDGE_STEP`` up to ``NUDGE_MAX`` at the loaded reverse speed, the footprint
    keeping ``NUDGE_KEEP`` on the way; a ``nudge`` event says how far. Succeeds at once when the
    leg starts without a turn in place or the turn keeps clear, and after the distance or its
    time (the distance at reverse speed plus ``NUDGE_SLACK``); never fails. It stands while the
    sensing is stale.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"plan": PortInformation(RemovalPlan, required=True,
                                           description="removal_plan.RemovalPlan whose carry leg is next")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def initialise(self) -> None:
        """Measure how far to drive ahead before the carry leg's first turn."""
        self.plan = self.get_input("plan")
        self.start_manoeuvre()  # for the stale-sensing wait
        self.start = np.array(self.ctx.pose_tuple()[:2])
        self.distance = self._distance()
        self.until = self.ctx.clock + self.distance / self.ctx.robot.base.reverse_speed + NUDGE_SLACK

    def _distance(self) -> float:
        """How far to drive straight ahead so that the lidar shows one way round the first turn
        keeping ``TURN_CLEARANCE`` (0: no turn in place, or no need); a ``nudge`` event says so."""
        fp = footprint(self.ctx)
        points = scan_near(self.ctx, fp)
        if points is None:
            return 0.0
        x, y, th = self.ctx.pose_tuple()
        f = PurePursuit(self.plan.carry.vertices, self.ctx.follower)
        target = f.point_at(min(f.params.lookahead, f.length))
        alpha = wrap_angle(math.atan2(target[1] - y, target[0] - x) - th)
        if abs(alpha) <= f.params.rotate_in_place:
            return 0.0
        steps = np.arange(NUDGE_STEP, NUDGE_MAX + 1e-9, NUDGE_STEP)
        d, now, after = nudge_for_turn(alpha, points, fp, TURN_CLEARANCE, steps, NUDGE_KEEP)
        if d > 0.0:
            self.emit("nudge", mo=self.plan.marker_id, distance=round(d, 3), clearance=round(now, 3),
                      clearance_after=round(after, 3))
        return d

    def update(self) -> Status:
        """Drive ahead one tick, or end once the distance (or its time) is done."""
        mid = self.plan.marker_id
        if self.distance <= 0.0:
            self.feedback_message = f"no nudge needed: the first turn with MO {mid} keeps clear"
            return Status.SUCCESS
        if self.stale_sensing():
            return Status.RUNNING
        here = np.array(self.ctx.pose_tuple()[:2])
        moved = float(np.hypot(*(here - self.start)))
        if moved < self.distance and self.ctx.clock < self.until:
            self.ctx.link.cmd_vel(self.ctx.robot.base.reverse_speed, 0.0)
            self.feedback_message = f"moving ahead {self.distance - moved:.2f} m to turn with MO {mid} clear"
            return Status.RUNNING
        self.feedback_message = f"moved ahead {moved:.2f} m with MO {mid}"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        """Stop the robot when a nudge that drove ends or is interrupted."""
        if getattr(self, "distance", 0.0) > 0.0:
            self.ctx.link.stop()
