"""The experiment runner: a tiny blockage grid with two workers, results.csv, resume, summary."""

from __future__ import annotations

import csv
import json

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


PAPER_PAIR = "namounc,namounc_no_blockage_unc"  # the blockage grid has NAMOUnc-E's pair too


def test_a_small_run_writes_results_and_resumes_without_redoing(tmp_path, capsys):
    out = tmp_path / "blockage"
    assert cli.main(["blockage", "--trials", "1", "--workers", "2", "--strategies", PAPER_PAIR, "--out", str(out)]) == 0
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
    assert cli.main(["blockage", "--trials", "1", "--workers", "2", "--strategies", PAPER_PAIR, "--out", str(out)]) == 0
    assert "0 missions to run (4 already" in capsys.readouterr().out
    assert len(done_keys(out / "results.csv")) == 4
    # a second draw for one strategy only
    assert cli.main(["blockage", "--trials", "2", "--workers", "2", "--strategies", "namounc", "--out", str(out)]) == 0
    with open(out / "results.csv", newline="") as f:
        added = list(csv.DictReader(f))[4:]
    assert sorted((r["scenario"], r["strategy"], r["seed"]) for r in added) == [
        ("warehouse-AB", "namounc", "1"), ("warehouse-ABE", "namounc", "1")]


def _rows(experiment, scenario, strategy, values, fail_at=()):
    return [{"experiment": experiment, "scenario": scenario, "strategy": strategy, "seed": str(s),
             "trial": str(s), "success": "0" if s in fail_at else "1", "mission_time": str(v)}
            for s, v in enumerate(values)]


def test_paired_difference_matches_scipy_and_its_interval():
    import numpy as np
    from scipy.stats import ttest_rel

    from namo_bt.bench.results_doc import paired

    a = {0: 30.0, 1: 28.0, 2: 35.0, 3: 31.0}
    b = {0: 33.0, 1: 29.5, 2: 41.0, 3: 30.0, 9: 99.0}  # seed 9 has no pair and is left out
    mean, half, p, n = paired(a, b)
    d = np.array([-3.0, -1.5, -6.0, 1.0])
    assert n == 4 and mean == -2.375
    assert p == ttest_rel([30, 28, 35, 31], [33, 29.5, 41, 30]).pvalue
    assert half == __import__("pytest").approx(3.182446 * d.std(ddof=1) / 2.0, rel=1e-5)


def test_results_doc_rewrites_only_its_block_and_counts_failures(tmp_path):
    from namo_bt.bench.results_doc import BEGIN, END, write_results_doc

    rows = (_rows("blockage", "warehouse-ABE", "namounc", [30, 31, 29])
            + _rows("blockage", "warehouse-ABE", "namounc_no_blockage_unc", [40, 45, 300], fail_at=(2,))
            + _rows("overall", "room", "namounc", [35, 36, 34])
            + _rows("overall", "room", "priority_bypass", [300, 300, 300], fail_at=(0, 1, 2))
            + _rows("overall", "warehouse-AB", "namounc", [20, 22, 21])
            + _rows("overall", "warehouse-AB", "informed", [20, 20, 20]))
    doc = tmp_path / "docs" / "results.md"
    doc.parent.mkdir()
    doc.write_text(f"# Results\n\nDiscussion before.\n\n{BEGIN}\nold\n{END}\n\nDiscussion after.\n")
    # the hindsight reference: the fastest option executed at each draw's first decision
    draws = tmp_path / "calibration" / "draws"
    draws.mkdir(parents=True)
    for seed in range(3):
        opts = [{"option": n, "lo": 0, "hi": 99, "realised": r, "chosen": n == "bypass", "success": True,
                 "decision_t": 2.0, "blocked": [0, 0], "later_decisions": 0, "same_state": True}
                for n, r in (("bypass", 19.0), ("remove:2", 18.0))]
        (draws / f"warehouse-AB-{seed}.json").write_text(json.dumps(
            {"scenario": "warehouse-AB", "seed": seed, "trial": seed, "options": opts, "belief_holds": True}))
    write_results_doc(doc, rows, 12.5, "namo-bench all --trials 3", results=tmp_path)
    text = doc.read_text()
    assert "Discussion before." in text and "Discussion after." in text and "old" not in text
    assert "12.5 min" in text and "`namo-bench all --trials 3`" in text
    assert "| ABE | 128.3 ± 148.7 | 30.0 ± 1.0 | -98.3" in text  # w/o, w/, paired w/ − w/o
    assert "| room | 35.0 | 300.0 (3) |" in text
    assert "prio. bypass 300.0 s, 3/3 failed" in text
    assert "| NAMOUnc | 3 | 21.0 ± 2.5 | 0 | 1.050 |" in text  # ratio to hindsight (2 + 18 s)
    assert "| informed | 3 | 20.0 ± 0.0 | 0 | 1.000 |" in text
    assert "| hindsight | 3 | 20.0 ± 0.0 | 0 | 1.000 |" in text
    assert (doc.parent / "results" / "overall.png").stat().st_size > 1000
    assert (doc.parent / "results" / "blockage.png").stat().st_size > 1000


def test_bad_strategy_or_estimator_config_exits_2_naming_it(tmp_path, capsys):
    assert cli.main(["blockage", "--strategies", "namounc,teleport", "--out", str(tmp_path / "x")]) == 2
    assert "teleport" in capsys.readouterr().err
    bad = tmp_path / "est.yaml"
    bad.write_text("blockage: {k: -1.0}\n")
    assert cli.main(["blockage", "--estimator-config", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "k" in err
    assert not (tmp_path / "x" / "results.csv").exists()


def test_wilson_interval_holds_the_share_and_stays_in_0_1():
    from namo_bt.bench.results_doc import wilson

    for k, n in [(0, 10), (10, 10), (93, 100), (1, 3)]:
        lo, hi = wilson(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo, hi = wilson(93, 100)
    assert (round(lo, 3), round(hi, 3)) == (0.863, 0.966)  # the textbook Wilson interval


def test_the_realism_section_counts_contacts_and_beliefs_over_every_mission():
    from namo_bt.bench.results_doc import realism_section

    def row(collisions, checked, held, inside):
        return {"collisions": collisions, "beliefs_checked": checked, "beliefs_held": held,
                "loc_inside_95": inside, "loc_p95_position_m": 0.06, "loc_p95_heading_rad": 0.03}

    text = "\n".join(realism_section([row(0, 2, 2, 0.95), row(3, 1, 0, 0.90), row(1, 0, 0, None)]))
    assert "**4 contacts**" in text and "(2 missions with any)" in text
    assert "held its true centre at 2 of 3 estimates (0.667" in text
    assert "| 0.925 |" in text  # the median of the missions that have a score


def test_the_cluster_bootstrap_widens_the_interval_when_the_misses_share_a_draw():
    from namo_bt.bench.results_doc import cluster_bootstrap_share

    assert cluster_bootstrap_share([(5, 5), (3, 3)]) == (1.0, 1.0)
    spread = cluster_bootstrap_share([(9, 10)] * 10)  # one miss in each draw
    shared = cluster_bootstrap_share([(10, 10)] * 9 + [(0, 10)])  # all ten misses in one draw
    assert spread[0] == spread[1] == 0.9, "identical draws: nothing to resample"
    assert shared[0] < 0.8 and shared[1] == 1.0
    assert cluster_bootstrap_share([(1, 2), (0, 0)]) == (0.5, 0.5), "a draw without estimates is left out"


def test_the_realism_section_gives_the_beliefs_interval_over_draws():
    from namo_bt.bench.results_doc import realism_section

    def row(scenario, seed, checked, held):
        return {"scenario": scenario, "seed": seed, "collisions": 0, "beliefs_checked": checked,
                "beliefs_held": held, "loc_inside_95": 0.95, "loc_p95_position_m": 0.06, "loc_p95_heading_rad": 0.03}

    # warehouse seed 1 in two configurations is one draw; the room's seed 1 another
    text = "\n".join(realism_section([row("warehouse-AB", "1", 2, 0), row("warehouse-ABC", "1", 2, 0),
                                      row("room", "1", 4, 4), row("room", "2", 0, 0)]))
    assert "resampling the 2 draws (world, seed)" in text and "1 of them had an estimate that missed" in text
    assert "the 95% CI is 0.000–1.000" in text


def test_the_realism_section_splits_contacts_by_world_and_what_was_touched():
    from namo_bt.bench.results_doc import realism_section

    def row(scenario, walls, mos):
        return {"scenario": scenario, "collisions": walls + mos, "contacts_walls": walls, "contacts_mos": mos,
                "beliefs_checked": 0, "beliefs_held": 0, "loc_inside_95": 0.95, "loc_p95_position_m": 0.06,
                "loc_p95_heading_rad": 0.03}

    text = "\n".join(realism_section([row("room", 0, 2), row("room", 0, 1), row("warehouse-ABC", 3, 0),
                                      row("warehouse-ABDE", 0, 0)]))
    assert "| room | 2 | 0 (0) | 3 (2) |" in text
    assert "| warehouse | 2 | 3 (1) | 0 (0) |" in text


def test_the_expected_pricings_ablations_are_paired_per_grid_and_pooled():
    from namo_bt.bench.results_doc import expected_ablation_section

    rows = (_rows("blockage", "warehouse-AB", "namounc_expected", [20, 21, 22])
            + _rows("blockage", "warehouse-AB", "namounc_expected_no_blockage_unc", [20, 21, 22])
            + _rows("blockage", "warehouse-ABE", "namounc_expected", [25, 26, 27])
            + _rows("blockage", "warehouse-ABE", "namounc_expected_no_blockage_unc", [45, 46, 50])
            + _rows("blockage", "warehouse-ABE", "namounc", [99, 99, 99]))
    text = "\n".join(expected_ablation_section(rows))
    assert "| blockage | warehouse-ABE | blockage unc. | 47.0 ± 2.6 | 26.0 ± 1.0 | -21.0" in text
    assert "| blockage | **pooled** | blockage unc. | 34.0 ± 14.4 | 23.5 ± 2.9 | -10.5" in text
    assert "action" not in text.split("|---|")[-1]  # no action rows without action missions
    assert expected_ablation_section(_rows("blockage", "warehouse-AB", "namounc", [1, 2])) == []
