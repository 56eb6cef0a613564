"""The mission's tree as BehaviorTree.CPP 4 and Groot2 see it: uids, statuses, the live server.

- :class:`UidTree`: a ``_uid`` for every node of the running py_trees tree, numbered as
  BT.CPP numbers a tree (depth first from 1, a ``SubTree`` node before its contents), and the
  XML that ``WriteTreeToXML(tree, add_metadata=true)`` would give for it.
- :class:`StatusTrack`: the one status tracker of the tree: the tree's post-tick handler, every
  status change of a node, stamped on the robot clock, for ``tree.btlog``
  (:mod:`namo_bt.observe.btlog`), ``tree.html`` (:mod:`namo_bt.observe.tree_html`) and the
  server; ``snapshots.txt`` and ``bt/snapshot`` (:class:`namo_bt.observe.recording.SnapshotLog`)
  are written after each tick in which it found a change.
- :class:`Groot2Server`: BT.CPP's ``Groot2Publisher`` protocol (``groot2_protocol.h``) on a
  ZeroMQ REP socket at ``port`` and a PUB socket at ``port + 1``, polled without blocking once
  per tick of the mission (``namo-mission --groot PORT``).

The byte layouts follow BT.CPP 4.10's ``groot2_protocol.h`` and ``groot2_publisher.cpp``: a
request is ``uint8 protocol (2), uint8 type, uint32 LE id``; a reply is that header, the
16-byte tree UUID, then the body; an error is the two frames ``"error", message``.
"""

from __future__ import annotations

import json
import logging
import struct
import time
import uuid
import xml.etree.ElementTree as ET
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

import py_trees
from py_trees.common import Status

from namo_bt.behaviours.btcpp import btcpp_type

log = logging.getLogger("namo_bt.observe.groot2")

PROTOCOL = 2
IDLE, RUNNING, SUCCESS, FAILURE, SKIPPED = 0, 1, 2, 3, 4
STATUS_NAMES = {IDLE: "IDLE", RUNNING: "RUNNING", SUCCESS: "SUCCESS", FAILURE: "FAILURE",
                SKIPPED: "SKIPPED"}
#: py_trees' statuses as BT.CPP's NodeStatus (a node not ticked, or stopped, is IDLE)
FROM_PY_TREES = {Status.INVALID: IDLE, Status.RUNNING: RUNNING, Status.SUCCESS: SUCCESS,
                 Status.FAILURE: FAILURE}
FULLTREE, STATUS, BLACKBOARD = ord("T"), ord("S"), ord("B")
HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK = ord("I"), ord("R"), ord("U")
HOOKS_DUMP, REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS = ord("D"), ord("A"), ord("X")
TOGGLE_RECORDING, GET_TRANSITIONS = ord("r"), ord("t")
REQUEST_HEADER = struct.Struct("<BBI")  # protocol, type, unique id
#: in a STATUS reply, a node gone IDLE is 10 + the status it had (Groot2 shows it faded)
IDLE_FROM = 10
HEARTBEAT_TIMEOUT = 5.0  # [s, wall clock] Groot2Publisher's max_heartbeat_delay
RECORDED_TRANSITIONS = 1000  # Groot2Publisher keeps the last 1000 for GET_TRANSITIONS


@dataclass
class UidNode:
    """One node of the BT.CPP view of the tree.

    Args:
        uid: BT.CPP's ``_uid`` (from 1)
        node: the py_trees behaviour whose status it has (a ``SubTree`` node: its subtree's root)
        tag: the XML tag (``Sequence``, ``FollowPath``, ``SubTree``)
        name: the XML ``name``
        parent: the parent's uid (0 for the root)
        depth: 0 for the root
        ports: the XML attributes other than ``name`` (ports and parameters, as written)
        kind: BT.CPP's node type: ``Control``, ``Decorator``, ``Action``, ``Condition``
            (:func:`namo_bt.behaviours.btcpp.btcpp_type`), ``SubTree``
        subtree: the index of the subtree instance it belongs to (0: the main tree; a
            ``SubTree`` node belongs to its parent's)
    """

    uid: int
    node: py_trees.behaviour.Behaviour
    tag: str
    name: str
    parent: int
    depth: int
    ports: dict[str, str]
    kind: str
    subtree: int = 0


class UidTree:
    """A uid for each node of the py_trees tree built from a BT.CPP v4 file, and its XML.

    py_trees' parser inlines a ``<SubTree>``: BT.CPP has a node for it, so it gets a uid of its
    own with the status of its subtree's root, and the subtree's nodes go into a
    ``<BehaviorTree ID=... _fullpath=...>`` of their own, as in ``WriteTreeToXML``.

    Args:
        document: the tree file's ``<root>`` element (as :func:`namo_bt.trees.check_tree_file`
            returns it); None: the py_trees tree as it is, its nodes depth first from 1, without
            SubTree nodes, ports or XML (a tree built without a file, for a
            :class:`StatusTrack`)
        root: the py_trees tree built from it
        model: the ``<TreeNodesModel>`` to include (None: the file's, if any)

    Raises:
        ValueError: when the py_trees tree does not have the file's shape
    """

    def __init__(self, document: ET.Element | None, root: py_trees.behaviour.Behaviour,
                 model: ET.Element | None = None):
        self.nodes: list[UidNode] = []
        self.main_id = "" if document is None else str(document.get("main_tree_to_execute"))
        self.subtrees: dict[str, str] = {self.main_id: ""}  # blackboard name -> subtree path
        if document is None:
            self._number(root, 0, 0)
            self.status_order = list(range(len(self.nodes)))
            self.xml = ""
            return
        bodies = {t.get("ID"): t for t in document.findall("BehaviorTree")}
        out = ET.Element("root", BTCPP_format="4")

        pending: list[ET.Element] = []

        def pair(elem: ET.Element, node, parent_out: ET.Element, path: str, parent: int,
                 depth: int, subtree: int) -> None:
            uid = len(self.nodes) + 1
            attrs = {k: v for k, v in elem.attrib.items() if k != "name"}
            name = elem.get("name", "")
            self.nodes.append(UidNode(uid, node, elem.tag, name, parent, depth, attrs,
                                      "SubTree" if elem.tag == "SubTree" else btcpp_type(node), subtree))
            if elem.tag == "SubTree":
                sub_path = f"{path}/{name}" if path else name
                ET.SubElement(parent_out, "SubTree", {"ID": str(elem.get("ID")), "_fullpath": sub_path,
                                                      "_uid": str(uid), **attrs})
                self.subtrees[sub_path] = sub_path
                # BT.CPP numbers the subtree's nodes right after its SubTree node
                sub_tree = ET.Element("BehaviorTree", ID=str(elem.get("ID")), _fullpath=sub_path)
                pending.append(sub_tree)
                pair(bodies[elem.get("ID")][0], node, sub_tree, sub_path, uid, depth + 1,
                     len(pending))
                return
            if not (node.name == name or node.name.endswith("." + name)):
                raise ValueError(f"the py_trees node {node.name!r} is not the file's {elem.tag} "
                                 f"{name!r}")
            out_elem = ET.SubElement(parent_out, elem.tag, {"name": name, "_uid": str(uid), **attrs})
            children = list(elem)
            if len(children) != len(node.children):
                raise ValueError(f"{node.name!r} has {len(node.children)} children, the file "
                                 f"{len(children)}")
            for child_elem, child in zip(children, node.children, strict=True):
                pair(child_elem, child, out_elem, path, uid, depth + 1, subtree)

        main = ET.SubElement(out, "BehaviorTree", ID=self.main_id, _fullpath="")
        pair(bodies[self.main_id][0], root, main, "", 0, 0, 0)
        for sub_tree in pending:  # after the main tree, as BT.CPP's tree.subtrees orders them
            out.append(sub_tree)
        #: uid indices in the order of a STATUS reply: subtree by subtree, as BT.CPP fills it
        self.status_order = sorted(range(len(self.nodes)), key=lambda i: (self.nodes[i].subtree, i))
        model = model if model is not None else document.find("TreeNodesModel")
        out.append(model if model is not None else ET.Element("TreeNodesModel"))
        ET.indent(out, space="    ")
        #: the tree as Groot2's FULLTREE reply and the ``.btlog`` header give it
        self.xml = ET.tostring(out, encoding="unicode")

    def _number(self, node: py_trees.behaviour.Behaviour, parent: int, depth: int) -> None:
        uid = len(self.nodes) + 1
        self.nodes.append(UidNode(uid, node, type(node).__name__, node.name, parent, depth, {},
                                  btcpp_type(node)))
        for child in node.children:
            self._number(child, uid, depth + 1)

    def statuses(self) -> list[int]:
        """The BT.CPP status of every node now, in uid order."""
        return [FROM_PY_TREES[n.node.status] for n in self.nodes]


class StatusTrack:
    """The tree's status tracker: every status change of a node, stamped on the robot clock;
    the tree's post-tick handler (:meth:`__call__`).

    The statuses are read from the py_trees tree after each tick, so all changes of a tick get
    that tick's stamp, in uid order; a node that changes and changes back within one tick (no
    py_trees node does: a status stays until the next tick) would be missed. Every node starts
    IDLE (not ticked), so the first sweep after a tick finds a change.

    Args:
        uids: the uids of the tree
        clock: the robot clock [s] (stamps of :meth:`__call__`)
        sinks: each called with ``(stamp [s], [(uid, status), ...])`` for every sweep that
            found a change
    """

    def __init__(self, uids: UidTree, clock: Callable[[], float] = time.time,
                 sinks: list[Callable[[float, list[tuple[int, int]]], None]] | None = None):
        self.uids = uids
        self.clock = clock
        self.sinks = list(sinks or [])
        self.current = [IDLE] * len(uids.nodes)
        self.shown = [IDLE] * len(uids.nodes)  # STATUS reply bytes: IDLE after X is 10 + X
        self.transitions: list[tuple[float, int, int]] = []  # (stamp [s], uid, status)
        self.first_stamp: float | None = None

    def __call__(self, tree: Any = None) -> None:
        """Record what changed since the last call (``tree``: py_trees' post-tick handler
        argument, unused)."""
        stamp = self.clock()
        if self.first_stamp is None:
            self.first_stamp = stamp
        changes = self.changes()
        if changes:
            self.transitions.extend((stamp, uid, status) for uid, status in changes)
            for sink in self.sinks:
                sink(stamp, changes)

    def changes(self) -> list[tuple[int, int]]:
        """``(uid, status)`` of every node whose status changed since the last sweep, in uid
        order (the sweep, unstamped: :meth:`__call__` stamps and keeps what it finds)."""
        changes = []
        for i, status in enumerate(self.uids.statuses()):
            if status != self.current[i]:
                changes.append((i + 1, status))
                self.shown[i] = status if status != IDLE else IDLE_FROM + self.current[i]
                self.current[i] = status
        return changes

    def status_buffer(self) -> bytes:
        """The STATUS reply body: ``uint16 LE uid, uint8 status`` for every node, subtree by
        subtree (the main tree's nodes, then each SubTree's), as ``Groot2Publisher`` sends it."""
        return b"".join(struct.pack("<HB", i + 1, self.shown[i]) for i in self.uids.status_order)


def _blackboard_value(value: Any) -> Any:
    """A blackboard value as JSON for Groot2: plain data as it is, anything else (or anything
    longer than :data:`MAX_BLACKBOARD_VALUE` characters of JSON) by its type's name, so that a
    path of thousands of points does not go down the wire each poll."""
    from namo_bt.observe.plain import jsonable

    try:
        plain = jsonable(value)
        text = json.dumps(plain, allow_nan=False)
    except (TypeError, ValueError):
        return f"<{type(value).__name__}>"
    return plain if len(text) <= MAX_BLACKBOARD_VALUE else f"<{type(value).__name__}, {len(text)} characters>"


MAX_BLACKBOARD_VALUE = 2000
MAX_REQUEST_BYTES = 65536  # ZeroMQ drops a peer that sends more (MAXMSGSIZE): no request is so long
MAX_REQUESTS_PER_POLL = 8  # a flood of requests cannot hold up a tick for long


class Groot2Server:
    """BT.CPP 4's Groot2 protocol for the mission's tree: REP on ``port``, PUB on ``port + 1``.

    :meth:`poll` answers the requests waiting, without blocking, and is called once per tick
    by the tick loop: the server never holds up the mission. A malformed request (wrong header
    size or protocol, unknown type, bad body) is answered BT.CPP's way, ``"error", message``,
    and counted in :attr:`errors`. Breakpoints and hooks are not offered: inserting one is a
    clean error; dumping, removing or disabling all of them answers as for none.

    Args:
        port: the REP port (the PUB socket binds ``port + 1``)
        address: the interface to bind (loopback unless asked: design section 2)
        clock: the robot clock [s] (recording timestamps)

    Raises:
        OSError: the ports cannot be bound
    """

    def __init__(self, port: int, address: str = "127.0.0.1", clock: Callable[[], float] = time.time):
        import zmq

        self.zmq = zmq
        self.port = port
        self.clock = clock
        self.context = zmq.Context()
        self.rep = self.context.socket(zmq.REP)
        self.pub = self.context.socket(zmq.PUB)
        for sock in (self.rep, self.pub):
            sock.setsockopt(zmq.LINGER, 0)
        self.rep.setsockopt(zmq.MAXMSGSIZE, MAX_REQUEST_BYTES)
        # a reply the peer cannot take within this is dropped, not waited for
        self.rep.setsockopt(zmq.SNDTIMEO, 0)
        try:
            self.rep.bind(f"tcp://{address}:{port}")
            self.pub.bind(f"tcp://{address}:{port + 1}")
        except zmq.ZMQError as exc:
            self.context.destroy(linger=0)
            raise OSError(f"cannot bind the Groot2 ports {port} and {port + 1} on {address}: "
                          f"{exc.strerror}") from None
        self.tree_uuid = uuid.uuid4().bytes
        self.uids: UidTree | None = None
        self.track: StatusTrack | None = None
        self.requests = 0
        self.errors = 0
        self.last_request: float | None = None  # [s, wall clock] the heartbeat
        self.recording_start: float | None = None  # [s, robot clock]
        self.recorded: deque[tuple[float, int, int]] = deque(maxlen=RECORDED_TRANSITIONS)

    def serve(self, track: StatusTrack) -> None:
        """Serve this tree from now on (before: every request is answered with an error)."""
        self.uids, self.track = track.uids, track
        track.sinks.append(self._record)

    @property
    def connected(self) -> bool:
        """A client asked something within :data:`HEARTBEAT_TIMEOUT` (Groot2Publisher's
        heartbeat: every request counts)."""
        return self.last_request is not None and time.monotonic() - self.last_request < HEARTBEAT_TIMEOUT

    def poll(self) -> int:
        """Answer the requests waiting (at most :data:`MAX_REQUESTS_PER_POLL`) without
        blocking; the number answered."""
        answered = 0
        while answered < MAX_REQUESTS_PER_POLL:
            try:
                frames = self.rep.recv_multipart(self.zmq.NOBLOCK)
            except self.zmq.Again:
                break
            answered += 1
            self.requests += 1
            self.last_request = time.monotonic()
            reply = self.answer(frames)
            try:
                self.rep.send_multipart(reply, self.zmq.NOBLOCK)
            except self.zmq.ZMQError as exc:  # the client went away: REP drops the reply
                log.info("Groot2 reply not sent: %s", exc)
        return answered

    def _error(self, message: str) -> list[bytes]:
        self.errors += 1
        log.info("Groot2 request refused (%d so far): %s", self.errors, message)
        return [b"error", message.encode()]

    def answer(self, frames: list[bytes]) -> list[bytes]:
        """The reply frames to one request's frames."""
        head = frames[0]
        if len(head) != REQUEST_HEADER.size:
            return self._error("wrong request header")
        protocol, kind, request_id = REQUEST_HEADER.unpack(head)
        if protocol != PROTOCOL:
            return self._error(f"protocol {protocol} not supported (this is {PROTOCOL})")
        if self.track is None or self.uids is None:
            return self._error("the mission's tree is not built yet")
        reply = [REQUEST_HEADER.pack(PROTOCOL, kind, request_id) + self.tree_uuid]
        body = frames[1].decode("utf-8", "replace") if len(frames) > 1 else None
        if kind == FULLTREE:
            return reply + [self.uids.xml.encode()]
        if kind == STATUS:
            return reply + [self.track.status_buffer()]
        if kind == BLACKBOARD:
            if body is None:
                return self._error("must be 2 parts message")
            return reply + [self._blackboard(body.split(";"))]
        if kind == HOOKS_DUMP:
            return reply + [b"[]"]
        if kind in (REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS):
            return reply  # there are none: nothing to remove or disable
        if kind in (HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK):
            return self._error("breakpoints are not supported by namo-mission")
        if kind == TOGGLE_RECORDING:
            if body == "start":
                self.recording_start = self.clock()
                self.recorded.clear()
                return reply + [str(round(self.recording_start * 1e6)).encode()]
            if body == "stop":
                self.recording_start = None
                return reply
            return self._error("toggle recording needs 'start' or 'stop'")
        if kind == GET_TRANSITIONS:
            return reply + [self._transitions()]
        return self._error("Request not recognized")

    def _blackboard(self, names: list[str]) -> bytes:
        """msgpack ``{name: {key: value}}`` of the blackboards named (a tree ID or subtree
        path), as ``ExportBlackboardToJSON`` gives them; unknown names are left out, as BT.CPP
        does."""
        import msgpack

        assert self.uids is not None
        storage = py_trees.blackboard.Blackboard.storage
        dump: dict[str, dict[str, Any]] = {}
        for name in names:
            if name not in self.uids.subtrees and name != "ROOT":
                continue
            path = self.uids.subtrees.get(name, "")
            prefix = f"/{path}/" if path else "/"
            dump[name] = {key[len(prefix):]: _blackboard_value(value)
                          for key, value in sorted(storage.items())
                          if key.startswith(prefix) and "/" not in key[len(prefix):]}
        return msgpack.packb(dump)

    def _record(self, stamp: float, changes: list[tuple[int, int]]) -> None:
        if self.recording_start is not None:
            self.recorded.extend((stamp, uid, status) for uid, status in changes)

    def _transitions(self) -> bytes:
        """GET_TRANSITIONS: the recorded transitions since the last request, 9 bytes each
        (``uint48 LE`` µs since the recording started, ``uint16 LE uid``, ``uint8 status``)."""
        start = self.recording_start if self.recording_start is not None else 0.0
        out = b"".join(pack_transition(stamp - start, uid, status) for stamp, uid, status in self.recorded)
        self.recorded.clear()
        return out

    def close(self) -> None:
        """Unbind both ports."""
        self.context.destroy(linger=0)

    def __enter__(self) -> Groot2Server:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def pack_transition(since_first: float, uid: int, status: int) -> bytes:
    """One 9-byte transition of BT.CPP's loggers: ``uint48 LE`` µs since the first timestamp
    ``since_first`` [s], ``uint16 LE`` uid, ``uint8`` status."""
    usec = max(0, round(since_first * 1e6))
    return usec.to_bytes(6, "little") + struct.pack("<HB", uid, status)
