"""The robot process dies mid-mission: the executive notices at once, writes its report with the
reason and exits 3 (design section 8)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from namo_bt.robot_process import start_robot_process

MISSION = str(Path(sys.executable).with_name("namo-mission"))


def _wait_for_start(run: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    events = run / "events.jsonl"
    while time.monotonic() < deadline:
        if events.exists() and "mission_start" in events.read_text():
            return
        time.sleep(0.05)
    raise AssertionError("the mission did not start")


def _signal_mid_mission(tmp_path: Path, robot, sig: int, extra=()) -> tuple[subprocess.Popen, Path, float]:
    """Run a room mission against ``robot``, send ``sig`` to the robot process half a second
    after it started; returns the finished mission, its run directory and the seconds from the
    signal to the mission's exit (the robot is left as the signal left it)."""
    run = tmp_path / "run"
    mission = subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--connect",
                                robot.endpoint, "--out", str(run), "--quiet", "--fresh", *extra],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_start(run)
        time.sleep(0.5)
        sent = time.monotonic()
        os.kill(robot.pid, sig)
        mission.wait(timeout=30)
        return mission, run, time.monotonic() - sent
    finally:
        mission.kill()


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_robot_killed_mid_mission_exits_3_with_a_report(tmp_path, clock):
    extra = ["--clock", clock] + (["--rtf", "1"] if clock == "realtime" else [])
    with start_robot_process("room", seed=1, clock=clock, rtf=1.0 if clock == "realtime" else None) as robot:
        mission, run, waited = _signal_mid_mission(tmp_path, robot, signal.SIGKILL, extra)
    assert mission.returncode == 3, mission.stderr.read()
    report = json.loads((run / "report.json").read_text())
    assert report["reason"].startswith("robot lost") and not report["success"]
    assert waited < 3.0, f"noticed and reported {waited:.2f} s after the kill"


def test_no_robot_at_the_endpoint_exits_3(tmp_path):
    r = subprocess.run([MISSION, "--connect", "tcp/127.0.0.1:9", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 3
    assert "cannot reach the robot" in r.stderr and "Traceback" not in r.stderr


def test_a_hung_robot_is_noticed_at_its_lease(tmp_path):
    """SIGSTOP: the process lives but answers nothing; its token goes at the 1 s lease."""
    with start_robot_process("room", seed=1, lease_ms=1000) as robot:
        try:
            mission, run, waited = _signal_mid_mission(tmp_path, robot, signal.SIGSTOP)
        finally:
            os.kill(robot.pid, signal.SIGCONT)
    assert mission.returncode == 3, mission.stderr.read()
    report = json.loads((run / "report.json").read_text())
    assert report["reason"].startswith("robot lost")
    assert waited < 4.0, f"noticed and reported {waited:.2f} s after the hang"


def test_the_robot_stops_when_the_executive_is_killed(tmp_path):
    """The 0.5 s command watchdog on the robot clock: a killed executive sends nothing more."""
    import zenoh

    from namo_bt import protocol as P

    with start_robot_process("warehouse-AB", seed=2, clock="realtime", rtf=1.0) as robot:
        truth = []
        cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        session.declare_subscriber(P.key(P.TRUTH_POSE), lambda s: truth.append(json.loads(s.payload.to_bytes())))
        mission = subprocess.Popen([MISSION, "--scenario", "warehouse-AB", "--seed", "2", "--connect",
                                    robot.endpoint, "--clock", "realtime", "--out", str(tmp_path / "run"),
                                    "--quiet", "--fresh"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not (truth and abs(truth[-1]["v"]) > 0.2):
                time.sleep(0.02)
            assert truth and abs(truth[-1]["v"]) > 0.2, "the robot drives"
            os.kill(mission.pid, signal.SIGKILL)
            mission.wait(timeout=10)
            killed_at = truth[-1]["stamp"]
            time.sleep(1.5)
            # the watchdog fires 0.5 s after the last command; braking at the acceleration
            # limits (0.8 m/s^2, 2.5 rad/s^2) from at most 0.5 m/s, 1.2 rad/s takes <= 0.5 s more
            braking = [t for t in truth if killed_at + 0.55 <= t["stamp"] < killed_at + 1.1]
            stopped = [t for t in truth if t["stamp"] >= killed_at + 1.1]
            assert braking and stopped, "truth keeps coming"
            speeds = [abs(t["v"]) + 0.3 * abs(t["w"]) for t in braking]
            assert all(b <= a + 1e-3 for a, b in zip(speeds, speeds[1:])), "slowing down"
            assert all(abs(t["v"]) < 0.02 and abs(t["w"]) < 0.02 for t in stopped), \
                [(t["stamp"], t["v"], t["w"]) for t in stopped[:6]]
        finally:
            mission.kill()
            session.close()


def test_a_restarted_robot_process_fails_the_mission_cleanly(tmp_path):
    """A new robot process on the same endpoint is a new world: the executive does not resume."""
    first = start_robot_process("room", seed=1, clock="realtime", rtf=1.0)
    port = first.endpoint.rsplit(":", 1)[1]
    run = tmp_path / "run"
    mission = subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--connect", first.endpoint,
                                "--clock", "realtime", "--out", str(run), "--quiet", "--fresh"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    second = None
    try:
        _wait_for_start(run)
        time.sleep(0.5)
        os.kill(first.pid, signal.SIGKILL)
        first.proc.wait(10)
        second = subprocess.Popen([str(Path(sys.executable).with_name("namo-sim")), "--scenario", "room",
                                   "--seed", "1", "--clock", "realtime", "--listen", f"tcp/127.0.0.1:{port}"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        mission.wait(timeout=30)
    finally:
        mission.kill()
        if second is not None:
            second.terminate()
            second.wait(10)
    assert mission.returncode == 3
    assert json.loads((run / "report.json").read_text())["reason"].startswith("robot lost")
