"""The terminal lines of a mission, for ``namo-mission`` and ``namo-watch`` alike.

Every line starts with one clock, the mission time (robot seconds since the mission started;
events carry the robot clock, which with ``--connect`` may have run long before the mission).
Fields without a value are left out, positions are rounded, robot-clock stamps are not repeated.
A decision identical to the one before (same MO, same options, same choice), with only the
blockage that caused it in between, is counted instead of printed; the count and the reason
(``no way to the goal: waiting for one, 59 times``) follow once something else happens.
:func:`repeats` and :class:`DecisionRun` are the one collapse of repeated decisions: the
console's and ``trajectory.png``'s (:mod:`namo_bt.observe.plots`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

#: events shown with their fields; the others (plans, estimates, legs) are in events.jsonl
SHOWN = ("mo_seen", "blockage", "load", "unload", "stock", "replan", "link_down", "link_up", "mission_start",
         "mission_end")
#: fields never shown: the kind and node, and robot-clock stamps (the line has the mission time)
HIDDEN = ("t", "event", "node", "stamp")
#: [s] of mission time after which an unchanged running leaf is said again
HEARTBEAT = 30.0


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.2f}" if math.isfinite(v) else str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _interval(iv) -> str:
    return f"[{_fmt(float(iv[0]))}, {_fmt(float(iv[1]))}]"


def _number(v: Any) -> float:
    return float(v)  # "inf" as JSON writes it, or a number


def describe_decision(e: dict) -> str:
    """``decision at MO 7: bypass [31.08, 128.18] U=79.63, remove:2 [...] U=... -> bypass``."""
    options = ", ".join(f"{n} {_interval(iv)} U={_fmt(_number(e['utilities'][n]))}"
                        for n, iv in e["options"].items())
    if not options:  # a strategy without a cost model (priority bypass, priority removal)
        options = f"no intervals ({e.get('strategy') or 'no'} strategy)"
    forced = " (forced)" if e.get("forced") else ""
    return f"decision at MO {e['mo']}: {options} -> {e['choice']}{forced}"


def describe_event(e: dict) -> str | None:
    """The text of an event's line (without the time), or None for events not shown."""
    kind = e["event"]
    if kind == "decision":
        return describe_decision(e)
    if kind not in SHOWN:
        return None
    rest = ", ".join(f"{k}={_fmt(v)}" for k, v in e.items()
                     if k not in HIDDEN and v is not None and v != "" and v != [])
    return f"{kind}: {rest}" if rest else kind


def repeated_reason(no_way: bool, mo: Any) -> str:
    """Why a decision was taken again and again: no way to the goal (a plan failed, or every
    option cost infinity), else the same MO blocking the way taken."""
    return "no way to the goal: waiting for one" if no_way else f"MO {mo} blocked the way again"


def _no_way(e: dict) -> bool:
    """Every option of the decision costs infinity: there is no way to the goal."""
    costs = [_number(iv[0]) for iv in e["options"].values()]
    return bool(costs) and all(math.isinf(c) for c in costs)


def repeats(previous: dict, decision: dict) -> bool:
    """``decision`` repeats ``previous``: it says the same (:func:`describe_decision`), the same
    MO, options, intervals, utilities and choice. Decisions are events or the report's records."""
    return describe_decision(decision) == describe_decision(previous)


@dataclass
class DecisionRun:
    """Decisions in a row, each repeating the one before (:func:`repeats`): said, or drawn, once
    with the count and why they were taken again (:meth:`reason`).

    Args:
        index: the first decision's number in the mission, from 0
        decisions: the run's decisions, in order (events or the report's records)
        no_way: a plan failed after one of them, or every option of one was infinite
        place: where the first was taken (x, y) [m], for a picture (None: not needed)
    """

    index: int
    decisions: list[dict]
    no_way: bool = False
    place: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        self.no_way = self.no_way or any(_no_way(d) for d in self.decisions)

    @property
    def count(self) -> int:
        return len(self.decisions)

    @property
    def mo(self) -> Any:
        return self.decisions[0].get("mo")

    @property
    def choice(self) -> str:
        return str(self.decisions[0].get("choice"))

    def takes(self, decision: dict) -> bool:
        """``decision`` repeats the run's last one."""
        return repeats(self.decisions[-1], decision)

    def add(self, decision: dict) -> None:
        """One more decision of the run (it :meth:`takes` it)."""
        self.decisions.append(decision)
        self.no_way = self.no_way or _no_way(decision)

    def reason(self) -> str:
        """Why the decision was taken again and again (:func:`repeated_reason`)."""
        return repeated_reason(self.no_way, self.mo)


class Console:
    """The mission's terminal lines, on mission time, identical decisions collapsed.

    Args:
        write: prints one line
    """

    def __init__(self, write: Callable[[str], None]):
        self.write = write
        self.origin: float | None = None  # robot clock at the mission start [s]
        self._waiting: list[dict] = []  # events before the origin is known (a watcher joining late)
        self._repeat: DecisionRun | None = None  # the last decision said, and its repeats
        self._held: list[tuple[float, str]] = []  # lines since the run's last repeat
        self._running = ("", -math.inf)  # the last running leaf said, and when

    def start(self, origin: float) -> None:
        """The mission started at robot time ``origin`` [s]; events held until now are said."""
        self.origin = origin
        waiting, self._waiting = self._waiting, []
        for e in waiting:
            self.event(e)

    def _line(self, t: float, text: str) -> None:
        assert self.origin is not None
        self.write(f"[t={t - self.origin:7.2f} s] {text}")

    def event(self, e: dict) -> None:
        """Say one event (as in ``events.jsonl``: ``t`` on the robot clock)."""
        if e.get("event") == "mission_start":
            self.start(float(e["t"]))
        if self.origin is None:
            self._waiting.append(e)
            return
        t, kind = float(e["t"]), e["event"]
        repeat = self._repeat
        if kind == "plan" and repeat is not None and not e.get("ok"):
            repeat.no_way = True
        text = describe_event(e)
        if text is None:
            return
        if kind == "decision":
            self._decision(t, e, text)
        elif repeat is not None and kind == "blockage" and e.get("mo") == repeat.mo:
            if repeat.count > 1:
                self._held.append((t, text))  # the cause of the next repeat, most likely
            else:
                self._line(t, text)
        else:
            self.flush()
            self._line(t, text)
            if kind == "mission_end":
                self.origin = None  # a watcher's next mission has its own start

    def _decision(self, t: float, e: dict, text: str) -> None:
        repeat = self._repeat
        if repeat is not None and repeat.takes(e):
            repeat.add(e)
            self._held.clear()
            return
        self.flush()
        self._line(t, text)
        self._repeat = DecisionRun(0, [e])

    def running(self, stamp: float, leaf: str) -> None:
        """Say the running leaf at robot time ``stamp`` [s]: when it changed, or after
        :data:`HEARTBEAT` seconds of the same."""
        if self.origin is None:
            return
        last, when = self._running
        if leaf == last and stamp - when < HEARTBEAT:
            return
        self._running = (leaf, stamp)
        self._line(stamp, f"running: {leaf or '(nothing)'}")

    def flush(self) -> None:
        """End a run of identical decisions: say how many and why, then the lines held."""
        repeat, self._repeat = self._repeat, None
        held, self._held = self._held, []
        if repeat is None:
            return
        if repeat.count > 1:
            first, last = float(repeat.decisions[0]["t"]), float(repeat.decisions[-1]["t"])
            self._line(last, f"decision at MO {repeat.mo} -> {repeat.choice} repeated "
                       f"({repeat.reason()}, {repeat.count} times since "
                       f"t={first - (self.origin or 0.0):.2f} s)")
        for t, text in held:
            self._line(t, text)
