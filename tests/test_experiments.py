"""The experiment runner: a tiny blockage grid with two workers, results.csv, resume, summary."""

from __future__ import annotations

import csv

from namo_bt.bench import cli
from namo_bt.bench.experiments import cells_for, done_keys


def test_grids_name_existing_scenarios_and_strategies():
    from namo_bt import world as W
    from namo_bt.mission import STRATEGIES

    for name in ("blockage", "action", "sr-bias", "overall"):
        cells = cells_for(name, trials=2)
        assert cells and len({c.key() for c in cells}) == len(cells)
        for c in cells:
            W.load_scenario(c.scenario)
            assert c.strategy in STRATEGIES


def test_a_small_run_writes_results_and_resumes_without_redoing(tmp_path, capsys):
    out = tmp_path / "blockage"
    assert cli.main(["blockage", "--trials", "1", "--workers", "2", "--out", str(out)]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    assert {r["strategy"] for r in rows} == {"namounc", "namounc_no_blockage_unc"}
    for r in rows:
        assert float(r["mission_time"]) > 0 and r["success"] in ("0", "1")
    summary = (out / "summary.md").read_text()
    assert "## blockage: warehouse-ABE" in summary and "95% CI" in summary
    assert (out / "blockage_warehouse-AB.png").stat().st_size > 1000
    capsys.readouterr()
    assert cli.main(["blockage", "--trials", "1", "--workers", "2", "--out", str(out)]) == 0
    assert "0 missions to run (4 already" in capsys.readouterr().out
    assert len(done_keys(out / "results.csv")) == 4
