"""UnloadMO: put the carried MO down at the stock region.

XML::

    <UnloadMO name="unload" target="{target_mo}" stock="{stock}" timeout="30.0"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import ActionLeaf
from namo_bt.knowledge import REMOVED
from namo_bt.planning.stock import StockPose
from namo_bt.pricing.removal_plan import unload_standoff


class UnloadMO(ActionLeaf, register=False):
    """Send ``unload {x, y}`` at the stock pose the carry took; the MO's track moves there.

    The drop point is taken along the robot's line to the stock pose at the unload stand-off
    (the robot stops within its goal tolerance of the stand, not exactly on it), so it always
    lies in the band of distances the robot accepts.

    Args:
        name: node name
        context: the mission context
        timeout: robot time after which an unload that never reports fails [s]
    """

    ACTION = "unload"
    FAILED = Failure.UNLOAD_FAILED
    INPUT_PORTS = {"target": PortInformation(int, required=True, description="MO being carried"),
                   "stock": PortInformation(StockPose, required=True,
                                            description="planning.stock.StockPose where the MO goes")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def send(self):
        """Send the unload goal at the stock pose."""
        self.track = self.ctx.knowledge.tracks[self.get_input("target")]
        stock = self.get_input("stock")
        x, y, th = self.ctx.pose_tuple()
        d = np.array([stock.x - x, stock.y - y])
        n = float(np.hypot(*d))
        u = d / n if n > 1e-6 else np.array([np.cos(th), np.sin(th)])
        self.drop = np.array([x, y]) + unload_standoff(self.ctx.knowledge) * u
        return self.ctx.link.unload(float(self.drop[0]), float(self.drop[1]))

    def finished(self, ok: bool, reason: str) -> Status:
        """On success the MO is an obstacle at the stock pose (until seen again)."""
        if ok:
            pose_cov = np.asarray(self.ctx.pose.cov, dtype=float)[:2, :2]
            self.track.mean = self.drop.copy()
            self.track.cov = pose_cov + np.eye(2) * 1e-4
            if self.track.cov_camera is not None:  # the drop point is the robot's pose: no camera part
                self.track.cov_camera = np.eye(2) * 1e-4
            self.track.state = REMOVED
            self.track.moved(self.ctx.clock)
        self.emit("unload", mo=self.track.marker_id, success=ok, reason=reason, stamp=self.ctx.clock)
        status = Status.SUCCESS if ok else Status.FAILURE
        return self.end_leg("unload", status, None, predicted=self.ctx.robot.base.unload_duration,
                            mo=self.track.marker_id)
