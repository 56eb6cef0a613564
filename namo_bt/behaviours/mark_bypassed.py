"""MarkBypassed: record in the world model that the robot goes around an MO.

XML::

    <MarkBypassed name="mark_bypassed" mo="{blocking_mo}"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import MissionLeaf
from namo_bt.knowledge import BYPASSED, SEEN


class MarkBypassed(MissionLeaf, register=False):
    """Mark ``mo`` bypassed (it stays an obstacle, and a later blockage may still choose to
    remove it); always succeeds. The track's state is what the report and the plots say of
    the MO; planning reads only its belief region.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"mo": PortInformation(int, required=False, default_value=-1,
                                         description="marker id of the MO being bypassed (-1: none)")}
    OUTPUT_PORTS = {}

    def update(self) -> Status:
        """Mark a seen MO bypassed."""
        mo = self.get_input("mo")
        track = self.ctx.knowledge.tracks.get(mo)
        if track is not None and track.state == SEEN:
            track.state = BYPASSED
            self.feedback_message = f"MO {mo} bypassed"
        else:
            self.feedback_message = "nothing to mark" if track is None else f"MO {mo} is {track.state}"
        return Status.SUCCESS
