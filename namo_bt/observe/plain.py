"""Plain JSON of what a mission records: :func:`jsonable`, for the run directory's files
(:mod:`~namo_bt.observe.recording`, :mod:`~namo_bt.observe.tree_html`) and Groot2's
blackboard (:mod:`~namo_bt.observe.groot2`). It imports nothing of the project, so that all of
them may use it without importing each other.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def jsonable(x: Any) -> Any:
    """Plain JSON: arrays to lists, inf as the string "inf" (strict JSON has no infinity)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(x, np.integer):
        return int(x)
    if hasattr(x, "to_list"):
        return jsonable(x.to_list())
    return x
