"""10,000 hostile payloads on every key the robot process and the executive's link listen to or
answer: neither crashes, the robot does not move, both count what they dropped."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
import zenoh

from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt.transport.namo_wire import namo_link
from namo_bt.robot_process import start_robot_process

N_PUTS, N_GETS = 8500, 1500
ROBOT_SUBSCRIBES = [P.CMD_VEL]
ROBOT_ANSWERS = [P.SIM_STEP, P.SIM_RESET, P.SIM_MISSION] + [
    f"actions/{a}/{part}" for a in P.ACTIONS for part in ("goal", "cancel")]
LINK_SUBSCRIBES = [P.POSE, P.SCAN, P.MARKERS, P.IMAGE, P.SIM_CLOCK] + [f"actions/{a}/status" for a in P.ACTIONS]


def hostile(rng: np.random.Generator) -> bytes:
    """A payload no receiver may accept: garbage, wrong types, non-finite numbers, huge arrays,
    wrong schema versions, truncated JSON, or a scan or an image with a lying header."""
    kind = int(rng.integers(10))
    if kind == 0:
        return rng.bytes(int(rng.integers(0, 3000)))
    if kind == 1:
        return json.dumps([[1, 2], "text", 3, None, True][int(rng.integers(5))]).encode()
    if kind == 2:
        field = str(rng.choice(["v", "w", "dt", "x", "stamp", "seq", "marker_id", "range"]))
        return ('{"%s": %s, "seq": 10, "v": 0.1, "w": 0}' % (field, rng.choice(["NaN", "Infinity", "-Infinity"]))).encode()
    if kind == 3:
        return json.dumps({"seq": 1, "v": [0.0] * 200000, "w": 0.0, "dt": 0.1}).encode()
    if kind == 4:
        return json.dumps({"schema": int(rng.integers(2, 99)), "seq": 5, "v": 0.3, "w": 0.0,
                           "dt": 0.1, "stamp": 1.0, "x": 0, "y": 0, "theta": 0,
                           "cov": [[0] * 3] * 3, "detections": []}).encode()
    if kind == 5:
        return json.dumps({"seq": "one", "v": "fast", "w": {}, "dt": [], "marker_id": "seven",
                           "scenario": 12, "seed": -4, "goal_id": 3.5}).encode()
    if kind == 6:
        text = json.dumps({"seq": 99, "v": 0.2, "w": 0.1, "stamp": 2.0})
        return text[: int(rng.integers(1, len(text) - 1))].encode()
    if kind == 7:
        head = P.SCAN_HEADER.pack(P.SCAN_MAGIC, P.SCHEMA_VERSION, 0, 1.0, 7, 0.0, 0.01, 0.1, 10.0,
                                  int(rng.integers(1, 10**6)))
        return head + rng.bytes(int(rng.integers(0, 400)))
    if kind == 8:  # framed as a JPEG, but its header lies about its size or the JPEG is noise
        body = b"\xff\xd8" + rng.bytes(int(rng.integers(0, 2000))) + b"\xff\xd9"
        size = len(body) if rng.random() < 0.5 else int(rng.integers(0, 10**6))
        return P.IMAGE_HEADER.pack(P.IMAGE_MAGIC, P.SCHEMA_VERSION, 0, 1.0, 3, 320, 240, b"jpeg", size) + body
    return json.dumps({"seq": -1, "v": 0.3, "w": 0.0, "dt": -3.0, "x": 1e308, "y": "0",
                       "stamp": -1, "marker_id": -7}).encode()


FUZZ_TIME_LIMIT = 300.0  # [s] wall


@pytest.fixture(scope="module")
def robot():
    with start_robot_process("warehouse-AB", seed=5, extra_args=["--mode", "router"]) as proc:
        yield proc


def _truth_pose(session, link) -> tuple[float, float, float]:
    """The true pose, stepping the lockstep robot by 0.2 s until one arrives (truth is published
    only when stepping, and only once the new subscription has reached the robot)."""
    got = []
    sub = session.declare_subscriber(P.key(P.TRUTH_POSE), lambda s: got.append(json.loads(s.payload.to_bytes())))

    def stepped_and_got() -> bool:
        link.step(0.2)
        return wait_until(lambda: bool(got), 0.2)

    wait_until(stepped_and_got, 10.0, interval=0.0, message="no truth/pose")
    sub.undeclare()
    return got[-1]["x"], got[-1]["y"], got[-1]["theta"]


@pytest.mark.timeout(420)  # a bound, not a speed target: on a loaded machine 10 000 payloads took over 120 s
def test_ten_thousand_hostile_payloads_change_nothing(robot):
    rng = np.random.default_rng(2026)
    with namo_link(robot.endpoint) as link:
        assert link.wait_ready(20.0, step=0.1)
        cfg = P.zenoh_config(listen=[], connect=[robot.endpoint], mode="client")
        intruder = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        try:
            before = _truth_pose(intruder, link)  # also: the intruder's session is routed
            pubs = {k: intruder.declare_publisher(P.key(k)) for k in ROBOT_SUBSCRIBES + LINK_SUBSCRIBES}
            t0 = time.monotonic()
            answered = 0
            for i in range(N_PUTS + N_GETS):
                if time.monotonic() - t0 > FUZZ_TIME_LIMIT:
                    pytest.fail(f"fuzzing took over {FUZZ_TIME_LIMIT:.0f} s after {i} payloads")
                payload = hostile(rng)
                if i < N_PUTS:
                    key = list(pubs)[int(rng.integers(len(pubs)))]
                    pubs[key].put(payload)
                else:
                    key = ROBOT_ANSWERS[int(rng.integers(len(ROBOT_ANSWERS)))]
                    for reply in intruder.get(P.key(key), payload=payload, timeout=2.0):
                        if reply.ok is not None:
                            answered += 1
                            answer = json.loads(reply.ok.payload.to_bytes())
                            assert answer.get("ok") is False or answer.get("accepted") is False \
                                or key.endswith("mission") or key.endswith("cancel"), (key, answer)
            link_min = 0.5 * N_PUTS * len(LINK_SUBSCRIBES) / len(pubs)
            wait_until(lambda: sum(link.dropped.values()) >= link_min, 10.0)  # puts still in flight
            assert answered >= 0.95 * N_GETS, "every query is answered, with its error"
            # the robot process is alive and the robot has not moved
            assert link.alive
            link.step(0.6)
            after = _truth_pose(intruder, link)
            assert math.hypot(after[0] - before[0], after[1] - before[1]) < 1e-3
            assert abs(after[2] - before[2]) < 1e-3
            # both sides counted what they dropped
            dropped = sum(link.dropped.values())
            assert dropped >= link_min
            diag = []
            sub = intruder.declare_subscriber(P.key(P.DIAGNOSTICS), lambda s: diag.append(json.loads(s.payload.to_bytes())))

            robot_min = 0.5 * N_PUTS * len(ROBOT_SUBSCRIBES) / len(pubs)

            def rejected() -> int:
                return sum(v for k, v in diag[-1]["cmd_vel"].items() if k not in ("accepted", "clamped"))

            def stepped_and_diagnosed() -> bool:  # the robot may still be taking the last puts
                link.step(1.5)
                return wait_until(lambda: bool(diag), 0.5) and rejected() >= robot_min

            wait_until(stepped_and_diagnosed, 20.0, interval=0.0)
            sub.undeclare()
            assert diag, "diagnostics are published"
            cmd = diag[-1]["cmd_vel"]
            assert rejected() >= robot_min
            assert cmd["accepted"] <= 5  # a random payload is almost never a valid command
        finally:
            intruder.close()
