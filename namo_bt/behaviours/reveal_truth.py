"""RevealTruth: the informed reference's clairvoyance, as a step of its tree.

XML::

    <RevealTruth name="reveal_truth"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.knowledge import MoTrack

ORACLE_COUNTS = 1e4  # Beta counts that pin the success rate to its true value
TRUE_POSE_VARIANCE = 1e-6  # [m^2] a point belief


class RevealTruth(MissionLeaf, register=False):
    """Give the world model every MO's true pose and success rate and the whole map explored.

    Only the informed tree has this node, right after its first plan: that plan is made as if no
    MO were there (none is known yet), so the tree drives into every blockage on the way and
    decides there with the truth. With near-point intervals, NAMOUnc's decision then takes the
    minimum expected-time way: the reference no executive with partial knowledge beats on
    expectation. The truth is the scenario's draw (``context.truth``); a mission without it
    fails here.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def update(self) -> Status:
        """Reveal once."""
        truth = self.ctx.truth
        if truth is None:
            return self.fail(Failure.BAD_INPUT, "no ground truth given to this mission (informed only)")
        k = self.ctx.knowledge
        for mo in truth:
            p = min(max(mo.success_rate, 1e-3), 1 - 1e-3)
            k.tracks[mo.marker_id] = MoTrack(mo.marker_id, np.array([mo.x, mo.y]),
                                             np.eye(2) * TRUE_POSE_VARIANCE,
                                             SuccessBelief(p * ORACLE_COUNTS, (1 - p) * ORACLE_COUNTS),
                                             last_seen=self.ctx.clock)
        k.explored.explored[:] = True
        self.emit("informed", mos=[m.marker_id for m in truth])
        self.feedback_message = f"{len(truth)} MOs revealed"
        return Status.SUCCESS
