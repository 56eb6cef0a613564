"""Waiting in tests: on a condition with a deadline, never a fixed sleep."""

from __future__ import annotations

import time
from typing import Callable


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.002) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` [s wall] passed; returns its last
    truth value (so ``assert wait_until(...)`` fails with the condition still false)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
