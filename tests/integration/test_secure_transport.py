"""The secured transport: TLS, user/password authentication and the access-control list of
configs/zenoh/secure.json5 (certificates made by scripts/make_certs.sh in a temporary folder).
A session without credentials cannot connect; an authenticated observer can watch but cannot
move the robot or start an action; the executive's identity drives."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt.transport.link import LinkError
from namo_bt.transport.namo_wire import namo_link
from namo_bt.resources import config_path
from namo_bt.robot_process import free_port

ROOT = Path(__file__).resolve().parents[2]
SECURE = config_path("zenoh", "secure.json5")


@pytest.fixture(scope="module")
def secure_robot(tmp_path_factory):
    certs = tmp_path_factory.mktemp("certs")
    subprocess.run(["bash", str(ROOT / "scripts" / "make_certs.sh"), str(certs)], check=True,
                   capture_output=True, timeout=60)
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    env = dict(os.environ, NAMO_CERTS=str(certs), PYTHONUNBUFFERED="1")
    log = open(certs / "sim.log", "w")
    proc = subprocess.Popen([str(Path(sys.executable).with_name("namo-sim")), "--scenario", "warehouse-AB",
                             "--seed", "2", "--listen", endpoint, "--zenoh-config", str(SECURE)],
                            stdout=log, stderr=subprocess.STDOUT, env=env)
    ready = wait_until(lambda: "namo-sim ready" in (certs / "sim.log").read_text() or proc.poll() is not None,
                       60.0, interval=0.05)
    assert ready and proc.poll() is None, (certs / "sim.log").read_text()
    yield certs, f"tls/localhost:{port}"
    proc.terminate()
    proc.wait(10)


def _client(certs: Path, endpoint: str, who: str | None):
    cfg = P.zenoh_config(listen=[], connect=[endpoint], mode="client")
    return zenoh.open(P.zenoh_session_config(cfg, None if who is None else certs / f"{who}.json5"))


def test_a_session_without_credentials_cannot_connect(secure_robot):
    certs, endpoint = secure_robot
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        _client(certs, endpoint, None)  # TLS without a CA and without a user
    (certs / "nopass.json5").write_text(
        '{transport: {link: {tls: {root_ca_certificate: "%s"}}}}' % (certs / "ca.crt"))
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        _client(certs, endpoint, "nopass")
    (certs / "wrongpass.json5").write_text(
        '{transport: {link: {tls: {root_ca_certificate: "%s"}}, auth: {usrpwd: {user: "executive", '
        'password: "guess"}}}}' % (certs / "ca.crt"))
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        _client(certs, endpoint, "wrongpass")
    with pytest.raises(LinkError, match="cannot open Zenoh session"):
        namo_link(endpoint)  # plain client: no TLS at all


def test_an_observer_can_watch_but_not_move_the_robot(secure_robot):
    certs, endpoint = secure_robot
    with namo_link(endpoint, zenoh_file=str(certs / "executive.json5")) as link:
        assert link.wait_ready(20.0, step=0.1)
        observer = _client(certs, endpoint, "observer")
        try:
            seen = []
            observer.declare_subscriber(P.key(P.POSE), lambda s: seen.append(P.decode_pose(s.payload.to_bytes())))
            # the robot publishes only when stepped: step until the observer's subscription is
            # in place and it sees a pose
            def stepped_and_seen() -> bool:
                link.step(0.1)
                return bool(seen)

            wait_until(stepped_and_seen, 20.0, message="the observer sees no pose")
            start = link.snapshot().pose
            for i in range(20):  # the observer commands full speed for 2 s
                observer.put(P.key(P.CMD_VEL), P.encode_cmd_vel(P.CmdVel(10_000 + i, 0.5, 0.0)))
                link.step(0.1)
            goal = list(observer.get(P.action_key("load", "goal"), payload=P.encode_load_goal(2), timeout=1.0))
            step = list(observer.get(P.key(P.SIM_STEP), payload=P.encode_step(1.0), timeout=1.0))
            link.step(0.1)
            end = link.snapshot().pose
            assert math.hypot(end.x - start.x, end.y - start.y) < 0.1, "the observer moved the robot"
            assert not any(r.ok for r in goal) and not any(r.ok for r in step)
            assert seen, "the observer still sees the pose"
            # the executive's identity drives
            for _ in range(20):
                link.cmd_vel(0.4, 0.0)
                link.step(0.1)
            moved = link.snapshot().pose
            assert math.hypot(moved.x - end.x, moved.y - end.y) > 0.4
        finally:
            observer.close()
