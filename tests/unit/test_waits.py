"""tests/waits.py: a wait returns as soon as its condition holds, and gives up at its deadline."""

from __future__ import annotations

import time

import pytest
from waits import wait_until


def test_returns_at_once_when_the_condition_holds():
    t0 = time.monotonic()
    assert wait_until(lambda: True, 10.0)
    assert time.monotonic() - t0 < 1.0


def test_polls_until_the_condition_holds():
    calls = []
    assert wait_until(lambda: calls.append(1) or len(calls) >= 3, 10.0, interval=0.001)
    assert len(calls) == 3


def test_gives_up_at_the_deadline_or_raises_with_the_message():
    t0 = time.monotonic()
    assert not wait_until(lambda: False, 0.05)
    assert 0.05 <= time.monotonic() - t0 < 5.0
    with pytest.raises(AssertionError, match=r"never happened \(waited 0.02 s\)"):
        wait_until(lambda: False, 0.02, message="never happened")
