"""FollowPath: drive along the planned path to its end (pure pursuit, robot limits).

XML::

    <FollowPath name="follow_path" path="{path}"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import DriveLeaf


class FollowPath(DriveLeaf, register=False):
    """Follow ``path``; succeed at its end, fail when stuck.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"path": PortInformation(object, required=True,
                                           description="planning.paths.Path to follow")}
    OUTPUT_PORTS = {}

    def initialise(self) -> None:
        """Start following the path on the blackboard (its collision-free polyline)."""
        self.start_drive(self.get_input("path").vertices)

    def update(self) -> Status:
        """Send the follower's command (none on stale sensing); report progress."""
        if self.stale_sensing():
            return Status.RUNNING
        cmd = self.drive()
        if cmd is None:
            return self.fail(Failure.STUCK, "stuck: no progress")
        if cmd.arrived:
            self.feedback_message = "reached the end of the path"
            return Status.SUCCESS
        self.feedback_message = f"{cmd.remaining:.1f} m to go"
        return Status.RUNNING
