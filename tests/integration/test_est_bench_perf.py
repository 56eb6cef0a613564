"""``namo-bench``: the perf subcommand's estimator section and the pending subcommands."""

import json

import pytest

from namo_bt.bench import cli, perf


def test_every_subcommand_has_a_handler():
    assert set(cli.COMMANDS) == set(cli.HANDLERS)
    assert not cli.PENDING


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["nonsense"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        cli.main(["perf", "--trials", "0"])
    assert exc.value.code == 2
    assert cli.main(["perf", "--sections", "nope"]) == 2
    assert "unknown" in capsys.readouterr().err


def _small_estimators(trials=None, seed=0):
    """A small GP keeps these tests fast; the command itself uses 1500 training points."""
    return perf.perf_estimators(trials=trials, seed=seed, n_train=150)


def test_run_perf_writes_summary(tmp_path, monkeypatch):
    monkeypatch.setitem(perf.SECTIONS, "estimators", _small_estimators)
    lines = []
    summary = perf.run_perf(tmp_path, ["estimators"], trials=5, echo=lines.append)
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written == json.loads(json.dumps(summary))
    est = written["estimators"]
    for key in ("trajectory_blockage_200_ms", "removal_cost_interval_ms", "gp_predict_100_ms", "gp_predict_100_1thread_ms"):
        assert est[key]["n"] == 5
        assert 0.0 < est[key]["min"] <= est[key]["p50"] <= est[key]["p99"]
    assert est["gp_predict_100_ms"]["n_train"] == 150
    assert est["gp_predict_100_1thread_ms"]["blas_threads"] == 1
    assert written["machine"]["cpu_count"] >= 1 and written["machine"]["python"]
    # keys this build cannot measure are absent, not faked
    for key in ("decision_cycle_ms", "planner_query_ms", "sim_rtf", "step_rtt_ms"):
        assert key not in written
    table = "\n".join(lines)
    assert "estimators.gp_predict_100_ms" in table and "summary.json" in table


def test_sections_registered():
    assert {"estimators", "planner"} <= set(perf.SECTIONS)
    with pytest.raises(ValueError, match="unknown perf section"):
        perf.run_perf("/nonexistent", ["nope"])


def test_cli_perf(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(perf.SECTIONS, "estimators", _small_estimators)
    assert cli.main(["perf", "--out", str(tmp_path / "p"), "--trials", "3", "--sections", "estimators"]) == 0
    assert (tmp_path / "p" / "summary.json").exists()
    assert "removal_cost_interval_ms" in capsys.readouterr().out


def test_faults_section_times_the_notice_and_the_exit():
    faults = perf.perf_faults(trials=1)["faults"]
    lease = faults["lease_ms"]
    for kind in ("kill", "hang"):
        notice, exit_ = faults[f"{kind}_notice_ms"], faults[f"{kind}_exit_ms"]
        assert notice["n"] == exit_["n"] == 1
        assert 0.0 < notice["p50"] < exit_["p50"]
    # a killed robot's connection closes at once; a hung one is noticed only at its lease
    assert faults["kill_notice_ms"]["p50"] < lease <= faults["hang_notice_ms"]["p50"] + 0.5 * lease
