"""Lockstep real-time factor and ``sim/step`` round trip of a real ``namo-sim`` process.

``measure(seconds)`` starts ``namo-sim`` (lockstep, warehouse-ABC by default, lidar 10 Hz,
camera 5 Hz as in robot.yaml) on a free loopback port, connects a Zenoh peer, and drives the
robot from the south floor north into the aisles and back while stepping 50 ms at a time
(``cmd/vel`` then ``sim/step``, like an executive ticking at 20 Hz), so MOs are in the camera's
view for much of the run. Returns::

    {"sim_rtf": robot seconds / wall seconds, "step_rtt_ms": {"p50", "p99"},
     "sim_seconds", "wall_seconds", "steps", "camera": {"frames", "skipped", "pixels"}}

Command line: ``python -m sim.bench [--seconds S] [--scenario NAME]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from namo_bt import protocol as P


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def namo_sim_command() -> list[str]:
    exe = Path(sys.executable).with_name("namo-sim")
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-m", "sim.server"]


class SimProcess:
    """A ``namo-sim`` subprocess on a free loopback port (context manager)."""

    def __init__(self, scenario: str = "room", seed: int = 0, clock: str = "lockstep",
                 extra: list[str] | None = None, ready_timeout: float = 30.0, robot: str = P.DEFAULT_ROBOT):
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.robot = robot
        cmd = namo_sim_command() + ["--scenario", scenario, "--seed", str(seed), "--clock", clock,
                                    "--listen", self.endpoint, "--robot", robot] + list(extra or [])
        self.stderr = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: it never fills up
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.stderr, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.ready_line = self._wait_ready(ready_timeout)

    def _wait_ready(self, timeout: float) -> str:
        found: list[str] = []
        done = threading.Event()

        def reader():
            for line in self.proc.stdout:
                if line.startswith("namo-sim ready"):
                    found.append(line.strip())
                    done.set()
            done.set()

        threading.Thread(target=reader, daemon=True).start()
        if not done.wait(timeout) or not found:
            self.close()
            err = self.stderr_text()
            raise RuntimeError(f"namo-sim not ready within {timeout} s: {err[-2000:]}")
        return found[0]

    def stderr_text(self) -> str:
        self.stderr.flush()
        self.stderr.seek(0)
        return self.stderr.read()

    def close(self, timeout: float = 10.0) -> int | None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_client(endpoint: str):
    import zenoh

    cfg = P.zenoh_config(listen=[], connect=[endpoint])
    return zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))


def query(session, key: str, payload: bytes = b"", timeout: float = 30.0) -> dict:
    """One ``get``; returns the decoded JSON reply, raises RuntimeError on no / error reply."""
    for r in session.get(key, payload=payload, timeout=timeout):
        if r.ok is not None:
            return json.loads(r.ok.payload.to_bytes())
        raise RuntimeError(f"error reply on {key}: {r.err.payload.to_bytes()!r}")
    raise RuntimeError(f"no reply on {key}")


def measure(seconds: float = 60.0, scenario: str = "warehouse-ABC", seed: int = 0, dt: float = 0.05) -> dict:
    """Lockstep RTF and step RTT of a real namo-sim driven over Zenoh for ``seconds`` robot time."""
    with SimProcess(scenario, seed) as sim:
        s = open_client(sim.endpoint)
        try:
            diag: list[dict] = []
            sub = s.declare_subscriber(P.key(P.DIAGNOSTICS), lambda smp: diag.append(json.loads(smp.payload.to_bytes())))
            pub = s.declare_publisher(P.key(P.CMD_VEL))
            deadline = time.monotonic() + 10
            while True:  # the first get after connecting may race the route set-up
                try:
                    query(s, P.key(P.SIM_MISSION), timeout=2)
                    break
                except RuntimeError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.1)
            n = int(round(seconds / dt))
            rtt = np.empty(n)
            t0 = time.perf_counter()
            stamp = 0.0
            for i in range(n):
                t = i * dt
                phase = (t % 24.0)
                # drive north 8 s, turn, drive back, turn: MOs come in and out of view
                if phase < 8.0 or 12.0 <= phase < 20.0:
                    v, w = 0.4, 0.05 * math.sin(t)
                else:
                    v, w = 0.0, 0.8
                pub.put(P.encode_cmd_vel(P.CmdVel(i, v, w)))
                a = time.perf_counter()
                stamp = query(s, P.key(P.SIM_STEP), P.encode_step(dt))["stamp"]
                rtt[i] = time.perf_counter() - a
            wall = time.perf_counter() - t0
            query(s, P.key(P.SIM_STEP), P.encode_step(1.0))  # flush a diagnostics publication
            time.sleep(0.2)
            sub.undeclare()
            cam = diag[-1]["camera"] if diag else {}
        finally:
            s.close()
    return {"sim_rtf": stamp / wall, "step_rtt_ms": {"p50": float(np.percentile(rtt, 50) * 1e3),
                                                      "p99": float(np.percentile(rtt, 99) * 1e3)},
            "sim_seconds": stamp, "wall_seconds": wall, "steps": n, "camera": cam}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.bench")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--scenario", default="warehouse-ABC")
    a = ap.parse_args(argv)
    print(json.dumps(measure(a.seconds, a.scenario), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
