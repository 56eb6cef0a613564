"""Groot2 live and replay (issue 13 parts 1-2), checked against BehaviorTree.CPP itself.

The tests' Groot2 client and ``.btlog`` reader (``groot_clients``, written from BT.CPP 4.10's
headers) first read BT.CPP's own ``Groot2Publisher`` and ``FileLogger2`` through
``behaviortreepy``; then they read ours for the same tree file, and ``btview`` (an independent
Groot2 client from PyPI) reads our server too. Real ZeroMQ sockets on 127.0.0.1; every wait
bounded.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import msgpack
import py_trees
import pytest

from groot_clients import GrootClient, read_btlog, statuses_at, tags_of, uids_of
from namo_bt import trees
from namo_bt.observe.btlog import BtLogWriter
from namo_bt.observe.groot2 import Groot2Server, StatusTrack, UidTree

behaviortreepy = pytest.importorskip("behaviortreepy")

# BT.CPP built-in nodes only, so that BT.CPP and namo_bt build the same tree from one file;
# the SubTree is a node of its own in BT.CPP and inlined by py_trees' parser
TREE = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence name="seq">
      <AlwaysSuccess name="first"/>
      <Fallback name="choose">
        <AlwaysFailure name="no"/>
        <SubTree ID="Wait" name="wait"/>
      </Fallback>
      <AlwaysSuccess name="never"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Wait">
    <Sequence name="inner">
      <Sleep name="nap" msec="100000"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def free_port() -> int:
    """A free even port whose successor is free too (REP on it, PUB on the next)."""
    for _ in range(50):
        with socket.socket() as a, socket.socket() as b:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
            try:
                b.bind(("127.0.0.1", port + 1))
            except OSError:
                continue
            return port
    raise RuntimeError("no free pair of ports")


def btcpp_tree(tmp_path: Path):
    factory = behaviortreepy.BehaviorTreeFactory()
    return factory.create_tree_from_text(TREE)


def ours(tmp_path: Path):
    """Our side of the same file: the py_trees tree, its uids, its track on a fixed clock."""
    path = tmp_path / "tree.xml"
    path.write_text(TREE)
    clock = [100.0]
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(lambda: clock[0])
    root = trees.load_tree(path, registry)
    uids = UidTree(trees.check_tree_file(path, registry), root)
    bt = py_trees.trees.BehaviourTree(root)
    track = StatusTrack(uids, lambda: clock[0])
    bt.add_post_tick_handler(track)
    return bt, track, clock


class Polled:
    """Our server polled from a thread every 2 ms (as the tick loop polls it once a tick), for
    clients that block on their reply."""

    def __init__(self, server: Groot2Server):
        self.server, self.stop = server, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        deadline = time.monotonic() + 60.0
        while not self.stop.is_set() and time.monotonic() < deadline:
            self.server.poll()
            time.sleep(0.002)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(timeout=5)


def read_btcpp_log(logger, path):
    """BT.CPP's FileLogger2 hands transitions to a writer thread of its own: let go at once
    after a tick, it can leave the file without them (seen after the hypothesis fuzz tests ran
    first; ``flush`` does not wait for the thread). Read its file once the ticks' transitions
    are in (at most 5 s), *then* let the logger go."""
    deadline = time.monotonic() + 5.0
    logger.flush()
    log = read_btlog(path)
    while not log.transitions and time.monotonic() < deadline:
        time.sleep(0.02)
        logger.flush()
        log = read_btlog(path)
    return log


def test_the_tests_client_and_reader_read_btcpp_own_publisher_and_logger(tmp_path):
    tree = btcpp_tree(tmp_path)
    logger = behaviortreepy.FileLogger(tree, str(tmp_path / "btcpp.btlog"))
    port = free_port()
    publisher = behaviortreepy.Groot2Publisher(tree, port)
    client = GrootClient(port)
    try:
        assert tree.tick_once() == behaviortreepy.NodeStatus.RUNNING
        xml = client.tree()
        uids = uids_of(xml)
        assert sorted(uids.values()) == list(range(1, len(uids) + 1))
        statuses = client.statuses()
        assert sorted(uid for uid, _ in statuses) == sorted(uids.values()), "every node once"
        got = dict(statuses)
        assert got[uids["seq"]] == 1 and got[uids["first"]] == 2 and got[uids["no"]] == 3
        assert got[uids["nap"]] == 1 and got[uids["never"]] == 0
        reply = client.request("B", b"Main")
        assert reply.protocol == 2 and len(reply.tree_uuid) == 16
        assert "Main" in msgpack.unpackb(reply.body[0])
        assert client.raw([b"\x02T"]) == [b"error", b"wrong request header"]
    finally:
        client.close()
        del publisher
    log = read_btcpp_log(logger, tmp_path / "btcpp.btlog")
    del logger
    assert uids_of(log.xml) == uids
    assert log.transitions and all(uid in uids.values() for _, uid, _ in log.transitions)
    assert [t for t, _, _ in log.transitions] == sorted(t for t, _, _ in log.transitions)
    assert statuses_at(log, 10**12)[uids["nap"]] == 1


def test_our_server_gives_btcpp_uids_statuses_and_layout_for_the_same_file(tmp_path):
    tree = btcpp_tree(tmp_path)
    port_cpp, port_ours = free_port(), free_port()
    publisher = behaviortreepy.Groot2Publisher(tree, port_cpp)
    bt, track, _ = ours(tmp_path)
    cpp, mine = GrootClient(port_cpp), GrootClient(port_ours)
    try:
        with Groot2Server(port_ours) as server, Polled(server):
            server.serve(track)
            tree.tick_once()
            bt.tick()
            xml_cpp, xml_ours = cpp.tree(), mine.tree()
            assert uids_of(xml_ours) == uids_of(xml_cpp), "the same uid for every node"
            assert tags_of(xml_ours) == tags_of(xml_cpp), "and the same type"
            subtree = ET.fromstring(xml_ours).findall("BehaviorTree")[1]
            assert (subtree.get("ID"), subtree.get("_fullpath")) == ("Wait", "wait")
            assert mine.statuses() == cpp.statuses(), "the same statuses after one tick"
            a, b = cpp.request("S"), mine.request("S")
            assert (a.protocol, len(a.tree_uuid), len(a.body)) == (b.protocol, len(b.tree_uuid), len(b.body))
            assert mine.request("T").tree_uuid == b.tree_uuid != a.tree_uuid, "one UUID per tree"
            board = msgpack.unpackb(mine.request("B", b"Main;nobody").body[0])
            assert set(board) == {"Main"}, "unknown names are left out, as BT.CPP does"
    finally:
        cpp.close()
        mine.close()
        del publisher


def test_a_node_gone_idle_shows_as_ten_plus_its_last_status_as_in_btcpp(tmp_path):
    bt, track, clock = ours(tmp_path)
    bt.tick()
    bt.root.stop(py_trees.common.Status.INVALID)  # halted: every node IDLE
    track()
    buffer = track.status_buffer()
    shown = dict(struct.unpack_from("<HB", buffer, i) for i in range(0, len(buffer), 3))
    uids = uids_of(track.uids.xml)
    assert shown[uids["first"]] == 12 and shown[uids["no"]] == 13 and shown[uids["nap"]] == 11
    assert shown[uids["never"]] == 0, "never ticked: plain IDLE"
    assert track.transitions[-1][2] == 0, "the transitions themselves say IDLE"


def test_btview_reads_our_server(tmp_path):
    from btview.client import Groot2Client

    bt, track, _ = ours(tmp_path)
    port = free_port()
    with Groot2Server(port) as server, Polled(server):
        server.serve(track)
        bt.tick()
        client = Groot2Client("127.0.0.1", port, timeout_ms=2000)
        try:
            model = client.fetch_tree()
            names = {n.uid: n.name for n in model.walk()}
            mine = uids_of(track.uids.xml)
            assert {name: uid for uid, name in names.items() if name in mine} == \
                {k: v for k, v in mine.items() if k != "wait"}
            polled = client.poll()
            assert polled is not None
            status = {uid: int(s.status) for uid, s in polled.statuses.items()}
            assert status[mine["nap"]] == 1 and status[mine["no"]] == 3 and status[mine["first"]] == 2
            assert client.tree_uuid.replace("-", "") == server.tree_uuid.hex()
        finally:
            client.close()


@pytest.mark.parametrize("frames, message", [
    ([b"\x02S"], "wrong request header"),
    ([struct.pack("<BBI", 1, ord("S"), 5)], "protocol 1"),
    ([struct.pack("<BBI", 2, ord("?"), 5)], "not recognized"),
    ([struct.pack("<BBI", 2, ord("B"), 5)], "2 parts"),
    ([struct.pack("<BBI", 2, ord("I"), 5), b'{"uid": 1}'], "breakpoints"),
    ([struct.pack("<BBI", 2, ord("r"), 5), b"sideways"], "start"),
])
def test_a_malformed_request_gets_a_clean_error_and_is_counted(tmp_path, frames, message):
    bt, track, _ = ours(tmp_path)
    port = free_port()
    client = GrootClient(port)
    try:
        with Groot2Server(port) as server, Polled(server):
            server.serve(track)
            reply = client.raw(frames)
            assert reply[0] == b"error" and message in reply[1].decode()
            assert server.errors == 1
            assert len(client.statuses()) == len(track.uids.nodes), "and the server goes on"
            assert server.errors == 1 and server.requests == 2
    finally:
        client.close()


def test_recording_returns_the_transitions_since_start_on_the_robot_clock(tmp_path):
    bt, track, clock = ours(tmp_path)
    port = free_port()
    client = GrootClient(port)
    try:
        with Groot2Server(port, clock=lambda: clock[0]) as server, Polled(server):
            server.serve(track)
            start = client.request("r", b"start").body[0]
            assert int(start) == 100_000_000, "µs of the robot clock"
            clock[0] = 100.5
            bt.tick()
            body = client.request("t").body[0]
            assert len(body) == 9 * len(track.transitions)
            assert {int.from_bytes(body[i:i + 6], "little") for i in range(0, len(body), 9)} == {500_000}
            assert client.request("t").body[0] == b"", "each transition once"
    finally:
        client.close()


def test_poll_returns_at_once_without_requests(tmp_path):
    _, track, _ = ours(tmp_path)
    with Groot2Server(free_port()) as server:
        server.serve(track)
        start = time.perf_counter()
        for _ in range(1000):
            assert server.poll() == 0
        assert (time.perf_counter() - start) / 1000 < 1e-3, "well under a millisecond a tick"


def test_a_port_in_use_is_an_os_error_naming_it():
    port = free_port()
    with Groot2Server(port):
        with pytest.raises(OSError, match=str(port)):
            Groot2Server(port)


def test_our_btlog_has_btcpp_layout_and_reads_like_btcpp_own(tmp_path):
    bt, track, clock = ours(tmp_path)
    with BtLogWriter(tmp_path / "ours.btlog", track.uids.xml) as log:
        track.sinks.append(log)
        bt.tick()
        clock[0] = 100.25
        bt.root.stop(py_trees.common.Status.INVALID)
        track()
    mine = read_btlog(tmp_path / "ours.btlog")
    assert mine.xml == track.uids.xml and mine.first_usec == 100_000_000
    uids = uids_of(mine.xml)
    assert statuses_at(mine, 0)[uids["nap"]] == 1
    assert statuses_at(mine, 250_000) == {uid: 0 for uid in uids.values()}
    assert {t for t, _, _ in mine.transitions} == {0, 250_000}
    # BT.CPP's log of the same tree, read by the same reader, names the same uids
    tree = btcpp_tree(tmp_path)
    logger = behaviortreepy.FileLogger(tree, str(tmp_path / "btcpp.btlog"))
    tree.tick_once()
    theirs = read_btcpp_log(logger, tmp_path / "btcpp.btlog")
    del logger
    assert uids_of(theirs.xml) == uids
    first_tick = {uid: s for _, uid, s in theirs.transitions}
    assert first_tick == {uid: s for t, uid, s in mine.transitions if t == 0}


def test_a_groot_port_in_use_is_bad_input_before_any_robot_process(tmp_path):
    from namo_bt.config import ConfigError
    from namo_bt.mission import MissionOptions, run_mission

    port = free_port()
    with Groot2Server(port):
        with pytest.raises(ConfigError, match="--groot"):
            run_mission(MissionOptions(scenario="room", seed=1, out=tmp_path / "run", quiet=True,
                                       groot=port))
    assert not list((tmp_path / "run").glob("namo-sim-*.log")), "no robot process was started"
