"""The terminal lines of namo-mission and namo-watch: one clock, no empty fields, repeated
decisions collapsed with their reason."""

from __future__ import annotations

from namo_bt.observe.console import Console


def _console():
    lines: list[str] = []
    return Console(lines.append), lines


START = 100.0  # robot clock at the mission start: a robot process that ran before (--connect)


def _decision(t: float, mo: int = 7, options=None, choice: str = "bypass") -> dict:
    options = options or {}
    return {"t": t, "event": "decision", "stamp": t, "mo": mo, "options": options,
            "utilities": {n: iv[0] for n, iv in options.items()}, "choice": choice,
            "strategy": "bypass", "forced": False}


def test_every_line_is_on_mission_time_without_robot_stamps_or_empty_fields():
    c, lines = _console()
    c.event({"t": START, "event": "mission_start", "scenario": "room", "start": [1.03809, 1.2325, 1.49]})
    c.event({"t": START + 0.1, "event": "mo_seen", "mo": 7, "x": 2.577, "y": 3.535, "stamp": START + 0.1})
    c.event({"t": START + 20.6, "event": "load", "mo": 7, "success": True, "reason": "", "stamp": START + 20.6})
    c.running(START + 25.0, "unload")
    assert lines == ["[t=   0.00 s] mission_start: scenario=room, start=[1.04, 1.23, 1.49]",
                     "[t=   0.10 s] mo_seen: mo=7, x=2.58, y=3.54",
                     "[t=  20.60 s] load: mo=7, success=True",
                     "[t=  25.00 s] running: unload"]


def test_events_before_the_start_wait_for_the_mission_clock():
    c, lines = _console()  # a watcher that joined late: the clock comes with the first snapshot
    c.event({"t": START + 5.0, "event": "blockage", "mo": 3, "stamp": START + 5.0})
    assert lines == []
    c.start(START)
    assert lines == ["[t=   5.00 s] blockage: mo=3"]


def test_identical_decisions_are_collapsed_with_the_reason_and_the_count():
    c, lines = _console()
    c.event({"t": START, "event": "mission_start", "scenario": "room"})
    for i in range(59):
        t = START + 1.2 + 5.1 * i
        c.event({"t": t, "event": "blockage", "mo": 7, "stamp": t})
        c.event(_decision(t))
        c.event({"t": t, "event": "plan", "ok": False, "bypass": 7})
        c.running(t + 3.0, "wait_before_replanning")
    c.event({"t": START + 300.0, "event": "mission_end", "success": False, "reason": "time limit"})
    decisions = [line for line in lines if "decision" in line]
    assert decisions == [
        "[t=   1.20 s] decision at MO 7: no intervals (bypass strategy) -> bypass",
        "[t= 297.00 s] decision at MO 7 -> bypass repeated (no way to the goal: waiting for one, "
        "59 times since t=1.20 s)"]
    assert sum("blockage" in line for line in lines) == 2  # the first two; the rest are the repeats'
    assert lines[-1] == "[t= 300.00 s] mission_end: success=False, reason=time limit"
    # the running leaf is said when it changes and every 30 s, not at every progress tick
    assert 5 <= sum("running:" in line for line in lines) <= 12


def test_a_different_decision_ends_the_run_and_is_said_in_full():
    c, lines = _console()
    c.event({"t": START, "event": "mission_start", "scenario": "room"})
    for t in (1.0, 6.0, 11.0):
        c.event({"t": START + t, "event": "blockage", "mo": 7, "stamp": START + t})
        c.event(_decision(START + t, options={"bypass": [30.0, 40.0]}))
    c.event({"t": START + 16.0, "event": "blockage", "mo": 7, "stamp": START + 16.0})
    c.event(_decision(START + 16.0, options={"bypass": [30.0, 40.0], "remove:7": [10.0, 20.0]},
                      choice="remove:7"))
    assert lines[1:] == [
        "[t=   1.00 s] blockage: mo=7",
        "[t=   1.00 s] decision at MO 7: bypass [30.00, 40.00] U=30.00 -> bypass",
        "[t=   6.00 s] blockage: mo=7",
        "[t=  11.00 s] decision at MO 7 -> bypass repeated (MO 7 blocked the way again, 3 times "
        "since t=1.00 s)",
        "[t=  16.00 s] blockage: mo=7",
        "[t=  16.00 s] decision at MO 7: bypass [30.00, 40.00] U=30.00, remove:7 [10.00, 20.00] "
        "U=10.00 -> remove:7"]
