"""One robot, one commander (issue 16, parts 1-3): command authority, trusted sensing and
stale-data stops, against real robot processes, real executives and real second Zenoh sessions
on 127.0.0.1. Every loop here is bounded in count and in time.

- a stranger flooding valid-looking ``cmd/vel`` (with no lease, or with the executive's lease
  copied off the wire) does not move the robot: the mission is the one it is without the flood;
- a second executive is refused at start (exit 3, naming the holder); ``--take-over`` takes the
  robot, and the executive it was taken from fails with that reason; a dead holder's lease
  lapses within its Zenoh lease plus the robot's grace (``robot.yaml`` ``link.grace``);
- a fake ``state/pose`` at the goal ends the mission with "conflicting sensing", never GOAL
  REACHED; a burst of high seqs does not make the link reject the real stream;
- ``--faults drop=0.99``: the robot stands instead of driving blind and the mission fails with
  "sensing lost", the lost messages counted; ``drop=1.0`` is "sensing lost", not "robot lost".
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import pytest
import zenoh
from namo_sim.authority import Authority
from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt import world as W
from namo_bt.transport.link import AuthorityError
from namo_bt.transport.namo_wire import claim, executive_name, namo_link
from namo_bt.mission import EXIT_FAILED, EXIT_ROBOT_LOST, MissionOptions, run_mission
from namo_bt.robot_process import start_robot_process

MISSION = str(Path(sys.executable).with_name("namo-mission"))
LEASE_S = 1.0  # the Zenoh lease of the sessions here (RobotLink's default, start_robot_process's)
GRACE_S = 3.0  # configs/robot.yaml link.grace: how long the robot keeps a lease whose holder went
RUN_TIMEOUT_S = 240.0  # a whole mission subprocess, on a loaded machine
# compared between two runs of one seed: what the robot did and what the executive decided
SAME = ("success", "reason", "mission_time", "distance", "true_distance", "collisions", "contacts",
        "load_attempts", "decisions", "mos", "ticks")


def _peer(endpoint: str) -> zenoh.Session:
    """A second Zenoh session on the robot's endpoint: a stranger on the network."""
    cfg = P.zenoh_config(listen=[], connect=[endpoint], mode="peer")
    return zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))


class Repeater:
    """Calls ``send(i)`` on its own thread as fast as it can or every ``period`` [s], at most
    ``max_count`` times and for at most ``max_seconds``; stops on :meth:`stop`."""

    def __init__(self, send: Callable[[int], None], max_count: int, max_seconds: float,
                 period: float = 0.0):
        self.send, self.max_count, self.max_seconds, self.period = send, max_count, max_seconds, period
        self.count = 0
        self.errors = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="repeater", daemon=True)

    def _run(self) -> None:
        deadline = time.monotonic() + self.max_seconds
        while self.count < self.max_count and time.monotonic() < deadline and not self._stop.is_set():
            try:
                self.send(self.count)
            except zenoh.ZError:  # the session closes under it at the end
                self.errors += 1
            self.count += 1
            if self.period:
                self._stop.wait(self.period)

    def __enter__(self) -> "Repeater":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10.0)

    def __exit__(self, *exc) -> None:
        self.stop()


def _diagnostics(session: zenoh.Session) -> tuple[list[dict], object]:
    got: list[dict] = []
    sub = session.declare_subscriber(P.key(P.DIAGNOSTICS), lambda s: got.append(json.loads(s.payload.to_bytes())))
    return got, sub


# ------------------------------------------------------------------------ the robot's rules


def test_the_authority_refuses_what_the_holder_did_not_sign():
    """No Zenoh: the rules of sim/authority.py on payloads and signatures."""
    alive = {"tok-a", "tok-b"}
    changes: list[str] = []
    auth = Authority(lambda t: t in alive, lambda what: changes.append(what) or 0)
    cmd = P.encode_cmd_vel(P.CmdVel(1, 0.5, 0.0))
    assert auth.check(cmd, None) == "no_lease", "nobody holds the robot"
    grant = P.decode_grant(P.decode_json(auth.claim(P.encode_claim("exec A", "tok-a"), 1.0)))
    mine = P.encode_cmd_vel(P.CmdVel(1, 0.5, 0.0, grant.lease))
    assert auth.check(mine, P.sign(grant.command_key, mine)) is None
    assert auth.check(mine, None) == "foreign", "the lease copied off the wire, unsigned"
    assert auth.check(mine, secrets.token_bytes(32)) == "foreign", "a made-up signature"
    assert auth.check(mine, P.sign(grant.sensing_key, mine)) == "foreign", "signed with the wrong key"
    assert auth.check(cmd, P.sign(grant.command_key, cmd)) is None, "the signature decides, not the field"
    assert auth.check(cmd, None) == "no_lease"
    # a second executive is refused, naming the holder; the holder itself may claim again
    refused = P.decode_json(auth.claim(P.encode_claim("exec B", "tok-b"), 2.0))
    assert refused["ok"] is False and refused["holder"] == "exec A" and "exec A" in refused["error"]
    assert P.decode_json(auth.claim(P.encode_claim("exec C", "tok-gone"), 2.0))["ok"] is False
    taken = P.decode_grant(P.decode_json(auth.claim(P.encode_claim("exec B", "tok-b", take_over=True), 3.0)))
    assert taken.previous == "exec A" and taken.lease != grant.lease
    assert auth.check(mine, P.sign(grant.command_key, mine)) == "foreign", "the old lease is void"
    assert taken.sensing_key == grant.sensing_key, "one sensing key per robot process"
    auth.token_gone("tok-a")  # not the holder's token: nothing happens
    assert auth.current is not None and auth.current.holder == "exec B"
    auth.token_gone("tok-b")
    assert auth.current is None and changes == ["granted", "taken over", "lapsed"]
    assert auth.as_dict()["lapsed"] == 1 and auth.as_dict()["taken_over"] == 1


# ------------------------------------------------------------------------------- the flood


def test_a_stranger_flooding_cmd_vel_does_not_drive_the_robot(tmp_path):
    """A second session floods cmd/vel at 1-2 kHz with high seqs, first with no lease,
    then with the executive's lease copied off the wire. The robot obeys only its executive:
    the mission is, decision for decision and centimetre for centimetre, the one it is without
    the flood (lockstep, one seed), and the robot counts the flood as refused."""
    with start_robot_process("warehouse-AB", seed=2) as robot:
        base = run_mission(MissionOptions(scenario="warehouse-AB", seed=2, connect=robot.endpoint,
                                          reset=True, out=tmp_path / "alone", quiet=True))
        assert base.report["success"], base.report["reason"]
        stranger = _peer(robot.endpoint)
        try:
            seen_lease: list[str] = []

            def copy_lease(sample) -> None:  # what any session on the network can read
                lease = P.lease_of(sample.payload.to_bytes())
                if lease and not seen_lease:
                    seen_lease.append(lease)

            spy = stranger.declare_subscriber(P.key(P.CMD_VEL), copy_lease)
            diag, diag_sub = _diagnostics(stranger)
            pub = stranger.declare_publisher(P.key(P.CMD_VEL))

            def flood(i: int) -> None:
                lease = seen_lease[0] if seen_lease else None
                payload = P.encode_cmd_vel(P.CmdVel(10**9 + i, 0.5, 1.2, lease))
                pub.put(payload, attachment=secrets.token_bytes(32) if lease else None)

            with Repeater(flood, max_count=400_000, max_seconds=120.0, period=0.0005) as flooding:
                wait_until(lambda: flooding.count > 1000, 10.0, message="the flood started")
                at_start = flooding.count
                flooded = run_mission(MissionOptions(scenario="warehouse-AB", seed=2, connect=robot.endpoint,
                                                     reset=True, out=tmp_path / "flooded", quiet=True))
                sent = flooding.count - at_start
                assert flooding.count < flooding.max_count, "the flood lasted the whole mission"
            wall = flooded.report["wall_time"]
            wait_until(lambda: diag and diag[-1]["authority"]["lease"] is None, 10.0,
                       message="the executive's lease lapsed when it closed")
            for sub in (spy, diag_sub):
                sub.undeclare()
        finally:
            stranger.close()
    assert flooded.report["success"], flooded.report["reason"]
    for key in SAME:
        assert flooded.report[key] == base.report[key], key
    refused = diag[-1]["cmd_vel"]  # since the flooded mission's reset (counters restart there)
    assert refused["foreign"] > 1000 and refused["no_lease"] > 0, refused
    print(f"\nflood: {sent} cmd/vel sent during a {wall:.1f} s (wall) mission ({sent / wall:.0f} Hz); robot refused "
          f"{refused['foreign']} foreign + {refused['no_lease']} no_lease; accepted {refused['accepted']}")


# ---------------------------------------------------------------------- two executives


def _mission_cmd(robot, out: Path, *extra: str) -> list[str]:
    return [MISSION, "--scenario", "warehouse-AB", "--seed", "2", "--connect", robot.endpoint,
            "--out", str(out), "--quiet", "--fresh", *extra]


def test_a_second_executive_is_refused_with_exit_3_naming_the_holder(tmp_path):
    with start_robot_process("warehouse-AB", seed=2) as robot, namo_link(robot.endpoint) as holder:
        t0 = time.monotonic()
        r = subprocess.run(_mission_cmd(robot, tmp_path / "second"), capture_output=True, text=True,
                           timeout=RUN_TIMEOUT_S)
        took = time.monotonic() - t0
        assert r.returncode == 3, (r.returncode, r.stderr)
        assert executive_name() in r.stderr and "--take-over" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
        assert not holder.snapshot().refused, "the holder keeps the robot"
        holder.step(0.1)  # and still commands it
    print(f"\nsecond executive refused after {took:.1f} s (process start included)")


def test_take_over_takes_the_robot_and_the_old_executive_fails_with_that_reason(tmp_path):
    """A realtime mission holds the robot; an operator's --take-over mission takes it. The first
    one notices its commands are refused, stops, writes its report and exits 3 with the
    reason; the second one drives the robot to the goal."""
    with start_robot_process("warehouse-AB", seed=2, clock="realtime", rtf=1.0) as robot:
        rt = ("--clock", "realtime")
        first = subprocess.Popen(_mission_cmd(robot, tmp_path / "first", *rt),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        second = None
        try:
            events = tmp_path / "first" / "events.jsonl"
            wait_until(lambda: (events.exists() and '"plan"' in events.read_text()) or first.poll() is not None,
                       120.0, message="the first mission planned")
            assert first.poll() is None, first.communicate()
            second = subprocess.Popen(_mission_cmd(robot, tmp_path / "second", *rt, "--take-over"),
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            out1, err1 = first.communicate(timeout=RUN_TIMEOUT_S)
            out2, err2 = second.communicate(timeout=RUN_TIMEOUT_S)
        finally:
            for p in (first, second):
                if p is not None:
                    p.kill()
    assert first.returncode == 3, (first.returncode, out1, err1)
    report1 = json.loads((tmp_path / "first" / "report.json").read_text())
    assert report1["reason"].startswith("commands refused (the robot was taken over by namo-mission pid "
                                        f"{second.pid}"), report1["reason"]
    assert second.returncode == 0, (out2, err2)
    assert "GOAL REACHED" in out2


def test_a_lockstep_robot_taken_over_refuses_the_old_holder():
    """Link level, lockstep: after a take-over the old holder's commands and steps are refused
    and it knows why; the new holder drives."""
    with start_robot_process("warehouse-AB", seed=2) as robot, namo_link(robot.endpoint) as old:
        assert old.wait_ready(20.0, step=0.1)
        with namo_link(robot.endpoint, take_over=True) as new:
            assert new.wire.grant.previous == executive_name()
            with pytest.raises(AuthorityError, match="sim/step refused: the robot is held by"):
                old.step(0.1)
            wait_until(lambda: old.snapshot().refused, 10.0, message="the old holder learnt of the take-over")
            assert old.snapshot().refused.startswith("the robot was taken over by namo-mission pid")
            old.cmd_vel(0.5, 0.0)
            x0 = new.snapshot().pose
            for _ in range(10):
                new.cmd_vel(0.3, 0.0)
                new.step(0.1)
            assert new.snapshot().pose.stamp > (x0.stamp if x0 else 0.0)
            assert not new.snapshot().refused


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "hung"])
def test_a_dead_holders_lease_lapses_within_its_zenoh_lease_plus_the_grace(sig):
    """The holder is another process, killed or frozen: its liveliness token goes (at once for
    a kill, at the 1 s Zenoh lease for a hang), and the robot keeps its lease for the grace
    (robot.yaml link.grace, 3 s: the holder may only be cut off by the network, issue 29), then
    lets it lapse: the robot says so in ``diagnostics`` unasked, and a second claim succeeds
    without --take-over (refused before, then waiting for the lapse: the refusal says how long)."""
    code = ("import sys, time; from namo_bt.transport.namo_wire import namo_link\n"
            "link = namo_link(sys.argv[1]); print('claimed', flush=True); time.sleep(300)")
    with start_robot_process("room", seed=1) as robot:
        holder = subprocess.Popen([sys.executable, "-c", code, robot.endpoint], stdout=subprocess.PIPE,
                                  text=True)
        session = _peer(robot.endpoint)
        diag, _sub = _diagnostics(session)
        try:
            assert holder.stdout is not None and holder.stdout.readline().strip() == "claimed"
            with pytest.raises(AuthorityError, match=f"namo-mission pid {holder.pid} "):
                claim(session, holder="a second executive")
            os.kill(holder.pid, sig)
            t0 = time.monotonic()
            # lockstep: the robot publishes diagnostics on the change only (its clock stands)
            announced = wait_until(lambda: diag and diag[-1]["authority"]["lease"] is None
                                   and diag[-1]["authority"]["lapsed"] >= 1, 10.0)
            noticed = time.monotonic() - t0
            grant = None
            while grant is None and time.monotonic() - t0 < 10.0:
                try:
                    grant, token = claim(session, holder="a second executive")
                except AuthorityError:
                    time.sleep(0.02)
            lapsed = time.monotonic() - t0
        finally:
            os.kill(holder.pid, signal.SIGCONT)
            holder.kill()
            holder.wait(10)
            session.close()
    assert announced, "the robot did not announce the lapse"
    assert grant is not None, "the dead holder's lease never lapsed"
    assert GRACE_S <= noticed < LEASE_S + GRACE_S + 1.0, f"lapsed {noticed:.2f} s after the {sig.name}"
    print(f"\nlease lapsed {noticed:.3f} s after {sig.name} of the holder (claimed again after {lapsed:.3f} s)")


# -------------------------------------------------------------------------- fake sensing


def test_a_fake_pose_at_the_goal_ends_the_mission_with_conflicting_sensing(tmp_path):
    """A stranger publishes state/pose at the goal (high seqs, the robot's own format) all the
    while. The executive does not believe it: no GOAL REACHED; the mission fails at once with
    "conflicting sensing" and a report, the fake poses counted as foreign."""
    with start_robot_process("warehouse-AB", seed=2, extra_args=["--mode", "router"]) as robot:
        gx, gy = W.draw_mission(W.load_scenario("warehouse-AB"), 2).goal[:2]
        stranger = _peer(robot.endpoint)
        pub = stranger.declare_publisher(P.key(P.POSE))

        def fake(i: int) -> None:
            pub.put(P.encode_pose(P.Pose(0.05 * i, 10**6 + i, gx, gy, 0.0,
                                         [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]])))

        try:
            with Repeater(fake, max_count=20_000, max_seconds=120.0, period=0.005):
                result = run_mission(MissionOptions(scenario="warehouse-AB", seed=2, connect=robot.endpoint,
                                                    out=tmp_path / "run", quiet=True))
        finally:
            stranger.close()
    report = result.report
    assert not report["success"] and result.exit_code == EXIT_FAILED
    assert report["reason"].startswith("conflicting sensing (state/pose"), report["reason"]
    assert report["dropped_messages"].get("state/pose:foreign", 0) >= 1, report["dropped_messages"]
    assert (result.out / "report.json").exists()


def test_a_burst_of_high_seqs_does_not_lock_the_real_stream_out():
    """Fake poses and a fake ring scan with seqs far ahead: the link flags the second
    publisher and keeps taking the robot's own messages, step after step."""
    with start_robot_process("warehouse-AB", seed=2, extra_args=["--mode", "router"]) as robot, \
            namo_link(robot.endpoint) as link:
        assert link.wait_ready(20.0, step=0.1)
        stranger = _peer(robot.endpoint)
        try:
            pose_pub = stranger.declare_publisher(P.key(P.POSE))
            scan_pub = stranger.declare_publisher(P.key(P.SCAN))
            wait_until(lambda: pose_pub.matching_status.matching and scan_pub.matching_status.matching, 10.0,
                       message="the stranger learnt of the link's subscribers")
            import numpy as np

            ring = np.full(360, 0.5)  # a wall all round at 0.5 m: a phantom obstacle
            for i in range(2000):
                pose_pub.put(P.encode_pose(P.Pose(1e4 + i, 2**40 + i, 0.0, 0.0, 0.0, [[0.0] * 3] * 3)))
                scan_pub.put(P.encode_scan(P.Scan(1e4 + i, 2**31 + i, -np.pi, 2 * np.pi / 360, 0.1, 10.0, ring)))
            # Zenoh may drop part of a burst on a loaded machine (puts are congestion-controlled
            # by dropping): half of it is far more than enough to lock a seq check out
            wait_until(lambda: link.dropped[(P.POSE, "foreign")] >= 1000 and link.dropped[(P.SCAN, "foreign")] >= 1000,
                       20.0, message="the burst arrived")
            for _ in range(10):
                stamp = link.step(0.1)
                s = link.snapshot()
                assert s.pose.stamp == pytest.approx(stamp) and s.pose.seq < 1000
                assert s.scan.stamp == pytest.approx(stamp) and float(s.scan.ranges.min()) > 0.0
                assert not np.allclose(s.scan.ranges, 0.5)
            assert s.conflict in (P.POSE, P.SCAN)
        finally:
            stranger.close()


# ------------------------------------------------------------------------- stale sensing


def test_nearly_all_sensing_lost_the_robot_stands_and_the_mission_fails_sensing_lost(tmp_path):
    """--faults drop=0.99: a pose now and then. The robot drives at most a moment on each and
    stands otherwise; the mission fails "sensing lost" (not "no way", not "robot lost"), the
    lost messages counted by key. Before, the follower drove 2.7 m on one pose into walls.
    The executive's ``sensing.lost_after`` is 20 s here, so that a robot driving on stale
    sensing would have the time to drive far."""
    import yaml

    from namo_bt.resources import config_path

    cfg = yaml.safe_load(config_path("robot.yaml").read_text())
    cfg["sensing"]["lost_after"] = 20.0
    robot_yaml = tmp_path / "robot.yaml"
    robot_yaml.write_text(yaml.safe_dump(cfg))
    with start_robot_process("warehouse-AB", seed=2, extra_args=["--faults", "drop=0.99"]) as robot:
        result = run_mission(MissionOptions(scenario="warehouse-AB", seed=2, connect=robot.endpoint,
                                            out=tmp_path / "run", quiet=True, robot_config=str(robot_yaml)))
    report = result.report
    assert report["reason"].startswith("sensing lost"), report["reason"]
    assert result.exit_code == EXIT_FAILED
    assert report["true_distance"] < 0.5, report["true_distance"]
    assert report["collisions"] == 0
    events = [json.loads(line) for line in (result.out / "events.jsonl").read_text().splitlines()]
    assert any(e["event"] == "sensing_stale" for e in events), "the robot stood and waited"
    dropped = report["dropped_messages"]
    assert dropped.get("state/pose:lost", 0) >= 20 and dropped.get("sensors/scan:lost", 0) >= 10, dropped


def test_all_sensing_lost_is_sensing_lost_not_robot_lost(tmp_path):
    with start_robot_process("room", seed=1, extra_args=["--faults", "drop=1.0"]) as robot:
        t0 = time.monotonic()
        result = run_mission(MissionOptions(scenario="room", seed=1, connect=robot.endpoint,
                                            out=tmp_path / "run", quiet=True))
        took = time.monotonic() - t0
    report = result.report
    assert report["reason"].startswith("sensing lost (no state/pose"), report["reason"]
    assert result.exit_code == EXIT_FAILED and result.exit_code != EXIT_ROBOT_LOST
    assert took < 30.0, "decided on the robot clock (5 s), not after the 30 s wall-clock wait"
