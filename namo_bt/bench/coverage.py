"""Belief coverage: whether an MO's 95% belief region at a blockage held its true centre.

Read from a run's ``events.jsonl`` and ``report.json`` (the truth at the start), for the
experiments' rows (``beliefs_checked``, ``beliefs_held``) and the calibration's summary.
"""

from __future__ import annotations

import numpy as np


def _estimate_holds(estimate: dict, truth: dict, confidence: float) -> bool | None:
    from namo_bt.estimators.observation import belief_ellipse

    if estimate["mo"] not in truth:
        return None
    belief = estimate["beliefs"].get(str(estimate["mo"])) or estimate["beliefs"].get(estimate["mo"])
    if belief is None:
        return None
    ellipse = belief_ellipse(np.array(belief["mean"]), np.array(belief["cov"]), confidence)
    true_xy = np.array([[truth[estimate["mo"]]["x"], truth[estimate["mo"]]["y"]]])
    return bool(ellipse.contains(true_xy)[0])


def belief_holds_truth(events: list[dict], report: dict, confidence: float = 0.95) -> bool | None:
    """Whether the blocking MO's belief region at the first decision holds its true centre."""
    estimate = next((e for e in events if e["event"] == "estimate"), None)
    truth = {m["marker_id"]: m for m in report.get("true_mos_at_start") or []}
    return None if estimate is None else _estimate_holds(estimate, truth, confidence)


def beliefs_at_decisions(events: list[dict], report: dict, confidence: float = 0.95) -> tuple[int, int]:
    """``(checked, held)``: of the estimates at a blockage whose MO had not been moved yet, how
    many had the blocking MO's 95% region hold its true centre (the truth at the start)."""
    truth = {m["marker_id"]: m for m in report.get("true_mos_at_start") or []}
    checked = held = 0
    moved: set = set()
    for e in events:
        if e["event"] == "load" and e.get("success"):
            moved.add(e.get("mo"))
        elif e["event"] == "estimate" and e.get("mo") not in moved:
            holds = _estimate_holds(e, truth, confidence)
            if holds is not None:
                checked += 1
                held += int(holds)
    return checked, held
