"""``namo-bench perf --sections mission`` (issue 25): the fixed lockstep mission set and its
end-to-end real-time factor; and the profile of one mission's parts."""

from __future__ import annotations

import cProfile
import json

from namo_bt.bench import cli, perf
from namo_bt.bench.perf_mission import MISSION_SET, run_mission_set
from namo_bt.bench.perf_profile import parts


def test_the_mission_set_is_fixed_and_has_twenty_missions():
    assert len(MISSION_SET) == 20 and len(set(MISSION_SET)) == 20
    assert {s for s, _, _ in MISSION_SET} == {"room", "warehouse-AB", "warehouse-ABE", "warehouse-ABDE"}
    assert {st for _, st, _ in MISSION_SET} == {"namounc", "priority_removal"}
    assert {seed for _, _, seed in MISSION_SET} == {0, 1, 2}


def test_the_mission_section_is_chosen_not_default(tmp_path, monkeypatch):
    assert "mission" in perf.SECTIONS and "mission" not in perf.DEFAULT_SECTIONS
    seen = {}

    def fake(trials=None, seed=0, out=None):
        seen.update(trials=trials, out=out)
        return {"mission": {"rtf": {"p50": 12.0, "p10": 9.0, "min": 8.0, "max": 20.0, "n": 2},
                            "wall_total_s": 10.0, "missions": [{"rtf": 12.0}]}}
    monkeypatch.setitem(perf.SECTIONS, "mission", fake)
    out = tmp_path / "p"
    assert cli.main(["perf", "--out", str(out), "--trials", "2", "--sections", "mission"]) == 0
    assert seen == {"trials": 2, "out": str(out)}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sections"] == ["mission"] and summary["mission"]["rtf"]["p10"] == 9.0
    assert "p10" in perf.format_table(summary)


def test_one_mission_of_the_set_end_to_end(tmp_path):
    """One real lockstep mission as a worker runs it: its RTF is its robot time over the wall
    time of its run_mission call, its row holds what a comparison needs, its run directory is
    where scripts/compare_reports.py looks."""
    out = run_mission_set(tmp_path, [("room", "namounc", 0)])["mission"]
    (row,) = out["missions"]
    report = json.loads((tmp_path / "runs" / "room-namounc-0" / "report.json").read_text())
    assert row["mission_time"] == report["mission_time"] > 0
    assert row["choices"] == [d["choice"] for d in report["decisions"]]
    assert abs(row["rtf"] - report["mission_time"] / row["wall_s"]) < 0.01
    assert out["rtf"]["p50"] == out["rtf"]["p10"] == row["rtf"]
    assert out["n"] == 1 and out["wall_total_s"] >= row["wall_s"] - 0.01
    assert out["cpu_s"]["executive"] > 0 and out["cpu_s"]["robot"] > 0
    assert abs(out["rtf_cpu"] - report["mission_time"] / sum(out["cpu_s"].values())) < 0.01


def _work():
    return sum(i * i for i in range(20000))


def test_profile_parts_are_cumulative_times_of_named_functions(tmp_path):
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(3):
        _work()
    prof.disable()
    prof.dump_stats(str(tmp_path / "p.prof"))
    (row, missing) = parts(tmp_path / "p.prof", [("work", "tests/integration/test_perf_mission.py", "_work"),
                                                 ("nothing", "x.py", "nothing")])
    assert row["part"] == "work" and row["calls"] == 3 and row["seconds"] > 0
    assert missing == {"part": "nothing", "calls": 0, "seconds": 0.0}
