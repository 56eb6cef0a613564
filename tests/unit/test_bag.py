"""The recorder of ``mission.mcap`` on a made-up mission (no robot, no Zenoh): what it writes is a
rosbag2 bag both independent readers open (tests/bag_readers.py), with the standard types,
robot-clock stamps and REP-105 frames; and a bag that cannot be written never stops a mission."""

from __future__ import annotations

import io
import json
import math
import threading
import types

import numpy as np
import pytest
import yaml

from bag_readers import STANDARD_TYPES, read_mcap, read_rosbags, rosbag2_metadata, yaw
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.observe import rosmsg as R
from namo_bt.observe.bag import MissionRecorder
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.transport import protocol as P

TICKS = 60  # 6 s of robot time at 10 Hz


def _knowledge():
    occupied = np.zeros((40, 60), dtype=bool)
    occupied[0, :] = True  # the row of the lowest y: a wall along the south edge
    static = OccupancyGrid(occupied, 0.05, (-1.0, -0.5))
    track = types.SimpleNamespace(state="seen", mean=np.array([1.2, 0.4]), cov=np.diag([0.01, 0.004]),
                                  belief=SuccessBelief(2.0, 1.0))
    return types.SimpleNamespace(
        static=static, robot=types.SimpleNamespace(lidar=types.SimpleNamespace(height=0.2)),
        tracks={7: track}, estimators=types.SimpleNamespace(confidence=0.95), mo_radius=0.35,
        clearance=0.35, explored=types.SimpleNamespace(explored=np.zeros(static.shape, dtype=bool)))


class _Truth:
    latest_pose: tuple | None = None


def _mission(recorder: MissionRecorder, ticks: int = TICKS) -> dict:
    """Tick the recorder through a made-up mission; what it was handed, for the checks."""
    k, truth = _knowledge(), _Truth()
    recorder.attach(k, ["mission", "PlanPath", "leg"], truth)
    rng = np.random.default_rng(0)
    handed = {"plans": 0, "decisions": 0, "last": None}
    for i in range(ticks):
        t = 0.1 * i
        k.explored.explored[5 + i % 30, :20] = True
        truth.latest_pose = (t, 0.02 * i + 0.01, 0.3, 0.05)
        pose = P.Pose(t, i, 0.02 * i, 0.3, 0.05 + 0.001 * i, [[1e-3, 0, 0], [0, 2e-3, 0], [0, 0, 1e-4]])
        scan = P.Scan(t, i, -math.pi, 2 * math.pi / 360, 0.1, 10.0, 3.0 + 0.01 * rng.random(360))
        recorder.tick(t, pose, scan, (0.3, -0.1), 0.05 * (i // 5))
        handed["last"] = pose
        if i % 20 == 0:
            recorder.event({"t": t, "event": "plan", "ok": True, "vertices": [[0, 0], [1, 0.5], [2, 0.5]]})
            handed["plans"] += 1
            recorder.event({"t": t, "event": "plan", "ok": False, "bypass": 7})  # no path: no /plan
            recorder.event({"t": t, "event": "decision", "mo": 7, "choice": "bypass",
                            "options": {"bypass": [3.0, 5.0], "remove_7": [4.0, "inf"]}})
            handed["decisions"] += 1
            recorder.status(t, [(1, 1), (2, 2)])
        if i == 30:
            recorder.event({"t": t, "event": "stock", "mo": 7, "x": 2.0, "y": 1.0, "ok": True})
    recorder.close()
    return handed


def test_both_readers_read_every_message_with_the_standard_types(tmp_path):
    path = tmp_path / "mission.mcap"
    handed = _mission(MissionRecorder(path))
    a, b = read_rosbags(path), read_mcap(path)
    assert len(a) == len(b) > 4 * TICKS
    assert [(t, ns) for t, _, ns, _ in a] == [(t, ns) for t, _, ns, _ in b]
    assert {t: ty for t, ty, _, _ in a} == STANDARD_TYPES
    counts = {t: sum(1 for x in a if x[0] == t) for t in STANDARD_TYPES}
    assert counts["/plan"] == handed["plans"] and counts["/decisions"] == handed["decisions"]
    assert counts["/tf"] == counts["/pose"] == counts["/scan"] == counts["/cmd_vel"] == TICKS
    assert counts["/map"] == counts["/tf_static"] == 1
    assert counts["/distance"] == 12  # each time it grew: every fifth tick
    assert 1 <= counts["/explored"] <= TICKS / 10 + 1  # about 1 Hz: the area grew every tick
    # the last /tf of base_link is the last pose handed in; the truth on its own frame
    last = [m for t, _, _, m in b if t == "/tf"][-1]
    frames = {tf.child_frame_id: tf for tf in last.transforms}
    est, p = frames["base_link"], handed["last"]
    assert est.header.frame_id == "odom"
    assert (est.transform.translation.x, est.transform.translation.y) == pytest.approx((p.x, p.y))
    assert yaw(est.transform.rotation) == pytest.approx(p.theta)
    assert frames["base_link_truth"].header.frame_id == "map"
    static = {tf.child_frame_id: tf.header.frame_id for tf in [m for t, _, _, m in a if t == "/tf_static"][0].transforms}
    assert static == {"odom": "map", "laser": "base_link"}


def test_stamps_are_the_robot_clock_and_monotonic(tmp_path):
    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path))
    last: dict[str, int] = {}
    for topic, _, ns, msg in read_rosbags(path):
        assert ns >= last.get(topic, 0), topic
        last[topic] = ns
        header = getattr(msg, "header", None)
        if header is not None:  # the header's stamp is a robot-clock stamp too: at most the log time
            assert header.stamp.sec * 10**9 + header.stamp.nanosec <= ns
    assert max(last.values()) == round(0.1 * (TICKS - 1) * 1e9)


def test_the_map_is_row_major_from_its_origin_as_ros_has_it(tmp_path):
    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path), ticks=12)
    grid = [m for t, _, _, m in read_mcap(path) if t == "/map"][0]
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (60, 40, pytest.approx(0.05))
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-1.0, -0.5)
    cells = np.asarray(grid.data, dtype=np.int8).reshape(40, 60)
    assert (cells[0] == 100).all() and (cells[1:] == 0).all()  # row 0 is the south wall
    explored = [m for t, _, _, m in read_mcap(path) if t == "/explored"][-1]
    seen = np.asarray(explored.data, dtype=np.int8).reshape(40, 60)
    assert set(np.unique(seen)) <= {-1, 0, 100} and (seen[5, :20] == 0).all() and (seen[0] == -1).all()


def test_the_mos_carry_belief_keep_out_label_and_stock(tmp_path):
    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path))
    arrays = [m for t, _, _, m in read_rosbags(path) if t == "/mos"]
    # the MO stood still: sent once, then again with the stock pose (markers stay drawn)
    assert len(arrays) == 2
    markers = arrays[-1].markers
    assert markers[0].action == 3  # DELETEALL first: no stale marker stays drawn
    by_ns = {(m.ns, m.id): m for m in markers[1:]}
    belief, keep_out = by_ns[("belief", 7)], by_ns[("keep_out", 7)]
    r_belief = np.hypot([p.x - 1.2 for p in belief.points], [p.y - 0.4 for p in belief.points])
    r_keep = np.hypot([p.x - 1.2 for p in keep_out.points], [p.y - 0.4 for p in keep_out.points])
    # the 95% ellipse of the covariance: semi-axes sqrt(5.99 * 0.01), sqrt(5.99 * 0.004)
    assert r_belief.max() == pytest.approx(math.sqrt(5.991 * 0.01), rel=1e-2)
    assert r_belief.min() == pytest.approx(math.sqrt(5.991 * 0.004), rel=2e-2)
    assert r_keep.min() == pytest.approx(r_belief.min() + 0.7, rel=2e-2)  # + MO radius + clearance
    assert "MO 7 seen" in by_ns[("label", 7)].text and "Beta(2, 1)" in by_ns[("label", 7)].text
    assert (by_ns[("stock", 0)].pose.position.x, by_ns[("stock", 0)].pose.position.y) == (2.0, 1.0)


def test_decisions_and_statuses_are_json_strings(tmp_path):
    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path), ticks=3)
    msgs = {t: m for t, _, _, m in read_mcap(path) if t in ("/decisions", "/bt/status")}
    decision = json.loads(msgs["/decisions"].data)
    assert decision["options"] == {"bypass": [3.0, 5.0], "remove_7": [4.0, "inf"]}
    assert decision["choice"] == "bypass" and decision["t"] == 0.0
    status = json.loads(msgs["/bt/status"].data)
    assert status["changes"] == [{"uid": 1, "node": "mission", "status": "RUNNING"},
                                 {"uid": 2, "node": "PlanPath", "status": "SUCCESS"}]


def test_the_rosbag2_metadata_says_what_is_in_the_bag(tmp_path):
    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path), ticks=5)
    info = yaml.safe_load(rosbag2_metadata(path))["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["message_count"] == len(read_mcap(path))
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {n: t["topic_metadata"]["type"] for n, t in topics.items()} == STANDARD_TYPES
    assert "durability: 1" in topics["/map"]["topic_metadata"]["offered_qos_profiles"]  # latched
    assert "durability: 2" in topics["/scan"]["topic_metadata"]["offered_qos_profiles"]


def test_chunks_are_compressed(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path))
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert chunks and all(c.compression == "zstd" and c.compressed_size < c.uncompressed_size for c in chunks)


def test_message_definitions_carry_their_dependencies():
    text = R.message_definition("nav_msgs/msg/Path")
    assert text.startswith("std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n")
    assert f"{'=' * 80}\nMSG: geometry_msgs/PoseStamped\n" in text and "MSG: builtin_interfaces/Time" in text


def test_a_bag_that_cannot_be_opened_is_a_warning(tmp_path):
    said: list[str] = []
    recorder = MissionRecorder(tmp_path / "no such folder" / "mission.mcap", warn=said.append)
    _mission(recorder, ticks=5)  # nothing raises
    assert recorder.error and len(said) == 1 and "warning" in said[0] and "goes on" in said[0], said


class _FullDisk(io.BytesIO):
    """A file that takes ``room`` bytes, then fails as a full disk does."""

    def __init__(self, room: int):
        super().__init__()
        self.room = room

    def write(self, b) -> int:
        if len(b) > self.room:
            raise OSError(28, "No space left on device")
        self.room -= len(b)
        return super().write(b)


def test_a_bag_that_cannot_be_written_is_a_warning_and_the_mission_goes_on(tmp_path, monkeypatch):
    import namo_bt.observe.bag as bag

    said: list[str] = []
    monkeypatch.setattr(bag, "open", lambda path, mode: _FullDisk(room=20_000), raising=False)
    monkeypatch.setattr(bag, "CHUNK_BYTES", 4096)  # chunks written as the mission goes
    recorder = MissionRecorder(tmp_path / "mission.mcap", warn=said.append)
    _mission(recorder)  # the full disk is met in the middle: nothing raises
    assert recorder.error and "No space left" in recorder.error
    assert len(said) == 1 and "the mission goes on" in said[0], said


def test_a_writer_that_falls_behind_drops_and_says_so(tmp_path):
    said: list[str] = []
    recorder = MissionRecorder(tmp_path / "mission.mcap", warn=said.append, queue_items=2)
    gate, write = threading.Event(), recorder._write

    def slow(*message):  # the writer thread stalls (a slow disk) until the gate opens
        gate.wait(10.0)
        return write(*message)

    recorder._write = slow  # type: ignore[method-assign]
    for i in range(10):
        recorder.tick(0.1 * i, None, None, (0.0, 0.0))
    gate.set()
    recorder.close()
    assert recorder.dropped >= 7 and any("fell behind" in s for s in said), said
    assert read_mcap(tmp_path / "mission.mcap") is not None  # still a finished bag


def test_no_bag_and_no_server_records_nothing(tmp_path):
    recorder = MissionRecorder(None)
    _mission(recorder, ticks=5)
    assert list(tmp_path.iterdir()) == [] and recorder.error is None


def test_the_shipped_foxglove_layout_shows_the_bags_topics():
    from pathlib import Path

    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "namo.json").read_text())
    panels = layout["configById"]
    topics = set(R.TOPIC_TYPES)
    three_d = next(c for k, c in panels.items() if k.startswith("3D!"))
    assert {"/map", "/scan", "/pose", "/plan", "/mos"} <= set(three_d["topics"]) <= topics
    assert three_d["transforms"]["frame"] == "map" and three_d["followTf"] == "base_link"
    raw = [c["topicPath"] for k, c in panels.items() if k.startswith("RawMessages!")]
    assert "/decisions.data" in raw
    image = next(c for k, c in panels.items() if k.startswith("Image!"))
    assert image["imageMode"]["imageTopic"] == R.IMAGE_TOPIC.name  # --record-images
    plot = next(c for k, c in panels.items() if k.startswith("Plot!"))
    assert [p["value"] for p in plot["paths"]] == ["/distance.data"] and plot["xAxisVal"] == "timestamp"

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)  # every panel placed, none missing


def test_the_bag_picture_draws_a_bag_read_back(tmp_path):
    from namo_bt.observe.bag_picture import read_bag, render

    path = tmp_path / "mission.mcap"
    _mission(MissionRecorder(path))
    topics = read_bag(path)
    assert set(topics) == set(STANDARD_TYPES)
    assert render(path, tmp_path / "bag.png", at=3.0) == 3.0
    assert (tmp_path / "bag.png").stat().st_size > 20_000


def test_a_recorder_that_breaks_is_a_warning_not_a_failed_mission(tmp_path):
    said: list[str] = []
    recorder = MissionRecorder(tmp_path / "mission.mcap", warn=said.append)
    recorder.attach(types.SimpleNamespace(), [], None)  # a world model without a map: a bug
    for i in range(3):
        recorder.tick(0.1 * i, None, None, (0.0, 0.0))  # raises inside: said once, nothing raised
    recorder.close()
    assert len(said) == 1 and "tick failed" in said[0] and "the mission goes on" in said[0], said


def test_a_recorder_starts_writing_only_after_the_codecs_warm_up(tmp_path, monkeypatch):
    """The writer thread and the tick loop import nothing while the mission runs: a recorder
    made while the warm-up thread still works waits for it (a Ctrl-C beside two threads'
    imports once left the writer waiting for ever)."""
    from namo_bt.observe import bag

    release = threading.Event()
    slow = R.warm_up

    def held_warm_up():
        release.wait(5.0)
        slow()

    monkeypatch.setattr(R, "warm_up", held_warm_up)
    thread = bag.warm_up()
    timer = threading.Timer(0.3, release.set)
    timer.start()
    try:
        recorder = MissionRecorder(tmp_path / "m.mcap")
        assert not thread.is_alive(), "the recorder started before the warm-up finished"
        recorder.close()
    finally:
        release.set()
        timer.cancel()
        thread.join(10.0)
