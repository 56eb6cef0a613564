"""``mission.mcap`` of real missions (issue 28): a room mission (with ``--record-images``) and a
warehouse-ABE mission (without) read by two independent readers (tests/bag_readers.py), their
counts checked against the mission's own record; the live Foxglove server watched by a client
written from the protocol's spec (tests/foxglove_client.py); and the bag of a mission ended by
Ctrl-C or a lost robot."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from bag_readers import IMAGE_TYPES, STANDARD_TYPES, read_mcap, read_rosbags, yaw
from waits import wait_until

from namo_bt.mission import MissionOptions, run_mission
from namo_bt.robot_process import start_robot_process

MISSION = str(Path(sys.executable).with_name("namo-mission"))
EXIT_TIMEOUT_S = 60.0  # the picture and the interpreter's teardown on a loaded machine
MAX_ROOM_BAG = 5 * 1024 * 1024  # [B] a 40 s room mission without images (issue 28)
IMAGE_TOPIC = next(iter(IMAGE_TYPES))


@pytest.fixture(scope="module", params=[("room", 1, True), ("warehouse-ABE", 0, False)],
                ids=["room-with-images", "warehouse-ABE"])
def mission_run(request, tmp_path_factory):
    """One lockstep mission with its own robot process: its run directory and both readings.
    The room's records the camera images too (one mission for both: CI time)."""
    scenario, seed, images = request.param
    out = tmp_path_factory.mktemp(scenario) / "run"
    run_mission(MissionOptions(scenario=scenario, seed=seed, out=out, quiet=True, record_images=images))
    bag = out / "mission.mcap"
    report = json.loads((out / "report.json").read_text())  # as written: infinities as "inf"
    return report, out, read_rosbags(bag), read_mcap(bag)


def _events(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]


def test_both_readers_read_every_message_on_the_standard_topics(mission_run):
    report, out, a, b = mission_run
    assert report["success"], report["reason"]
    assert len(a) == len(b) > 1000
    assert [(t, ns) for t, _, ns, _ in a] == [(t, ns) for t, _, ns, _ in b]
    expected = {**STANDARD_TYPES, **(IMAGE_TYPES if report["scenario"] == "room" else {})}
    assert {t: ty for t, ty, _, _ in a} == expected  # every topic has messages, standard types
    assert {t: ty for t, ty, _, _ in b} == expected


def test_counts_match_the_mission(mission_run):
    report, out, a, b = mission_run
    events = _events(out)
    plans = [e for e in events if e["event"] == "plan" and e.get("ok")]
    topics = [t for t, _, _, _ in a]
    assert topics.count("/plan") == len(plans) >= 1  # one /plan per planned path
    decisions = [json.loads(m.data) for t, _, _, m in b if t == "/decisions"]
    assert [d["choice"] for d in decisions] == [d["choice"] for d in report["decisions"]]
    assert [d["options"] for d in decisions] == [d["options"] for d in report["decisions"]]
    # the planned paths are the events' vertices
    paths = [m for t, _, _, m in b if t == "/plan"]
    for path, e in zip(paths, plans, strict=True):
        xy = [c for p in path.poses for c in (p.pose.position.x, p.pose.position.y)]
        assert xy == pytest.approx([c for v in e["vertices"] for c in v])
    assert topics.count("/tf") == topics.count("/cmd_vel") == report["ticks"]  # one a tick
    assert topics.count("/map") == topics.count("/tf_static") == 1
    distance = [m.data for t, _, _, m in b if t == "/distance"]  # the layout's plot
    assert distance == sorted(distance) and distance[-1] == pytest.approx(report["distance"], abs=1e-3)


def test_stamps_are_monotonic_on_the_robot_clock(mission_run):
    report, out, a, b = mission_run
    last: dict[str, int] = {}
    headers: dict[tuple, int] = {}
    for topic, _, ns, msg in a:
        assert ns >= last.get(topic, 0), f"{topic} goes back in time at {ns}"
        last[topic] = ns
        stamps = [(tf.child_frame_id, tf.header.stamp) for tf in msg.transforms] if topic == "/tf" else \
            [("", msg.header.stamp)] if hasattr(msg, "header") else []
        for child, s in stamps:
            t = s.sec * 10**9 + s.nanosec
            assert t >= headers.get((topic, child), 0) and t <= ns + 1, (topic, child)
            headers[(topic, child)] = t
    start = next(e for e in _events(out) if e["event"] == "mission_start")["t"]
    # lockstep: the robot clock starts at 0; the bag spans the mission on it
    assert min(last.values()) >= 0
    assert max(last.values()) / 1e9 == pytest.approx(start + report["mission_time"], abs=0.11)


def test_the_last_tf_pose_is_the_reports_final_estimate(mission_run):
    report, out, a, b = mission_run
    last = [m for t, _, _, m in b if t == "/tf" and any(tf.child_frame_id == "base_link" for tf in m.transforms)][-1]
    est = next(tf for tf in last.transforms if tf.child_frame_id == "base_link")
    final = report["final_pose"]
    assert est.header.frame_id == "odom"
    assert est.transform.translation.x == pytest.approx(final["x"], abs=1e-9)
    assert est.transform.translation.y == pytest.approx(final["y"], abs=1e-9)
    assert yaw(est.transform.rotation) == pytest.approx(final["theta"], abs=1e-9)
    truth = [tf for t, _, _, m in a if t == "/tf" for tf in m.transforms if tf.child_frame_id == "base_link_truth"]
    assert truth and truth[-1].header.frame_id == "map"  # the truth on a frame of its own


def test_the_mos_are_drawn(mission_run):
    report, out, a, b = mission_run
    arrays = [m for t, _, _, m in b if t == "/mos"]
    labels = {m.id for arr in arrays for m in arr.markers if m.ns == "label"}
    assert labels == {int(k) for k in report["mos"]}


def test_a_bag_is_small_for_its_mission_time(mission_run):
    # the bound: a 40 s room mission's bag <= 5 MB without images; the same rate for
    # the warehouse mission (its mission time, not its scenario, sets how much is recorded),
    # which records no images. The room's bag has its images too: they only add messages (the
    # rest is the same, test_camera_image.py), so it meets the bound without them a fortiori.
    report, out, a, b = mission_run
    if report["scenario"] == "room":
        assert 35.0 <= report["mission_time"] <= 50.0
    assert (out / "mission.mcap").stat().st_size <= MAX_ROOM_BAG * max(1.0, report["mission_time"] / 40.0)


def test_the_camera_images_are_recorded_only_when_asked(mission_run):
    report, out, a, b = mission_run
    if report["scenario"] != "room":  # recorded without --record-images: off by default
        assert IMAGE_TOPIC not in {t for t, _, _, _ in a}
        static = next(m for t, _, _, m in a if t == "/tf_static")
        assert "camera_optical_frame" not in {tf.child_frame_id for tf in static.transforms}
        return
    start = next(e for e in _events(out) if e["event"] == "mission_start")["t"]
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    for reading in (a, b):
        images = [(ns, m) for t, _, ns, m in reading if t == IMAGE_TOPIC]
        # 1 Hz of robot time, from the clock's start to the mission's end
        assert abs(len(images) - (start + report["mission_time"])) <= 1.0, len(images)
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in images]
        assert stamps == [ns for ns, _ in images] and all(x < y for x, y in zip(stamps, stamps[1:], strict=False))
        assert {m.format for _, m in images} == {"jpeg"}
        assert {m.header.frame_id for _, m in images} == {"camera_optical_frame"}
        seen, busy = set(), 0
        for _, m in images:
            img = cv2.imdecode(np.frombuffer(bytes(m.data), np.uint8), cv2.IMREAD_COLOR)
            assert img.shape == (240, 320, 3)
            busy += np.abs(img.astype(float) - img.mean()).mean() > 5  # not a blank frame
            _, ids, _ = detector.detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
            seen |= set() if ids is None else {int(i) for i in ids.ravel()}
        # nearly all show walls, floor, edges (a few are one surface seen from up close: the
        # robot standing at the MO to load it) ...
        assert busy >= 0.9 * len(images), (busy, len(images))
        assert {int(k) for k in report["mos"]} <= seen  # ... and the MO's marker is in some
    static = next(m for t, _, _, m in a if t == "/tf_static")
    parents = {tf.child_frame_id: tf.header.frame_id for tf in static.transforms}
    assert parents["camera_optical_frame"] == "camera_link" and parents["camera_link"] == "base_link"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_foxglove_during_a_mission_then_ctrl_c_leaves_a_readable_bag(tmp_path):
    """A warehouse mission served live: the spec's client subscribes, gets the channels'
    advertisements and messages and decodes them; then SIGINT: exit 130, and the bag opens."""
    from foxglove_client import watch

    run, port = tmp_path / "run", _free_port()
    mission = subprocess.Popen([MISSION, "--scenario", "warehouse-ABE", "--seed", "0", "--out", str(run),
                                "--fresh", "--foxglove", str(port), "--record-images"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: (run / "events.jsonl").exists() and "mission_start" in (run / "events.jsonl").read_text()
                   or mission.poll() is not None, 60.0, message="the mission did not start")
        assert mission.poll() is None, mission.communicate()
        wanted = {"/map", "/tf", "/scan", "/pose", "/cmd_vel", "/bt/status", IMAGE_TOPIC}

        def enough(got) -> bool:
            return {t for t, _, _ in got.messages} >= wanted and len(got.messages) >= 40

        got = watch(f"ws://127.0.0.1:{port}", wanted, enough, timeout=60.0)
        os.kill(mission.pid, signal.SIGINT)
        _, stderr = mission.communicate(timeout=EXIT_TIMEOUT_S)
    finally:
        mission.kill()
    assert got.server_info is not None and got.server_info["op"] == "serverInfo"
    advertised = {ch["topic"]: ch for ch in got.channels.values()}
    assert {t: ch["schemaName"] for t, ch in advertised.items()} == {**STANDARD_TYPES, **IMAGE_TYPES}
    assert all(ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg" for ch in advertised.values())
    assert enough(got), {t for t, _, _ in got.messages}
    grid = next(m for t, _, m in got.messages if t == "/map")  # latched: sent to a late subscriber
    assert grid.info.width > 100 and grid.info.resolution == pytest.approx(0.05)
    tf = next(m for t, _, m in got.messages if t == "/tf")
    assert tf.transforms[0].header.frame_id in ("odom", "map")
    scans = [(ns, m) for t, ns, m in got.messages if t == "/scan"]
    assert len(scans[-1][1].ranges) == 360 and scans[-1][0] >= scans[0][0]
    image = next(m for t, _, m in got.messages if t == IMAGE_TOPIC)
    assert image.format == "jpeg"
    assert cv2.imdecode(np.frombuffer(bytes(image.data), np.uint8), cv2.IMREAD_COLOR).shape == (240, 320, 3)
    assert mission.returncode == 130, stderr
    report = json.loads((run / "report.json").read_text())
    assert report["reason"] == "interrupted"
    a, b = read_rosbags(run / "mission.mcap"), read_mcap(run / "mission.mcap")
    # the bag holds every message the live client got (and more): the SIGINT may come a few ticks in
    assert len(a) == len(b) >= len(got.messages)
    assert [t for t, _, _, _ in a].count("/tf") == report["ticks"]


def test_a_lost_robot_leaves_a_readable_bag(tmp_path):
    run = tmp_path / "run"
    with start_robot_process("room", seed=1) as robot:
        mission = subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--connect", robot.endpoint,
                                    "--out", str(run), "--quiet", "--fresh"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_until(lambda: (run / "events.jsonl").exists() and '"event": "plan"' in (run / "events.jsonl").read_text()
                       or mission.poll() is not None, 60.0, message="the mission did not plan")
            os.kill(robot.pid, signal.SIGKILL)
            _, stderr = mission.communicate(timeout=EXIT_TIMEOUT_S)
        finally:
            mission.kill()
    assert mission.returncode == 3, stderr
    report = json.loads((run / "report.json").read_text())
    assert report["reason"].startswith("robot lost")
    a, b = read_rosbags(run / "mission.mcap"), read_mcap(run / "mission.mcap")
    assert len(a) == len(b) >= 5 and [t for t, _, _, _ in a].count("/tf") == report["ticks"] >= 1


def test_no_record_writes_no_bag(tmp_path):
    run = tmp_path / "run"
    mission = subprocess.Popen([MISSION, "--scenario", "room", "--seed", "1", "--out", str(run), "--quiet",
                                "--fresh", "--no-record"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: (run / "events.jsonl").exists() and '"event": "plan"' in (run / "events.jsonl").read_text()
                   or mission.poll() is not None, 60.0, message="the mission did not plan")
        os.kill(mission.pid, signal.SIGINT)
        _, stderr = mission.communicate(timeout=EXIT_TIMEOUT_S)
    finally:
        mission.kill()
    assert mission.returncode == 130, stderr
    assert (run / "report.json").exists() and not (run / "mission.mcap").exists()


def test_a_foxglove_port_in_use_is_bad_input(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = subprocess.run([MISSION, "--scenario", "room", "--seed", "1", "--out", str(tmp_path / "run"),
                               "--quiet", "--fresh", "--foxglove", str(port)],
                              capture_output=True, text=True, timeout=EXIT_TIMEOUT_S)
    assert done.returncode == 2, done.stderr
    assert "--foxglove" in done.stderr and "in use" in done.stderr and "Traceback" not in done.stderr
    assert not list((tmp_path / "run").glob("namo-sim-*.log"))  # refused before a robot process started
