"""Whole missions over Zenoh: a real namo-sim child per mission, lockstep and seeded.

Each test runs ``namo_bt.mission.run_mission`` exactly as ``namo-mission`` does and reads the
run directory it leaves behind.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from namo_bt.config import config_path
from namo_bt.mission import EXIT_FAILED, EXIT_SUCCESS, MissionOptions, run_mission


def _events(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]


def _run(tmp_path: Path, scenario: str, strategy: str = "namounc", seed: int = 0, name: str = "run"):
    result = run_mission(MissionOptions(scenario=scenario, strategy=strategy, seed=seed,
                                        out=tmp_path / name, quiet=True))
    return result, _events(result.out)


def _loads(events, success=None):
    return [e for e in events if e["event"] == "load" and e["attempted"]
            and (success is None or e["success"] == success)]


def test_room_namounc_removes_the_mo_and_arrives(tmp_path):
    result, events = _run(tmp_path, "room", seed=1)
    r = result.report
    assert result.exit_code == EXIT_SUCCESS, r["reason"]
    assert r["success"] and r["mission_time"] < 300.0
    assert _loads(events, success=True), "the only way is through the MO: it was loaded"
    assert any(e["event"] == "unload" and e["success"] for e in events)
    assert r["decisions"] and r["decisions"][0]["choice"].startswith("remove:")
    # the legs executed after the decision, each with the interval it was priced at
    legs = r["decisions"][0]["legs"]
    names = [leg["name"] for leg in legs]
    loads = names.count("load")
    assert names == ["approach", "load"] * loads + ["backout", "carry", "unload", "after"], names
    for leg in legs:
        lo, hi = leg["predicted"]
        assert 0.0 <= lo <= hi and leg["actual"] >= 0.0, leg
    assert legs[-1]["ok"], "the route after the removal reached the goal"
    assert sum(leg["actual"] for leg in legs) <= r["mission_time"]
    plan = [e for e in events if e["event"] == "estimate"][0]["options"][r["decisions"][0]["choice"]]["plan"]
    assert legs[0]["predicted"] == plan["predicted"]["approach"]
    for name in ("report.json", "events.jsonl", "tree.dot", "snapshots.txt", "trajectory.png"):
        assert (result.out / name).stat().st_size > 0, name


def test_room_priority_bypass_fails_by_the_time_limit(tmp_path):
    # the room with a 60 s limit (300 s in the shipped file): the same failure in a fifth of the run
    scenario = tmp_path / "room-60s.yaml"
    scenario.write_text("extends: room\nname: room-60s\ntime_limit: 60.0\n")
    result, events = _run(tmp_path, str(scenario), strategy="priority_bypass", seed=1)
    assert result.exit_code == EXIT_FAILED
    assert not result.report["success"] and result.report["reason"] == "time limit"
    assert result.report["mission_time"] == pytest.approx(60.0, abs=0.2)
    assert not _loads(events)


@pytest.mark.parametrize("scenario", ["warehouse-AB", "warehouse-BC"])
def test_warehouse_missions_arrive_without_contacts(tmp_path, scenario):
    result, _ = _run(tmp_path, scenario, seed=2)
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    assert result.report["collisions"] == 0


def test_warehouse_abe_prices_the_detours_unseen_mos_and_arrives(tmp_path):
    # ABE: the detour round B runs up unexplored aisles (E waits unseen at the north end of
    # aisle 3-4), so the bypass is priced with a blockage term; whichever way the decisions go,
    # the robot arrives. (On the ideal robot NAMOUnc removed B up front for this seed; on the
    # realistic one removals price higher and it goes round: docs/results.md.)
    result, events = _run(tmp_path, "warehouse-ABE", seed=0)
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    first = next(e for e in events if e["event"] == "estimate")
    bypass = first["options"]["bypass"]
    assert 0.0 < bypass["p_block"] < 1.0
    assert bypass["blocked"][0] > 0.0 and bypass["blocked"][1] > bypass["blocked"][0]
    # the bypass interval is its navigation plus that term
    assert bypass["cost"][1] == pytest.approx(bypass["nav"][1] + bypass["blocked"][1], rel=1e-6)
    assert result.report["collisions"] == 0


def test_a_hopeless_load_is_retried_m_times_then_bypassed(tmp_path):
    # ABC: every aisle mouth on the south side is blocked, the only detour is the long way round
    base = yaml.safe_load(config_path("scenarios", "warehouse-ABC.yaml").read_text())
    base["name"] = "warehouse-ABC-hopeless"
    base["prior"] = {"alpha": 60.0, "beta": 1.0}  # the executive believes loading always works
    for mo in base["mos"]:
        mo["success_rate"] = 0.0  # and it never does
    path = tmp_path / "warehouse-ABC-hopeless.yaml"
    path.write_text(yaml.safe_dump(base))
    result, events = _run(tmp_path, str(path), seed=2)
    loads = [i for i, e in enumerate(events) if e["event"] == "load" and e["attempted"]]
    assert len(loads) >= 5, "a removal was chosen and tried"
    first = loads[:5]
    assert all(not events[i]["success"] for i in first)
    assert len({events[i]["mo"] for i in first}) == 1, "M = 5 attempts on the same MO"
    after = events[first[-1] + 1:]
    nxt = next(e for e in after if e["event"] in ("plan", "load"))
    assert nxt["event"] == "plan" and nxt["node"].endswith("bypass") and nxt["ok"], nxt
    belief = events[first[-1]]
    assert (belief["alpha"], belief["beta"]) == (60.0, 6.0), "each failure updated the Beta belief"
    assert result.report["load_attempts"] == len(loads)


def test_two_runs_with_one_seed_give_identical_reports(tmp_path):
    a, _ = _run(tmp_path, "warehouse-AB", seed=4, name="a")
    b, _ = _run(tmp_path, "warehouse-AB", seed=4, name="b")
    wall = {"deliberation_time", "wall_time"}
    ra = {k: v for k, v in a.report.items() if k not in wall}
    rb = {k: v for k, v in b.report.items() if k not in wall}
    assert ra == rb


def test_a_mission_with_its_own_robot_process_is_the_experiments_mission_of_its_seed(tmp_path):
    # seed 1: B is in view from the start; the camera frame of stamp 0 is published by a reset,
    # which an experiment's worker always sends and a fresh robot process used to skip
    from namo_bt.robot_process import start_robot_process

    own, own_events = _run(tmp_path, "warehouse-AB", seed=1, name="own")
    with start_robot_process("room", 0, log_dir=tmp_path / "logs") as robot:
        reused = run_mission(MissionOptions(scenario="warehouse-AB", strategy="namounc", seed=1,
                                            out=tmp_path / "reused", connect=robot.endpoint,
                                            reset=True, quiet=True))
    first_seen = [next(e for e in ev if e["event"] == "mo_seen") for ev in (own_events, _events(reused.out))]
    assert first_seen[0]["stamp"] == first_seen[1]["stamp"] == 0.0
    wall = {"deliberation_time", "wall_time", "dropped_messages", "belief_store"}
    assert {k: v for k, v in own.report.items() if k not in wall} == \
        {k: v for k, v in reused.report.items() if k not in wall}


@pytest.mark.parametrize("strategy", ["priority_removal", "informed"])
def test_room_other_strategies_remove_the_mo_and_arrive(tmp_path, strategy):
    result, events = _run(tmp_path, "room", strategy=strategy, seed=2)
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    assert _loads(events, success=True)


def test_the_informed_reference_decides_with_the_truth_even_at_a_blockage_in_view_from_the_start(tmp_path):
    # seed 8: B is in view from the start, so the first decision comes in the first tick
    result, events = _run(tmp_path, "warehouse-ABE", strategy="informed", seed=8)
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    kinds = [e["event"] for e in events]
    assert kinds.index("plan") < kinds.index("informed") < kinds.index("decision")
    first = result.report["decisions"][0]["options"]
    assert "remove:5" in first, "E, out of sight behind the shelves, is known: the truth is in"


def test_room_an_obstacle_only_the_lidar_sees_is_driven_towards_until_identified(tmp_path):
    # seed 102: from the start the lidar sees the MO out of the camera's view; the corridor it
    # closes is the only way, so an unidentified obstacle leaves no option: drive on, read it
    result, events = _run(tmp_path, "room", seed=102)
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    assert result.report["decisions"][0]["choice"] == "remove:7"
    assert not [e for e in events if e["event"] == "estimate" and e["mo"] == -1]


def test_warehouse_abde_blocks_every_way_so_bypassing_alone_fails_and_namounc_arrives(tmp_path):
    result, _ = _run(tmp_path, "warehouse-ABDE", seed=0, name="namounc")
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    assert any(d["choice"].startswith("remove:") for d in result.report["decisions"])
    # bypassing alone: every way is tried and found blocked until the limit (120 s here, not the
    # shipped 300 s: NAMOUnc arrived in 75 s, and the failure is the same)
    limited = tmp_path / "abde-120s.yaml"
    limited.write_text("extends: warehouse-ABDE\nname: warehouse-ABDE-120s\ntime_limit: 120.0\n")
    bypass, events = _run(tmp_path, str(limited), strategy="priority_bypass", seed=0, name="bypass")
    assert bypass.exit_code == EXIT_FAILED and not _loads(events)
    assert bypass.report["reason"] == "time limit" and result.report["mission_time"] < 120.0


def test_namounc_expected_removes_b_where_the_paper_bypasses_into_e(tmp_path):
    # warehouse-ABE seed 0: the paper's intervals choose the detour through aisle 3-4 (and meet
    # E there); priced with recourse, the detour's unseen MO makes it dearer than removing B
    result, events = _run(tmp_path, "warehouse-ABE", strategy="namounc_expected", seed=0)
    assert result.exit_code == EXIT_SUCCESS, result.report["reason"]
    decision = result.report["decisions"][0]
    estimate = next(e for e in events if e["event"] == "estimate")
    expected = {n: o["expected"] for n, o in estimate["options"].items()}
    assert decision["utilities"] == pytest.approx(expected)
    assert decision["choice"] == min(expected, key=expected.get) == "remove:2"
    for name, (lo, hi) in decision["options"].items():
        assert lo <= expected[name] <= hi, name  # the expectation lies in its predictive interval
    bypass = estimate["options"]["bypass"]["recourse"]
    assert bypass["p_block"] > 0.0 and bypass["blocked_extra"] > 0.0
    removal = estimate["options"]["remove:2"]["recourse"]
    assert 1.0 < removal["expected_attempts"] < 5.0 and 0.0 < removal["p_all_fail"] < 0.05
    paper, _ = _run(tmp_path, "warehouse-ABE", strategy="namounc", seed=0, name="paper")
    assert paper.report["decisions"][0]["choice"] == "bypass"
    assert result.report["mission_time"] < paper.report["mission_time"]
