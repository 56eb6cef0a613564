"""``namo-bench perf --sections control``: how regularly a realtime robot gets its commands.

A realtime mission (room, NAMOUnc, the robot at ``rtf`` 1) runs while a Zenoh subscriber of
its own, beside the executive, records when each ``cmd/vel`` and each mission event arrives
(wall clock). The gaps between consecutive commands are reported over the whole mission and
inside the decision windows: from a ``blockage`` event to the ``decision`` event that follows
it, while the tree deliberates. Twice: with the executive's controller
(:class:`namo_bt.transport.link.Controller`, ``command_rate`` 20 Hz) and without it (the tree
sends as it ticks, the behaviour before issue 26).

Returns ``{"control": {"controller": {...}, "tree": {...}}}``, each with ``interval_ms``
(p50, p99, max over the mission), ``decision_interval_ms`` (the same inside the decision
windows), ``commands`` and ``decisions``.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

SCENARIO, STRATEGY, SEED = "room", "namounc", 1


def _stats(gaps: list[float]) -> dict:
    if not gaps:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    a = np.asarray(gaps) * 1000.0
    return {"p50": round(float(np.percentile(a, 50)), 2), "p99": round(float(np.percentile(a, 99)), 2),
            "max": round(float(a.max()), 2), "n": len(gaps)}


def command_gaps(command_rate: float, seed: int = SEED, rtf: float = 1.0) -> dict:
    """One realtime mission with ``command_rate`` [Hz] (0: the tree sends); its command gaps."""
    import zenoh

    from namo_bt.mission import MissionOptions, run_mission
    from namo_bt.robot_process import start_robot_process
    from namo_bt.transport import protocol as P

    cmds: list[float] = []
    events: list[tuple[float, str]] = []
    lock = threading.Lock()

    def on_cmd(sample) -> None:
        with lock:
            cmds.append(time.monotonic())

    def on_event(sample) -> None:
        try:
            kind = json.loads(sample.payload.to_bytes()).get("event", "")
        except ValueError:
            return
        with lock:
            events.append((time.monotonic(), kind))

    with tempfile.TemporaryDirectory(prefix="namo-perf-control-") as tmp, \
            start_robot_process(SCENARIO, seed, clock="realtime", rtf=rtf, log_dir=tmp) as robot:
        cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
        session = zenoh.open(P.zenoh_session_config(cfg, None))
        try:
            subs = [session.declare_subscriber(P.key(P.CMD_VEL, P.DEFAULT_ROBOT), on_cmd),
                    session.declare_subscriber(P.key(P.MISSION_EVENTS, P.DEFAULT_ROBOT), on_event)]
            report = run_mission(MissionOptions(scenario=SCENARIO, strategy=STRATEGY, seed=seed,
                                                out=Path(tmp) / "run", connect=robot.endpoint,
                                                clock="realtime", rtf=rtf, quiet=True,
                                                command_rate=command_rate)).report
            time.sleep(0.2)  # the last puts in flight
            for sub in subs:
                sub.undeclare()
        finally:
            session.close()
    with lock:
        t = np.asarray(cmds)
        windows, start = [], None
        for at, kind in events:
            if kind == "blockage":
                start = at
            elif kind == "decision" and start is not None:
                windows.append((start, at))
                start = None
    gaps = np.diff(t).tolist() if len(t) > 1 else []
    inside = [b - a for a, b in zip(t[:-1], t[1:], strict=True) if any(lo <= b and a <= hi for lo, hi in windows)]
    return {"interval_ms": _stats(gaps), "decision_interval_ms": _stats(inside), "commands": int(len(t)),
            "decisions": len(windows), "success": bool(report["success"]),
            "mission_time_s": report["mission_time"]}


def control_intervals(trials: int | None = None, seed: int = 0) -> dict:
    """The section: the mission with the controller and without it."""
    return {"control": {"controller": command_gaps(20.0, seed=SEED + seed),
                        "tree": command_gaps(0.0, seed=SEED + seed)}}
