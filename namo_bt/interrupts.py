"""Ctrl-C and SIGTERM, delivered where ``namo-mission`` can stop cleanly.

Python runs a signal's handler in the main thread between two bytecodes, wherever that thread
is. An exception raised there can land between a lock's acquire and the block that releases it
(CPython bpo-29988): inside ``queue.Queue.put`` (the bag recorder's queue), a ``logging``
handler's lock or a link's condition. Another thread waiting for that lock then waits for ever,
and with it the process's exit: the mission hung after a signal about once in three full
integration runs (issue 28). So while the tick loop runs (:func:`deferred`), the handler only
records the signal, and the loop raises it between two ticks (:func:`raise_pending`); a tick
is 0.05 s of robot time, an outage's wait at most the link's grace. Outside the loop (start-up,
teardown) the handler raises at once, as before.

Whatever still hangs, the first signal also arms a watchdog (``faulthandler``, a C thread that
takes no Python lock): a process still running :data:`EXIT_WATCHDOG_S` after it prints every
thread's stack to stderr and exits 1.
"""

from __future__ import annotations

import contextlib
import faulthandler
import signal
import sys
from collections.abc import Callable, Iterator

EXIT_WATCHDOG_S = 45.0  # [s wall] after the first signal: the teardown writes its picture and bag well within


class _State:
    """The handlers' state, touched by the main thread only (handlers run there)."""

    def __init__(self) -> None:
        self.raiser: Callable[[int], None] | None = None
        self.depth = 0  # nested deferred() blocks
        self.pending: int | None = None  # the first signal received while deferred
        self.armed = False  # the watchdog


_state = _State()


def install(raiser: Callable[[int], None], signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
    """Handle ``signals``: ``raiser(signum)`` raises the exception that ends the mission, at
    once or, inside :func:`deferred`, at the next :func:`raise_pending`."""
    _state.raiser, _state.depth, _state.pending, _state.armed = raiser, 0, None, False
    for s in signals:
        signal.signal(s, _handle)


def _handle(signum: int, frame: object) -> None:
    if not _state.armed:
        _state.armed = True
        faulthandler.dump_traceback_later(EXIT_WATCHDOG_S, exit=True, file=sys.stderr)
    if _state.depth > 0:
        if _state.pending is None:
            _state.pending = signum
        return
    if _state.raiser is not None:
        _state.raiser(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A block in which a signal is only recorded, for :func:`raise_pending` to raise."""
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1


def raise_pending() -> None:
    """Raise the signal recorded in a :func:`deferred` block, if one was (once)."""
    signum, _state.pending = _state.pending, None
    if signum is not None and _state.raiser is not None:
        _state.raiser(signum)

