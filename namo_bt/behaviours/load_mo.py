"""LoadMO: one load attempt on an MO; the Beta belief of its success rate is updated after it.

XML::

    <LoadMO name="load" target="{target_mo}" timeout="30.0"/>
"""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import TIMEOUT, ActionLeaf
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.knowledge import CARRIED


class LoadMO(ActionLeaf, register=False):
    """Send ``load {marker_id}``; succeed when the MO is lifted.

    Every finished attempt updates the MO's ``SuccessBelief`` (Beta(α+1, β) or Beta(α, β+1)),
    except a refusal (out of reach, nothing there): that was no attempt at loading; and except
    a timeout: an action that never reports is a hung manipulator (or a lost link), which says
    nothing about how well this MO loads, so it fails the attempt but is not learned from
    (the ``load`` event's ``learned`` says which).

    Args:
        name: node name
        context: the mission context
        timeout: robot time after which an attempt that never reports fails [s]
    """

    ACTION = "load"
    FAILED = Failure.LOAD_FAILED
    INPUT_PORTS = {"target": PortInformation(int, required=True, description="MO to load")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def send(self):
        """Send the load goal."""
        self.track = self.ctx.knowledge.tracks[self.get_input("target")]
        return self.ctx.link.load(self.track.marker_id)

    def finished(self, ok: bool, reason: str) -> Status:
        """Record the attempt and its outcome."""
        attempted = not self.refused and reason != "canceled"
        learned = attempted and reason != TIMEOUT
        if learned:
            store = self.ctx.knowledge.store
            if store is not None:  # persisted first: a killed executive loses no attempt
                alpha, beta = store.record(self.track.marker_id, ok, self.ctx.knowledge.prior)
                self.track.belief = SuccessBelief(alpha, beta)
            else:
                self.track.belief = self.track.belief.update(ok)
        if attempted:
            self.track.attempts += 1
        if ok:
            self.track.state = CARRIED
            self.track.moved(self.ctx.clock)
        self.emit("load", mo=self.track.marker_id, success=ok, reason=reason, attempted=attempted,
                  learned=learned, alpha=self.track.belief.alpha, beta=self.track.belief.beta, stamp=self.ctx.clock)
        status = Status.SUCCESS if ok else Status.FAILURE
        return self.end_leg("load", status, None, predicted=self.ctx.robot.base.load_duration,
                            mo=self.track.marker_id)
