"""The realtime command controller (issue 26, part 4): the base's latest command goes out at a
fixed rate whatever the tree does, a command not renewed within its hold goes out as zero, and a
stop goes out at once."""

from __future__ import annotations

import time

from namo_bt.transport.link import Controller, LinkError


class Puts:
    """Records each command with its wall time; raises LinkError after ``fail_after`` puts."""

    def __init__(self, fail_after: int | None = None):
        self.sent: list[tuple[float, float, float]] = []
        self.fail_after = fail_after

    def __call__(self, v: float, w: float) -> None:
        if self.fail_after is not None and len(self.sent) >= self.fail_after:
            raise LinkError("closed")
        self.sent.append((time.monotonic(), v, w))


def test_the_latest_command_goes_out_at_the_rate_while_the_tree_is_busy():
    puts = Puts()
    c = Controller(puts, period=0.02, hold=1.0)
    try:
        c.set(0.4, 0.1)
        time.sleep(0.4)  # the tree deliberates: it sets nothing
    finally:
        c.close()
    moving = [s for s in puts.sent if s[1:] == (0.4, 0.1)]
    assert len(moving) >= 10, len(moving)  # 20 at 50 Hz; a loaded machine may miss some
    gaps = [b[0] - a[0] for a, b in zip(moving, moving[1:], strict=False)]
    assert max(gaps) < 0.15, max(gaps)


def test_a_command_not_set_again_within_its_hold_goes_out_as_zero():
    puts = Puts()
    c = Controller(puts, period=0.02, hold=0.1)
    try:
        c.set(0.5, 0.0)
        time.sleep(0.4)
    finally:
        c.close()
    t0 = puts.sent[0][0]
    late = [s for s in puts.sent if s[0] - t0 > 0.2]
    assert late and all(s[1:] == (0.0, 0.0) for s in late), late[:3]
    assert any(s[1:] == (0.5, 0.0) for s in puts.sent)


def test_close_ends_the_sending_and_a_closed_session_ends_it_too():
    puts = Puts()
    c = Controller(puts, period=0.01, hold=1.0)
    c.set(0.2, 0.0)
    time.sleep(0.05)
    c.close()
    n = len(puts.sent)
    time.sleep(0.1)
    assert len(puts.sent) == n
    closing = Puts(fail_after=3)
    c = Controller(closing, period=0.01, hold=1.0)
    time.sleep(0.1)
    assert len(closing.sent) == 3 and not c._thread.is_alive()
    c.close()
