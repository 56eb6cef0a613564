"""What the leaves that drive with an MO on the lift share: its footprint and the scan near it.

Not a node: :class:`~namo_bt.behaviours.nudge_for_turn.NudgeForTurn` and
:class:`~namo_bt.behaviours.carry_to_stand.CarryToStand` read the latest scan around the loaded
footprint to measure how close a turn in place swings the MO to what the lidar sees
(:mod:`namo_bt.planning.turn_sweep`).
"""

from __future__ import annotations

import numpy as np

from namo_bt.behaviours.context import MissionContext
from namo_bt.planning.turn_sweep import LoadedFootprint, scan_points

#: a loaded turn in place goes the long way round when the short way swings the MO nearer
#: than this to what the lidar sees and the long way keeps more [m]
TURN_CLEARANCE = 0.05
#: the farthest a nudge drives straight ahead before the first loaded turn [m]; the scan is
#: read this far and 0.5 m beyond the loaded footprint's reach
NUDGE_MAX = 0.6


def footprint(ctx: MissionContext) -> LoadedFootprint:
    """The robot's footprint with the MO on the lift."""
    k = ctx.knowledge
    return LoadedFootprint(k.robot_radius, k.robot.base.carry_offset, 0.5 * k.estimators.mo_size.mu)


def scan_near(ctx: MissionContext, fp: LoadedFootprint) -> np.ndarray | None:
    """The latest scan's returns near the loaded footprint ``fp``, in base_link [m] (None
    without a scan)."""
    scan = ctx.sensing.scan if ctx.sensing is not None else None
    if scan is None:
        return None
    return scan_points(scan.ranges, scan.angle_min, scan.angle_increment, fp.reach + NUDGE_MAX + 0.5)
