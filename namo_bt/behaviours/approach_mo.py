"""ApproachMO: drive to the removal plan's loading stand in front of an MO and face it.

XML::

    <ApproachMO name="approach" plan="{removal_plan}"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import DriveLeaf
from namo_bt.planning.paths import GridPlanner
from namo_bt.pricing.removal_plan import RemovalPlan, approach_grid, leg_is_clear

#: the robot is "where the plan starts" (or "at the stand") within this distance [m]
AT_PLAN_TOLERANCE = 0.3


class ApproachMO(DriveLeaf, register=False):
    """Follow the plan's approach leg to the loading stand, then turn in place to face the MO.

    The priced leg is followed as it is unless the world changed since it was priced: the robot
    is not where the plan starts (a failed load left it at the stand: it only turns; anything
    else: the leg is replanned from here), or the leg now meets an obstacle (a newly seen MO, or
    the MO's own disc inside the stand-off). A replanned leg emits a ``replan`` event with the
    reason. Each finished approach emits a ``leg`` event with its predicted and actual time.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"plan": PortInformation(RemovalPlan, required=True,
                                           description="removal_plan.RemovalPlan to follow")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def initialise(self) -> None:
        """Take the priced approach leg, or replan it when the world changed."""
        self.plan = self.get_input("plan")
        k = self.ctx.knowledge
        self.track = k.tracks[self.plan.marker_id]
        here = np.array(self.ctx.pose_tuple()[:2])
        self.begin_leg()
        with self.ctx.deliberate():
            grid = approach_grid(k, self.track)
            at_start = float(np.hypot(*(here - self.plan.start))) <= AT_PLAN_TOLERANCE
            at_stand = float(np.hypot(*(here - self.plan.approach))) <= AT_PLAN_TOLERANCE
            self.replanned = ""
            if at_start and leg_is_clear(grid, self.plan.to_mo):
                path = self.plan.to_mo
            elif at_stand:
                path = None  # a retry: the robot already stands there
            else:
                self.replanned = ("an obstacle on the approach leg" if at_start
                                  else "the robot is not where the plan starts")
                path = GridPlanner(grid, spacing=k.estimators.blockage.waypoint_spacing).plan(
                    here, self.plan.approach)
        if self.replanned:
            self.emit("replan", mo=self.plan.marker_id, leg="approach", reason=self.replanned,
                      ok=path is not None)
        self.path = path
        self.no_path = path is None and not at_stand
        if path is not None:
            self.start_drive(path.vertices)
        else:
            self.start_facing()

    def update(self) -> Status:
        """Drive, then face the MO."""
        mid = self.plan.marker_id
        if self.no_path:
            self.end_leg("approach", Status.FAILURE, self.plan, replanned=self.replanned)
            return self.fail(Failure.NO_WAY, f"no path to MO {mid}")
        status = self.drive_then_face(self.track.mean, stuck="stuck on the way to the MO",
                                      driving=f"{{remaining:.1f}} m to MO {mid}",
                                      turning=f"turning to MO {mid}", done=f"in front of MO {mid}")
        return self.end_leg("approach", status, self.plan, replanned=self.replanned)
