"""``namo-bench soak --missions N``: consecutive lockstep missions on one robot process (issue 29).

One robot process, started once; this process runs the missions one after another against it
(``sim/reset`` between them, as an experiment's worker does). Mission ``i`` is the scenario's
seed ``i mod 20``, so that every window of 20 missions is the same set and the first 20 and
the last 20 can be compared. Every 20 missions (and after the last) it samples both processes'
resident memory (``VmRSS``) and open file descriptors (``/proc/<pid>/fd``).

Writes into ``--out`` (default ``results/soak``): ``missions.csv`` (one row a mission: its
seed, outcome, wall time [s], mission time [s robot clock] and the CPU seconds of the executive
and of the robot process), ``samples.csv`` (after which
mission, each process's RSS [MB] and descriptors, the executive's Python threads) and ``summary.json``: the growth of RSS and
descriptors from the first sample (after mission 1: imports and caches loaded) to the last,
the RSS growth after the warm-up (from the sample after mission :data:`WARMUP` to the last),
and the mean wall and CPU time of the first and the last 20 missions (the wall time of a
shared machine moves with its load; the CPU time with the missions' work). The aim (issue 29): RSS growth
at most 30 MB over 200 missions, no descriptor growth, the last 20 no more than 10% slower
than the first 20.

Between two missions it calls :func:`~namo_bt.bench.worker.release_mission_memory`, as an
experiment's worker does: a mission ends with 40-45 MB in reference cycles (py_trees' links,
matplotlib's figure) that only the collector's rare full collection frees, and glibc keeps the
native heap a mission freed; without it the executive's RSS climbed by the garbage of several
missions at a time (``scripts/soak_memory.py`` measured it, docs/results.md). The growth after
a warm-up (every seed once) is reported beside the growth from mission 1, which includes the
allocator's first fill. A mission's run directory is removed once its row is written (200 of them
would only fill the disk), unless it failed.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import sys
import threading
import time
from pathlib import Path
from typing import Any

SAMPLE_EVERY = 20  # missions between two samples of memory and descriptors
SEEDS = 20  # mission i runs seed i mod SEEDS: every window of 20 missions is the same set
WARMUP = SEEDS  # missions before the second growth figure counts: every seed's peak met once
AIM_RSS_MB = 30.0
AIM_SLOWDOWN = 0.10


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` [MB] (``VmRSS`` of ``/proc/<pid>/status``)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def cpu_seconds(pid: int) -> float:
    """CPU time process ``pid`` has used [s], all its threads, user and system
    (``/proc/<pid>/stat`` fields 14 and 15; 0 where it cannot be read)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def open_fds(pid: int) -> int:
    """How many file descriptors process ``pid`` has open."""
    return len(os.listdir(f"/proc/{pid}/fd"))


def run_soak(out: Path, missions: int, scenario: str = "room", strategy: str = "namounc",
             say=print, record: bool = True) -> dict:
    """Run ``missions`` consecutive lockstep missions on one robot process; write ``out``;
    return the summary (see the module docstring). ``record``: each mission writes its
    ``mission.mcap`` (``--no-record``: none)."""
    from namo_bt.bench.worker import release_mission_memory
    from namo_bt.mission import MissionOptions, run_mission
    from namo_bt.robot_process import start_robot_process

    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    samples: list[dict] = []
    with start_robot_process(scenario, 0, log_dir=out / "logs") as robot, contextlib.suppress(KeyboardInterrupt):
        # Ctrl-C ends the soak after the missions done: their figures are summed up below
        for i in range(missions):
            seed = i % SEEDS
            run_dir = out / "runs" / f"{i:04d}-{scenario}-{seed}"
            t0, cpu0 = time.perf_counter(), (cpu_seconds(os.getpid()), cpu_seconds(robot.pid))
            result = run_mission(MissionOptions(scenario=scenario, strategy=strategy, seed=seed, out=run_dir,
                                                connect=robot.endpoint, reset=True, quiet=True,
                                                record=record))
            wall = time.perf_counter() - t0
            cpu = (cpu_seconds(os.getpid()) - cpu0[0], cpu_seconds(robot.pid) - cpu0[1])
            release_mission_memory()  # as an experiment's worker does between its missions
            r = result.report
            rows.append({"mission": i + 1, "seed": seed, "success": int(bool(r["success"])),
                         "reason": r["reason"], "wall_time": round(wall, 3), "mission_time": r["mission_time"],
                         "cpu_executive_s": round(cpu[0], 2), "cpu_robot_s": round(cpu[1], 2)})
            if r["success"]:
                shutil.rmtree(run_dir, ignore_errors=True)
            if i == 0 or (i + 1) % SAMPLE_EVERY == 0 or i + 1 == missions:
                sample = {"after": i + 1,
                          "executive_rss_mb": round(rss_mb(os.getpid()), 1), "executive_fds": open_fds(os.getpid()),
                          # Python threads alive between missions: the bag writer's is joined
                          "executive_threads": threading.active_count(),
                          "robot_rss_mb": round(rss_mb(robot.pid), 1), "robot_fds": open_fds(robot.pid)}
                samples.append(sample)
                # written as it goes: a soak cut short (a deadline, a signal) keeps its figures
                _write_csv(out / "missions.csv", rows)
                _write_csv(out / "samples.csv", samples)
                say(f"namo-bench soak: after mission {i + 1}/{missions}: executive RSS "
                    f"{sample['executive_rss_mb']:.1f} MB, {sample['executive_fds']} fds; robot RSS "
                    f"{sample['robot_rss_mb']:.1f} MB, {sample['robot_fds']} fds; this mission "
                    f"{wall:.2f} s wall ({'ok' if r['success'] else r['reason']})")
    if not samples:
        raise KeyboardInterrupt  # not even one mission: nothing to sum up
    _write_csv(out / "missions.csv", rows)
    _write_csv(out / "samples.csv", samples)
    summary = _summary(rows, samples, scenario, strategy)
    summary["record"] = record
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["mission"])
        writer.writeheader()
        writer.writerows(rows)


def _window_means(rows: list[dict], window: int, *fields: str) -> tuple[float, float]:
    """Mean over the first and over the last ``window`` missions of the sum of ``fields``."""
    def mean(part: list[dict]) -> float:
        return sum(sum(r[f] for f in fields) for r in part) / len(part)
    return mean(rows[:window]), mean(rows[-window:])


def _summary(rows: list[dict], samples: list[dict], scenario: str, strategy: str) -> dict:
    """Growth from the first sample to the last, and the first and last windows' wall and CPU
    times."""
    first, last = samples[0], samples[-1]
    window = min(SEEDS, len(rows))
    mean_head, mean_tail = _window_means(rows, window, "wall_time")
    # on a shared machine the wall time also counts the other processes' turns; the CPU
    # seconds of both processes are what a mission costs
    cpu_head, cpu_tail = _window_means(rows, window, "cpu_executive_s", "cpu_robot_s")
    rss = {p: round(last[f"{p}_rss_mb"] - first[f"{p}_rss_mb"], 1) for p in ("executive", "robot")}
    warm = next((x for x in samples if x["after"] >= WARMUP), None)
    rss_warm = None if warm is None or warm is last else \
        {p: round(last[f"{p}_rss_mb"] - warm[f"{p}_rss_mb"], 1) for p in ("executive", "robot")}
    fds = {p: last[f"{p}_fds"] - first[f"{p}_fds"] for p in ("executive", "robot")}
    slowdown = round(mean_tail / mean_head - 1.0, 3)
    cpu_slowdown = round(cpu_tail / cpu_head - 1.0, 3) if cpu_head > 0 else None
    summary: dict[str, Any] = {
        "missions": len(rows), "scenario": scenario, "strategy": strategy,
        "succeeded": sum(r["success"] for r in rows),
        "rss_growth_mb": rss, "fd_growth": fds,
        # None until a sample after the warm-up and a later one exist
        "warmup_missions": WARMUP, "rss_growth_after_warmup_mb": rss_warm,
        "first_window_wall_s": round(mean_head, 3), "last_window_wall_s": round(mean_tail, 3),
        "window": window, "slowdown": slowdown,
        "first_window_cpu_s": round(cpu_head, 3), "last_window_cpu_s": round(cpu_tail, 3),
        "cpu_slowdown": cpu_slowdown,
        "total_wall_s": round(sum(r["wall_time"] for r in rows), 1),
        "aims_met": {"rss": all(v <= AIM_RSS_MB for v in rss.values()), "fds": all(v <= 0 for v in fds.values()),
                     "speed": slowdown <= AIM_SLOWDOWN,
                     "speed_cpu": None if cpu_slowdown is None else cpu_slowdown <= AIM_SLOWDOWN,
                     "rss_after_warmup": None if rss_warm is None else all(v <= AIM_RSS_MB for v in rss_warm.values())},
    }
    return summary


def main_soak(out: str | None, missions: int, record: bool = True) -> int:
    """The command's body: run, print the summary."""
    summary = run_soak(Path(out or "results/soak"), missions, say=lambda line: print(line, flush=True),
                       record=record)
    print(json.dumps(summary, indent=2))
    return 0 if summary["succeeded"] == summary["missions"] else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main_soak(None, int(sys.argv[1]) if len(sys.argv) > 1 else 200))
