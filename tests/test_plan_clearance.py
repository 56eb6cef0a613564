"""The clearance band's pieces are the formulas the module docstring states, computed faster."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.planning.clearance import TAPER, tapered


def dense_tapered(need: np.ndarray, s: np.ndarray, taper: float) -> np.ndarray:
    """The taper as the docstring states it: every pair of samples, weighted by arc length."""
    weight = np.clip(1.0 - np.abs(s[:, None] - s[None, :]) / taper, 0.0, None)
    return (weight * need[None, :]).max(axis=1)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0.001, 0.3), st.floats(0.0, 0.06)), min_size=1, max_size=120),
       st.floats(0.05, 1.0))
def test_tapered_is_the_largest_weighted_need_of_every_pair(steps, taper):
    gaps, need = (np.array(v) for v in zip(*steps, strict=True))
    need[np.arange(len(need)) % 3 == 0] = 0.0  # most samples need no push
    s = np.cumsum(gaps)
    assert np.array_equal(tapered(need, s, taper), dense_tapered(need, s, taper))


def test_a_lone_push_fades_out_over_the_taper():
    s = np.arange(0.0, 2.0, 0.05)
    need = np.zeros_like(s)
    need[20] = 0.06
    push = tapered(need, s, TAPER)
    assert push[20] == 0.06
    assert push[24] == np.float64(0.06) * (1.0 - abs(s[24] - s[20]) / TAPER)
    assert push[11] == 0.0 and push[29] == 0.0  # more than 0.4 m away: no push
