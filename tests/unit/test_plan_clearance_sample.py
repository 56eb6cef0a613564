"""The band's samples: a station every ``step`` [m] along the path from its start and one at
its end, rising (the taper looks neighbours up by arc length), each on the polyline at its arc
length; also when a station falls exactly onto the end."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.planning.clearance import _sample


def _on_polyline(vertices: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The points at arc lengths ``s`` [m], walked segment by segment."""
    out = []
    for t in s:
        for k in range(len(vertices) - 1):
            a, b = vertices[k], vertices[k + 1]
            seg = float(np.hypot(*(b - a)))
            if t <= seg or k == len(vertices) - 2:
                out.append(a + (b - a) * (min(t, seg) / seg if seg > 0 else 0.0))
                break
            t -= seg
    return np.array(out)


def _check(vertices: np.ndarray, step: float) -> None:
    pts, s = _sample(vertices, step)
    length = float(np.hypot(*np.diff(vertices, axis=0).T).sum())
    assert s[0] == 0.0 and (np.diff(s) > 0.0).all(), f"the stations do not rise: {s}"
    assert s[-1] == pytest.approx(length, abs=1e-9)  # the end, once
    k = np.arange(len(s) - 1)
    assert np.allclose(s[:-1], k * step, rtol=0.0, atol=1e-9)  # every step from the start
    assert length - s[-2] <= step + 1e-9 if len(s) > 1 else length == 0.0
    assert np.allclose(pts, _on_polyline(vertices, s), atol=1e-9)
    assert np.allclose(pts[-1], vertices[-1], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)), min_size=2, max_size=8),
       st.sampled_from([0.01, 0.03, 0.05, 0.1, 0.2]))
def test_a_station_every_step_and_the_end_each_on_the_path(vertices, step):
    _check(np.array(vertices), step)


@pytest.mark.parametrize("vertices", [
    [[0.0, 0.0], [0.27, 0.0]],
    [[0.0, 0.0], [0.1, 0.0], [0.27, 0.0]],  # two segments: the first vertex is no station
    [[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.17, 0.1]],
], ids=["one segment", "two segments", "three segments"])
def test_a_station_landing_exactly_on_the_end_is_the_end_once(vertices):
    # np.arange(0, 0.27, 0.03)'s last value is 0.27 itself (9 x 0.03 rounds to 0.27, 0.27 / 0.03
    # to more than 9)
    v = np.array(vertices)
    assert np.cumsum(np.hypot(*np.diff(v, axis=0).T))[-1] == 0.27
    assert np.arange(0.0, 0.27, 0.03)[-1] == 0.27
    _check(v, 0.03)
    assert len(_sample(v, 0.03)[1]) == 10


def test_a_path_of_no_length_is_one_sample():
    pts, s = _sample(np.array([[1.0, 2.0], [1.0, 2.0]]), 0.05)
    assert s.tolist() == [0.0] and pts.tolist() == [[1.0, 2.0]]
