"""The end-to-end real-time factor of lockstep missions: ``namo-bench perf --sections mission``.

A fixed set of 20 lockstep missions (:data:`MISSION_SET`: room, warehouse-AB, -ABE, -ABDE;
NAMOUnc and priority removal; seeds 0-2 in the room and AB, 0-1 in ABE and ABDE) runs the way
an experiment's worker runs them: one robot process, each mission ``run_mission`` with
``connect`` and ``reset`` in this process, with every output of its run directory. A mission's
real-time factor is its robot time (``mission_time``) over the wall time of its
``run_mission`` call (link, reset, tree, tick loop, outputs: everything but the robot process's
start, which a worker pays once). The imports a worker has after its first mission are made
before the first one is timed.

Returns ``{"mission": {rtf: {p50, p10, min, max}, wall_total_s, robot_time_total_s,
start_s, cpu_s: {executive, robot}, rtf_cpu, n, missions: [...]}}`` (``rtf_cpu``: robot time over
the CPU time of both processes); each mission's row carries what
must not change when the code gets faster (success, mission time, choices, load attempts,
contacts) and its run directory is ``OUT/runs/<scenario>-<strategy>-<seed>``, the layout of
``scripts/seed_set.sh``, so ``scripts/compare_reports.py`` compares two runs of the set.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from namo_bt.bench.soak import cpu_seconds

#: (scenario, strategy, seed): the fixed mission set, 20 missions
MISSION_SET: list[tuple[str, str, int]] = [
    (scenario, strategy, seed)
    for scenario, seeds in (("room", (0, 1, 2)), ("warehouse-AB", (0, 1, 2)),
                            ("warehouse-ABE", (0, 1)), ("warehouse-ABDE", (0, 1)))
    for strategy in ("namounc", "priority_removal")
    for seed in seeds
]


def warm_up() -> None:
    """What a worker has imported after its first mission: matplotlib (the picture), tree.html."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401

    import namo_bt.observe.plots  # noqa: F401
    import namo_bt.observe.tree_html  # noqa: F401


def mission_row(report: dict) -> dict:
    """What a mission's result is, for a comparison of two runs: nothing on the wall clock."""
    return {"success": report["success"], "reason": report["reason"],
            "mission_time": report["mission_time"],
            "choices": [d["choice"] for d in report["decisions"]],
            "load_attempts": report["load_attempts"], "collisions": report["collisions"],
            "contacts": [[c.get("stamp"), c.get("what")] for c in report.get("contacts", [])],
            "distance": report.get("distance"), "ticks": report.get("ticks")}


def run_mission_set(out: str | Path, missions: list[tuple[str, str, int]] | None = None,
                    echo=None) -> dict:
    """Run ``missions`` (default :data:`MISSION_SET`) on one robot process; the section's dict."""
    from namo_bt.mission import MissionOptions, run_mission
    from namo_bt.robot_process import start_robot_process

    missions = list(MISSION_SET if missions is None else missions)
    out = Path(out)
    warm_up()
    rows = []
    t_start = time.perf_counter()
    with start_robot_process(missions[0][0], missions[0][2], log_dir=out / "logs") as robot:
        start_s = time.perf_counter() - t_start
        cpu_exec0, cpu_robot0 = time.process_time(), cpu_seconds(robot.pid)
        t_set = time.perf_counter()
        for scenario, strategy, seed in missions:
            t0 = time.perf_counter()
            report = run_mission(MissionOptions(scenario=scenario, strategy=strategy, seed=seed,
                                                out=out / "runs" / f"{scenario}-{strategy}-{seed}",
                                                connect=robot.endpoint, reset=True, quiet=True)).report
            wall = time.perf_counter() - t0
            row = {"scenario": scenario, "strategy": strategy, "seed": seed, "wall_s": round(wall, 3),
                   "rtf": round(report["mission_time"] / wall, 3),
                   "deliberation_time": report["deliberation_time"], **mission_row(report)}
            rows.append(row)
            if echo is not None:
                echo(f"  {scenario} {strategy} seed {seed}: {report['mission_time']:.1f} s robot time "
                     f"in {wall:.2f} s wall, RTF {row['rtf']:.1f}x")
        wall_total = time.perf_counter() - t_set
        cpu = {"executive": round(time.process_time() - cpu_exec0, 2),
               "robot": round(cpu_seconds(robot.pid) - cpu_robot0, 2)}
    rtf = np.array([r["rtf"] for r in rows])
    robot_time = float(sum(r["mission_time"] for r in rows))
    return {"mission": {
        "rtf": {"p50": float(np.percentile(rtf, 50)), "p10": float(np.percentile(rtf, 10)),
                "min": float(rtf.min()), "max": float(rtf.max()), "n": len(rows)},
        "wall_total_s": round(wall_total, 2), "robot_time_total_s": round(robot_time, 2),
        "rtf_total": round(robot_time / wall_total, 3), "start_s": round(start_s, 2), "cpu_s": cpu,
        # robot time per CPU-second of both processes: lockstep runs them one after the other,
        # so this is the RTF of the set on an idle machine, and it moves less than the wall
        # clock when other jobs share the cores
        "rtf_cpu": round(robot_time / max(1e-9, cpu["executive"] + cpu["robot"]), 3),
        "deliberation_total_s": round(sum(r["deliberation_time"] for r in rows), 2),
        "n": len(rows), "missions": rows}}


def main(argv: list[str] | None = None) -> int:
    """``python -m namo_bt.bench.perf_mission OUT``: the set, its summary as JSON."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m namo_bt.bench.perf_mission")
    ap.add_argument("out", type=Path)
    ap.add_argument("--missions", type=int, default=None, help="only the first N of the set")
    a = ap.parse_args(argv)
    from namo_bt.bench.worker import one_blas_thread

    one_blas_thread()
    missions = MISSION_SET[: a.missions] if a.missions else None
    summary = run_mission_set(a.out, missions, echo=print)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    m = summary["mission"]
    print(f"RTF p50 {m['rtf']['p50']:.2f}x p10 {m['rtf']['p10']:.2f}x; wall {m['wall_total_s']} s "
          f"for {m['robot_time_total_s']} s of robot time; CPU {m['cpu_s']} (RTF per CPU-second "
          f"{m['rtf_cpu']:.2f}x)")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
