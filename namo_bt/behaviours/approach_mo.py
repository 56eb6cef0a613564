"""ApproachMO: drive to the loading pose in front of an MO and face it.

XML::

    <ApproachMO name="approach" target="{target_mo}"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import DriveLeaf
from namo_bt.behaviours.costs import approach_along, removal_option, standoff
from namo_bt.estimators.observation import Ellipse
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.removal_time import approach_point


class ApproachMO(DriveLeaf, register=False):
    """Plan to the point at the loading stand-off from the MO's estimated centre, on the side the
    removal estimate chose (that of the path the removal opens), follow it, then turn in place
    to face the MO.

    The approach is planned on the map without the target's belief region but with a disc just
    inside the stand-off around its centre, so the path ends in front of the MO, not through it.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"target": PortInformation(int, required=True, description="MO to approach")}
    OUTPUT_PORTS = {}

    def initialise(self) -> None:
        """Plan the approach."""
        k = self.ctx.knowledge
        self.track = k.tracks[self.get_input("target")]
        here = np.array(self.ctx.pose_tuple()[:2])
        off = standoff(k)
        # the side the estimate priced (that of the path the removal opens); without an
        # estimate (priority removal, random choice) the same side, found here
        grid = k.planning_grid(exclude=[self.track.marker_id])
        estimate = self.ctx.estimates.get(removal_option(self.track.marker_id))
        with self.ctx.deliberate():
            if estimate is not None and estimate.removal is not None:
                side = estimate.removal.approach
            else:
                routes = GridPlanner(grid).routes_to(self.ctx.goal)
                route = routes.cells_from(here) if routes is not None else None
                side = approach_along(route, self.track.mean, here, off)
        self.stand = approach_point(self.track.mean, side, off)
        grid = grid.with_regions([Ellipse(self.track.mean, (0.0, 0.0), 0.0)], off - 0.1)
        with self.ctx.deliberate():
            path = GridPlanner(grid, spacing=k.estimators.blockage.waypoint_spacing).plan(here, self.stand)
        self.path = path
        if path is not None:
            self.start_drive(path.vertices)

    def update(self) -> Status:
        """Drive, then face the MO."""
        if self.path is None:
            self.feedback_message = f"no path to MO {self.track.marker_id}"
            return Status.FAILURE
        mid = self.track.marker_id
        return self.drive_then_face(self.track.mean, stuck="stuck on the way to the MO",
                                    driving=f"{{remaining:.1f}} m to MO {mid}",
                                    turning=f"turning to MO {mid}", done=f"in front of MO {mid}")
