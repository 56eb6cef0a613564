"""PlanPath: plan the path to the goal around every known MO (also the bypass and the replan).

XML::

    <PlanPath name="plan_to_goal" path="{path}" static_only="true"/>
    <PlanPath name="bypass" path="{path}" bypass="{blocking_mo}"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.knowledge import CARRIED
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import routes_to
from namo_bt.pricing.removal_plan import carried_radius


class PlanPath(MissionLeaf, register=False):
    """Plan from the current pose to the goal on the static map plus the known MOs' regions.

    ``bypass`` names the MO being bypassed in the ``plan`` event (``MarkBypassed`` marks it in
    the world model; planning changes nothing there). While an MO rides on the lift the path is
    planned for the loaded footprint. Fails when no path exists.

    With ``static_only`` the path is planned on the static map alone, the known MOs and the
    lidar's obstacles aside: every blockage on it is then met, and decided, on the way. That is
    the first plan's (the paper's robot plans on the map it was given, then decides at each
    blockage); perception runs outside the tree, so what is in view at the start is known
    before this plan, and planning around it would take every such MO's detour undecided.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"bypass": PortInformation(int, required=False, default_value=-1,
                                             description="MO being bypassed (-1: none)"),
                   "static_only": PortInformation(bool, required=False, default_value=False,
                                                  description="plan on the static map alone (the first plan)")}
    OUTPUT_PORTS = {"path": PortInformation(object, required=True,
                                            description="planning.paths.Path in the map frame")}

    def update(self) -> Status:
        """Plan once; succeed with the path or fail."""
        k = self.ctx.knowledge
        bypassed = self.get_input("bypass")
        static_only = bool(self.get_input("static_only"))
        carrying = any(t.state == CARRIED for t in k.tracks.values())
        extra = carried_radius(k) - k.robot_radius if carrying else 0.0
        with self.ctx.deliberate():
            grid = k.inflated if static_only and extra == 0.0 else k.planning_grid(extra_radius=extra)
            planner = GridPlanner(grid, spacing=k.estimators.blockage.waypoint_spacing)
            # read off the static map's routes (kept per goal) unless the known MOs block them
            routes = routes_to(planner, self.ctx.goal, base=k.static_routes_to(self.ctx.goal))
            path = routes.path_from(self.ctx.pose_tuple()[:2]) if routes is not None else None
        if path is None:
            self.emit("plan", ok=False, bypass=bypassed)
            return self.fail(Failure.NO_WAY, "no path to the goal around the known MOs")
        self._set_output("path", path)
        self.feedback_message = (f"path of {path.length:.1f} m, {len(path.waypoints)} waypoints"
                                 + (" on the static map" if static_only else ""))
        self.emit("plan", ok=True, bypass=bypassed, length=path.length,
                  vertices=path.vertices.tolist())
        return Status.SUCCESS
