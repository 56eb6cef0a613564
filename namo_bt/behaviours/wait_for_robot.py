"""WaitForRobot: succeed once the robot's liveliness token and a first pose are there.

XML::

    <WaitForRobot name="wait_for_robot" timeout="10.0"/>
"""

from __future__ import annotations

import time

from py_trees.common import Status

from namo_bt.behaviours.base import MissionLeaf


class WaitForRobot(MissionLeaf, register=False):
    """Wait for the robot process: liveliness token present and a pose received.

    The robot clock does not run before the robot answers, so this one wait is bounded on the
    wall clock.

    Args:
        name: node name
        context: the mission context
        timeout: how long to wait [s, wall clock]
    """

    INPUT_PORTS = {}
    OUTPUT_PORTS = {}

    def __init__(self, name: str, context, timeout: float = 10.0, behaviour_class_name=None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        self.timeout = float(timeout)

    def initialise(self) -> None:
        """Start the wall-clock bound."""
        self.started = time.perf_counter()

    def update(self) -> Status:
        """Check the link for the token and a pose."""
        sensing = self.ctx.sensing
        if sensing is not None and sensing.alive and sensing.pose is not None:
            self.feedback_message = f"robot up at t={sensing.clock:.2f} s"
            return Status.SUCCESS
        if time.perf_counter() - self.started > self.timeout:
            self.feedback_message = f"no robot after {self.timeout:.0f} s"
            return Status.FAILURE
        self.feedback_message = "waiting for the robot's token and first pose"
        return Status.RUNNING
