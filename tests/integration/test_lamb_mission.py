"""Strategy ``lamb`` over a robot process (issue 27): a room mission and a warehouse-AB
mission, lockstep and seeded, each a real namo-sim child, as ``namo-mission --strategy lamb``.

The room's only way is through its MO: LaMB finds no path under the visibility constraint nor a
relaxed one, searches through the MOs and removes the MO (back-chaining), then reaches the goal.
In warehouse-AB it goes round the MOs it sees, looking before each step into unseen space.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from namo_bt.mission import EXIT_SUCCESS, MissionOptions, run_mission


def _run(tmp_path: Path, scenario: str, seed: int):
    result = run_mission(MissionOptions(scenario=scenario, strategy="lamb", seed=seed,
                                        out=tmp_path / scenario, quiet=True))
    events = [json.loads(line) for line in (result.out / "events.jsonl").read_text().splitlines()]
    return result, events


def _plans(events):
    return [e for e in events if e["event"] == "lamb_plan"]


@pytest.mark.timeout(420)
def test_room_lamb_removes_the_mo_and_arrives_without_contact(tmp_path):
    result, events = _run(tmp_path, "room", 0)
    r = result.report
    assert result.exit_code == EXIT_SUCCESS, r["reason"]
    assert r["success"] and r["mission_time"] < 300.0 and r["collisions"] == 0
    plans = _plans(events)
    removal = [p for p in plans if p["plan"] == "remove"]
    assert removal and removal[0]["mo"] == 7
    assert removal[0]["steps"][:3] == ["constrained:none", "relaxed:none", "through_mos:found"]
    assert any(e["event"] == "load" and e["success"] for e in events)
    assert any(e["event"] == "unload" and e["success"] for e in events)
    assert plans[-1]["plan"] == "goal"
    for p in plans:  # every decision says what it cost
        assert p["wall"] > 0 and p["cpu"] >= 0 and p["lattice"] > 0


@pytest.mark.timeout(600)
def test_warehouse_ab_lamb_goes_round_and_arrives_without_contact(tmp_path):
    result, events = _run(tmp_path, "warehouse-AB", 0)
    r = result.report
    assert result.exit_code == EXIT_SUCCESS, r["reason"]
    assert r["success"] and r["mission_time"] < 300.0 and r["collisions"] == 0
    plans = _plans(events)
    assert plans and plans[-1]["plan"] == "goal"
    assert not [e for e in events if e["event"] == "load"]  # a way round exists: LaMB removes nothing
    assert {e["reason"] for e in events if e["event"] == "lamb_stop"} <= {"unseen", "new_mo"}
