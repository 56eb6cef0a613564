"""Ctrl-C (SIGINT) and SIGTERM during a mission: a real namo-mission process driving a real
robot process. The executive stops the robot (its last command is a stop), writes report.json
with ``success: false, reason: "interrupted"`` and exits 130 or 143 (128 + the signal)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt.robot_process import start_robot_process

MISSION = str(Path(sys.executable).with_name("namo-mission"))
EXIT_TIMEOUT_S = 60.0  # the picture and the interpreter's teardown on a loaded machine


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_robot_and_writes_the_report(tmp_path, sig):
    import zenoh

    run = tmp_path / "run"
    with start_robot_process("warehouse-AB", seed=2, clock="realtime", rtf=1.0) as robot:
        truth, commands = [], []
        cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        session.declare_subscriber(P.key(P.TRUTH_POSE), lambda s: truth.append(json.loads(s.payload.to_bytes())))
        session.declare_subscriber(P.key(P.CMD_VEL), lambda s: commands.append(json.loads(s.payload.to_bytes())))
        mission = subprocess.Popen([MISSION, "--scenario", "warehouse-AB", "--seed", "2", "--connect",
                                    robot.endpoint, "--clock", "realtime", "--out", str(run), "--quiet",
                                    "--fresh"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_until(lambda: truth and abs(truth[-1]["v"]) > 0.2, 60.0, interval=0.02,
                       message="the robot drives")
            os.kill(mission.pid, sig)
            try:
                _, stderr = mission.communicate(timeout=EXIT_TIMEOUT_S)
            except subprocess.TimeoutExpired:  # say all it said: where the bag writer waits, if it logged that
                mission.kill()
                pytest.fail(f"no exit {EXIT_TIMEOUT_S:.0f} s after the signal; its stderr:\n{mission.communicate()[1]}")
            stopped_at = truth[-1]["stamp"]
            wait_until(lambda: truth[-1]["stamp"] >= stopped_at + 1.0, 30.0, interval=0.02,
                       message="truth keeps coming for 1 s of robot time")
        finally:
            mission.kill()
            session.close()
    assert mission.returncode == 128 + sig, (mission.returncode, stderr)
    assert "Traceback" not in stderr and "interrupted" in stderr, stderr
    report = json.loads((run / "report.json").read_text())
    assert report["success"] is False and report["reason"] == "interrupted"
    assert (commands[-1]["v"], commands[-1]["w"]) == (0.0, 0.0), "the executive's last command is a stop"
    after = [t for t in truth if t["stamp"] >= stopped_at + 0.8]
    assert after and all(abs(t["v"]) < 0.02 and abs(t["w"]) < 0.02 for t in after), after[:5]
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    assert events[-1]["event"] == "mission_end" and events[-1]["reason"] == "interrupted"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_start_up_writes_the_report(tmp_path, sig):
    """issue 29, part 6: the executive waits for a robot that is not there yet (a router, no
    robot behind it); a signal then still leaves report.json, reason "interrupted"."""
    from netfaults import Router

    from namo_bt.robot_process import free_port

    run = tmp_path / "run"
    router = Router(f"tcp/127.0.0.1:{free_port()}")
    try:
        router.start()
        mission = subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--connect", router.endpoint,
                                    "--out", str(run), "--quiet", "--fresh"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            # the map is written before the link opens: the executive is waiting for the robot
            wait_until(lambda: (run / "map.yaml").exists() or mission.poll() is not None, 60.0,
                       message="the executive started")
            time.sleep(1.0)
            assert mission.poll() is None, mission.communicate()
            os.kill(mission.pid, sig)
            _, stderr = mission.communicate(timeout=EXIT_TIMEOUT_S)
        finally:
            mission.kill()
    finally:
        router.close()
    assert mission.returncode == 128 + sig, (mission.returncode, stderr)
    assert "Traceback" not in stderr and "interrupted" in stderr and str(run) in stderr, stderr
    report = json.loads((run / "report.json").read_text())
    assert report["success"] is False and report["reason"] == "interrupted" and report["started"] is False
    assert report["failure"] == "INTERRUPTED" and report["signal"] == signal.Signals(sig).name


def test_a_process_that_hangs_after_a_signal_exits_with_every_threads_stack(tmp_path):
    """namo_bt.interrupts' watchdog: whatever still hangs after a signal, the process exits
    (1, faulthandler's) with every thread's stack on stderr."""
    script = tmp_path / "hang.py"
    script.write_text(textwrap.dedent("""
        import signal, threading
        from namo_bt import interrupts
        interrupts.EXIT_WATCHDOG_S = 1.0
        def raiser(signum):
            raise KeyboardInterrupt(signum)
        def stuck_for_ever():
            lock = threading.Lock()
            lock.acquire()
            lock.acquire()
        interrupts.install(raiser)
        with interrupts.deferred():
            signal.raise_signal(signal.SIGTERM)
            stuck_for_ever()
    """))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done
    assert "Timeout" in done.stderr and "stuck_for_ever" in done.stderr, done.stderr
