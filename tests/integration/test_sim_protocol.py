"""The wire contract: keys, codecs round trips, DecodeError for bad payloads, scan header layout,
the Zenoh config helper; and the load action's seeded outcome logic (200 attempts)."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
from scipy import stats

from namo_bt.transport import protocol as P
from namo_sim.actions import ActionServer, LoadOutcomes


def test_keys():
    assert P.key(P.POSE) == "namo/robot0/state/pose"
    assert P.key(P.SCAN, "r2") == "namo/r2/sensors/scan"
    assert P.action_key("load", "goal") == "namo/robot0/actions/load/goal"
    assert P.action_key("unload", "status", "x") == "namo/x/actions/unload/status"
    with pytest.raises(ValueError):
        P.key(P.POSE, "a/b")
    with pytest.raises(ValueError):
        P.action_key("fly", "goal")


def test_zenoh_config_listens_on_loopback_without_multicast():
    cfg = P.zenoh_config()
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:0"]
    assert cfg["scouting"]["multicast"]["enabled"] is False
    cfg = P.zenoh_config(listen=[], connect="tcp/127.0.0.1:7447", lease_ms=1000)
    assert cfg["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert cfg["transport"]["link"]["tx"]["lease"] == 1000
    import zenoh

    zenoh.Config.from_json5(json.dumps(cfg))  # a valid zenoh config


def test_round_trips():
    pose = P.Pose(1.5, 3, 1.0, -2.0, 0.5, [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.01]])
    assert P.decode_pose(P.encode_pose(pose)) == pose
    cmd = P.CmdVel(7, 0.3, -0.2)
    assert P.decode_cmd_vel(P.encode_cmd_vel(cmd)) == cmd
    m = P.Markers(2.0, 1, [P.Detection(4, 2.5, 0.1, [[0.002, 0.0], [0.0, 0.0003]])])
    assert P.decode_markers(P.encode_markers(m)) == m
    assert P.decode_goal("load", P.encode_load_goal(3)) == {"marker_id": 3}
    assert P.decode_goal("unload", P.encode_unload_goal(1.0, 2.0, 0.5)) == {"x": 1.0, "y": 2.0, "theta": 0.5}
    st = P.decode_status(P.encode_status("load-1", "failed", "slipped", 4.0))
    assert st == {"goal_id": "load-1", "state": "failed", "reason": "slipped", "stamp": 4.0}
    assert P.decode_goal_reply(P.encode_goal_reply(True, "load-1")) == {"accepted": True, "goal_id": "load-1",
                                                                     "reason": ""}
    assert P.decode_step_request(P.encode_step(0.05, 12)) == (0.05, 12)
    assert P.decode_step(P.encode_step(0.05)) == 0.05
    assert P.decode_reset(P.encode_reset("room", 4)) == {"scenario": "room", "seed": 4}
    assert P.decode_cancel(b"") == {"goal_id": None}
    assert json.loads(P.encode_pose(pose))["schema"] == P.SCHEMA_VERSION


def test_scan_header_byte_layout():
    r = np.array([1.0, 2.5, np.inf], np.float32)
    data = P.encode_scan(P.Scan(12.25, 9, -math.pi, 2 * math.pi / 3, 0.1, 10.0, r))
    assert len(data) == 40 + 3 * 4
    assert data[0:4] == b"NSCN"
    assert struct.unpack_from("<H", data, 4)[0] == P.SCHEMA_VERSION
    assert struct.unpack_from("<d", data, 8)[0] == 12.25
    assert struct.unpack_from("<I", data, 16)[0] == 9
    assert struct.unpack_from("<f", data, 20)[0] == pytest.approx(-math.pi)
    assert struct.unpack_from("<f", data, 24)[0] == pytest.approx(2 * math.pi / 3)
    assert struct.unpack_from("<f", data, 28)[0] == pytest.approx(0.1)
    assert struct.unpack_from("<f", data, 32)[0] == 10.0
    assert struct.unpack_from("<I", data, 36)[0] == 3
    assert list(struct.unpack_from("<3f", data, 40)) == [1.0, 2.5, math.inf]
    s = P.decode_scan(data)
    assert s.seq == 9 and s.stamp == 12.25 and np.array_equal(s.ranges, r.astype(float))


@pytest.mark.parametrize("payload, kind", [
    (b"", "malformed"), (b"{", "malformed"), (b"[]", "malformed"), (b'"x"', "malformed"),
    (b'{"seq": 1, "v": 0}', "malformed"), (b'{"seq": 1.5, "v": 0, "w": 0}', "malformed"),
    (b'{"seq": 1, "v": NaN, "w": 0}', "nonfinite"), (b'{"seq": 1, "v": 0, "w": -Infinity}', "nonfinite"),
    (b'{"seq": 1, "v": 1e999, "w": 0}', "nonfinite"), (b'{"seq": 1, "v": true, "w": 0}', "malformed"),
    (b'{"seq": 1, "v": 0, "w": 0, "x": "' + b"a" * 2000 + b'"}', "oversized"),
    (b'{"schema": 2, "seq": 1, "v": 0, "w": 0}', "version"), (b"\xff\xfe\xfd", "malformed"),
    (b"[" * 5000 + b"]" * 5000, "oversized"),
])
def test_bad_cmd_vel_raises_decode_error(payload, kind):
    with pytest.raises(P.DecodeError) as exc:
        P.decode_cmd_vel(payload)
    assert exc.value.kind == kind


def test_bad_scans_and_goals():
    good = P.encode_scan(P.Scan(0.0, 0, 0.0, 0.1, 0.1, 10.0, np.ones(4, np.float32)))
    for bad in (good[:30], b"XXXX" + good[4:], good + b"\0", good[:4] + b"\x09\x00" + good[6:],
                good[:40] + struct.pack("<f", math.nan) + good[44:]):
        with pytest.raises(P.DecodeError):
            P.decode_scan(bad)
    with pytest.raises(P.DecodeError):
        P.decode_scan(b"\0" * (40 + 4 * (P.MAX_SCAN_RAYS + 1)))
    for bad in (b'{"marker_id": -1}', b'{"marker_id": 1.0}', b"{}"):
        with pytest.raises(P.DecodeError):
            P.decode_goal("load", bad)
    for bad in (b'{"x": 1}', b'{"x": NaN, "y": 0}', b'{"x": 1, "y": 0, "theta": "n"}'):
        with pytest.raises(P.DecodeError):
            P.decode_goal("unload", bad)
    for bad in (b'{"dt": -0.1}', b'{"dt": 100}', b'{"dt": 0.1, "cmd_seq": -3}', b'{}'):
        with pytest.raises(P.DecodeError):
            P.decode_step_request(bad)
    with pytest.raises(ValueError):
        P.encode_json({"x": math.nan})


def test_load_success_frequency_in_binomial_band():
    """200 seeded attempts (the action's RNG logic in-process): inside the 99% binomial band."""
    for seed, p in ((0, 0.7), (1, 0.2), (2, 0.9), (3, 0.5)):
        outcomes = LoadOutcomes(seed)
        k = sum(outcomes.draw(p) for _ in range(200))
        lo, hi = stats.binom.ppf(0.005, 200, p), stats.binom.ppf(0.995, 200, p)
        assert lo <= k <= hi, (seed, p, k)
        assert outcomes.draws == 200
    # the same seed gives the same sequence; a success rate of 0 / 1 is certain
    a, b = LoadOutcomes(7), LoadOutcomes(7)
    assert [a.draw(0.5) for _ in range(50)] == [b.draw(0.5) for _ in range(50)]
    assert not any(LoadOutcomes(1).draw(0.0) for _ in range(100))
    assert all(LoadOutcomes(1).draw(1.0) for _ in range(100))


def test_action_server_bookkeeping():
    srv = ActionServer()
    g = srv.start("load", {"marker_id": 1}, 10.0, 4.0)
    assert srv.busy() and g.goal_id == "load-1"
    assert srv.due(13.99) is None and srv.due(14.0) is g
    ok, gid, reason = srv.cancel("load-9")
    assert not ok and "not running" in reason
    ok, gid, _ = srv.cancel(None)
    assert ok and gid == "load-1" and not srv.busy() and srv.history[-1].state == "canceled"
    g2 = srv.start("unload", {"x": 0, "y": 0}, 20.0, 3.0)
    assert g2.goal_id == "unload-2"
    srv.finish("succeeded", "")
    assert srv.history[-1].state == "succeeded" and not srv.busy()


def test_the_robot_process_imports_no_executive_module():
    """sim/ reads the shared contract (protocol, and the config and world file formats with
    their bounded reader, ``inputs``; ``geometry``'s one ``wrap_angle``) and nothing of the
    executive: no link, leaves, tree, planner or py_trees."""
    import subprocess
    import sys

    code = ("import sys, sim.server, sim.engine, sim.faults; "
            "print(' '.join(sorted(m for m in sys.modules if m.startswith(('namo_bt', 'py_trees', 'skimage')))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    loaded = set(out.stdout.split())
    shared = {"namo_bt", "namo_bt.transport", "namo_bt.transport.protocol", "namo_bt.transport.arguments", "namo_bt.config", "namo_bt.geometry", "namo_bt.inputs", "namo_bt.resources", "namo_bt.world",
              "namo_bt.world.model", "namo_bt.world.scenario", "namo_bt.world.occupancy"}
    assert loaded <= shared, loaded - shared
