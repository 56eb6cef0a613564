"""Compare two run sets of scripts/seed_set.sh: decisions, successes, times and contacts.

Usage: python scripts/compare_reports.py OUT_A OUT_B [--strict]

``--strict`` also compares every other field of the two reports (intervals, legs, contacts,
distances, MO beliefs, localisation score, dropped messages...) but the wall-clock ones
(:data:`WALL_CLOCK`), and names the fields that differ.
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path


#: report fields measured on the wall clock: they differ from run to run by nature
WALL_CLOCK = {"deliberation_time", "wall_time", "compute_time", "compute_s", "wall_s"}


def without_wall_clock(x):
    """``x`` with every :data:`WALL_CLOCK` field taken out, at any depth."""
    if isinstance(x, dict):
        return {k: without_wall_clock(v) for k, v in x.items() if k not in WALL_CLOCK}
    if isinstance(x, list):
        return [without_wall_clock(v) for v in x]
    return x


def differing_fields(a: dict, b: dict) -> list[str]:
    """The top-level report fields whose values differ, wall-clock fields aside."""
    a, b = without_wall_clock(a), without_wall_clock(b)
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def key(r: dict) -> tuple:
    return (r["success"], r["mission_time"], [d["choice"] for d in r["decisions"]], r["load_attempts"],
            r["collisions"])


def main(a_dir: str, b_dir: str, *flags: str) -> None:
    strict = "--strict" in flags
    a_root, b_root = Path(a_dir), Path(b_dir)
    same = 0
    deltas, rows = [], []
    for d in sorted(p for p in b_root.iterdir() if (p / "report.json").exists()):
        ra = a_root / d.name / "report.json"
        if not ra.exists():
            continue
        a, b = json.loads(ra.read_text()), json.loads((d / "report.json").read_text())
        same += key(a) == key(b)
        deltas.append(b["mission_time"] - a["mission_time"])
        rows.append((d.name, a, b))
    n = len(rows)
    print(f"{n} missions: identical {same}; same decisions "
          f"{sum(key(a)[2] == key(b)[2] for _, a, b in rows)}; successes "
          f"{sum(a['success'] for _, a, _ in rows)} -> {sum(b['success'] for _, _, b in rows)}; contacts "
          f"{sum(a['collisions'] for _, a, _ in rows)} -> {sum(b['collisions'] for _, _, b in rows)}")
    if deltas:
        print(f"mission time change [s]: mean {statistics.mean(deltas):+.2f}, median "
              f"{statistics.median(deltas):+.2f}, min {min(deltas):+.1f}, max {max(deltas):+.1f}")
    for name, a, b in rows:
        if key(a) != key(b):
            print(f"  {name}: {key(a)} -> {key(b)}")
    if strict:
        diff = {name: differing_fields(a, b) for name, a, b in rows}
        print(f"strict: {sum(not d for d in diff.values())} of {n} reports identical in every field "
              f"but the wall-clock ones ({', '.join(sorted(WALL_CLOCK))})")
        for name, fields in diff.items():
            if fields:
                print(f"  {name}: {', '.join(fields)}")


if __name__ == "__main__":
    main(*sys.argv[1:])
