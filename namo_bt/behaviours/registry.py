"""The mission leaves by their XML tag, for the tree parser's node registry."""

from __future__ import annotations

import functools

from namo_bt.behaviours.approach_mo import ApproachMO
from namo_bt.behaviours.at_goal import AtGoal
from namo_bt.behaviours.back_out import BackOut
from namo_bt.behaviours.carry_to_stand import CarryToStand
from namo_bt.behaviours.decide import Decide
from namo_bt.behaviours.detect_mos import DetectMOs
from namo_bt.behaviours.estimate_options import EstimateOptions
from namo_bt.behaviours.follow_lattice import FollowLattice
from namo_bt.behaviours.follow_path import FollowPath
from namo_bt.behaviours.is_removal import IsRemoval
from namo_bt.behaviours.lamb_plan import LambPlan
from namo_bt.behaviours.load_mo import LoadMO
from namo_bt.behaviours.mark_bypassed import MarkBypassed
from namo_bt.behaviours.nudge_for_turn import NudgeForTurn
from namo_bt.behaviours.plan_path import PlanPath
from namo_bt.behaviours.plan_removal import PlanRemoval
from namo_bt.behaviours.reveal_truth import RevealTruth
from namo_bt.behaviours.take_stock import TakeStock
from namo_bt.behaviours.unload_mo import UnloadMO

LEAVES = {cls.__name__: cls for cls in (
    PlanPath, FollowPath, DetectMOs, EstimateOptions, Decide, IsRemoval, PlanRemoval, ApproachMO,
    LoadMO, BackOut, TakeStock, NudgeForTurn, CarryToStand, UnloadMO, MarkBypassed, AtGoal, RevealTruth,
    LambPlan, FollowLattice)}


def mission_leaves(context) -> dict:
    """tag -> ``functools.partial(Leaf, context=context)``."""
    return {tag: functools.partial(cls, context=context) for tag, cls in LEAVES.items()}
