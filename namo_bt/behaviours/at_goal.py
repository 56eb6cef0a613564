"""AtGoal: succeed when the robot is within the goal tolerance.

XML::

    <AtGoal name="goal_reached"/>
"""

from __future__ import annotations

import math

from py_trees.common import Status

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf


class AtGoal(MissionLeaf, register=False):
    """Condition: the pose estimate is within the goal tolerance.

    Args:
        name: node name
        context: the mission context
    """

    BT_KIND = "Condition"
    INPUT_PORTS = {}
    OUTPUT_PORTS = {}

    def update(self) -> Status:
        """Compare the pose with the goal."""
        p, g = self.ctx.pose, self.ctx.goal
        d = math.hypot(p.x - g[0], p.y - g[1])
        if d <= self.ctx.goal_tolerance:
            self.feedback_message = f"at the goal ({d:.2f} m)"
            return Status.SUCCESS
        return self.fail(Failure.NOT_AT_GOAL, f"{d:.2f} m from the goal")
