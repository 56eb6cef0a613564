"""EstimateOptions: the cost interval of every option at this blockage (paper section 4).

XML::

    <EstimateOptions name="estimate" blocking_mo="{blocking_mo}" options="{options}"
                     plans="{removal_plans}" utilities="{utilities}"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.pricing.options import estimate_options


class EstimateOptions(MissionLeaf, register=False):
    """Bypass and removal intervals with observation, model, action and blockage uncertainty.

    Writes ``options`` (name -> Interval: the paper's cost interval, or with the ``expected``
    criterion the 5-95% predictive interval), ``utilities`` (name -> the Laplace midpoint, or
    the expected time with recourse [s]) and ``plans`` (marker id -> the
    :class:`~namo_bt.pricing.removal_plan.RemovalPlan` each removal was priced on, with its legs'
    predicted intervals), which the removal leaves execute. Fails only when no option is finite.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"blocking_mo": PortInformation(int, required=True,
                                                  description="marker id of the blocking MO")}
    OUTPUT_PORTS = {
        "options": PortInformation(dict, required=True, description="option name -> cost Interval [s]"),
        "utilities": PortInformation(dict, required=False,
                                     description="option name -> utility [s]: Laplace midpoint or expected time"),
        "plans": PortInformation(dict, required=False,
                                 description="marker id -> removal_plan.RemovalPlan priced"),
    }

    def update(self) -> Status:
        """Estimate once (the robot stands still meanwhile)."""
        self.ctx.link.stop()
        blocking = self.get_input("blocking_mo")
        with self.ctx.deliberate() as watch:
            estimates = estimate_options(self.ctx.knowledge, self.ctx.pose_tuple(),
                                         (float(self.ctx.goal[0]), float(self.ctx.goal[1])),
                                         blocking, self.ctx.costs)
        self._set_output("options", {n: e.cost for n, e in estimates.items()})
        self._set_output("utilities", {n: e.cost.mid if e.expected is None else e.expected
                                       for n, e in estimates.items()})
        self._set_output("plans", {e.removal.marker_id: e.removal for e in estimates.values()
                                   if e.removal is not None})
        tracks = self.ctx.knowledge.tracks
        self.emit("estimate", mo=blocking, compute_ms=1e3 * watch.elapsed,
                  options={n: e.to_dict() for n, e in estimates.items()},
                  beliefs={mid: {"mean": t.mean.tolist(), "cov": t.cov.tolist()} for mid, t in tracks.items()})
        finite = [n for n, e in estimates.items() if e.cost.is_finite]
        self.feedback_message = "; ".join(
            f"{n} [{e.cost.lo:.1f}, {e.cost.hi:.1f}] s" for n, e in estimates.items())
        if not finite:
            return self.fail(Failure.NO_WAY, "no way: every option costs inf")
        return Status.SUCCESS
