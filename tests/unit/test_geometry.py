"""wrap_angle, the one angle wrap of the executive, its estimators and the robot process."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from namo_bt.geometry import wrap_angle


def test_wrap_angle_hand_values():
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(2 * math.pi + 0.5) == pytest.approx(0.5)
    assert wrap_angle(-2 * math.pi - 0.5) == pytest.approx(-0.5)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi  # (-π, π]
    assert wrap_angle(2 * math.pi) == 0.0 and wrap_angle(-2 * math.pi) == 0.0
    assert isinstance(wrap_angle(1.0), float)
    assert wrap_angle(np.array([3 * math.pi, -3 * math.pi, 0.25])) == pytest.approx([math.pi, math.pi, 0.25])


def _fmod_wrap(a: float) -> float:
    """The executive's former scalar wrap (control.py), kept here as the reference."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_numbers_and_arrays_give_the_same_bits_as_the_former_wraps(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert w == _fmod_wrap(a)  # control.py's
    old = np.mod(np.float64(a) + math.pi, 2.0 * math.pi) - math.pi  # estimators/bypass.py's
    assert float(wrap_angle(np.array([a]))[0]) == w == (math.pi if old == -math.pi else old)
