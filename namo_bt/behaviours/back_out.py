"""BackOut: reverse with the loaded MO straight away from where it stood, to the plan's back-out point.

XML::

    <BackOut name="backout" plan="{removal_plan}"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import DriveLeaf
from namo_bt.failures import Failure
from namo_bt.pricing.removal_plan import BACKOUT_MAX, RemovalPlan, carry_grid

#: the robot is at the plan's back-out point within this distance [m] (the carry leg still
#: starts from there, see :class:`namo_bt.behaviours.take_stock.TakeStock`)
AT_BACKOUT_TOLERANCE = 0.3
#: the back-out stops when the robot would come within BACKOUT_WALL_GAP of a wall or shelf
#: this far behind it [m]
BACKOUT_LOOK, BACKOUT_WALL_GAP = 0.1, 0.03


class BackOut(DriveLeaf, register=False):
    """Reverse straight away from where the MO stood for the plan's back-out distance.

    The MO rides on the lift, so the loaded footprint is a larger disc. The robot reverses for
    the plan's back-out distance, further while the loaded disc is not free of the map and the
    MOs it was loaded among (by at most ``AT_BACKOUT_TOLERANCE``, so that the plan's carry leg
    still holds), and never where the robot would no longer fit behind it (the map, or what
    only the lidar sees there). It stands while the sensing is stale, and fails when it makes
    no progress for ``base.stuck_time``. Emits the ``backout`` leg.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"plan": PortInformation(RemovalPlan, required=True,
                                           description="removal_plan.RemovalPlan being carried out")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def initialise(self) -> None:
        """Take the back-out distance and what the loaded disc must clear."""
        self.plan = self.get_input("plan")
        k = self.ctx.knowledge
        self.origin = np.array(self.ctx.pose_tuple()[:2])
        self.distance = float(np.hypot(*(self.plan.backout - self.plan.approach)))
        # what the back-out clears the MO of: the map and the MOs it was loaded among; what only
        # the lidar sees is for the loaded turn to keep off (the turn check and the nudge read
        # the scan itself), and reversing on would only take the robot nearer to it
        self.loaded_among = carry_grid(k, self.plan.marker_id, lidar=False)
        self.touching = k.static.inflate(k.robot_radius + BACKOUT_WALL_GAP)  # the robot's centre here touches
        self.start_manoeuvre()
        self.backed = 0.0  # [m] the farthest backed out so far (the stuck timer's progress)
        self.begin_leg()
        self.feedback_message = f"backing out {self.distance:.2f} m with MO {self.plan.marker_id}"

    def update(self) -> Status:
        """Reverse one tick, or stop once backed out far enough (or where nothing fits behind)."""
        mid = self.plan.marker_id
        if self.stale_sensing():
            return Status.RUNNING
        x, y, th = self.ctx.pose_tuple()
        here = np.array([x, y])
        behind = here - BACKOUT_LOOK * np.array([np.cos(th), np.sin(th)])
        moved = float(np.hypot(*(here - self.origin)))
        clear = bool(self.loaded_among.is_free(here[None, :])[0])
        # beyond the plan only as far as the carry leg still starts from here (a back-out
        # parallel to a wall never clears: reversing on would take the robot into a corner)
        further = min(BACKOUT_MAX, self.distance + AT_BACKOUT_TOLERANCE)
        # nothing behind: neither the map nor what the lidar sees there (the world model is
        # kept current while the carry runs)
        behind_fits = (bool(self.touching.is_free(behind[None, :])[0])
                       and not self.ctx.knowledge.unknown_on(behind[None, :]))
        if behind_fits and (moved < self.distance or (moved < further and not clear)):
            if moved > self.backed + self.PROGRESS_STEP:
                self.backed = moved
                self.progressed()
            elif self.stuck():
                self.ctx.link.stop()
                self.end_leg("backout", Status.FAILURE, self.plan)
                return self.fail(Failure.STUCK, f"stuck backing out with MO {mid}")
            self.ctx.link.cmd_vel(-self.ctx.robot.base.reverse_speed, 0.0)
            self.feedback_message = f"backing out with MO {mid}: {moved:.2f} m"
            return Status.RUNNING
        self.feedback_message = (f"backed out {moved:.2f} m with MO {mid}" if behind_fits
                                 else f"backed out {moved:.2f} m with MO {mid}: no room behind")
        return self.end_leg("backout", Status.SUCCESS, self.plan)  # DriveLeaf.terminate stops the robot
