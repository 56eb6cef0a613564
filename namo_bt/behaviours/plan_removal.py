"""PlanRemoval: the removal plan of the MO to remove, as the estimate priced it.

XML::

    <PlanRemoval name="removal_plan" target="{target_mo}" plans="{removal_plans}"
                 plan="{removal_plan}"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import routes_to
from namo_bt.pricing.removal_plan import RemovalPlan, plan_removal


class PlanRemoval(MissionLeaf, register=False):
    """Hand the priced plan of ``target`` on to the removal leaves.

    The plan comes from EstimateOptions' ``plans``; where the estimate priced no removal of this
    MO (a baseline that removes without a cost model, or an MO whose removal opens no shorter
    way) it is made here with the same planner, and a ``replan`` event says so. Fails when the
    MO cannot be removed (no path to it, no stock region, no way on from there).

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {
        "target": PortInformation(int, required=True, description="marker id of the MO to remove"),
        "plans": PortInformation(dict, required=False, default_value={},
                                 description="marker id -> removal_plan.RemovalPlan priced"),
    }
    OUTPUT_PORTS = {"plan": PortInformation(RemovalPlan, required=True,
                                            description="removal_plan.RemovalPlan to execute")}

    def update(self) -> Status:
        """Take the priced plan, or plan the removal when none was priced."""
        target = self.get_input("target")
        plan = self.get_input("plans").get(target)
        if plan is None:
            with self.ctx.deliberate():
                plan = self._plan(target)
            self.emit("replan", mo=target, leg="all", reason="no priced plan for this MO",
                      ok=plan is not None and plan.feasible)
        if plan is None or not plan.feasible:
            return self.fail(Failure.NOT_REMOVABLE, f"MO {target} cannot be removed (no path or no stock region)")
        self._set_output("plan", plan)
        self.feedback_message = (f"remove MO {target}: stand ({plan.approach[0]:.2f}, "
                                 f"{plan.approach[1]:.2f}), stock ({plan.stock.x:.2f}, {plan.stock.y:.2f})")
        return Status.SUCCESS

    def _plan(self, target: int) -> RemovalPlan | None:
        k = self.ctx.knowledge
        track = k.tracks[target]
        here = np.array(self.ctx.pose_tuple()[:2])
        planner = GridPlanner(k.planning_grid(exclude=[target]),
                              spacing=k.estimators.blockage.waypoint_spacing)
        routes = routes_to(planner, self.ctx.goal, base=k.static_routes_to(self.ctx.goal))
        if routes is None:
            return None
        return plan_removal(k, track, here, routes, planner, routes.cells_from(here))
