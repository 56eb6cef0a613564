"""How fast the executive notices a lost robot process, for ``namo-bench perf`` (section ``faults``).

A room mission runs against its own ``namo-sim`` (lockstep, 1 s Zenoh lease); once the tree has
planned its path the robot process is killed (SIGKILL) or hung (SIGSTOP). Measured on the wall
clock from the signal: ``notice`` until ``report.json`` exists (the executive noticed and wrote
its report), ``exit`` until ``namo-mission`` exited (after its picture, the session close and
the interpreter's teardown). The tests (``tests/test_faults.py``) check the notice against the
lease only, so that they pass on a loaded machine; the tight figures are the targets here
(``TARGETS_MS`` in :mod:`namo_bt.bench.perf`): the executive gone within 3 s of a kill and
within 4 s of a hang.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

LEASE_MS = 1000  # the robot's Zenoh lease: a hung robot process is noticed after about this
_SIGNALS = {"kill": signal.SIGKILL, "hang": signal.SIGSTOP}


def _wait(predicate, timeout: float, interval: float) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(interval)
    return True


def lose_robot_once(kind: str, seed: int = 1, timeout: float = 60.0) -> tuple[float, float]:
    """One room mission whose robot process is killed (``kind="kill"``) or hung (``"hang"``)
    once the path is planned; returns (notice, exit) [s] after the signal. Raises
    ``RuntimeError`` when the mission does not start or does not end with exit code 3."""
    from namo_bt.robot_process import start_robot_process

    mission_exe = str(Path(sys.executable).with_name("namo-mission"))
    with tempfile.TemporaryDirectory(prefix="namo-faults-") as tmp:
        run = Path(tmp) / "run"
        events, report = run / "events.jsonl", run / "report.json"
        with start_robot_process("room", seed=seed, lease_ms=LEASE_MS, log_dir=tmp) as robot:
            mission = subprocess.Popen(
                [mission_exe, "--scenario", "room", "--seed", str(seed), "--connect", robot.endpoint,
                 "--out", str(run), "--quiet", "--fresh"],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            try:
                planned = _wait(lambda: (events.exists() and '"event": "plan"' in events.read_text())
                                or mission.poll() is not None, timeout, 0.01)
                if not planned or mission.poll() is not None:
                    raise RuntimeError(f"the mission did not start: {mission.communicate()[1][-2000:]}")
                sent = time.monotonic()
                os.kill(robot.pid, _SIGNALS[kind])
                _wait(lambda: report.exists() or mission.poll() is not None, timeout, 0.002)
                notice = time.monotonic() - sent
                try:
                    mission.wait(timeout)
                except subprocess.TimeoutExpired:
                    raise RuntimeError(f"namo-mission still running {timeout:.0f} s after the {kind}") from None
                exited = time.monotonic() - sent
            finally:
                if kind == "hang":
                    os.kill(robot.pid, signal.SIGCONT)
                mission.kill()
                mission.wait()
        if mission.returncode != 3:
            raise RuntimeError(f"namo-mission exited {mission.returncode} after the {kind}, not 3: "
                               f"{mission.stderr.read()[-2000:] if mission.stderr else ''}")
    return notice, exited


def _stats(seconds: list[float]) -> dict:
    ms = np.asarray(seconds) * 1e3
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
            "min": float(ms.min()), "n": len(ms)}


def robot_lost_times(trials: int = 3, seed: int = 1) -> dict:
    """``{kill_notice_ms, kill_exit_ms, hang_notice_ms, hang_exit_ms, lease_ms}``, each timing
    ``{p50, p99, min, n}`` [ms] over ``trials`` missions."""
    out: dict = {"lease_ms": LEASE_MS}
    for kind in _SIGNALS:
        times = [lose_robot_once(kind, seed) for _ in range(trials)]
        out[f"{kind}_notice_ms"] = _stats([t[0] for t in times])
        out[f"{kind}_exit_ms"] = _stats([t[1] for t in times])
    return out
