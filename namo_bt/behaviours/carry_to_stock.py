"""CarryToStock: carry the lifted MO to a stock region (backing out of a tight spot first).

XML::

    <CarryToStock name="carry" target="{target_mo}" path="{path}"/>
"""

from __future__ import annotations


import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import DriveLeaf
from namo_bt.behaviours.costs import (BACKOUT_MAX, BACKOUT_MIN, carried_radius, stock_clearance,
                                      unload_standoff)
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.removal_time import drop_standpoint
from namo_bt.planning.stock import find_stock_pose


class CarryToStock(DriveLeaf, register=False):
    """Carry the loaded MO off the way (paper section 4.3, design section 4).

    The MO rides on the lift, so the loaded footprint is a slightly larger disc; where the robot
    stands too close to walls for that disc (an aisle mouth), it first reverses straight away
    from where the MO stood until the disc is free (at most ``BACKOUT_MAX``). It then searches a
    stock region (free, reachable, off the path to the goal, out of narrow passages) for the
    loaded footprint, drives to the unload stand and faces the drop point.
    Writes the drop point to the context for the unload. Fails when there is no stock region.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"target": PortInformation(int, required=True, description="MO being carried")}
    OUTPUT_PORTS = {}
    REVERSE_SPEED = 0.2  # [m/s]

    def initialise(self) -> None:
        """Start backing out."""
        k = self.ctx.knowledge
        self.track = k.tracks[self.get_input("target")]
        self.origin = np.array(self.ctx.pose_tuple()[:2])
        self.phase = "backout"
        self.path = None
        self.carry_grid = k.planning_grid(extra_radius=carried_radius(k) - k.robot_radius)

    def _plan(self) -> bool:
        k = self.ctx.knowledge
        here = np.array(self.ctx.pose_tuple()[:2])
        spacing = k.estimators.blockage.waypoint_spacing
        with self.ctx.deliberate():
            # the way the robot will take once the MO is put down: from here, through where the
            # MO stood, to the goal; the stock region must stay off it
            through = GridPlanner(k.planning_grid(), spacing=spacing).plan(here, self.ctx.goal)
            carry_grid = self.carry_grid
            route = through.waypoints if through is not None else np.empty((0, 2))
            stock = find_stock_pose(carry_grid, k.static, self.track.mean, here, route,
                                    k.mo_radius, k.robot_radius, path_clearance=stock_clearance(k))
            if stock is None:
                return False
            self.stock = stock
            self.stand = drop_standpoint(stock, unload_standoff(k))
            self.path = GridPlanner(carry_grid, spacing=spacing, snap_radius=0.5).plan(here, self.stand)
        self.ctx.stock = stock
        self.emit("stock", mo=self.track.marker_id, x=stock.x, y=stock.y, ok=self.path is not None)
        if self.path is None:
            return False
        self.start_drive(self.path.vertices)
        return True

    def update(self) -> Status:
        """Back out, plan, drive, face the drop point."""
        if self.phase == "backout":
            here = np.array(self.ctx.pose_tuple()[:2])
            moved = float(np.hypot(*(here - self.origin)))
            clear = bool(self.carry_grid.is_free(here[None, :])[0])
            if moved < BACKOUT_MIN or (moved < BACKOUT_MAX and not clear):
                self.ctx.link.cmd_vel(-self.REVERSE_SPEED, 0.0)
                self.feedback_message = f"backing out with MO {self.track.marker_id}: {moved:.2f} m"
                return Status.RUNNING
            self.ctx.link.stop()
            if not self._plan():
                self.feedback_message = f"no stock region for MO {self.track.marker_id}"
                return Status.FAILURE
            self.phase = "carry"
        return self.drive_then_face((self.stock.x, self.stock.y), stuck="stuck while carrying",
                                    driving=f"carrying MO {self.track.marker_id}: {{remaining:.1f}} m to go",
                                    turning="turning to the drop point",
                                    done=f"at the stock region ({self.stock.x:.2f}, {self.stock.y:.2f})")
