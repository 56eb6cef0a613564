"""Decide: choose among the options by the Laplace criterion (or a baseline's rule).

XML::

    <Decide name="decide" options="{options}" blocking_mo="{blocking_mo}" choice="{choice}"
            strategy="laplace"/>
    <Decide name="decide" options="{options}" utilities="{utilities}" blocking_mo="{blocking_mo}"
            choice="{choice}" strategy="expected"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.pricing.costs import BYPASS, removal_option
from namo_bt.estimators import decision

STRATEGIES = ("laplace", "expected", "random", "remove_blocking", "bypass")


class Decide(MissionLeaf, register=False):
    """Pick an option and record the decision with its intervals and utilities.

    ``laplace`` (NAMOUnc, paper eq. 11): the smallest interval midpoint; ``expected``
    (``namounc_expected``): the smallest expected time with recourse, EstimateOptions'
    ``utilities``, ties broken by name; ``random``: bypass or
    remove the blocking MO with probability 0.5 each (seeded); ``remove_blocking``: always remove
    the blocking MO (priority removal); ``bypass``: always bypass (priority bypass). ``forced``
    overrides the rule for the decisions it names (``{"0": "bypass"}``: the first decision
    bypasses), so that ``namo-bench calibration`` can execute every option from one state.

    Args:
        name: node name
        context: the mission context
        strategy: one of laplace, expected, random, remove_blocking, bypass
    """

    INPUT_PORTS = {
        "options": PortInformation(dict, required=False, default_value={},
                                   description="option name -> cost Interval [s]"),
        "utilities": PortInformation(dict, required=False, default_value={},
                                     description="option name -> expected time [s] (strategy expected)"),
        "blocking_mo": PortInformation(int, required=True, description="the blocking MO"),
        "forced": PortInformation(dict, required=False, default_value={},
                                  description="decision number (from 0) -> option to take instead "
                                              "(namo-bench calibration)"),
    }
    OUTPUT_PORTS = {"choice": PortInformation(str, required=True,
                                              description="'bypass' or 'remove:<marker id>'")}

    def __init__(self, name: str, context, strategy: str = "laplace", behaviour_class_name=None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        if strategy not in STRATEGIES:
            raise ValueError(f"Decide '{name}': strategy={strategy!r}; known: {list(STRATEGIES)}")
        self.strategy = strategy
        self.decisions = 0  # made by this node so far

    @classmethod
    def required_inputs(cls, attributes: dict[str, str]) -> set[str]:
        """The inputs a node with these XML attributes needs: ``options`` unless its rule
        ignores them (priority bypass and removal)."""
        needed = {"blocking_mo"}
        if attributes.get("strategy", "laplace") in ("laplace", "expected"):
            needed.add("options")
        if attributes.get("strategy") == "expected":
            needed.add("utilities")
        return needed

    def update(self) -> Status:
        """Decide once and record it."""
        options = self.get_input("options")
        if self.strategy in ("laplace", "expected") and not options:
            return self.fail(Failure.NO_WAY, "no options to decide between")
        blocking = self.get_input("blocking_mo")
        with self.ctx.deliberate():
            if self.strategy == "expected":
                utilities = {n: float(u) for n, u in self.get_input("utilities").items() if n in options}
                missing = sorted(set(options) - set(utilities))
                if missing:
                    return self.fail(Failure.BAD_INPUT, f"no expected time for {missing}")
            else:
                utilities = {n: decision.laplace_utility(iv) for n, iv in options.items()}
            if self.strategy == "expected":
                choice = min(sorted(utilities), key=utilities.__getitem__)
            elif self.strategy == "laplace":
                choice = decision.decide(options)
            elif self.strategy == "random":
                choice = BYPASS if self.ctx.rng.random() < 0.5 else removal_option(blocking)
            elif self.strategy == "remove_blocking":
                choice = removal_option(blocking)
            else:
                choice = BYPASS
        forced = self.get_input("forced").get(str(self.decisions))
        self.decisions += 1
        if forced is not None:
            if forced not in options:
                return self.fail(Failure.BAD_INPUT, f"forced option {forced} is not an option here: {sorted(options)}")
            choice = forced
        self._set_output("choice", choice)
        record = {"stamp": self.ctx.clock, "mo": blocking,
                  "options": {n: iv.to_list() for n, iv in options.items()},
                  "utilities": utilities, "choice": choice, "strategy": self.strategy,
                  "forced": forced is not None}
        self.emit("decision", **record)
        self.feedback_message = f"{choice} (" + ", ".join(
            f"{n}: U={u:.1f}" for n, u in utilities.items()) + ")"
        return Status.SUCCESS
