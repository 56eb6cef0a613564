"""The live view: a mission attached with --connect publishes bt/snapshot and mission/events, and
namo-watch, another process on the same robot endpoint, prints the tree."""

from __future__ import annotations

import json
import subprocess
import sys
from itertools import pairwise
from pathlib import Path

from namo_bt.transport import protocol as P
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
    lines = [line for line in lines[lines.index(next(x for x in lines if x.startswith("--- t="))):]
             if not line.startswith("[t=")]  # the snapshot, without the events' lines
    assert lines[0].startswith("--- t=")
    assert lines[1] == "* mission"
    assert any(line.strip().startswith("✓ plan_to_goal") for line in lines)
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


def _advance_robot_clock(endpoint: str, seconds: float) -> float:
    """Let a lockstep robot run ``seconds`` before the mission, as one attached with --connect
    may have; returns its clock."""
    from namo_bt.transport.namo_wire import namo_link

    link = namo_link(endpoint)
    try:
        stamp = 0.0
        for _ in range(round(seconds / 0.1)):
            stamp = link.step(0.1)
        return stamp
    finally:
        link.close()


def _times(lines: list[str]) -> list[float]:
    return [float(line[3:line.index(" s]")]) for line in lines if line.startswith("[t=")]


def test_namo_watch_waits_says_decisions_as_namo_mission_does_and_exits_after_the_mission(tmp_path, capsys):
    import time

    with start_robot_process("room", seed=1) as robot:
        assert _advance_robot_clock(robot.endpoint, 20.0) >= 20.0
        watch = subprocess.Popen([str(Path(sys.executable).with_name("namo-watch")), "--connect",
                                  robot.endpoint, "--timeout", "120"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            first = watch.stdout.readline()  # type: ignore[union-attr]
            result = run_mission(MissionOptions(scenario="room", seed=1, connect=robot.endpoint,
                                                out=tmp_path / "run"))
            ended = time.monotonic()
            out, err = watch.communicate(timeout=30)
            waited = time.monotonic() - ended
        finally:
            watch.kill()
    assert result.report["success"], result.report["reason"]
    assert first.startswith("namo-watch: waiting for a mission of robot robot0 at tcp/")
    assert watch.returncode == 0 and waited < 10.0, (err, waited)  # it left after mission_end
    mission = [line for line in capsys.readouterr().out.splitlines() if line.startswith("[t=")]
    watched = [line for line in out.splitlines() if line.startswith("[t=")]
    # one clock, the mission's, although the robot clock stood at 20 s when it started
    assert mission[0].startswith("[t=   0.00 s] mission_start:") and watched[0] == mission[0]
    assert max(_times(mission)) <= result.report["mission_time"] + 0.2
    assert _times(mission) == sorted(_times(mission))
    decisions = [line for line in mission if "decision at MO" in line]
    assert decisions and decisions == [line for line in watched if "decision at MO" in line]
    assert watched[-1].startswith("[t=") and "mission_end: success=True" in watched[-1]
    headers = [line for line in out.splitlines() if line.startswith("--- t=")]
    assert headers and float(headers[0].split("=")[1].split()[0]) < 1.0  # snapshots: mission time too


def test_namo_watch_says_an_unreachable_endpoint_without_source_paths():
    r = subprocess.run([str(Path(sys.executable).with_name("namo-watch")), "--connect",
                        "tcp/127.0.0.1:9", "--timeout", "5"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "namo-watch: cannot connect to tcp/127.0.0.1:9" in r.stderr
    assert ".rs:" not in r.stderr and "/root/.cargo" not in r.stderr, r.stderr
