"""Riding through a network fault (issue 29): real processes, real Zenoh sessions, on loopback.

- The router between the executive and the robot is killed and started again mid-mission: an
  outage shorter than ``robot.yaml`` ``link.grace`` (3 s) pauses the mission, which then reaches
  its goal without contact; a longer one ends it, exit 3, "link lost", the robot stopped.
- A TCP proxy between the executive and the robot adds 100 ms of latency with jitter and cuts
  the link for a while: the realtime mission still reaches its goal.
- A load that ends during an outage: its status put is lost with the link, and the re-claim
  tells the executive at once how it ended (not at the leaf's own timeout).

These tests must fail without the grace: ``NAMO_TEST_LINK_GRACE=0`` runs them with
``link.grace: 0`` in both processes' robot.yaml (then every outage ends the mission, "robot
lost"). The kill of the robot itself (exit 3 at once, "robot lost") is ``test_faults.py``'s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
import zenoh

from netfaults import LinkProxy, Router, robot_yaml
from waits import wait_until

from namo_bt.robot_process import free_port, start_robot_process
from namo_bt.transport.link import LinkError
from namo_bt.transport import protocol as P
from namo_bt.transport.namo_wire import namo_link

MISSION = str(Path(sys.executable).with_name("namo-mission"))
GRACE_S = float(os.environ.get("NAMO_TEST_LINK_GRACE", "3.0"))
LEASE_S = 1.0  # both processes' Zenoh lease: a cut link is noticed after about this long
# a realtime mission on a busy machine: the mission itself is about 30 s of robot time
MISSION_TIMEOUT_S = 240.0
START_TIMEOUT_S = 90.0


def _events(run: Path) -> list[dict]:
    path = run / "events.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:  # the line being written
            break
    return out


def _driving(run: Path, mission: subprocess.Popen, after: float = 2.0) -> None:
    """Wait (bounded) until the mission planned its path, then ``after`` seconds more (the
    realtime robot drives meanwhile)."""
    wait_until(lambda: mission.poll() is not None or any(e.get("event") == "plan" and e.get("ok")
                                                         for e in _events(run)),
               START_TIMEOUT_S, interval=0.05, message="the mission did not plan its path")
    assert mission.poll() is None, mission.communicate()[1][-3000:]
    time.sleep(after)
    assert mission.poll() is None, mission.communicate()[1][-3000:]


def _mission(run: Path, endpoint: str, robot_cfg: Path) -> subprocess.Popen:
    return subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--connect", endpoint,
                             "--clock", "realtime", "--rtf", "1", "--robot-config", str(robot_cfg),
                             "--out", str(run), "--quiet", "--fresh"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(mission: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = mission.communicate(timeout=MISSION_TIMEOUT_S)
    finally:
        mission.kill()
    return mission.returncode, err


def _outage(events: list[dict]) -> tuple[list[dict], list[dict]]:
    return ([e for e in events if e["event"] == "link_down"], [e for e in events if e["event"] == "link_up"])


@pytest.fixture
def router_and_robot(tmp_path):
    """A router (restartable on its port) and a realtime robot process connected to it only."""
    router = Router(f"tcp/127.0.0.1:{free_port()}")
    cfg = robot_yaml(tmp_path, GRACE_S)
    robot = None
    try:
        router.start()
        robot = start_robot_process("room", seed=1, clock="realtime", rtf=1.0, lease_ms=int(LEASE_S * 1000),
                                    robot_config=cfg, extra_args=["--connect", router.endpoint],
                                    log_dir=tmp_path / "robot")
        yield router, robot, cfg
    finally:
        if robot is not None:
            robot.stop()
        router.close()


@pytest.mark.parametrize("outage_s", [1.0, 2.0])
def test_a_short_router_outage_pauses_the_mission(tmp_path, router_and_robot, outage_s):
    router, robot, cfg = router_and_robot
    run = tmp_path / "run"
    mission = _mission(run, router.endpoint, cfg)
    try:
        _driving(run, mission)
        router.kill()
        time.sleep(outage_s)
        router.start()
        code, err = _finish(mission)
    finally:
        mission.kill()
    report = json.loads((run / "report.json").read_text())
    assert code == 0 and report["success"], (code, report["reason"], err[-3000:])
    down, up = _outage(_events(run))
    assert len(down) == 1 and len(up) == 1, (down, up)
    # the outage as the executive saw it: from the token's loss to the re-claim
    assert outage_s * 0.8 <= up[0]["outage"] < GRACE_S, up
    assert report["outages"] == [up[0]["outage"]]
    # the robot clock ran on through it (the mission time counts it; the stuck timers skip it)
    assert up[0]["paused"] >= outage_s * 0.8, up
    assert not _contacts_near(report, down[0]["t"], up[0]["outage"]), report["contacts"]
    print(f"\n{outage_s:.0f} s router outage: {up[0]['outage']:.2f} s without the robot, mission time "
          f"{report['mission_time']:.1f} s, {report['collisions']} contacts in all")


def _contacts_near(report: dict, down_t: float, outage: float, after: float = 5.0) -> list[dict]:
    """The contacts that began between the link's loss and ``after`` seconds (robot clock)
    past its return: the outage's. A realtime mission on a machine this loaded (load average
    10-20 on 2 cores) grazes a wall now and then with no outage at all, minutes away from it."""
    return [c for c in report["contacts"] if down_t <= c["stamp"] <= down_t + outage + after]


def test_a_long_router_outage_ends_the_mission_link_lost(tmp_path, router_and_robot):
    router, robot, cfg = router_and_robot
    run = tmp_path / "run"
    mission = _mission(run, router.endpoint, cfg)
    try:
        _driving(run, mission)
        router.kill()
        killed = time.monotonic()
        code, err = _finish(mission)  # ends during the outage: nothing to wait for
        ended = time.monotonic() - killed
    finally:
        mission.kill()
    report = json.loads((run / "report.json").read_text())
    assert code == 3, (code, report["reason"], err[-3000:])
    assert report["reason"] == f"link lost for {GRACE_S:.1f} s (robot unreachable)", report["reason"]
    assert report["failure"] == "LINK_LOST"
    assert ended >= GRACE_S, ended
    down, up = _outage(_events(run))
    assert len(down) == 1 and not up
    # 6 s after the kill the router comes back: the robot stands still, its lease lapsed
    time.sleep(max(0.0, 6.0 - (time.monotonic() - killed)))
    router.start()
    poses: list[dict] = []
    session = zenoh.open(P.zenoh_session_config(P.zenoh_config(listen=[], connect=[router.endpoint],
                                                               mode="client")))
    try:
        session.declare_subscriber(P.key(P.TRUTH_POSE), lambda s: poses.append(json.loads(s.payload.to_bytes())))
        wait_until(lambda: len(poses) >= 10, 30.0, interval=0.05, message="the robot's truth through the router")
    finally:
        session.close()
    assert all(abs(p["v"]) < 0.02 and abs(p["w"]) < 0.02 for p in poses[-10:]), poses[-3:]
    wait_until(lambda: "lapsed" in robot.log_tail(200), 10.0, interval=0.1,
               message="the robot process says the lease lapsed")


def test_a_cut_link_under_latency_is_ridden_through(tmp_path):
    """A proxy between executive and robot: 100 ms +- 30 ms each way the whole mission, and a
    2 s cut while it drives. The realtime mission reaches its goal."""
    cfg = robot_yaml(tmp_path, GRACE_S)
    with start_robot_process("room", seed=1, clock="realtime", rtf=1.0, lease_ms=int(LEASE_S * 1000),
                             robot_config=cfg, log_dir=tmp_path / "robot") as robot:
        proxy = LinkProxy(int(robot.endpoint.rsplit(":", 1)[1]), latency=0.1, jitter=0.03, seed=1)
        run = tmp_path / "run"
        mission = _mission(run, proxy.endpoint, cfg)
        try:
            _driving(run, mission)
            proxy.cut()
            time.sleep(2.0)
            proxy.restore()
            code, err = _finish(mission)
        finally:
            mission.kill()
            proxy.close()
    report = json.loads((run / "report.json").read_text())
    assert code == 0 and report["success"], (code, report["reason"], err[-3000:])
    # no contact-free claim here: 200 ms of round trip is beyond what the path follower was
    # tuned for, and it grazes walls at corners (said in the output)
    print(f"\nunder 100 ms +- 30 ms latency: mission time {report['mission_time']:.1f} s, "
          f"{report['collisions']} contacts, outages {report.get('outages')}")
    down, up = _outage(_events(run))
    assert len(down) == 1 and len(up) == 1, (down, up)
    # noticed at the lease (the cut holds bytes, no connection closes), back at the restore
    assert up[0]["outage"] < GRACE_S, up


def _in_front_of_an_mo(tmp_path: Path) -> Path:
    """The room with its MO moved into the open west part and the start 0.75 m west of it,
    facing it: a load can start at once. Success rate 1: the load succeeds."""
    root = Path(__file__).resolve().parents[2] / "configs"
    world = yaml.safe_load((root / "worlds" / "room.yaml").read_text())
    world["regions"] = [{"name": "MO", "x": 1.5, "y": 1.5, "yaw": 0.0}]
    world["areas"].append({"name": "front", "x_min": 0.74, "x_max": 0.76, "y_min": 1.49, "y_max": 1.51})
    (tmp_path / "front.yaml").write_text(yaml.safe_dump(world))
    scenario = yaml.safe_load((root / "scenarios" / "room.yaml").read_text())
    scenario.update(name="room-front", world=str(tmp_path / "front.yaml"),
                    start={"area": "front", "theta_min": 0.0, "theta_max": 0.0, "clearance": 0.45})
    scenario["mos"] = [{**scenario["mos"][0], "success_rate": 1.0, "jitter_xy": 0.0, "jitter_yaw": 0.0}]
    out = tmp_path / "room-front.yaml"
    out.write_text(yaml.safe_dump(scenario))
    return out


def test_a_load_that_ends_during_an_outage_is_known_at_the_re_claim(tmp_path):
    """The load (1 s) ends while the router is down: the status put is lost; the re-claim's
    grant tells the status, so the executive knows "succeeded" as soon as it is back."""
    cfg = robot_yaml(tmp_path, GRACE_S)
    robot_cfg = yaml.safe_load(cfg.read_text())
    robot_cfg["base"]["load_duration"] = 1.0
    cfg.write_text(yaml.safe_dump(robot_cfg))
    router = Router(f"tcp/127.0.0.1:{free_port()}")
    robot = link = None
    try:
        router.start()
        robot = start_robot_process(str(_in_front_of_an_mo(tmp_path)), seed=0, clock="realtime", rtf=1.0,
                                    lease_ms=int(LEASE_S * 1000), robot_config=cfg,
                                    extra_args=["--connect", router.endpoint], log_dir=tmp_path / "robot")
        link = namo_link(router.endpoint, lease_ms=int(LEASE_S * 1000))
        assert link.wait_ready(START_TIMEOUT_S)
        handle = link.load(7)
        assert handle.accepted, handle.reason
        # a witness on the robot's own endpoint (not through the router) sees the load end
        ended: list[str] = []
        witness = zenoh.open(P.zenoh_session_config(P.zenoh_config(listen=[], connect=[robot.endpoint],
                                                                   mode="client")))
        witness.declare_subscriber(P.action_key("load", "status"),
                                   lambda s: ended.append(json.loads(s.payload.to_bytes())["state"]))
        router.kill()  # at once: the load runs on, its end is published to nobody on the router
        wait_until(lambda: link.lost, 10.0, interval=0.01, message="the link saw the router go")
        assert (link.goal_status(handle) or {}).get("state", "pending") in ("pending", "running")
        wait_until(lambda: "succeeded" in ended, 30.0, interval=0.02, message="the load ended in the outage")
        witness.close()
        router.start()
        assert link.wait_back(GRACE_S + 5.0), "the robot's token did not come back"
        wait_until(lambda: _rejoined(link), 10.0, interval=0.05, message="the re-claim")
        status = link.goal_status(handle)  # right after the re-claim: nothing else told it
        assert status is not None and status["state"] == "succeeded", status
        assert "lapsed" not in robot.log_tail(200)  # the lease was kept: the goal was not canceled
    finally:
        if link is not None:
            link.close()
        if robot is not None:
            robot.stop()
        router.close()


def _rejoined(link) -> bool:
    """One re-claim attempt (the robot's token may be back before its claim queryable is
    reachable again): True once it went through."""
    try:
        link.rejoin(timeout=2.0)
    except LinkError:
        return False
    return True
