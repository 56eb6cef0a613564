"""What LaMB's planning costs (issue 27): per decision wall and CPU time, lattice size and
expansions, room against warehouse, beside the missions' outcome and time.

Reads the run directories of ``lamb`` missions (their ``lamb_plan`` events and
``report.json``) and writes ``summary.json``, ``summary.md`` and the missions' rows in the
form of ``results.csv`` (experiment ``overall``)::

    python -m namo_bt.bench.lamb_cost RUN_DIR... --out results/lamb

Lockstep does not charge deliberation to the robot clock, so the mission time of a lockstep
run leaves the planning out; the wall time per decision is what a robot would wait.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from namo_bt.bench.experiments import FIELDS
from namo_bt.bench.worker import mission_row


def decisions(run_dir: Path) -> list[dict]:
    """The ``lamb_plan`` events of one run directory."""
    lines = (run_dir / "events.jsonl").read_text().splitlines()
    return [e for e in (json.loads(line) for line in lines) if e["event"] == "lamb_plan"]


def _pct(values: list[float]) -> dict:
    if not values:
        return {"p50": None, "p95": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {"p50": round(float(np.percentile(a, 50)), 4), "p95": round(float(np.percentile(a, 95)), 4),
            "max": round(float(a.max()), 4)}


def summarise(run_dirs: list[Path]) -> dict:
    """scenario -> the missions and the decisions' costs."""
    out: dict[str, dict] = {}
    for d in sorted(run_dirs):
        report = json.loads((d / "report.json").read_text())
        cell = out.setdefault(report["scenario"], {"missions": [], "decisions": []})
        plans = decisions(d)
        cell["missions"].append({"seed": report["seed"], "success": report["success"],
                                 "mission_time": report["mission_time"], "reason": report["reason"],
                                 "collisions": report["collisions"], "decisions": len(plans),
                                 "deliberation_time": report["deliberation_time"],
                                 "load_attempts": report["load_attempts"]})
        cell["decisions"].extend(plans)
    summary = {}
    for scenario, cell in out.items():
        ds, ms = cell["decisions"], cell["missions"]
        ok = [m for m in ms if m["success"]]
        summary[scenario] = {
            "missions": len(ms), "reached": len(ok), "contacts": sum(m["collisions"] for m in ms),
            "mission_time_mean": round(float(np.mean([m["mission_time"] if m["success"] else 300.0 for m in ms])), 2),
            "decisions": len(ds),
            "decisions_per_mission": round(len(ds) / max(len(ms), 1), 1),
            "wall_s": _pct([e["wall"] for e in ds]), "cpu_s": _pct([e["cpu"] for e in ds]),
            "expansions": _pct([e["expansions"] for e in ds]),
            "lattice_size": int(max((e["lattice"] for e in ds), default=0)),
            "kinds": {k: sum(e["plan"] == k for e in ds) for k in ("goal", "view", "remove", "none")},
            "capped_searches": sum(e.get("capped", 0) for e in ds),
            "deliberation_per_mission_s": round(float(np.mean([m["deliberation_time"] for m in ms])), 2),
            "per_mission": ms,
        }
    return summary


def markdown(summary: dict) -> str:
    """The table of docs/results.md's LaMB section."""
    lines = ["| scenario | reached | contacts | mean mission time [s] | decisions / mission | "
             "wall per decision p50 / p95 [s] | CPU per decision p50 / p95 [s] | expansions p50 / p95 | lattice (x, y, θ) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for sc, s in summary.items():
        lines.append(f"| {sc} | {s['reached']}/{s['missions']} | {s['contacts']} | {s['mission_time_mean']} | "
                     f"{s['decisions_per_mission']} | {s['wall_s']['p50']} / {s['wall_s']['p95']} | "
                     f"{s['cpu_s']['p50']} / {s['cpu_s']['p95']} | {s['expansions']['p50']:.0f} / "
                     f"{s['expansions']['p95']:.0f} | {s['lattice_size']} |")
    return "\n".join(lines) + "\n"


def rows(run_dirs: list[Path]) -> list[dict]:
    """The missions' rows as ``namo-bench overall`` writes them (trial = seed; ``decisions``:
    the report's bypass-or-remove decisions, which LaMB does not make: its plans are counted
    in :func:`summarise`)."""
    out = []
    for d in sorted(run_dirs):
        r = json.loads((d / "report.json").read_text())
        c = SimpleNamespace(experiment="overall", scenario=r["scenario"], strategy=r["strategy"],
                            seed=r["seed"], trial=r["seed"])
        out.append(mission_row(c, r, d))
    return out


def outcomes(run_dirs: list[Path]) -> str:
    """Mean mission time (failures at 300 s), failures, contacts and deliberation per
    (scenario, strategy) of any strategy's run directories: the realtime subset's table."""
    cells: dict[tuple[str, str], list[dict]] = {}
    for d in sorted(run_dirs):
        r = json.loads((d / "report.json").read_text())
        cells.setdefault((r["scenario"], r["strategy"]), []).append(r)
    lines = ["| scenario | strategy | n | mean mission time [s] | failures | contacts | deliberation per mission (wall) [s] |",
             "|---|---|---|---|---|---|---|"]
    for (sc, st), rs in sorted(cells.items()):
        t = [r["mission_time"] if r["success"] else 300.0 for r in rs]
        lines.append(f"| {sc} | {st} | {len(rs)} | {np.mean(t):.1f} | {sum(not r['success'] for r in rs)} | "
                     f"{sum(r['collisions'] for r in rs)} | {np.mean([r['deliberation_time'] for r in rs]):.1f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m namo_bt.bench.lamb_cost", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run directories of lamb missions")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--outcomes", action="store_true",
                    help="also outcomes.md: every strategy's missions among the run directories")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.outcomes:
        (args.out / "outcomes.md").write_text(outcomes(args.runs))
        print(outcomes(args.runs))
        args.runs = [d for d in args.runs if json.loads((d / "report.json").read_text())["strategy"] == "lamb"]
    summary = summarise(args.runs)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (args.out / "summary.md").write_text(markdown(summary))
    with open(args.out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows(args.runs))
    print(markdown(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
