"""Lockstep real-time factor and ``sim/step`` round trip of a real ``namo-sim`` process.

``measure(seconds)`` starts ``namo-sim`` (lockstep, warehouse-ABC by default, lidar 10 Hz,
camera 5 Hz as in robot.yaml) with :func:`namo_bt.robot_process.start_robot_process`, connects
a Zenoh peer, and drives the robot from the south floor north into the aisles and back while
stepping 50 ms at a time (``cmd/vel`` then ``sim/step``, like an executive ticking at 20 Hz),
so MOs are in the camera's view for much of the run. The round trip is that of the bare query
(no wait for the sensing, unlike :meth:`namo_bt.transport.link.RobotLink.step`). Returns::

    {"sim_rtf": robot seconds / wall seconds, "step_rtt_ms": {"p50", "p99"},
     "sim_seconds", "wall_seconds", "steps", "camera": {"frames", "skipped", "pixels"}}

Command line: ``python -m namo_bt.bench.perf_sim [--seconds S] [--scenario NAME]``
(``namo-bench perf`` runs it as its ``sim`` section).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np
import zenoh

from namo_bt.transport import protocol as P
from namo_bt.robot_process import start_robot_process


class QueryError(RuntimeError):
    """A query that got no reply or an error reply."""


def open_client(endpoint: str) -> zenoh.Session:
    """A Zenoh peer that connects to ``endpoint`` and listens nowhere."""
    cfg = P.zenoh_config(listen=[], connect=[endpoint])
    return zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))


def query(session: Any, key: str, payload: bytes = b"", timeout: float = 30.0,
          sign_key: bytes | None = None) -> dict:
    """One ``get`` (signed with ``sign_key``, a lease's command key, when given); returns the
    decoded JSON reply, raises QueryError on no / error reply."""
    attachment = None if sign_key is None else P.sign(sign_key, payload)
    for r in session.get(key, payload=payload, attachment=attachment, timeout=timeout):
        if r.ok is not None:
            return json.loads(r.ok.payload.to_bytes())
        raise QueryError(f"error reply on {key}: {r.err.payload.to_bytes()!r}")
    raise QueryError(f"no reply on {key}")


def measure(seconds: float = 60.0, scenario: str = "warehouse-ABC", seed: int = 0, dt: float = 0.05) -> dict:
    """Lockstep RTF and step RTT of a real namo-sim driven over Zenoh for ``seconds`` robot time."""
    with start_robot_process(scenario, seed) as sim:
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
                except QueryError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.1)
            from namo_bt.transport.namo_wire import claim  # the lease that lets this client drive the robot
            grant, _token = claim(s, holder="namo-bench perf")
            key = grant.command_key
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
                cmd = P.encode_cmd_vel(P.CmdVel(i, v, w, grant.lease))
                pub.put(cmd, attachment=P.sign(key, cmd))
                a = time.perf_counter()
                stamp = query(s, P.key(P.SIM_STEP), P.encode_step(dt), sign_key=key)["stamp"]
                rtt[i] = time.perf_counter() - a
            wall = time.perf_counter() - t0
            end = query(s, P.key(P.SIM_STEP), P.encode_step(1.0), sign_key=key)["stamp"]  # a diagnostics falls due
            until = time.monotonic() + 2.0
            while not (diag and diag[-1]["stamp"] >= math.floor(end)) and time.monotonic() < until:
                time.sleep(0.01)
            sub.undeclare()
            cam = diag[-1]["camera"] if diag else {}
        finally:
            s.close()
    return {"sim_rtf": stamp / wall, "step_rtt_ms": {"p50": float(np.percentile(rtt, 50) * 1e3),
                                                      "p99": float(np.percentile(rtt, 99) * 1e3)},
            "sim_seconds": stamp, "wall_seconds": wall, "steps": n, "camera": cam}


def main(argv: list[str] | None = None) -> int:
    """``python -m namo_bt.bench.perf_sim``: print :func:`measure` as JSON."""
    ap = argparse.ArgumentParser(prog="python -m namo_bt.bench.perf_sim")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--scenario", default="warehouse-ABC")
    a = ap.parse_args(argv)
    print(json.dumps(measure(a.seconds, a.scenario), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
