"""Compare two run sets of scripts/seed_set.sh: decisions, successes, times and contacts.

Usage: python scripts/compare_reports.py OUT_A OUT_B
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path


def key(r: dict) -> tuple:
    return (r["success"], r["mission_time"], [d["choice"] for d in r["decisions"]], r["load_attempts"],
            r["collisions"])


def main(a_dir: str, b_dir: str) -> None:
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


if __name__ == "__main__":
    main(*sys.argv[1:3])
