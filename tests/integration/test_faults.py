"""The robot process dies mid-mission: the executive notices at once, writes its report with the
reason and exits 3 (design section 8).

Where the time goes between the signal and the exit (measured with 4 CPU burners on 2 cores,
load average 8-11, against idle): the notice itself, from the signal to ``report.json``, is
0.01-0.03 s idle and at most 0.13 s loaded for a kill (the closed connection tells), and the
lease (1.00 s) for a hang, loaded or not. After it the executive draws ``trajectory.png``
(0.6 s idle, 5-12 s loaded), closes its session (after a hang that waits for the reconnection
handshake, at most the executive's open timeout: its 1 s lease) and the interpreter tears down
(0.3-0.5 s idle, 3-5 s loaded). So the notice is checked against the robot-side lease, and the
exit only for its code and a generous bound: its time is CPU work that a loaded machine
stretches.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path

import pytest

from waits import wait_until

from namo_bt.robot_process import start_robot_process

MISSION = str(Path(sys.executable).with_name("namo-mission"))

# The Zenoh lease (transport/link/tx/lease) the robot processes of these tests announce: a hung
# robot's liveliness token goes, and its session is declared dead, after about this long.
LEASE_S = 1.0
# The grace of configs/robot.yaml (link.grace): how long the executive waits for a robot it
# cannot reach before it gives up, "link lost".
GRACE_S = 3.0
# Beyond the lease: the executive looks at the token every millisecond during a step query and
# every tick (0.05 s) in realtime, then writes its report; on a loaded machine a process can
# wait its turn for a CPU for a good fraction of a second.
NOTICE_ALLOWANCE_S = 1.0
# The exit comes after the picture, the session close and the interpreter's teardown: CPU work
# that a loaded machine stretches (12 s seen with load average 11); only a hang would exceed it.
EXIT_TIMEOUT_S = 60.0


def _has_event(run: Path, kind: str) -> bool:
    events = run / "events.jsonl"
    return events.exists() and f'"event": "{kind}"' in events.read_text()


def _signal_mid_mission(tmp_path: Path, robot, sig: int, extra=()) -> tuple[subprocess.Popen, Path, float, float]:
    """Run a room mission against ``robot``; once the tree has planned its path (the robot
    drives), send ``sig`` to the robot process. Returns the finished mission, its run directory,
    the seconds from the signal to the report and those to the mission's exit (the robot is
    left as the signal left it)."""
    run = tmp_path / "run"
    mission = subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--connect",
                                robot.endpoint, "--out", str(run), "--quiet", "--fresh", *extra],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: _has_event(run, "plan") or mission.poll() is not None, 60.0,
                   message="the mission did not plan its path")
        assert mission.poll() is None, mission.communicate()[1]
        sent = time.monotonic()
        os.kill(robot.pid, sig)
        report = run / "report.json"
        wait_until(lambda: report.exists() or mission.poll() is not None, EXIT_TIMEOUT_S, interval=0.005)
        noticed = time.monotonic() - sent
        mission.wait(timeout=EXIT_TIMEOUT_S)
        return mission, run, noticed, time.monotonic() - sent
    finally:
        mission.kill()


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_robot_killed_mid_mission_exits_3_with_a_report(tmp_path, clock):
    extra = ["--clock", clock] + (["--rtf", "1"] if clock == "realtime" else [])
    with start_robot_process("room", seed=1, clock=clock, rtf=1.0 if clock == "realtime" else None,
                             lease_ms=int(LEASE_S * 1000)) as robot:
        mission, run, noticed, exited = _signal_mid_mission(tmp_path, robot, signal.SIGKILL, extra)
    assert mission.returncode == 3, (mission.returncode, mission.stderr.read())
    report = json.loads((run / "report.json").read_text())
    assert report["reason"].startswith("robot lost") and not report["success"]
    # a killed process's connection closes at once: noticed well before its lease could expire
    assert noticed < LEASE_S, f"noticed and reported {noticed:.2f} s after the kill (exit {exited:.2f} s)"


def test_no_robot_at_the_endpoint_exits_3(tmp_path):
    r = subprocess.run([MISSION, "--connect", "tcp/127.0.0.1:9", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 3
    assert "cannot reach the robot" in r.stderr and "Traceback" not in r.stderr


def test_a_hung_robot_is_noticed_at_its_lease_plus_the_grace(tmp_path):
    """SIGSTOP: the process lives but answers nothing; its token goes at the 1 s lease. A hung
    robot cannot be told from a cut link (its kernel still accepts connections): the executive
    waits the grace (robot.yaml link.grace, 3 s) for it, then fails "link lost" (issue 29)."""
    with start_robot_process("room", seed=1, lease_ms=int(LEASE_S * 1000)) as robot:
        try:
            mission, run, noticed, exited = _signal_mid_mission(tmp_path, robot, signal.SIGSTOP)
        finally:
            os.kill(robot.pid, signal.SIGCONT)
    # -6 here was the Zenoh close still running on a daemon thread when the interpreter finalised
    assert mission.returncode == 3, (mission.returncode, mission.stderr.read())
    report = json.loads((run / "report.json").read_text())
    assert report["reason"] == f"link lost for {GRACE_S:.1f} s (robot unreachable)", report["reason"]
    assert GRACE_S < noticed < LEASE_S + GRACE_S + NOTICE_ALLOWANCE_S, \
        f"noticed and reported {noticed:.2f} s after the hang (lease {LEASE_S} s, grace {GRACE_S} s, exit {exited:.2f} s)"


def test_the_robot_stops_when_the_executive_is_killed(tmp_path):
    """The 0.5 s command watchdog on the robot clock: a killed executive sends nothing more."""
    import zenoh

    from namo_bt.transport import protocol as P

    with start_robot_process("warehouse-AB", seed=2, clock="realtime", rtf=1.0) as robot:
        truth = []
        cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        session.declare_subscriber(P.key(P.TRUTH_POSE), lambda s: truth.append(json.loads(s.payload.to_bytes())))
        mission = subprocess.Popen([MISSION, "--scenario", "warehouse-AB", "--seed", "2", "--connect",
                                    robot.endpoint, "--clock", "realtime", "--out", str(tmp_path / "run"),
                                    "--quiet", "--fresh"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait_until(lambda: truth and abs(truth[-1]["v"]) > 0.2, 60.0, interval=0.02,
                       message="the robot drives")
            os.kill(mission.pid, signal.SIGKILL)
            mission.wait(timeout=10)
            killed_at = truth[-1]["stamp"]
            wait_until(lambda: truth[-1]["stamp"] >= killed_at + 1.5, 30.0, interval=0.02,
                       message="truth keeps coming for 1.5 s of robot time")
            # the watchdog fires 0.5 s after the last command; braking at the acceleration
            # limits (0.8 m/s^2, 2.5 rad/s^2) from at most 0.5 m/s, 1.2 rad/s takes <= 0.5 s more
            braking = [t for t in truth if killed_at + 0.55 <= t["stamp"] < killed_at + 1.1]
            stopped = [t for t in truth if t["stamp"] >= killed_at + 1.1]
            assert braking and stopped, "truth keeps coming"
            speeds = [abs(t["v"]) + 0.3 * abs(t["w"]) for t in braking]
            assert all(b <= a + 1e-3 for a, b in pairwise(speeds)), "slowing down"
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
        wait_until(lambda: _has_event(run, "plan"), 60.0, message="the mission did not plan its path")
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
