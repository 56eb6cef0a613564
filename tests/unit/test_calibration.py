"""``namo-bench calibration``: realised costs, coverage figures, and the forced choice."""

from __future__ import annotations

import py_trees
import pytest

from namo_bt.bench.calibration import realised_cost, summarise
from namo_bt.bench.coverage import belief_holds_truth
from namo_bt.estimators.interval import Interval
from test_removal_leaves import GOAL, START, _leaf, _world
from fixtures_world import context


def _events(success: bool):
    return [{"t": 0.1, "event": "mission_start"}, {"t": 3.5, "event": "decision", "choice": "bypass"},
            {"t": 27.5, "event": "mission_end", "success": success}]


def test_the_realised_cost_runs_from_the_decision_to_the_goal_or_the_time_limit():
    assert realised_cost(_events(True), 300.0) == (pytest.approx(24.0), True)
    assert realised_cost(_events(False), 300.0) == (pytest.approx(296.6), False)
    assert realised_cost([{"t": 0.1, "event": "mission_start"}], 300.0) is None


def test_belief_coverage_checks_the_blocking_mos_95_percent_region():
    estimate = {"event": "estimate", "mo": 2, "beliefs": {"2": {"mean": [1.0, 2.0],
                                                                "cov": [[0.01, 0.0], [0.0, 0.01]]}}}
    inside = {"true_mos_at_start": [{"marker_id": 2, "x": 1.2, "y": 2.0}]}  # 2 sigma along x
    outside = {"true_mos_at_start": [{"marker_id": 2, "x": 1.3, "y": 2.0}]}  # 3 sigma: beyond 2.45
    assert belief_holds_truth([estimate], inside) is True
    assert belief_holds_truth([estimate], outside) is False
    assert belief_holds_truth([estimate], {"true_mos_at_start": []}) is None


def test_the_summary_figures():
    draws = [
        {"belief_holds": True, "options": [
            {"option": "bypass", "lo": 20.0, "hi": 30.0, "realised": 24.0, "chosen": True, "same_state": True},
            {"option": "remove:1", "lo": 25.0, "hi": 50.0, "realised": 22.0, "chosen": False, "same_state": True}]},
        {"belief_holds": False, "options": [
            {"option": "bypass", "lo": 20.0, "hi": 30.0, "realised": 21.0, "chosen": False, "same_state": True},
            {"option": "remove:1", "lo": 25.0, "hi": 50.0, "realised": 30.0, "chosen": True, "same_state": True}]},
        {"belief_holds": None, "options": []},
    ]
    s = summarise(draws)
    assert s["belief_coverage"] == 0.5
    assert s["interval_coverage"] == 0.75  # 24 in [20, 30], 22 not in [25, 50], 21 and 30 in theirs
    assert s["n_options"] == 4 and s["n_decisions"] == 2
    assert s["chose_fastest"] == 0.0
    assert s["mean_regret_s"] == pytest.approx((2.0 + 9.0) / 2)
    assert s["n_unblocked"] == 0  # these draws carry no blockage terms


def test_the_unblocked_coverage_takes_the_blockage_term_off_runs_that_met_no_blockage():
    def option(realised, blocked, later):
        return {"option": "bypass", "lo": 20.0, "hi": 40.0, "realised": realised, "chosen": True,
                "same_state": True, "blocked": blocked, "later_decisions": later}

    draws = [{"belief_holds": True, "options": [
        option(17.0, [4.0, 6.0], 0),    # in [16, 34] without the expected blockage, not in [20, 40]
        option(36.0, [4.0, 6.0], 0),    # in [20, 40], not in [16, 34]
        option(90.0, [4.0, 6.0], 1)]}]  # met another MO: not a run the unblocked interval is for
    s = summarise(draws)
    assert s["n_unblocked"] == 2
    assert s["interval_coverage_unblocked"] == 0.5
    assert s["interval_coverage"] == pytest.approx(1 / 3, abs=1e-4)


def test_decide_takes_the_forced_option_at_the_decision_it_names(tmp_path):
    k, _ = _world()
    ctx, events = context(k, START, GOAL)
    options = {"bypass": Interval(20.0, 22.0), "remove:1": Interval(10.0, 40.0)}
    xml = ('<Decide name="decide" options="{options}" blocking_mo="{blocking_mo}" choice="{choice}" '
           'forced="{forced_choices}"/>')
    leaf = _leaf(tmp_path, ctx, xml, {"/options": options, "/blocking_mo": 1,
                                      "/forced_choices": {"1": "remove:1"}})
    leaf.tick_once()
    assert py_trees.blackboard.Blackboard.get("/choice") == "bypass"  # decision 0: the rule
    leaf.tick_once()
    assert py_trees.blackboard.Blackboard.get("/choice") == "remove:1"  # decision 1: forced
    assert [f["forced"] for kind, f in events if kind == "decision"] == [False, True]


def test_the_results_doc_tables_the_calibration_per_configuration(tmp_path):
    import json

    from namo_bt.bench.results_doc import calibration_section

    def opt(option, lo, hi, realised, chosen, later=0, blocked=(0.0, 0.0)):
        return {"option": option, "lo": lo, "hi": hi, "realised": realised, "success": True, "chosen": chosen,
                "same_state": True, "decision_t": 0.1, "blocked": list(blocked), "later_decisions": later}

    draws = [  # AB: chose the fastest once, then 6 s too slow; ABE: the bypass met a further MO
        {"scenario": "warehouse-AB", "seed": 0, "trial": 0, "belief_holds": True,
         "options": [opt("bypass", 20, 30, 24, True), opt("remove:2", 25, 50, 28, False)]},
        {"scenario": "warehouse-AB", "seed": 1, "trial": 1, "belief_holds": True,
         "options": [opt("bypass", 20, 30, 31, True), opt("remove:2", 25, 50, 25, False)]},
        {"scenario": "warehouse-ABE", "seed": 0, "trial": 0, "belief_holds": False,
         "options": [opt("bypass", 25, 45, 52, True, later=1, blocked=(5, 15)),
                     opt("remove:2", 20, 60, 30, False)]}]
    (tmp_path / "draws").mkdir()
    for d in draws:
        (tmp_path / "draws" / f"{d['scenario']}-{d['seed']}.json").write_text(json.dumps(d))
    text = "\n".join(calibration_section(tmp_path))
    # decisions, options, in interval, w/o blockage term (n), chose the fastest, mean regret
    assert "| warehouse-AB | 2 | 4 | 0.75 | 0.75 (4) | 0.50 | 3.0 |" in text
    assert "| warehouse-ABE | 1 | 2 | 0.50 | 1.00 (1) | 0.00 | 22.0 |" in text
    assert "| **all** | 3 | 6 | 0.67 | 0.80 (5) | 0.33 | 9.3 |" in text
    assert "belief_coverage 0.6667" in text
    assert calibration_section(tmp_path / "not-run") == []


def test_the_results_doc_sets_the_fusions_side_by_side_on_the_same_missions(tmp_path):
    import csv

    from namo_bt.bench.results_doc import fusion_section

    def row(seed, checked, held, t):
        return {"experiment": "overall", "scenario": "warehouse-AB", "strategy": "namounc", "seed": str(seed),
                "success": "1", "mission_time": str(t), "beliefs_checked": str(checked), "beliefs_held": str(held)}

    ours = [row(0, 2, 2, 20.0), row(1, 3, 3, 22.0), row(2, 1, 1, 30.0)]  # seed 2 was not run independently
    (tmp_path / "ind").mkdir()
    with open(tmp_path / "ind" / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(ours[0]))
        w.writeheader()
        w.writerows([row(0, 2, 1, 21.0), row(1, 3, 0, 23.0)])
    text = "\n".join(fusion_section(ours, tmp_path / "ind"))
    assert "The same 2 missions" in text
    assert "| pose error shared (shipped) | 5 | 5 | 1.000 (0.566–1.000) | 21.0 ± 12.7 | 0 |" in text
    assert "| independent Kalman updates | 5 | 1 | 0.200 (0.036–0.624) | 22.0 ± 12.7 | 0 |" in text
    assert fusion_section(ours, tmp_path / "none") == []


def _decide_expected(tmp_path, options: dict, utilities: dict):
    """A ``Decide strategy="expected"`` leaf on these ports, ticked once; (leaf, events)."""
    k, _ = _world()
    ctx, events = context(k, START, GOAL)
    xml = ('<Decide name="decide" options="{options}" utilities="{utilities}" blocking_mo="{blocking_mo}" '
           'choice="{choice}" strategy="expected"/>')
    leaf = _leaf(tmp_path, ctx, xml, {"/options": options, "/blocking_mo": 1, "/utilities": utilities})
    leaf.tick_once()
    return leaf, events


def test_decide_expected_takes_the_smallest_expected_time_not_the_interval_midpoint(tmp_path):
    # the removal's predictive interval has the larger midpoint (25 s) but the smaller expectation
    options = {"bypass": Interval(20.0, 22.0), "remove:1": Interval(10.0, 40.0)}
    _, events = _decide_expected(tmp_path, options, {"bypass": 21.0, "remove:1": 18.5})
    assert py_trees.blackboard.Blackboard.get("/choice") == "remove:1"
    decision = [f for kind, f in events if kind == "decision"][0]
    assert decision["utilities"] == {"bypass": 21.0, "remove:1": 18.5}
    assert decision["options"]["remove:1"] == [10.0, 40.0]


def test_decide_expected_fails_when_an_option_has_no_expected_time(tmp_path):
    leaf, _ = _decide_expected(tmp_path, {"bypass": Interval(20.0, 22.0), "remove:1": Interval(1, 2)},
                               {"bypass": 21.0})
    assert leaf.status == py_trees.common.Status.FAILURE
    assert "remove:1" in leaf.feedback_message


def test_the_hindsight_reference_is_each_draws_fastest_executed_option():
    from namo_bt.bench.calibration import hindsight

    draws = [{"scenario": "warehouse-AB", "seed": 3, "options": [
        {"option": "bypass", "realised": 24.0}, {"option": "remove:1", "realised": 22.0}]},
        {"scenario": "warehouse-AB", "seed": 4, "options": []}]
    assert hindsight(draws) == {("warehouse-AB", 3): 22.0}


def test_calibration_names_a_bad_strategy_or_scenario_and_refuses_to_mix_strategies(tmp_path, capsys):
    import json

    from namo_bt.bench import cli
    from namo_bt.bench.calibration import run_calibration

    assert cli.main(["calibration", "--strategy", "teleport", "--out", str(tmp_path / "a")]) == 2
    assert "teleport" in capsys.readouterr().err
    assert cli.main(["calibration", "--scenarios", "warehouse-XYZ", "--out", str(tmp_path / "a")]) == 2
    assert "warehouse-XYZ" in capsys.readouterr().err
    assert cli.main(["overall", "--strategy", "namounc", "--out", str(tmp_path / "a")]) == 2
    assert not (tmp_path / "a").exists()
    (tmp_path / "b" / "draws").mkdir(parents=True)
    (tmp_path / "b" / "draws" / "warehouse-AB-0.json").write_text(json.dumps(
        {"scenario": "warehouse-AB", "seed": 0, "trial": 0, "options": [], "belief_holds": None}))
    with pytest.raises(SystemExit, match="strategy namounc, not namounc_expected"):
        run_calibration(tmp_path / "b", trials=1, workers=1, scenarios=["warehouse-AB"],
                        strategy="namounc_expected")


def test_the_observable_best_gives_draws_that_saw_the_same_the_same_choice():
    from namo_bt.bench.calibration import observable_best

    def draw(seed, bypass, remove, lo=20.0):
        return {"seed": seed, "options": [
            {"option": "bypass", "lo": lo, "hi": 40.0, "realised": bypass},
            {"option": "remove:2", "lo": 22.0, "hi": 44.0, "realised": remove}]}

    # seed 1 in AB (bypass 22 best) and ABE (bypass meets E: 43): one choice for both, remove (25 + 25)
    # seed 2 saw something else (its own intervals): bypass there
    draws = [draw(1, 22.0, 25.0), draw(1, 43.0, 25.0), draw(2, 21.0, 24.0, lo=19.0)]
    got = observable_best(draws)
    assert got["n_groups"] == 2
    assert got["observable_chose_fastest"] == pytest.approx(2 / 3, abs=1e-4)
    assert got["observable_regret_s"] == pytest.approx((3.0 + 0.0 + 0.0) / 3)
