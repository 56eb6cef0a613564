"""``namo-bench soak`` (issue 29, part 5) with a tiny N: the command runs consecutive lockstep
missions on one robot process and writes its figures; a mission leaves no descriptor and no
thread behind. The 200-mission soak itself is measured,
not asserted (docs/results.md, results/soak/)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

BENCH = str(Path(sys.executable).with_name("namo-bench"))


def test_a_tiny_soak_writes_its_figures(tmp_path):
    out = tmp_path / "soak"
    r = subprocess.run([BENCH, "soak", "--missions", "3", "--out", str(out)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    assert "after mission 1/3" in r.stdout and "after mission 3/3" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["missions"] == summary["succeeded"] == 3
    assert set(summary["rss_growth_mb"]) == set(summary["fd_growth"]) == {"executive", "robot"}
    assert summary["first_window_wall_s"] > 0 and set(summary["aims_met"]) == {"rss", "fds", "speed", "speed_cpu",
                                                                                   "rss_after_warmup"}
    assert summary["rss_growth_after_warmup_mb"] is None  # 3 missions: no sample after the warm-up
    rows = list(csv.DictReader((out / "missions.csv").open()))
    assert [int(row["seed"]) for row in rows] == [0, 1, 2]
    # a lockstep mission costs both processes CPU, and no more than its wall time allows
    assert all(0.0 < float(row["cpu_robot_s"]) and 0.0 < float(row["cpu_executive_s"]) for row in rows), rows
    assert all(float(row["cpu_executive_s"]) < 2.5 * float(row["wall_time"]) for row in rows), rows
    samples = list(csv.DictReader((out / "samples.csv").open()))
    assert [int(s["after"]) for s in samples] == [1, 3]
    # what a mission opens it closes: the Zenoh session's sockets, the bag file and its writer
    # thread (each mission records mission.mcap), on both sides of the link
    assert summary["fd_growth"] == {"executive": 0, "robot": 0}, samples
    assert [int(s["executive_threads"]) for s in samples] == [1, 1], samples
    assert not list((out / "runs").glob("*")), "a mission that succeeded leaves no run directory"
