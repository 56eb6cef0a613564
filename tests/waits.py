"""Waiting on a condition with a deadline, instead of sleeping a fixed time and hoping.

A fixed sleep is either too short on a loaded machine (the test fails for nothing) or longer
than needed everywhere else; a wait polls the condition and returns as soon as it holds.
"""

from __future__ import annotations

import time
from typing import Callable


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.01,
               message: str | None = None) -> bool:
    """Poll ``predicate`` every ``interval`` [s] until it is truthy or ``timeout`` [s] passed.

    Returns whether it held (it is tried once more at the deadline). With ``message``, raises
    ``AssertionError`` with that message and the timeout instead of returning False.
    """
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            break
        time.sleep(interval)
    if predicate():
        return True
    if message is not None:
        raise AssertionError(f"{message} (waited {timeout:g} s)")
    return False
