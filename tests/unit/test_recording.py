"""The report's record of a mission, built from its events alone (``ReportBuilder``)."""

from __future__ import annotations

import json

import pytest

from namo_bt.observe.recording import EventLog, ReportBuilder


def _feed(events):
    b = ReportBuilder()
    for e in events:
        b.event(e)
    return b


ESTIMATE = {"t": 3.5, "event": "estimate", "options": {
    "bypass": {"nav": [20.0, 22.0]}, "remove:2": {"nav": [6.0, 7.0]}}}


def test_a_removal_decision_gets_its_legs_and_the_route_after_it():
    b = _feed([
        {"t": 0.1, "event": "plan", "ok": True, "bypass": -1},
        {"t": 3.5, "event": "blockage", "mo": 2},
        ESTIMATE,
        {"t": 3.5, "event": "decision", "mo": 2, "choice": "remove:2", "options": {}, "utilities": {}},
        {"t": 8.0, "event": "leg", "leg": "approach", "mo": 2, "predicted": [4.0, 5.0], "actual": 4.5},
        {"t": 12.0, "event": "load", "mo": 2, "success": False, "attempted": True},
        {"t": 12.0, "event": "leg", "leg": "load", "mo": 2, "predicted": [4.0, 4.0], "actual": 4.0,
         "ok": False},
        {"t": 12.0, "event": "load", "mo": 2, "success": True, "attempted": True},
        {"t": 19.0, "event": "unload", "mo": 2, "success": True},
        {"t": 19.0, "event": "plan", "ok": True, "bypass": -1},
        {"t": 27.5, "event": "mission_end", "success": True},
    ])
    assert b.load_attempts == 2
    (d,) = b.decisions
    assert d["choice"] == "remove:2"
    assert [leg["name"] for leg in d["legs"]] == ["approach", "load", "after"]
    assert d["legs"][1]["ok"] is False
    after = d["legs"][-1]
    assert after["predicted"] == [6.0, 7.0] and after["actual"] == 8.5 and after["ok"] is True


def test_a_bypass_is_timed_until_the_next_blockage_and_marked_cut_short():
    b = _feed([
        {"t": 3.5, "event": "blockage", "mo": 2}, ESTIMATE,
        {"t": 3.5, "event": "decision", "mo": 2, "choice": "bypass", "options": {}, "utilities": {}},
        {"t": 3.5, "event": "plan", "ok": True, "bypass": 2},
        {"t": 10.0, "event": "blockage", "mo": 5},
        {"t": 10.0, "event": "decision", "mo": 5, "choice": "bypass", "options": {}, "utilities": {}},
    ])
    first, second = b.decisions
    assert first["legs"] == [{"name": "bypass", "mo": 2, "predicted": [20.0, 22.0], "actual": 6.5,
                              "ok": False, "replanned": ""}]
    assert second["legs"] == []


def test_the_distance_adds_the_way_between_poses():
    b = ReportBuilder()
    for x in [0.025 * i for i in range(201)] + [5.0] * 40:  # 5 m at 0.5 m/s and 20 Hz, then stop
        b.pose(x, 2.0)
    assert b.distance == pytest.approx(5.0, abs=0.1)


def test_pose_noise_around_a_standing_robot_adds_no_distance():
    import numpy as np

    b = ReportBuilder()
    rng = np.random.default_rng(3)
    for x, y in rng.normal(0.0, 0.02, size=(2000, 2)):  # 100 s at 20 Hz, sigma 2 cm
        b.pose(float(x), float(y))
    assert b.distance == 0.0


def test_a_contact_is_given_the_leaf_that_was_running_when_it_began():
    b = ReportBuilder()
    b.phase(0.1, "follow_path")
    b.phase(3.5, "estimate")
    b.phase(3.6, "approach")
    b.phase(8.0, "load")
    onsets = [{"stamp": 3.5, "with": ["walls"], "walls": 1, "mos": 0},
              {"stamp": 7.9, "with": ["walls"], "walls": 2, "mos": 0},
              {"stamp": 8.0, "with": ["mos"], "walls": 2, "mos": 1}]
    assert [c["phase"] for c in b.contacts(onsets)] == ["follow_path", "approach", "approach"]
    assert b.contacts(onsets)[2]["what"] == ["mos"]


def test_the_event_log_writes_strict_json_and_feeds_the_report(tmp_path):
    b = ReportBuilder()
    with EventLog(tmp_path / "events.jsonl", b) as log:
        log("decision", mo=1, choice="bypass", options={"bypass": [1.0, float("inf")]}, utilities={})
    (line,) = (tmp_path / "events.jsonl").read_text().splitlines()
    assert json.loads(line)["options"]["bypass"] == [1.0, "inf"]
    assert b.decisions[0]["options"]["bypass"] == [1.0, float("inf")]
    assert log.file.closed


def test_snapshots_are_written_on_the_ticks_the_status_tracker_finds_a_change(tmp_path):
    """SnapshotLog asks a StatusTrack (the one tracker) whether a tick changed a status: the
    same ticks as comparing every node's status with the tick before."""
    import py_trees
    from py_trees.common import Status

    from namo_bt.observe.recording import SnapshotLog

    script = iter([Status.RUNNING] * 3 + [Status.SUCCESS, Status.RUNNING, Status.FAILURE, Status.FAILURE])

    class Scripted(py_trees.behaviour.Behaviour):
        def update(self) -> Status:
            return next(script)

    root = py_trees.composites.Sequence("mission", memory=False, children=[Scripted("leaf")])

    class Publisher:
        sent: list[bytes] = []

        def put(self, payload: bytes) -> None:
            self.sent.append(payload)

    written, expected, last = [], [], None
    with SnapshotLog(tmp_path / "snapshots.txt", Publisher(), "T") as log:
        for tick in range(1, 8):
            root.tick_once()
            statuses = [n.status for n in root.iterate()]
            expected.append(statuses != last)
            last = statuses
            written.append(log.record(root, tick, 0.1 * tick))
    assert written == expected == [True, False, False, True, True, True, False]
    assert (tmp_path / "snapshots.txt").read_text().count("--- tick") == 4 == len(Publisher.sent)
    assert log.running == ""  # the leaf failed: nothing runs


class _Sample:
    """A Zenoh sample as the truth's callback reads it."""

    class _Bytes:
        def __init__(self, data: bytes):
            self.data = data

        def to_bytes(self) -> bytes:
            return self.data

    def __init__(self, key: str, data: bytes, mac: bytes | None):
        self.key_expr = key
        self.payload = self._Bytes(data)
        self.attachment = None if mac is None else self._Bytes(mac)


def test_truth_that_the_claimed_robot_did_not_sign_is_ignored_and_counted():
    """issue 29, part 6: a fake truth/collisions must not put contacts into the report."""
    from namo_bt.observe.recording import TruthRecorder
    from namo_bt.transport import protocol as P

    callbacks = {}

    class Session:  # declares nothing: the test calls the callbacks itself
        def declare_subscriber(self, key, cb):
            callbacks[key] = cb
            return object()

    key = b"k" * 32
    truth = TruthRecorder(Session(), "robot0", sensing_key=key)
    coll = P.key(P.TRUTH_COLLISIONS, "robot0")
    fake = json.dumps({"stamp": 1.0, "seq": 1, "total": 5, "walls": 5, "mos": 0}).encode()
    callbacks[coll](_Sample(coll, fake, None))
    callbacks[coll](_Sample(coll, fake, P.sign(b"x" * 32, fake)))
    assert truth.contacts() == 0
    assert truth.drop_report() == {"truth/collisions:foreign": 2}
    real = json.dumps({"stamp": 1.0, "seq": 2, "total": 1, "walls": 1, "mos": 0}).encode()
    callbacks[coll](_Sample(coll, real, P.sign(key, real)))
    assert truth.contacts() == 1
