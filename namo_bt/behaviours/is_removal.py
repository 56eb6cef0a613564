"""IsRemoval: succeed when the choice is to remove an MO, and name it.

XML::

    <IsRemoval name="removal_chosen" choice="{choice}" target="{target_mo}"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.pricing.costs import option_target


class IsRemoval(MissionLeaf, register=False):
    """Condition on the decision: ``remove:<id>`` succeeds and writes ``target``.

    Args:
        name: node name
        context: the mission context
    """

    BT_KIND = "Condition"
    INPUT_PORTS = {"choice": PortInformation(str, required=True, description="the decision")}
    OUTPUT_PORTS = {"target": PortInformation(int, required=False, default_value=-1,
                                              description="marker id of the MO to remove")}

    def update(self) -> Status:
        """Read the choice."""
        choice = self.get_input("choice")
        target = option_target(choice)
        if target is None or target not in self.ctx.knowledge.tracks:
            return self.fail(Failure.NOT_CHOSEN, f"choice is {choice}")
        self._set_output("target", target)
        self.feedback_message = f"remove MO {target}"
        return Status.SUCCESS
