"""Angles, the one piece of geometry that the executive, its estimators and the robot process
share: pure math on numbers and numpy arrays, importing nothing of the project (so that both
``namo_bt.estimators`` and ``sim`` may import it: the import-linter contracts in pyproject.toml).

Units: radians; REP-103 yaw, counter-clockwise from the map's x axis.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np

Angle = TypeVar("Angle", float, np.ndarray)

TAU = 2.0 * math.pi


def wrap_angle(angle: Angle) -> Angle:
    """``angle`` [rad] wrapped to (-π, π]: a number for a number, an array (elementwise) for a
    numpy array.

    ``%`` is Python's and numpy's floored remainder (``fmod``, plus the divisor when the signs
    differ), the same arithmetic for both, so a number gives the bits its array element would.
    """
    w = (angle + math.pi) % TAU - math.pi  # [-π, π)
    return w + (w == -math.pi) * TAU  # -π is π
