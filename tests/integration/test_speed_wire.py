"""The faster lockstep wire (issue 25), behaviour by behaviour, without a robot process.

- :meth:`namo_bt.transport.namo_wire.NamoWire.query` (:func:`namo_bt.transport.link.await_reply`)
  waits on a callback's replies (no polling): the first ok
  reply is the answer, however late it comes within the timeout; an error reply is refused;
  a query that ends without a reply, or whose robot's token goes, is a :class:`LinkError`.
- :class:`namo_sim.server.Server` answers a query from its main loop: the queryable's callback
  returns at once (it no longer waits for the main loop on Zenoh's thread), and the reply is
  sent, and the query finalised, when the main loop has handled the request, also for a
  request deferred behind a step and for the requests still queued at shutdown.
"""

from __future__ import annotations

import collections
import json
import queue
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from namo_bt.transport import protocol as P
from namo_bt.transport.link import AuthorityError, LinkError, Replies
from namo_bt.transport.namo_wire import NamoWire


class FakeReply:
    def __init__(self, payload: bytes | None):
        self.ok = None if payload is None else SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: payload),
                                                               attachment=None)


class FakeSession:
    """``get`` hands ``replies`` to the handler's callback from another thread, each after
    ``delay`` [s], then ends the query (the handler's drop), unless ``end`` is False."""

    def __init__(self, replies, delay: float = 0.0, end: bool = True):
        self.replies, self.delay, self.end = replies, delay, end
        self.gets = []

    def get(self, key, payload=None, attachment=None, timeout=None, handler=None):
        self.gets.append((key, payload))

        def deliver():
            for r in self.replies:
                time.sleep(self.delay)
                handler.callback(FakeReply(r))
            if self.end:
                handler.drop()
        threading.Thread(target=deliver, daemon=True).start()


class StubLink:
    """The link's part a query reads: whether the robot is lost, and the drop counters."""

    def __init__(self):
        self.lost = False
        self.dropped = collections.Counter()


def fake_link(session, query_timeout: float = 2.0) -> NamoWire:
    """A namo wire on ``session``, its claim stood in for (the query's wait is what is tested)."""
    wire = NamoWire(session, P.DEFAULT_ROBOT, query_timeout)
    wire.grant = P.Grant("lease", b"k" * 32, b"s" * 32, 0.0)
    wire._link = StubLink()  # type: ignore[assignment]
    return wire


def test_the_first_ok_reply_is_the_answer_even_when_it_comes_late():
    session = FakeSession([None, json.dumps({"ok": True, "stamp": 1.5}).encode(), b'{"ok": true, "stamp": 9}'],
                          delay=0.12)
    link = fake_link(session)
    t0 = time.monotonic()
    assert link.query("namo/robot0/sim/step", b"{}")["stamp"] == 1.5
    # later than one wait slice (0.05 s), long before the timeout: woken by the reply
    assert 0.2 <= time.monotonic() - t0 < 1.5
    assert session.gets == [("namo/robot0/sim/step", b"{}")]


def test_a_query_that_ends_without_a_reply_is_an_error_at_once():
    link = fake_link(FakeSession([]), query_timeout=5.0)
    t0 = time.monotonic()
    with pytest.raises(LinkError, match="no reply"):
        link.query("namo/robot0/sim/step", b"{}")
    assert time.monotonic() - t0 < 2.0  # the end of the query, not the timeout


def test_a_query_with_no_reply_gives_up_at_the_timeout():
    link = fake_link(FakeSession([], end=False), query_timeout=0.3)
    t0 = time.monotonic()
    with pytest.raises(LinkError, match="no reply"):
        link.query("namo/robot0/sim/step", b"{}")
    assert 0.25 <= time.monotonic() - t0 < 2.0


def test_refusals_and_malformed_replies():
    link = fake_link(FakeSession([P.error_reply("sim/step refused: held", holder="someone else")]))
    with pytest.raises(AuthorityError, match="refused"):
        link.query("namo/robot0/sim/step", b"{}")
    link = fake_link(FakeSession([P.error_reply("bad step")]))
    with pytest.raises(LinkError, match="bad step"):
        link.query("namo/robot0/sim/step", b"{}")
    link = fake_link(FakeSession([b"not json", b'{"ok": true, "stamp": 2}']))
    assert link.query("k", b"")["stamp"] == 2
    assert sum(link.link.dropped.values()) == 1


def test_a_robot_that_goes_while_the_query_waits_ends_it():
    link = fake_link(FakeSession([], end=False), query_timeout=5.0)
    threading.Timer(0.1, lambda: setattr(link.link, "lost", True)).start()
    t0 = time.monotonic()
    with pytest.raises(LinkError, match="liveliness token is gone"):
        link.query("k", b"")
    assert time.monotonic() - t0 < 2.0


def test_replies_hand_over_in_order_then_end():
    r = Replies()
    assert r.next(0.01) is Replies.NONE
    r.reply(FakeReply(b"a"))
    r.reply(FakeReply(None))  # an error reply is skipped
    r.reply(FakeReply(b"b"))
    r.done()
    assert [r.next(0.01), r.next(0.01), r.next(0.01)] == [(b"a", None), (b"b", None), Replies.END]


# ------------------------------------------------------------------ the robot process's side


class FakeQuery:
    def __init__(self, payload: bytes = b"{}"):
        self.key_expr = "namo/robot0/sim/step"
        self.payload = SimpleNamespace(to_bytes=lambda: payload)
        self.attachment = None
        self.sent: list[bytes] = []
        self.dropped = False

    def reply(self, key, payload):
        assert not self.dropped, "a reply after the query was finalised"
        self.sent.append(payload)

    def drop(self):
        self.dropped = True


def fake_server():
    from namo_sim.server import Server

    server = Server.__new__(Server)
    server.q = queue.Queue()
    server.deferred = []
    server.held = None
    server.sim = SimpleNamespace(stamp=0.0, counters=SimpleNamespace(queries={"errors": 0}))

    def step(req):
        req.reply = P.encode_json({"ok": True, "stamp": 0.1})

    def boom(req):
        raise RuntimeError("broken")
    server.handlers = {"step": step, "boom": boom}
    return server


def test_a_query_callback_returns_at_once_and_the_main_loop_replies():
    server = fake_server()
    q = FakeQuery()
    t0 = time.monotonic()
    server.query_cb("step", None)(q)  # Zenoh's thread: nobody handles the queue yet
    assert time.monotonic() - t0 < 0.5
    assert q.sent == [] and not q.dropped
    req = server.q.get_nowait()
    assert req.query is q and req.payload == b"{}"
    server._handle(req)
    assert [json.loads(p)["stamp"] for p in q.sent] == [0.1]
    assert q.dropped and req.done.is_set() and req.query is None
    server._handle(req)  # handled twice (cannot happen): still one reply
    assert len(q.sent) == 1


def test_a_failing_handler_still_answers_its_query():
    server = fake_server()
    q = FakeQuery()
    server.query_cb("boom", None)(q)
    server._handle(server.q.get_nowait())
    assert json.loads(q.sent[0])["ok"] is False and "broken" in json.loads(q.sent[0])["error"]
    assert q.dropped


def test_queries_still_queued_at_shutdown_are_answered():
    from namo_sim.server import Server

    server = fake_server()
    waiting, deferred = FakeQuery(), FakeQuery()
    server.query_cb("step", None)(waiting)
    server.query_cb("step", None)(deferred)
    server.deferred.append(server.q.get_nowait())
    server.wire = SimpleNamespace(close=lambda: None)
    server.session = SimpleNamespace(close=lambda: None)
    server.sim.close = lambda: None
    Server.close(server)
    for q in (waiting, deferred):
        answer = json.loads(q.sent[0])
        assert answer["ok"] is False and answer["error"] == "shutting down" and q.dropped


def test_a_step_puts_its_sensing_before_the_reply_and_the_rest_right_after():
    """The step's sensing (the keys its reply's ``last`` names) goes out before the reply, as
    before; ground truth, clock, diagnostics and statuses right after it, each once, in the
    order emitted, byte for byte; outside a step nothing is held back."""
    from namo_sim.faults import FaultInjector, parse_faults
    from namo_sim.namo_wire import NamoWire
    from namo_sim.server import Server

    log: list[tuple[str, bytes]] = []
    server = fake_server()
    server.robot = P.DEFAULT_ROBOT
    server.delivery = FaultInjector(parse_faults(None), 0)
    server.lockstep = True
    wire = NamoWire.__new__(NamoWire)
    wire.server, wire.robot, wire.pubs = server, P.DEFAULT_ROBOT, {}
    wire.authority = SimpleNamespace(sensing_key=b"s" * 32, held_by_other=lambda payload, mac: "")
    server.wire = wire

    def publisher(key, congestion_control=None):
        name = key.split(f"{P.DEFAULT_ROBOT}/", 1)[1]
        return SimpleNamespace(put=lambda d, attachment=None: log.append((name, d)))
    server.session = SimpleNamespace(declare_publisher=publisher)
    seqs = {"pose": 0, "scan": 0, "markers": 0}

    def emit(name, msg):
        if name in (P.POSE, P.SCAN):
            seqs["pose" if name == P.POSE else "scan"] += 1
        Server._emit(server, name, msg)

    def pose(seq):
        return P.Pose(0.1, seq, 1.0, 2.0, 0.0, [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]])

    def step(dt):  # the messages as the simulator emits them: the wire encodes each as it comes
        emit(P.POSE, pose(0))
        emit(P.TRUTH_POSE, {"m": "truth-1"})
        emit(P.SIM_CLOCK, {"m": "clock"})
        emit(P.SCAN, P.Scan(0.1, 0, -3.14, 0.0175, 0.05, 10.0, np.full(360, 3.0, np.float32)))
        emit(P.POSE, pose(1))
        emit(P.TRUTH_POSE, {"m": "truth-2"})
        return 0.1
    server.sim = SimpleNamespace(stamp=0.0, seqs=seqs, cmd_seq_seen=0, step_statuses=[], step=step,
                                 counters=SimpleNamespace(queries={"errors": 0, "malformed": 0, "foreign": 0}))
    server.handlers = {"step": lambda req: NamoWire._on_step(wire, req)}
    q = FakeQuery(P.encode_step(0.1))
    q.reply = lambda key, payload: log.append(("REPLY", payload))
    server.query_cb("step", None)(q)
    server._handle(server.q.get_nowait())
    names = [name for name, _ in log]
    assert names == [P.POSE, P.SCAN, P.POSE, "REPLY", P.TRUTH_POSE, P.SIM_CLOCK, P.TRUTH_POSE]
    assert [json.loads(d)["m"] for name, d in log if name == P.TRUTH_POSE] == ["truth-1", "truth-2"]
    assert json.loads(log[3][1])["last"] == {P.POSE: 1, P.SCAN: 0}
    assert server.held is None
    log.clear()
    emit(P.TRUTH_POSE, {"m": "truth-3"})  # outside a step: at once
    assert log == [(P.TRUTH_POSE, P.encode_json({"m": "truth-3"}))]


def test_the_bypass_model_is_loaded_once_per_file_version(monkeypatch):
    """A worker's missions share the fitted GLR model while its file is unchanged."""
    from namo_bt import mission
    from namo_bt.estimators import bypass

    loads = []
    real = bypass.BypassTimeModel.load

    def counting(path):
        loads.append(path)
        return real(path)
    monkeypatch.setattr(bypass.BypassTimeModel, "load", counting)
    monkeypatch.setattr(mission, "_MODEL_CACHE", {("another file", 0, 0): object()})
    first = mission.load_bypass_model()
    assert mission.load_bypass_model() is first and len(loads) == 1
    assert list(mission._MODEL_CACHE) != [("another file", 0, 0)]  # a stale entry is replaced
    monkeypatch.setattr(mission, "_MODEL_CACHE", {})  # as if the file had changed: read again
    assert mission.load_bypass_model() is not first and len(loads) == 2
