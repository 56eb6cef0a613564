"""The options at one blockage, priced as the strategy's criterion asks.

The paper's intervals (:func:`namo_bt.pricing.costs.paper_options`, eqs. 1-13) for every
criterion; for NAMOUnc-E (``criterion: expected``) the expected time with recourse on top
(:func:`namo_bt.pricing.recourse_costs.price_with_recourse`).
"""

from __future__ import annotations

from namo_bt.knowledge import Knowledge
from namo_bt.pricing.costs import CostSettings, OptionEstimate, paper_options
from namo_bt.pricing.recourse_costs import price_with_recourse


def estimate_options(k: Knowledge, pose: tuple[float, float, float], goal: tuple[float, float],
                     blocking_id: int | None, s: CostSettings) -> dict[str, OptionEstimate]:
    """Every option at this blockage, by name, with its interval [s] (and its expected time
    with recourse [s] under the expected criterion)."""
    options = paper_options(k, pose, goal, blocking_id, s)
    if s.criterion == "expected":
        price_with_recourse(k, options, s)
    return options
