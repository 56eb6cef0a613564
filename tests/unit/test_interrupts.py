"""namo_bt.interrupts: a signal in the tick loop is raised between two ticks, never inside a
lock's critical section (the watchdog that ends a process still hanging after a signal:
tests/integration/test_interrupt.py)."""

import faulthandler
import signal
import threading

import pytest

from namo_bt import interrupts


class Stop(Exception):
    """What the test's raiser raises (namo-mission raises Interrupted)."""


def _raise(signum: int) -> None:
    raise Stop(signum)


@pytest.fixture
def handlers():
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    interrupts.install(_raise)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()  # the watchdog the first signal armed
        for s, h in old.items():
            signal.signal(s, h)


def test_a_signal_outside_the_loop_raises_at_once(handlers):
    with pytest.raises(Stop) as e:
        signal.raise_signal(signal.SIGINT)
    assert e.value.args == (signal.SIGINT,)


def test_a_signal_in_a_deferred_block_is_raised_by_raise_pending_once(handlers):
    with interrupts.deferred():
        signal.raise_signal(signal.SIGTERM)
        signal.raise_signal(signal.SIGINT)  # a second one while deferred: the first is kept
        after = True
    assert after
    with pytest.raises(Stop) as e:
        interrupts.raise_pending()
    assert e.value.args == (signal.SIGTERM,)
    interrupts.raise_pending()  # nothing left: no second raise
    with pytest.raises(Stop):  # and outside the block, at once again
        signal.raise_signal(signal.SIGINT)


def test_a_nested_deferred_block_still_defers_after_the_inner_one_ends(handlers):
    with interrupts.deferred():
        with interrupts.deferred():
            pass
        signal.raise_signal(signal.SIGTERM)
    with pytest.raises(Stop):
        interrupts.raise_pending()


def test_a_lock_taken_and_released_in_a_deferred_block_is_never_left_held(handlers):
    """The hazard of issue 28's hang: a handler's exception between a lock's acquire and its
    release (what ``queue.Queue.put`` can meet) leaves the lock held for ever."""
    lock = threading.Lock()
    with interrupts.deferred():
        lock.acquire()
        signal.raise_signal(signal.SIGTERM)
        lock.release()  # no try/finally on purpose: the window CPython leaves open
    assert not lock.locked()
    with pytest.raises(Stop):
        interrupts.raise_pending()

