"""The room mission whose loaded turn touched the north wall (random choice, seed 40), over a
robot process: it now nudges ahead before it turns and touches nothing
(``namo_bt.planning.turn_sweep``; its unit tests are ``tests/unit/test_turn_sweep.py``)."""

from __future__ import annotations

import json


def test_the_room_mission_whose_loaded_turn_touched_the_wall_nudges_ahead_and_touches_nothing(tmp_path):
    """Room, random choice, seed 40: the robot stood 11 cm nearer the north wall than its pose
    estimate said, backed out along the wall, and its first loaded turn swung the MO's rear
    corner into the wall (either way round, the lidar shows). It now drives ahead first."""
    from namo_bt.mission import MissionOptions, run_mission

    out = tmp_path / "run"
    report = run_mission(MissionOptions(scenario="room", strategy="random_choice", seed=40, out=out,
                                        quiet=True)).report
    assert report["success"], report["reason"]
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    nudges = [e for e in events if e["event"] == "nudge"]
    assert nudges and nudges[0]["clearance"] < 0.0 <= nudges[0]["clearance_after"], nudges
    assert report["collisions"] == 0, report["contacts"]
