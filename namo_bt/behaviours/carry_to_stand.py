"""CarryToStand: follow the carry leg with the loaded MO to the unload stand and face the drop point.

XML::

    <CarryToStand name="to_stand" plan="{carry_plan}" leg_started="{carry_started}"
                  replanned="{carry_replanned}"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import DriveLeaf
from namo_bt.behaviours.loaded import TURN_CLEARANCE, footprint, scan_near
from namo_bt.planning.turn_sweep import choose_turn
from namo_bt.pricing.removal_plan import RemovalPlan


class CarryToStand(DriveLeaf, register=False):
    """Follow the plan's carry leg to the unload stand, then turn in place to face the stock pose.

    Each turn in place with the MO on the lift goes the way round that the lidar shows keeps
    the MO clear (``loaded.TURN_CLEARANCE``; a ``turn`` event when that is the long way). Ends
    the ``carry`` leg, timed from ``leg_started`` (where
    :class:`~namo_bt.behaviours.take_stock.TakeStock` took the leg, so that the leg's actual
    time covers the nudge too). Stands while the sensing is stale; fails when driving or
    turning makes no progress for ``base.stuck_time``.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {
        "plan": PortInformation(RemovalPlan, required=True,
                                description="removal_plan.RemovalPlan whose carry leg to drive"),
        "leg_started": PortInformation(float, required=True, description="robot time the carry leg started [s]"),
        "replanned": PortInformation(str, required=False, default_value="",
                                     description="why the carry leg was replanned ('' when it was not)"),
    }
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def initialise(self) -> None:
        """Start driving the carry leg; the leg's clock runs from ``leg_started``."""
        self.plan = self.get_input("plan")
        self.leg_started = float(self.get_input("leg_started"))
        self.replanned = self.get_input("replanned")
        self.start_drive(self.plan.carry.vertices, choose_turn=self._choose_turn)

    def _choose_turn(self, alpha: float) -> float:
        """The way round a loaded turn in place by ``alpha`` [rad] goes: the short way unless
        the lidar shows it swings the MO nearer than ``TURN_CLEARANCE`` to something and the
        long way keeps more (:mod:`namo_bt.planning.turn_sweep`); a ``turn`` event says so."""
        fp = footprint(self.ctx)
        points = scan_near(self.ctx, fp)
        if points is None:
            return alpha
        turn, short, other = choose_turn(alpha, points, fp, TURN_CLEARANCE)
        if turn != alpha:
            self.emit("turn", mo=self.plan.marker_id, turn=round(turn, 3), short_clearance=round(short, 3),
                      long_clearance=round(other, 3))
        return turn

    def update(self) -> Status:
        """Drive the carry leg, then face the drop point."""
        mid = self.plan.marker_id
        stock = self.plan.stock
        status = self.drive_then_face((stock.x, stock.y), stuck="stuck while carrying",
                                      driving=f"carrying MO {mid}: {{remaining:.1f}} m to go",
                                      turning="turning to the drop point",
                                      done=f"at the stock region ({stock.x:.2f}, {stock.y:.2f})")
        return self.end_leg("carry", status, self.plan, self.replanned)
