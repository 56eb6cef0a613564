"""namo-sim over Zenoh: one real lockstep process per module, reused through sim/reset.

Scenes are built from small test worlds written to a temporary folder (scenario files given
by path, like ``namo-sim --scenario FILE``): an open floor with a wall at x = 9.9 (face) and
the MOs placed where each test needs them; the robot starts at the origin facing +x.
"""

from __future__ import annotations

import json
import math
import subprocess
import time

import numpy as np
import pytest
import yaml
from simclient import SimClient
from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt.config import config_path, load_robot_config
from namo_bt.robot_process import RobotProcessError, sim_command, start_robot_process
from namo_sim.actions import LoadOutcomes
from namo_sim.truth import load_truth_config

pytestmark = pytest.mark.timeout(120)

CFG = load_robot_config()  # the spec the module's robot process simulates
TRUTH = load_truth_config(config_path("robot-truth-ideal.yaml"))  # and its truth: the ideal robot
B = CFG.base
WALL_FACE = 9.9


def write_world(path, regions):
    world = {
        "name": "test-open",
        "bounds": {"x_min": -3.0, "x_max": 10.5, "y_min": -5.0, "y_max": 5.0},
        "boxes": [
            {"name": "wall_e", "x": 10.0, "y": 0.0, "sx": 0.2, "sy": 10.0, "sz": 1.0},
            {"name": "wall_w", "x": -3.0, "y": 0.0, "sx": 0.2, "sy": 10.0, "sz": 1.0},
            {"name": "wall_n", "x": 3.5, "y": 5.0, "sx": 13.2, "sy": 0.2, "sz": 1.0},
            {"name": "wall_s", "x": 3.5, "y": -5.0, "sx": 13.2, "sy": 0.2, "sz": 1.0},
        ],
        "regions": [{"name": n, "x": x, "y": y, "yaw": yaw} for n, (x, y, yaw) in regions.items()],
        "areas": [{"name": "origin", "x_min": 0.0, "x_max": 0.0, "y_min": 0.0, "y_max": 0.0},
                  {"name": "G", "x_min": 8.0, "x_max": 8.5, "y_min": 3.0, "y_max": 3.5}],
    }
    path.write_text(yaml.safe_dump(world))


def write_scenario(dir_, name, mos, theta=0.0):
    """mos: list of (marker_id, x, y, yaw, success_rate)."""
    wpath = dir_ / f"{name}-world.yaml"
    write_world(wpath, {f"R{m[0]}": (m[1], m[2], m[3]) for m in mos})
    sc = {
        "name": name, "world": str(wpath),
        "start": {"area": "origin", "theta_min": theta, "theta_max": theta, "clearance": 0.0},
        "goal": {"area": "G", "clearance": 0.0},
        "mos": [{"region": f"R{m[0]}", "marker_id": m[0], "success_rate": m[4], "jitter_xy": 0.0,
                 "jitter_yaw": 0.0} for m in mos],
    }
    path = dir_ / f"{name}.yaml"
    path.write_text(yaml.safe_dump(sc))
    return str(path)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    d = tmp_path_factory.mktemp("scenes")
    s = {"empty": write_scenario(d, "empty", [])}
    s["front"] = write_scenario(d, "front", [(9, 0.75, 0.0, 0.0, 0.5)])  # within reach, ahead
    for dist in (1.0, 2.0, 3.0, 4.0, 5.0):
        for lat in (-0.6, 0.0, 0.6):
            if dist == 1.0 and lat != 0.0:
                continue  # a 0.45 m face 0.7 m from the camera and 0.6 m aside is not in view
            s[f"m{dist}_{lat}"] = write_scenario(d, f"m{dist}_{lat}".replace(".", "p"),
                                                 [(11, dist, lat, 0.4 * lat, 0.7)])
    s["push"] = write_scenario(d, "push", [(12, 1.2, 0.0, 0.0, 0.7)])
    return s


@pytest.fixture(scope="module")
def sim(scenes):
    # the ideal robot: these tests compare the motion with the commands (the imperfect drive
    # and the drifting localiser have their own tests in test_sim_realism.py)
    proc = start_robot_process(scenes["empty"], 0, timeout=60, truth_config=config_path("robot-truth-ideal.yaml"))
    client = SimClient(proc.endpoint)
    yield proc, client
    client.close()
    proc.stop()


def expected_distance(v: float, t_cmd: float, a: float) -> float:
    """Distance of a trapezoid: accelerate at a to v, hold, for t_cmd seconds."""
    t_acc = min(t_cmd, v / a)
    return 0.5 * a * t_acc ** 2 + v * (t_cmd - t_acc)


def test_ready_line_and_liveliness(sim):
    proc, client = sim
    assert proc.ready_line.startswith("namo-sim ready: robot=robot0 listen=tcp/127.0.0.1:")
    assert "clock=lockstep" in proc.ready_line
    replies = list(client.session.liveliness().get(P.key(P.ALIVE), timeout=5))
    assert any(r.ok is not None for r in replies)


def test_drive_and_turn_match_commanded_motion(sim, scenes):
    _, c = sim
    c.reset(scenes["empty"], 0)
    c.drive(0.4, 0.0, 2.0)
    p = c.truth_pose()
    # after 2 s of v = 0.4 with a 0.8 m/s^2 limit: 0.7 m, minus the constraint's small lag
    assert p["x"] == pytest.approx(expected_distance(0.4, 2.0, B.max_linear_accel), abs=0.03)
    assert abs(p["y"]) < 1e-3 and abs(p["theta"]) < 1e-3
    c.drive(0.0, 0.0, 1.0)  # decelerate and settle: the lag closes
    x_stop = c.truth_pose()["x"]
    # v ramps down at 0.8 m/s^2 over 0.5 s: + 0.1 m
    assert x_stop == pytest.approx(expected_distance(0.4, 2.0, 0.8) + 0.4 ** 2 / (2 * 0.8), abs=0.01)
    c.drive(0.0, 0.6, 2.0)
    th = c.truth_pose()["theta"]
    assert th == pytest.approx(expected_distance(0.6, 2.0, B.max_angular_accel), abs=0.03)
    c.drive(0.0, 0.0, 1.0)
    p = c.truth_pose()
    assert p["x"] == pytest.approx(x_stop, abs=0.005)  # turning on the spot
    # the localisation estimate is truth + noise with the covariance it reports
    c.wait_stamp(P.POSE, p["stamp"])
    est = c.last(P.POSE)
    assert est.stamp == p["stamp"]
    sx = math.sqrt(est.cov[0][0])
    assert abs(est.x - p["x"]) < 5 * sx and abs(est.y - p["y"]) < 5 * sx
    assert est.cov[0][0] == pytest.approx(TRUTH.localisation.sigma_xy ** 2)


def test_speed_is_clamped_and_walls_stop_the_robot(sim, scenes):
    _, c = sim
    c.reset(scenes["empty"], 0)
    c.drive(50.0, 0.0, 3.0)
    v = c.truth_pose()["v"]
    assert v <= B.max_linear_speed + 0.02
    end = c.drive(B.max_linear_speed, 0.0, 22.0)  # into the east wall
    c.wait_stamp(P.TRUTH_COLLISIONS, end - 0.1)
    c.wait_stamp(P.DIAGNOSTICS, math.floor(end))
    p = c.truth_pose()
    assert p["x"] < WALL_FACE - B.radius + 0.02  # bounded force: it cannot pass
    assert p["x"] > WALL_FACE - B.radius - 0.1  # and it did reach it
    col = c.last(P.TRUTH_COLLISIONS)
    assert 1 <= col["walls"] <= 2 and col["total"] == col["walls"]  # onsets, not one per step
    diag = c.last(P.DIAGNOSTICS)
    assert diag["cmd_vel"]["clamped"] >= 60


def test_lidar_range_to_known_wall(sim, scenes):
    _, c = sim
    c.reset(scenes["empty"], 0)
    c.wait_stamp(P.SCAN, c.drive(0.0, 0.0, 0.2))
    scan = c.last(P.SCAN)
    assert scan is not None and len(scan.ranges) == CFG.lidar.rays
    assert scan.range_max == CFG.lidar.range_max
    ang = scan.angles()
    ahead = int(np.argmin(np.abs(ang)))
    assert abs(ang[ahead]) < 1e-6
    assert scan.ranges[ahead] == pytest.approx(WALL_FACE, abs=4 * TRUTH.lidar.sigma + 0.01)
    left = int(np.argmin(np.abs(ang - math.pi / 2)))
    assert scan.ranges[left] == pytest.approx(4.9, abs=4 * TRUTH.lidar.sigma + 0.01)
    behind = int(np.argmin(np.abs(np.abs(ang) - math.pi)))
    assert scan.ranges[behind] == pytest.approx(2.9, abs=4 * TRUTH.lidar.sigma + 0.01)
    # 45 degrees: the north wall's face at y = 4.9
    diag45 = int(np.argmin(np.abs(ang - math.pi / 4)))
    assert scan.ranges[diag45] == pytest.approx(4.9 * math.sqrt(2), abs=0.05)


def test_marker_range_and_bearing_within_stated_noise(sim, scenes):
    _, c = sim
    cc = TRUTH.camera
    z_r, z_b, seen, frames = [], [], 0, 0
    for name in [k for k in scenes if k.startswith("m")]:
        c.reset(scenes[name], 1)
        c.step(0.0)
        end = c.drive(0.0, 0.0, 1.0)  # 5 camera frames
        c.wait_stamp(P.MARKERS, end)
        c.wait_stamp(P.TRUTH_MOS, end)
        tp = c.truth_pose()
        mo = c.last(P.TRUTH_MOS)["mos"][0]
        true_r = math.hypot(mo["x"] - tp["x"], mo["y"] - tp["y"])
        true_b = math.atan2(mo["y"] - tp["y"], mo["x"] - tp["x"]) - tp["theta"]
        for m in c.all(P.MARKERS):
            if m.stamp == 0.0:
                continue
            frames += 1
            for d in m.detections:
                assert d.id == 11
                seen += 1
                sd = cc.sigma_range_base + cc.sigma_range_per_m * true_r
                assert d.cov[0][0] == pytest.approx((cc.sigma_range_base + cc.sigma_range_per_m * d.range) ** 2,
                                                    rel=0.2)
                assert d.cov[1][1] == pytest.approx(cc.sigma_bearing ** 2)
                z_r.append((d.range - true_r) / sd)
                z_b.append(math.atan2(math.sin(d.bearing - true_b), math.cos(d.bearing - true_b)) / cc.sigma_bearing)
    assert frames >= 60
    assert seen >= 0.9 * frames  # the MO is in view in every scene
    z_r, z_b = np.array(z_r), np.array(z_b)
    assert np.abs(z_r).max() < 4.5 and np.abs(z_b).max() < 4.5
    assert 0.5 < np.sqrt(np.mean(z_r ** 2)) < 1.5  # consistent with the stated model
    assert 0.5 < np.sqrt(np.mean(z_b ** 2)) < 1.5
    assert abs(z_r.mean()) < 0.5 and abs(z_b.mean()) < 0.5


def test_nothing_reported_out_of_view(sim, scenes):
    _, c = sim
    c.reset(scenes["m3.0_0.0"], 0)
    t0 = c.drive(0.0, 1.2, 2.6)  # turn away: the MO is behind
    c.wait_stamp(P.MARKERS, c.drive(0.0, 0.0, 1.0))
    later = [m for m in c.all(P.MARKERS) if m.stamp > t0]
    assert len(later) == 5 and all(not m.detections for m in later)
    # and the camera did not even render: no MO in the frustum
    assert c.last(P.DIAGNOSTICS)["camera"]["skipped"] >= 5


def _wait_status(c, action, goal_id, seconds):
    c.drive(0.0, 0.0, seconds)

    def terminal():
        return [s for s in c.all(f"actions/{action}/status") if s["goal_id"] == goal_id and s["state"] != "running"]

    c.wait_for(lambda: bool(terminal()), 2.0)
    st = terminal() or [s for s in c.all(f"actions/{action}/status") if s["goal_id"] == goal_id]
    return st[-1] if st else None


def test_load_outcomes_follow_the_seeded_true_rate_and_unload_places(sim, scenes):
    _, c = sim
    seed = 5
    c.reset(scenes["front"], seed)
    expected = LoadOutcomes(seed)
    outcomes = []
    for attempt in range(10):
        r = c.goal("load", P.encode_load_goal(9))
        assert r["accepted"], r
        st = _wait_status(c, "load", r["goal_id"], B.load_duration + 0.1)
        assert st["state"] in ("succeeded", "failed"), (attempt, c.all("actions/load/status"), c.truth_pose())
        outcomes.append(st["state"] == "succeeded")
        assert outcomes[-1] == expected.draw(0.5)
        c.wait_stamp(P.TRUTH_MOS, c.truth_pose()["stamp"] - 0.05)
        mo = c.last(P.TRUTH_MOS)["mos"][0]
        if outcomes[-1]:
            assert mo["carried"] and mo["z"] > 0.225 + B.lift_travel - 0.02  # lifted
            # place it back where it was, 0.75 m ahead, rotated
            target = (0.75 + 0.05 * (attempt % 2), 0.05, 0.3)
            u = c.goal("unload", P.encode_unload_goal(*target))
            assert u["accepted"], u
            st = _wait_status(c, "unload", u["goal_id"], B.unload_duration + 0.5)
            assert st["state"] == "succeeded"
            c.wait_stamp(P.TRUTH_MOS, c.truth_pose()["stamp"] - 0.05)
            mo = c.last(P.TRUTH_MOS)["mos"][0]
            assert not mo["carried"]
            assert mo["x"] == pytest.approx(target[0], abs=0.01)
            assert mo["y"] == pytest.approx(target[1], abs=0.01)
            assert mo["z"] == pytest.approx(0.225, abs=0.01)
            assert mo["yaw"] == pytest.approx(target[2], abs=0.02)
        else:
            assert not mo["carried"]
    assert any(outcomes) and not all(outcomes)


def test_goal_rejections_and_cancel(sim, scenes):
    _, c = sim
    c.reset(scenes["m2.0_0.0"], 0)
    r = c.goal("load", P.encode_load_goal(11))
    assert not r["accepted"] and "reach" in r["reason"]
    r = c.goal("load", P.encode_load_goal(33))
    assert not r["accepted"]
    r = c.goal("unload", P.encode_unload_goal(1.0, 0.0))
    assert not r["accepted"] and "nothing carried" in r["reason"]
    for bad in (b"", b"{", b'{"marker_id": "x"}', b'{"marker_id": NaN}', b"x" * 10000,
                b'{"schema": 99, "marker_id": 11}'):
        r = c.goal("load", bad)
        assert r["accepted"] is False and r["reason"].startswith("bad goal"), bad[:20]
    r = c.goal("unload", b'{"x": Infinity, "y": 0}')
    assert r["accepted"] is False
    c.wait_stamp(P.DIAGNOSTICS, c.step(1.0))
    diag = c.last(P.DIAGNOSTICS)
    assert diag["goals"]["rejected"] == 3 and diag["goals"]["malformed"] == 3
    assert diag["goals"]["nonfinite"] == 2 and diag["goals"]["oversized"] == 1
    assert diag["goals"]["version"] == 1 and diag["goals"]["accepted"] == 0
    # cancel a running load: no outcome drawn, nothing attached
    c.reset(scenes["front"], 0)
    r = c.goal("load", P.encode_load_goal(9))
    assert r["accepted"]
    busy = c.goal("load", P.encode_load_goal(9))
    assert not busy["accepted"] and "busy" in busy["reason"]
    c.drive(0.0, 0.0, 1.0)
    cr = c.cancel("load", r["goal_id"])
    assert cr["accepted"] and cr["goal_id"] == r["goal_id"]
    st = _wait_status(c, "load", r["goal_id"], 0.1)
    assert st["state"] == "canceled"
    assert not c.last(P.TRUTH_MOS)["mos"][0]["carried"]
    assert not c.cancel("load")["accepted"]  # nothing running


def test_watchdog_stops_the_robot(sim, scenes):
    _, c = sim
    c.reset(scenes["empty"], 0)
    c.drive(0.4, 0.0, 1.0)
    c.drive(0.0, 0.0, 0.0)
    # no more commands: stepping only
    for _ in range(10):
        c.step(0.05)  # 0.5 s: still moving (last command younger than the watchdog)
    moving = c.truth_pose()["v"]
    assert moving > 0.3
    for _ in range(20):
        c.step(0.05)
    x1 = c.truth_pose()["x"]
    c.wait_stamp(P.DIAGNOSTICS, c.step(1.0))
    p = c.truth_pose()
    assert abs(p["v"]) < 1e-3 and p["x"] == pytest.approx(x1, abs=1e-3)
    assert c.last(P.DIAGNOSTICS)["watchdog"] is True


def test_lockstep_runs_with_one_seed_are_identical(sim, scenes):
    _, c = sim

    def run():
        c.reset(scenes["m3.0_0.6"], 7)
        for i in range(60):
            c.cmd(0.3 * math.sin(i / 10), 0.5 * math.cos(i / 7))
            c.step(0.05)
        c.wait_stamp(P.MARKERS, c.step(0.0))
        c.wait_stamp(P.SCAN, 3.0)
        poses = [(m.stamp, m.seq, m.x, m.y, m.theta) for m in c.all(P.POSE)]
        marks = [(m.stamp, [(d.id, d.range, d.bearing) for d in m.detections]) for m in c.all(P.MARKERS)]
        scans = [m.ranges.tobytes() for m in c.all(P.SCAN)]
        return poses, marks, scans

    a, b = run(), run()
    assert len(a[0]) == 61
    assert a == b


def test_malformed_commands_change_nothing(sim, scenes):
    _, c = sim
    c.reset(scenes["empty"], 0)
    c.drive(0.0, 0.0, 0.2)
    before = c.truth_pose()
    c.seq = 100
    c.cmd(0.0, 0.0)  # seq 101 accepted
    bad = [b"", b"not json", b"[1, 2]", b'{"seq": 102, "v": 0.3}', b'{"seq": 103, "v": NaN, "w": 0}',
           b'{"seq": 104, "v": Infinity, "w": 0}', b'{"seq": 105, "v": "fast", "w": 0}',
           b'{"seq": 106, "v": 1e400, "w": 0}', json.dumps({"seq": 107, "v": 0.3, "w": 0, "pad": "x" * 5000}).encode(),
           b'{"seq": 50, "v": 0.3, "w": 0.0}', b'{"seq": 101, "v": 0.3, "w": 0.0}',
           b'{"schema": 2, "seq": 108, "v": 0.3, "w": 0}', b'\xff\xfe', b'{"seq": -1, "v": 0.3, "w": 0}',
           b'{"seq": true, "v": 0.3, "w": 0}']
    for _ in range(3):
        for payload in bad:
            c.put_raw(payload)
        c.step(0.1)
    c.step(1.0)
    total = 3 * len(bad)

    def dropped(cv):
        return sum(cv[k] for k in ("malformed", "nonfinite", "oversized", "version", "stale"))

    for _ in range(10):  # the last puts may still be in flight: bounded wait on the counters
        if dropped(c.last(P.DIAGNOSTICS)["cmd_vel"]) >= total:
            break
        c.step(1.0)
        c.wait_stamp(P.DIAGNOSTICS, c.truth_pose()["stamp"])
    after = c.truth_pose()
    assert after["x"] == pytest.approx(before["x"], abs=1e-6)
    assert after["y"] == pytest.approx(before["y"], abs=1e-6)
    assert after["theta"] == pytest.approx(before["theta"], abs=1e-6)
    cv = c.last(P.DIAGNOSTICS)["cmd_vel"]
    assert dropped(cv) == total
    assert cv["stale"] == 6 and cv["oversized"] == 3 and cv["version"] == 3
    assert cv["nonfinite"] == 9  # NaN, Infinity, 1e400
    assert cv["accepted"] == 5  # the 4 of c.drive and seq 101
    # bad clock and reset requests get an error reply, the process keeps working
    assert c.get(P.SIM_STEP, b"{}")["ok"] is False
    assert c.get(P.SIM_STEP, P.encode_step(-1.0))["ok"] is False
    assert c.get(P.SIM_STEP, b'{"dt": NaN}')["ok"] is False
    t_before = c.step(0.05)
    r = c.get(P.SIM_RESET, P.encode_reset("no-such-scenario", 0))
    assert r["ok"] is False and "no-such-scenario" in r["error"]
    assert c.step(0.05) == pytest.approx(t_before + 0.05)  # the running scenario continues
    assert c.get(P.SIM_RESET, b"garbage")["ok"] is False
    assert c.step(0.05) > 0


def test_reset_replies_with_the_mission(sim):
    _, c = sim
    from namo_bt.world import draw_mission

    r = c.reset("warehouse-ABC", 3)
    m = draw_mission("warehouse-ABC", 3)
    assert r["ok"] and r["scenario"] == "warehouse-ABC" and r["seed"] == 3
    assert (r["start"]["x"], r["start"]["y"], r["start"]["theta"]) == pytest.approx(m.start)
    assert (r["goal"]["x"], r["goal"]["y"]) == pytest.approx(m.goal)
    assert r["time_limit"] == 300.0
    assert c.get(P.SIM_MISSION) == r
    tp = c.truth_pose()
    assert (tp["x"], tp["y"]) == pytest.approx(m.start[:2], abs=1e-6)
    mos = {mo["marker_id"]: mo for mo in c.last(P.TRUTH_MOS)["mos"]}
    assert sorted(mos) == [1, 2, 3]
    assert mos[2]["x"] == pytest.approx(m.mos[1].x, abs=1e-3)


def test_robot_cannot_shove_an_mo(sim, scenes):
    _, c = sim
    c.reset(scenes["push"], 0)
    end = c.drive(0.3, 0.0, 5.0)
    c.wait_stamp(P.TRUTH_MOS, end)
    c.wait_stamp(P.TRUTH_COLLISIONS, end)
    mo = c.last(P.TRUTH_MOS)["mos"][0]
    tp = c.truth_pose()
    assert mo["x"] == pytest.approx(1.2, abs=0.02)
    assert tp["x"] < 1.2 - 0.225 - B.radius + 0.02
    assert c.last(P.TRUTH_COLLISIONS)["mos"] == 1


# ------------------------------------------------------------ process-level behaviour


def test_bad_scenario_exits_2_with_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "bad", "world": "room", "start": {"area": "start"},
                                   "goal": {"area": "G"},
                                   "mos": [{"region": "MO", "marker_id": 7, "success_rate": 1.7}]}))
    r = subprocess.run(sim_command() + ["--scenario", str(bad), "--listen", "tcp/127.0.0.1:0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "mos[0].success_rate" in r.stderr and "1.7" in r.stderr and str(bad) in r.stderr
    assert "Traceback" not in r.stderr
    r = subprocess.run(sim_command() + ["--scenario", "no-such", "--listen", "tcp/127.0.0.1:0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no such scenario" in r.stderr and "Traceback" not in r.stderr


def test_realtime_clock_and_clean_sigterm():
    proc = start_robot_process("room", 0, clock="realtime", rtf=4, robot="rt1", timeout=60)
    try:
        c = SimClient(proc.endpoint, robot="rt1")
        assert "clock=realtime" in proc.ready_line
        r = c.get(P.SIM_STEP, P.encode_step(0.1))
        assert r["ok"] is False and "realtime" in r["error"]
        assert c.wait_for(lambda: c.last(P.SIM_CLOCK) is not None, 5)
        t0, w0 = c.last(P.SIM_CLOCK)["stamp"], time.monotonic()
        # 4 robot seconds take about 1 s of wall time at rtf 4
        assert c.wait_for(lambda: c.last(P.SIM_CLOCK)["stamp"] >= t0 + 4.0, 10)
        t1, w1 = c.last(P.SIM_CLOCK)["stamp"], time.monotonic()
        assert (t1 - t0) / (w1 - w0) == pytest.approx(4.0, rel=0.3)
        seen = []
        tok = c.session.liveliness().declare_subscriber(P.key(P.ALIVE, "rt1"), lambda s: seen.append(str(s.kind)))
        proc.proc.terminate()
        assert proc.proc.wait(10) == 0
        assert wait_until(lambda: any("DELETE" in k for k in seen), 5)
        tok.undeclare()
        c.close()
    finally:
        proc.stop()


def test_a_child_that_dies_while_starting_is_reported_with_its_log(tmp_path):
    with pytest.raises(RobotProcessError, match=r"exited with code 2 while starting:(.|\n)*no such scenario"):
        start_robot_process("no-such", 0, log_dir=tmp_path)
    assert list(tmp_path.glob("namo-sim-*.log")), "the log stays for reading"


def test_stop_terminates_then_reports_the_exit_code(scenes):
    proc = start_robot_process(scenes["empty"], 0, timeout=60)
    assert proc.running() and proc.ready_line.startswith("namo-sim ready: robot=robot0")
    assert proc.stop(timeout=10) == 0, proc.log_tail()
    assert not proc.running() and proc.stop() == 0, "stopping twice is harmless"


def test_bench_measure_reports_rtf_and_step_rtt():
    """perf_sim.measure (namo-bench perf's sim section): the numbers exist; >= 20x is a
    benchmark, not a timed test."""
    from namo_bt.bench.perf_sim import measure

    r = measure(2.0)
    assert r["sim_seconds"] == pytest.approx(2.0)
    assert r["sim_rtf"] > 0 and r["step_rtt_ms"]["p50"] > 0
    assert r["step_rtt_ms"]["p99"] >= r["step_rtt_ms"]["p50"]


def test_step_replies_carry_the_action_statuses_of_their_step(sim, scenes):
    """A status put may reach the client after the step's reply; the reply names it too."""
    _, c = sim
    c.reset(scenes["front"], 5)
    r = c.goal("load", P.encode_load_goal(9))
    assert r["accepted"], r
    carried = []
    for _ in range(int(round((B.load_duration + 0.5) / 0.05))):
        reply = c.get(P.SIM_STEP, P.encode_step(0.05))
        assert reply["ok"]
        for st in reply["statuses"]:
            assert st["stamp"] == pytest.approx(reply["stamp"], abs=0.05)
            carried.append(st)
    mine = [s for s in carried if s["goal_id"] == r["goal_id"]]
    assert mine and mine[-1]["state"] in ("succeeded", "failed")
    assert [s["state"] for s in mine[:-1]] == ["running"] * (len(mine) - 1)
    c.wait_for(lambda: any(s["goal_id"] == r["goal_id"] and s["state"] == mine[-1]["state"]
                           for s in c.all("actions/load/status")), 2.0)
