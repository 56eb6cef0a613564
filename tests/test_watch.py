"""The live view: a mission attached with --connect publishes bt/snapshot and mission/events, and
namo-watch, another process on the same robot endpoint, prints the tree."""

from __future__ import annotations

import json
import subprocess
import sys
from itertools import pairwise
from pathlib import Path

from namo_bt import protocol as P
from namo_bt.mission import MissionOptions, run_mission
from namo_bt.robot_process import start_robot_process


def test_namo_watch_prints_the_live_tree_of_a_connected_mission(tmp_path):
    with start_robot_process("room", seed=1) as robot:
        watch = subprocess.Popen([str(Path(sys.executable).with_name("namo-watch")), "--connect",
                                  robot.endpoint, "--once", "--timeout", "60"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            result = run_mission(MissionOptions(scenario="room", seed=1, connect=robot.endpoint,
                                                out=tmp_path / "run", quiet=True))
            out, err = watch.communicate(timeout=60)
        finally:
            watch.kill()
    assert result.report["success"], result.report["reason"]
    assert watch.returncode == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("--- t=")
    assert lines[1] == "* mission"
    assert any(line.strip().startswith("✓ wait_for_robot") for line in lines)
    assert any("follow_path" in line and "m to go" in line for line in lines)
    # parents before children: each node is indented one level under its parent
    depths = [(len(line) - len(line.lstrip())) // 4 for line in lines[1:]]
    assert all(b <= a + 1 for a, b in pairwise(depths))


def test_events_on_the_wire_match_the_run_directory(tmp_path):
    import zenoh

    got: list[dict] = []
    with start_robot_process("room", seed=1) as robot:
        cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        try:
            session.declare_subscriber(P.key(P.MISSION_EVENTS),
                                       lambda s: got.append(json.loads(s.payload.to_bytes())))
            result = run_mission(MissionOptions(scenario="room", seed=1, connect=robot.endpoint,
                                                out=tmp_path / "run", quiet=True))
        finally:
            session.close()
    on_disk = [json.loads(line) for line in (result.out / "events.jsonl").read_text().splitlines()]
    decisions = [e for e in got if e["event"] == "decision"]
    assert decisions and decisions == [e for e in on_disk if e["event"] == "decision"]
