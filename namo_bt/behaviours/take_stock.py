"""TakeStock: take the removal plan's stock region and carry leg, replanned when the world changed.

XML::

    <TakeStock name="take_stock" plan="{removal_plan}" stock="{stock}" carry_plan="{carry_plan}"
               leg_started="{carry_started}" replanned="{carry_replanned}"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.back_out import AT_BACKOUT_TOLERANCE
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.failures import Failure
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.stock import StockPose
from namo_bt.pricing.removal_plan import (CARRY_SNAP, RemovalPlan, carry_grid, leg_is_clear, stock_and_carry,
                                          stock_occupied)


class TakeStock(MissionLeaf, register=False):
    """Take where the loaded MO goes and the carry leg there; the carry leg starts here.

    The priced stock region and carry leg are kept unless the world changed since the plan was
    priced: the robot is off the back-out point (a failed load moved it, or the back-out
    stopped short), the carry leg meets an obstacle, or the stock region is no longer free.
    Then the carry leg is replanned from where the robot is (to the same stock region while it
    is free and reachable, else to one searched from here), with a ``replan`` event naming the
    reason. Writes the stock pose (a ``stock`` event), the plan with the carry leg to drive,
    and the robot time the ``carry`` leg starts from, which
    :class:`~namo_bt.behaviours.carry_to_stand.CarryToStand` ends (the leg's actual time runs
    from here through the nudge to facing the drop point). Fails when no stock region or no
    carry leg is left (the ``carry`` leg then ends here).

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"plan": PortInformation(RemovalPlan, required=True,
                                           description="removal_plan.RemovalPlan being carried out")}
    OUTPUT_PORTS = {
        "stock": PortInformation(StockPose, required=True, description="planning.stock.StockPose where the MO goes"),
        "carry_plan": PortInformation(RemovalPlan, required=True,
                                      description="removal_plan.RemovalPlan whose carry leg to drive (replanned or not)"),
        "leg_started": PortInformation(float, required=True, description="robot time the carry leg started [s]"),
        "replanned": PortInformation(str, required=True,
                                     description="why the carry leg was replanned ('' when it was not)"),
    }

    def update(self) -> Status:
        """Keep or replan the stock region and carry leg; write them."""
        self.plan = self.get_input("plan")
        mid = self.plan.marker_id
        self.begin_leg()
        k = self.ctx.knowledge
        here = np.array(self.ctx.pose_tuple()[:2])
        with self.ctx.deliberate():
            self.carry_grid = carry_grid(k, mid)
            self.replanned = self._why_replan(here)
            plan = self._replan(k, here) if self.replanned else self.plan
        if self.replanned:
            self.emit("replan", mo=mid, leg="carry", reason=self.replanned,
                      ok=plan is not None and plan.carry is not None)
        if plan is None:
            return self._none_left()
        stock = plan.stock
        assert stock is not None  # a priced plan is feasible, a replanned one has its stock
        self.plan = plan
        self._set_output("stock", stock)
        self.emit("stock", mo=mid, x=stock.x, y=stock.y, ok=plan.carry is not None)
        if plan.carry is None:
            return self._none_left()
        self._set_output("carry_plan", plan)
        self._set_output("leg_started", float(self.leg_started))
        self._set_output("replanned", self.replanned)
        self.feedback_message = (f"stock ({stock.x:.2f}, {stock.y:.2f}) for MO {mid}"
                                 + (f", carry leg replanned: {self.replanned}" if self.replanned else ""))
        return Status.SUCCESS

    def _none_left(self) -> Status:
        """FAILURE: no stock region or no carry leg is left; the ``carry`` leg ends here."""
        self.end_leg("carry", Status.FAILURE, self.plan, self.replanned)
        return self.fail(Failure.NOT_REMOVABLE, f"no stock region for MO {self.plan.marker_id}")

    def _why_replan(self, here: np.ndarray) -> str:
        """Why the priced stock region or carry leg no longer holds ("" when it holds)."""
        plan = self.plan
        if plan.stock is None or plan.carry is None:
            return "the plan has no stock region"
        if float(np.hypot(*(here - plan.backout))) > AT_BACKOUT_TOLERANCE:
            return "the robot is off the plan's back-out point"
        if stock_occupied(self.ctx.knowledge, plan):
            return "the stock region is occupied"
        if not leg_is_clear(self.carry_grid, plan.carry):
            return "an obstacle on the carry leg"
        return ""

    def _replan(self, k, here: np.ndarray) -> RemovalPlan | None:
        """The plan with its carry leg replanned from ``here``: to the priced stock region while
        that is free and reachable (only the leg's start moved), else to a stock region
        searched from ``here``; None without one."""
        plan = self.plan
        if plan.stock is not None and plan.stand is not None and not stock_occupied(k, plan):
            carry = GridPlanner(self.carry_grid, spacing=k.estimators.blockage.waypoint_spacing,
                                snap_radius=CARRY_SNAP).plan(here, plan.stand)
            if carry is not None:
                return plan.with_stock(plan.stock, plan.stand, carry, here)
        through = plan.through if plan.through is not None else np.empty((0, 2))
        found = stock_and_carry(k, k.tracks[plan.marker_id], here, through, self.carry_grid)
        if found is None:
            return None
        stock, stand, carry = found
        return plan.with_stock(stock, stand, carry, here)
