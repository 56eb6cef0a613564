"""Where the wall-seconds of one lockstep mission go: both processes under cProfile.

``python -m namo_bt.bench.perf_profile --scenario warehouse-ABE --strategy namounc --seed 0
--out DIR`` starts a ``namo-sim`` (lockstep) whose serving loop runs under cProfile
(``NAMO_SIM_PROFILE``, :mod:`sim.server`), warms the executive's imports, then runs the
mission in this process the way an experiment's worker does (``run_mission`` with
``connect`` and ``reset``) under cProfile. It writes ``exec.prof``, ``sim.prof``,
``profile.json`` (the parts below, in seconds) and prints the tables of ``docs/results.md``.

The parts are cumulative times of named functions (cProfile's ``ct``), so they nest:
the executive's ``tick loop`` holds ``step`` (waiting for the robot: its work plus the wire)
and ``tree tick`` (which holds the deliberation). Zenoh's callback threads are not profiled
(cProfile follows one thread): the executive's decoding of sensing is estimated apart
(``callbacks``: the decoders timed on this mission's payload kinds, times the messages
received). The wire is what is left of a step's round trip when the robot's handling of it
is taken away.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import tempfile
import time
from pathlib import Path

#: (part, file suffix, function name): the executive's parts
EXEC_PARTS = [
    ("mission (run_mission)", "namo_bt/mission.py", "run_mission"),
    ("open link (session, claim)", "namo_bt/mission.py", "_open_link"),
    ("sim/reset", "namo_bt/transport/link.py", "reset"),
    ("tick loop", "namo_bt/mission.py", "run"),
    ("  step: robot work + wire", "namo_bt/transport/link.py", "step"),
    ("  sensing snapshot", "namo_bt/behaviours/context.py", "refresh"),
    ("  tree tick", "py_trees/trees.py", "tick"),
    ("    world model: observe", "namo_bt/knowledge.py", "observe"),
    ("    world model: look (explored map)", "namo_bt/knowledge.py", "look"),
    ("    world model: scan (lidar layer)", "namo_bt/knowledge.py", "scan"),
    ("    cmd/vel", "namo_bt/transport/link.py", "cmd_vel"),
    ("  snapshots.txt", "namo_bt/observe/recording.py", "record"),
    ("events (events.jsonl, mission/events)", "namo_bt/observe/recording.py", "__call__"),
    ("outputs: trajectory.png", "namo_bt/observe/plots.py", "plot_trajectory"),
    ("outputs: tree.html", "namo_bt/observe/tree_html.py", "write_tree_html"),
    ("outputs: tree.dot", "namo_bt/observe/dumps.py", "write_tree_dot"),
    ("outputs: map files", "namo_bt/world/occupancy.py", "write_world_map"),
    ("load tree (checks, parse)", "namo_bt/trees.py", "load_tree"),
    ("bypass model load", "namo_bt/mission.py", "load_bypass_model"),
    ("close link", "namo_bt/transport/link.py", "close"),
]

#: the robot process's parts
SIM_PARTS = [
    ("serving loop (Server.run)", "sim/server.py", "run"),
    ("  idle: waiting for a request", "queue.py", "get"),
    ("  sim/step", "sim/namo_wire.py", "_on_step"),
    ("    wait for the step's cmd/vel", "sim/server.py", "await_cmd"),
    ("    physics tick (Simulator.advance)", "sim/engine.py", "advance"),
    ("      drive (Base.drive)", "sim/base.py", "drive"),
    ("      contacts (Base.after_tick)", "sim/base.py", "after_tick"),
    ("      actions (Manipulator.update)", "sim/actions.py", "update"),
    ("      publications due", "sim/engine.py", "_publish_due"),
    ("        state/pose", "sim/engine.py", "_pub_pose"),
    ("        lidar (sensors/scan)", "sim/engine.py", "_pub_scan"),
    ("          rays + ranges (Lidar.scan)", "sim/sensors.py", "scan"),
    ("        camera (sensors/markers)", "sim/engine.py", "_pub_markers"),
    ("          render (Camera.render)", "sim/sensors.py", "render"),
    ("          ArUco detect + solvePnP", "sim/sensors.py", "detect"),
    ("        truth/pose", "sim/engine.py", "_pub_truth_pose"),
    ("        truth/mos + collisions", "sim/engine.py", "_pub_truth_world"),
    ("        diagnostics", "sim/engine.py", "publish_diagnostics"),
    ("        emit: encode, sign + put (all keys)", "sim/server.py", "_emit"),
    ("          put (Zenoh)", "~", "<method 'put' of 'builtins.Publisher' objects>"),
    ("  puts held until after a step's reply", "sim/server.py", "_release_held"),
    ("  sim/reset", "sim/namo_wire.py", "_on_reset"),
    ("  cmd/vel", "sim/namo_wire.py", "_on_cmd_request"),
]


def _lookup(stats: pstats.Stats, suffix: str, name: str) -> tuple[int, float]:
    """(calls, cumulative seconds) of the function ``name`` in a file ending ``suffix`` (``~``:
    a builtin), summed over the matches (recursion counted once: cProfile's ``ct``)."""
    calls, ct = 0, 0.0
    for (file, _line, func), (_cc, nc, _tt, cum, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        if func != name:
            continue
        if suffix == "~" or file.endswith(suffix):
            calls += nc
            ct += cum
    return calls, ct


def parts(prof: str | Path, table: list[tuple[str, str, str]]) -> list[dict]:
    """The named parts of a cProfile file: ``[{part, calls, seconds}]``."""
    stats = pstats.Stats(str(prof))
    out = []
    for label, suffix, name in table:
        calls, ct = _lookup(stats, suffix, name)
        out.append({"part": label, "calls": calls, "seconds": round(ct, 3)})
    return out


def _frame_matches(frame: str, suffix: str, name: str) -> bool:
    """Does a py-spy frame ``"Class.func (path:line)"`` name ``name`` in a file ending ``suffix``?"""
    func, _, where = frame.partition(" (")
    path = where.rsplit(":", 1)[0]
    return (func == name or func.endswith("." + name)) and path.endswith(suffix)


def spy_parts(path: str | Path, rate: float) -> dict:
    """The parts of a ``py-spy record --subprocesses --idle --threads --format raw`` file, main
    threads only, inclusive (a sample counts for every part on its stack), in seconds (samples
    / ``rate``); a builtin (``~``) is invisible to py-spy without ``--native``: None."""
    tables = {"executive": EXEC_PARTS, "robot": SIM_PARTS}
    counts = {who: [0] * len(t) for who, t in tables.items()}
    for line in Path(path).read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        frames = stack.split(";")
        procs = [f for f in frames if f.startswith("process ")]
        threads = [f for f in frames if f.startswith("thread ")]
        if not procs or not threads or "MainThread" not in threads[0]:
            continue
        who = "robot" if "namo-sim" in procs[-1] else "executive"
        body = [f for f in frames if not f.startswith(("process ", "thread "))]
        for i, (_label, suffix, name) in enumerate(tables[who]):
            if suffix != "~" and any(_frame_matches(f, suffix, name) for f in body):
                counts[who][i] += int(n)
    return {who: [{"part": label, "seconds": None if suffix == "~" else round(c / rate, 2)}
                  for (label, suffix, _), c in zip(tables[who], counts[who], strict=True)]
            for who in tables}


def callback_estimate(link, received: dict) -> dict:
    """The executive's Zenoh callbacks' decoding, estimated: each sensing decoder (with the
    signature check) timed on a typical payload, times the messages received of its kind."""
    from namo_bt.transport import protocol as P
    import numpy as np

    from namo_bt.transport.namo_wire import NamoWire

    assert isinstance(link.wire, NamoWire) and link.wire.grant is not None  # the namo wire's signatures
    key = link.wire.grant.sensing_key
    pose = P.encode_pose(P.Pose(1.0, 1, 1.0, 2.0, 0.3, [[0.001, 0, 0], [0, 0.001, 0], [0, 0, 0.0001]]))
    scan = P.encode_scan(P.Scan(1.0, 1, -3.14159, 0.01745, 0.05, 10.0, np.full(360, 3.0, np.float32)))
    markers = P.encode_markers(P.Markers(1.0, 1, [P.Detection(3, 2.0, 0.1, [[0.001, 0], [0, 0.0003]])]))
    cases = {P.POSE: (pose, P.decode_pose), P.SCAN: (scan, P.decode_scan), P.MARKERS: (markers, P.decode_markers)}
    out = {}
    for name, (data, decode) in cases.items():
        mac = P.sign(key, data)
        n = 2000
        t0 = time.perf_counter()
        for _ in range(n):
            P.verify(key, data, mac)
            decode(data)
        per = (time.perf_counter() - t0) / n
        out[name] = {"per_message_ms": round(per * 1e3, 4), "messages": int(received.get(name, 0)),
                     "seconds": round(per * received.get(name, 0), 3)}
    return out


def warm_up() -> None:
    """Import what a worker has imported after its first mission (plots, tree.html, the GP)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import namo_bt.observe.plots  # noqa: F401
    import namo_bt.observe.tree_html  # noqa: F401
    from namo_bt.mission import load_bypass_model

    load_bypass_model()


def profile_mission(scenario: str, strategy: str, seed: int, out: Path, cprofile: bool = True) -> dict:
    """Run one lockstep mission with both processes profiled (``cprofile`` False: neither, for a
    sampling profiler outside, ``py-spy record --subprocesses``); returns the parts."""
    from namo_bt import mission as M
    from namo_bt.robot_process import start_robot_process

    out.mkdir(parents=True, exist_ok=True)
    sim_prof, exec_prof = out / "sim.prof", out / "exec.prof"
    for f in (sim_prof, exec_prof):
        f.unlink(missing_ok=True)
    warm_up()
    captured = {}
    real_open = M._open_link

    def open_link(opts, endpoint):  # keep the link, to read its counters after the mission
        captured["link"] = link = real_open(opts, endpoint)
        return link

    M._open_link = open_link
    try:
        env = {"NAMO_SIM_PROFILE": str(sim_prof)} if cprofile else {}
        with start_robot_process(scenario, seed, log_dir=out / "logs", env=env) as robot:
            profiler = cProfile.Profile()
            t0 = time.perf_counter()
            if cprofile:
                profiler.enable()
            result = M.run_mission(M.MissionOptions(scenario=scenario, strategy=strategy, seed=seed,
                                                    out=out / "run", connect=robot.endpoint, reset=True,
                                                    quiet=True))
            wall = time.perf_counter() - t0
            if cprofile:
                profiler.disable()
                profiler.dump_stats(str(exec_prof))
            robot.stop(timeout=30.0)
    finally:
        M._open_link = real_open
    link = captured["link"]
    report = result.report
    if not cprofile:
        return {"mission_time": report["mission_time"], "wall": round(wall, 3),
                "rtf": round(report["mission_time"] / wall, 2), "deliberation_time": report["deliberation_time"],
                "ticks": report["ticks"], "received": dict(link.received)}
    ex = parts(exec_prof, EXEC_PARTS)
    sim = parts(sim_prof, SIM_PARTS)
    step_exec = next(p for p in ex if p["part"].strip().startswith("step"))
    step_sim = next(p for p in sim if p["part"].strip() == "sim/step")
    wire = {"steps": step_exec["calls"], "round_trips_s": step_exec["seconds"],
            "robot_handling_s": step_sim["seconds"],
            "wire_s": round(step_exec["seconds"] - step_sim["seconds"], 3),
            "per_step_ms": round(1e3 * (step_exec["seconds"] - step_sim["seconds"]) / max(1, step_exec["calls"]), 3)}
    summary = {"scenario": scenario, "strategy": strategy, "seed": seed,
               "mission_time": report["mission_time"], "wall": round(wall, 3),
               "rtf": round(report["mission_time"] / wall, 2),
               "deliberation_time": report["deliberation_time"], "ticks": report["ticks"],
               "executive": ex, "robot": sim, "wire": wire,
               "callbacks": callback_estimate(link, dict(link.received)),
               "received": dict(link.received)}
    (out / "profile.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def tables(summary: dict) -> str:
    """The markdown tables of a profile (the executive, the robot process, the wire)."""
    wall = summary["wall"]
    lines = [f"{summary['scenario']}, {summary['strategy']}, seed {summary['seed']}: "
             f"{summary['mission_time']} s of robot time in {wall} s of wall time "
             f"(RTF {summary['rtf']}x), {summary['ticks']} ticks, deliberation "
             f"{summary['deliberation_time']} s (wall)", ""]
    for title, rows in (("executive", summary["executive"]), ("robot process", summary["robot"])):
        total = rows[0]["seconds"] or 1.0
        lines += [f"| {title} | calls | s | % of {rows[0]['part'].split(' (')[0]} |", "|---|---|---|---|"]
        for r in rows:
            name = r["part"].replace("  ", "&nbsp;&nbsp;")
            lines.append(f"| {name} | {r['calls']} | {r['seconds']:.3f} | {100 * r['seconds'] / total:.1f} |")
        if title == "executive":
            lines.append(f"| &nbsp;&nbsp;&nbsp;&nbsp;deliberation (wall, in tree tick) | | "
                         f"{summary['deliberation_time']:.3f} | {100 * summary['deliberation_time'] / total:.1f} |")
        lines.append("")
    w = summary["wire"]
    lines += ["| the wire | |", "|---|---|",
              f"| `sim/step` round trips, executive side | {w['steps']} in {w['round_trips_s']:.3f} s |",
              f"| robot's handling of them | {w['robot_handling_s']:.3f} s |",
              f"| wire and hand-offs (the difference) | {w['wire_s']:.3f} s, {w['per_step_ms']:.2f} ms a step |"]
    for name, c in summary["callbacks"].items():
        lines.append(f"| executive callbacks `{name}` (verify + decode, estimated) | {c['messages']} x "
                     f"{c['per_message_ms']:.3f} ms = {c['seconds']:.3f} s |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m namo_bt.bench.perf_profile")
    ap.add_argument("--scenario", default="warehouse-ABE")
    ap.add_argument("--strategy", default="namounc")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-cprofile", action="store_true", help="run unprofiled (under py-spy)")
    ap.add_argument("--spy", type=Path, default=None,
                    help="only summarise a py-spy raw file (record --subprocesses --idle --threads --format raw)")
    ap.add_argument("--rate", type=float, default=100.0, help="py-spy's sampling rate of --spy [Hz]")
    a = ap.parse_args(argv)
    if a.spy is not None:
        for who, rows in spy_parts(a.spy, a.rate).items():
            print(f"| {who} (py-spy, main thread) | s |\n|---|---|")
            for r in rows:
                if r["seconds"] is not None:
                    print(f"| {r['part'].replace('  ', '&nbsp;&nbsp;')} | {r['seconds']:.2f} |")
            print()
        return 0
    out = a.out or Path(tempfile.mkdtemp(prefix="namo-profile-"))
    from namo_bt.bench.worker import one_blas_thread
    one_blas_thread()  # as namo-bench's workers run
    summary = profile_mission(a.scenario, a.strategy, a.seed, out, cprofile=not a.no_cprofile)
    if a.no_cprofile:
        print(json.dumps(summary))
        return 0
    print(tables(summary))
    print(f"\nwrote {out / 'profile.json'}, {out / 'exec.prof'}, {out / 'sim.prof'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
