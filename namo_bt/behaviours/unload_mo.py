"""UnloadMO: put the carried MO down at the stock region.

XML::

    <UnloadMO name="unload" target="{target_mo}" timeout="30.0"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import ActionLeaf
from namo_bt.knowledge import REMOVED


class UnloadMO(ActionLeaf, register=False):
    """Send ``unload {x, y}`` at the stock pose chosen by the carry; the MO's track moves there.

    Args:
        name: node name
        context: the mission context
        timeout: robot time after which an unload that never reports fails [s]
    """

    ACTION = "unload"
    INPUT_PORTS = {"target": PortInformation(int, required=True, description="MO being carried")}
    OUTPUT_PORTS = {}

    def send(self):
        """Send the unload goal at the stock pose."""
        self.track = self.ctx.knowledge.tracks[self.get_input("target")]
        stock = self.ctx.stock
        if stock is None:
            raise ValueError("no stock pose chosen")
        return self.ctx.link.unload(stock.x, stock.y)

    def finished(self, ok: bool, reason: str) -> Status:
        """On success the MO is an obstacle at the stock pose (until seen again)."""
        if ok:
            stock = self.ctx.stock
            pose_cov = np.asarray(self.ctx.pose.cov, dtype=float)[:2, :2]
            self.track.mean = np.array([stock.x, stock.y])
            self.track.cov = pose_cov + np.eye(2) * 1e-4
            self.track.state = REMOVED
        self.emit("unload", mo=self.track.marker_id, success=ok, reason=reason, stamp=self.ctx.clock)
        return Status.SUCCESS if ok else Status.FAILURE
