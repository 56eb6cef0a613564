"""Two runs of the same grid, before and after a change: per strategy and cell, the rows that
changed and the paired difference of mission time (after - before) with its 95% CI and p.

    python scripts/compare_grids.py BEFORE.csv AFTER.csv [--experiment overall] [--pool warehouse]

Rows pair on (experiment, scenario, strategy, seed, trial); failures count at their mission time
(300 s, the time limit), as in the grid's tables. ``--pool warehouse`` adds one line per strategy
over the paper's six warehouse configurations. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict

import numpy as np
from scipy import stats

KEY = ("experiment", "scenario", "strategy", "seed", "trial")
POOL = {"warehouse": ("warehouse-AB", "warehouse-ABC", "warehouse-ABD", "warehouse-ABE", "warehouse-BC",
                      "warehouse-BCE")}


def read(path: str) -> dict[tuple, dict]:
    with open(path, newline="") as f:
        return {tuple(r[k] for k in KEY): r for r in csv.DictReader(f)}


def paired(before: list[float], after: list[float]) -> str:
    d = np.asarray(after) - np.asarray(before)
    if len(d) < 2 or not d.any():
        return f"{d.mean():+.2f}" if len(d) else "-"
    half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))
    p = stats.ttest_rel(after, before).pvalue
    return f"{d.mean():+.2f} [{d.mean() - half:+.2f}, {d.mean() + half:+.2f}], p = {p:.2g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--experiment", default=None, help="only this experiment")
    ap.add_argument("--pool", choices=sorted(POOL), default=None)
    args = ap.parse_args(argv)
    old, new = read(args.before), read(args.after)
    common = [k for k in new if k in old and (args.experiment is None or k[0] == args.experiment)]
    if not common:
        print("no rows in common", file=sys.stderr)
        return 1
    groups: dict[tuple, list[tuple]] = defaultdict(list)
    for k in common:
        groups[k[:3]].append(k)
        if args.pool and k[1] in POOL[args.pool]:
            groups[(k[0], f"**{args.pool} pooled**", k[2])].append(k)
    print("| experiment | cell | strategy | n | times changed | decision or load counts changed | before [s] | after [s] "
          "| after − before [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for g in sorted(groups):
        ks = groups[g]
        b = [float(old[k]["mission_time"]) for k in ks]
        a = [float(new[k]["mission_time"]) for k in ks]
        changed = sum(x != y for x, y in zip(b, a, strict=True))
        decisions = sum(old[k]["decisions"] != new[k]["decisions"] or old[k]["load_attempts"] != new[k]["load_attempts"]
                        for k in ks)
        print(f"| {g[0]} | {g[1]} | {g[2]} | {len(ks)} | {changed} | {decisions} | {np.mean(b):.2f} | "
              f"{np.mean(a):.2f} | {paired(b, a)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
