"""The executive's robot link against a real namo-sim process over Zenoh."""

from __future__ import annotations

import json
import math
import time

import pytest
import zenoh

from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt.transport.link import LinkError
from namo_bt.transport.namo_wire import namo_link
from namo_bt.robot_process import start_robot_process


@pytest.fixture(scope="module")
def robot():
    # router mode, so that a third session's messages reach the executive's session through it
    with start_robot_process("warehouse-AB", seed=3, extra_args=["--mode", "router"]) as proc:
        yield proc


@pytest.fixture()
def link(robot):
    with namo_link(robot.endpoint) as link:
        assert link.wait_ready(20.0, step=0.1), robot.log_tail()
        link.reset("warehouse-AB", 3)
        link.step(0.1)
        yield link


@pytest.fixture()
def intruder(robot):
    """A second, plain Zenoh session that publishes onto the executive's keys."""
    cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
    # a client publishes only to subscribers it has heard of: wait until the router told it of
    # the link's subscriptions on every key the tests write
    pubs = [session.declare_publisher(P.key(k)) for k in (P.POSE, P.SCAN, P.MARKERS)]
    wait_until(lambda: all(p.matching_status for p in pubs), 10.0,
               message="the intruder never learnt of the link's subscribers")
    for pub in pubs:
        pub.undeclare()
    yield session
    session.close()


def test_step_advances_the_robot_clock_and_delivers_that_steps_sensing(link):
    t0 = link.clock()
    stamp = link.step(0.5)
    assert stamp == pytest.approx(t0 + 0.5)
    s = link.snapshot()
    assert s.alive
    assert s.clock == pytest.approx(stamp)
    assert s.pose.stamp == pytest.approx(stamp)
    assert s.scan is not None and len(s.scan.ranges) == 360


def test_commands_move_the_robot_in_its_heading(link):
    s0 = link.snapshot().pose
    for _ in range(30):
        link.cmd_vel(0.4, 0.0)
        link.step(0.1)
    s1 = link.snapshot().pose
    moved = math.hypot(s1.x - s0.x, s1.y - s0.y)
    heading = math.atan2(s1.y - s0.y, s1.x - s0.x)
    assert 0.8 < moved < 1.25, moved  # 3 s at 0.4 m/s with a 0.8 m/s^2 ramp: about 1.1 m
    assert abs(math.remainder(heading - s0.theta, 2 * math.pi)) < 0.15


def test_the_truth_recorder_waits_for_the_truth_of_a_stamp(link):
    """The report's truth (distance, contacts) comes on keys the step does not wait for:
    ``TruthRecorder.wait_for`` holds until the truth/pose of a stamp came, and gives up on
    one that never comes."""
    from namo_bt.observe.recording import TruthRecorder

    truth = TruthRecorder(link.session, link.robot)
    distances = []
    for _ in range(15):  # driving 0.4 m/s
        link.cmd_vel(0.4, 0.0)
        stamp = link.step(0.1)
        assert truth.wait_for(stamp)
        assert truth.pose_stamp == pytest.approx(stamp)
        distances.append(truth.true_distance)
    assert distances == sorted(distances) and distances[-1] > 0.3
    t0 = time.monotonic()
    assert not truth.wait_for(stamp + 10.0, timeout=0.3)
    assert 0.25 < time.monotonic() - t0 < 2.0


def test_malformed_and_replayed_messages_are_dropped_and_counted(link, intruder):
    """Signed with the robot's sensing key (as if the robot itself sent them): the decoders and
    the seq check still drop them. Unsigned ones are another publisher's (test_authority.py)."""
    link.step(0.1)
    before = link.snapshot().pose
    key = P.key(P.POSE)
    garbage = [b"\xff\xfe not json", b"[1, 2]", b'{"stamp": 1}',
               json.dumps({"stamp": 1.0, "seq": 10**9, "x": float("nan"), "y": 0, "theta": 0,
                           "cov": [[0] * 3] * 3}).encode(),
               P.encode_pose(P.Pose(before.stamp, before.seq, 99.0, 99.0, 0.0,
                                    [[0.0] * 3 for _ in range(3)]))]  # a replay of the last seq
    sk = link.wire.grant.sensing_key
    for payload in garbage:
        intruder.put(key, payload, attachment=P.sign(sk, payload))
    intruder.put(P.key(P.SCAN), b"NSCN short", attachment=P.sign(sk, b"NSCN short"))
    markers = b'{"stamp": 0, "seq": 1, "detections": "many"}'
    intruder.put(P.key(P.MARKERS), markers, attachment=P.sign(sk, markers))

    def pose_drops() -> int:
        return sum(v for (k, _), v in dict(link.dropped).items() if k == P.POSE)  # a copy: Zenoh threads write it

    wait_until(lambda: pose_drops() >= len(garbage) and link.dropped[(P.SCAN, "malformed")] >= 1
               and link.dropped[(P.MARKERS, "malformed")] >= 1, 5.0)  # the puts are in flight
    after = link.snapshot().pose
    assert (after.x, after.y, after.seq) == (before.x, before.y, before.seq)
    assert pose_drops() >= len(garbage)
    assert link.dropped[(P.SCAN, "malformed")] >= 1
    assert link.dropped[(P.MARKERS, "malformed")] >= 1
    link.step(0.1)  # and the link still works
    assert link.snapshot().pose.stamp > before.stamp
    assert not link.snapshot().conflict, "signed messages are the robot's: no second publisher"


def test_a_refused_goal_comes_back_with_its_reason(link):
    handle = link.load(49)  # no MO carries marker 49 in this scenario
    assert not handle.accepted
    assert handle.reason


def test_a_dead_endpoint_is_an_error_not_a_hang():
    t0 = time.monotonic()
    with pytest.raises(LinkError, match="cannot open"):
        namo_link("tcp/127.0.0.1:9")
    assert time.monotonic() - t0 < 5.0
