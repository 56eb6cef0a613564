"""What a mission leaves behind: events, tree snapshots, ground truth, the report.

- :class:`EventLog`: ``events.jsonl``, the ``mission/events`` publication and terminal lines;
  every event also goes to the :class:`ReportBuilder`.
- :class:`SnapshotLog`: ``snapshots.txt`` and ``bt/snapshot`` after each tick that changed a
  status (found by a :class:`namo_bt.observe.groot2.StatusTrack`, the one status tracker).
- :class:`TruthRecorder`: ``truth/mos`` and ``truth/collisions``, for evaluation only.
- :class:`ReportBuilder`: the report's decisions (with the legs executed after each, their
  predicted intervals and actual robot times), load attempts and distance, from the events and
  poses alone.

Each writer is a context manager that closes its file on every path.
"""

from __future__ import annotations

import bisect
import collections
import json
import logging
import math
import threading
from pathlib import Path
from typing import Any, Callable

import py_trees
import zenoh
from py_trees.common import Status

from namo_bt.transport import protocol as P
from namo_bt.observe.console import Console
from namo_bt.observe.dumps import node_labels, snapshot_text, snapshots_header
from namo_bt.observe.groot2 import StatusTrack, UidTree
from namo_bt.observe.plain import jsonable

log = logging.getLogger("namo_bt.observe.recording")


class ReportBuilder:
    """The report's record of the mission, built from its events.

    Every decision gets ``legs: [{name, mo, predicted: [lo, hi] | None, actual, ok,
    replanned}]``: the removal's legs as their leaves report them (approach, load, backout,
    carry, unload), and the route driven after it (``after`` from the replan following the
    unload, ``bypass`` from a bypass plan), timed until the next blockage or the mission end
    (``ok`` false when a blockage cut it short)."""

    #: the distance follows the pose estimates smoothed by this exponential-average weight
    #: (a 0.25 s time constant at 20 Hz), counted in steps of at least ``DISTANCE_STEP`` [m]:
    #: fifteen standard deviations of the smoothed noise of a standing robot, which adds nothing
    DISTANCE_SMOOTHING = 0.2
    DISTANCE_STEP = 0.1

    def __init__(self) -> None:
        self.decisions: list[dict] = []
        self.load_attempts = 0
        self.distance = 0.0
        self.phases: list[tuple[float, str]] = []  # (robot time [s], running leaf) at each change
        self._last_xy: tuple[float, float] | None = None
        self._smooth_xy: tuple[float, float] | None = None
        self._options: dict = {}
        self._route: dict | None = None
        self._unloaded = False

    def pose(self, x: float, y: float) -> None:
        """Add the way driven to the pose estimate ``(x, y)`` [m]: the smoothed estimates,
        counted in steps of at least :attr:`DISTANCE_STEP`, so that pose noise around a standing
        robot adds nothing."""
        if self._smooth_xy is None or self._last_xy is None:
            self._smooth_xy = self._last_xy = (x, y)
            return
        a = self.DISTANCE_SMOOTHING
        sx, sy = self._smooth_xy
        self._smooth_xy = (sx + a * (x - sx), sy + a * (y - sy))
        step = math.dist(self._smooth_xy, self._last_xy)
        if step >= self.DISTANCE_STEP:
            self.distance += step
            self._last_xy = self._smooth_xy

    def phase(self, stamp: float, leaf: str) -> None:
        """The tree's running leaf from robot time ``stamp`` [s] on."""
        if not self.phases or self.phases[-1][1] != leaf:
            self.phases.append((stamp, leaf))

    def phase_at(self, stamp: float) -> str:
        """The leaf that was running when the step ending at ``stamp`` [s] began (the commands
        of the tick before ``stamp`` moved the robot then)."""
        i = bisect.bisect_left([t for t, _ in self.phases], stamp) - 1
        return self.phases[i][1] if i >= 0 else ""

    def contacts(self, onsets: list[dict]) -> list[dict]:
        """The contact onsets with their phase: ``[{stamp, phase, what, walls, mos}]``."""
        return [{"stamp": o["stamp"], "phase": self.phase_at(o["stamp"]), "what": o.get("with"),
                 "walls": o.get("walls"), "mos": o.get("mos")} for o in onsets]

    def event(self, e: dict) -> None:
        """Take one event (as written to ``events.jsonl``)."""
        kind = e["event"]
        if kind == "estimate":
            self._options = e.get("options", {})
        elif kind == "decision":
            self._close_route(e["t"], ok=False)
            record = {k: v for k, v in e.items() if k not in ("t", "event", "node")}
            recourse = {n: o["recourse"] for n, o in (self._options or {}).items() if o.get("recourse")}
            if recourse:  # namounc_expected: the terms of each option's expected time
                record["recourse"] = recourse
            record["legs"] = []
            self.decisions.append(record)
            self._unloaded = False
        elif kind == "load" and e.get("attempted"):
            self.load_attempts += 1
        elif kind == "leg" and self.decisions:
            self.decisions[-1]["legs"].append(
                {"name": e["leg"], "mo": e.get("mo"), "predicted": e.get("predicted"),
                 "actual": e["actual"], "ok": e.get("ok", True), "replanned": e.get("replanned", "")})
        elif kind == "unload" and e.get("success"):
            self._unloaded = True
        elif kind == "plan" and e.get("ok") and self.decisions and self._route is None:
            self._open_route(e)
        elif kind == "blockage":
            self._close_route(e["t"], ok=False)
        elif kind == "mission_end":
            self._close_route(e["t"], ok=bool(e.get("success")))

    def _open_route(self, e: dict) -> None:
        decision = self.decisions[-1]
        if e.get("bypass", -1) not in (-1, None) or not self._unloaded:
            name, option = "bypass", "bypass"
        else:
            name, option = "after", decision.get("choice", "")
        nav = self._options.get(option, {}).get("nav")
        self._route = {"name": name, "mo": decision.get("mo"), "predicted": nav, "start": e["t"]}

    def _close_route(self, t: float, ok: bool) -> None:
        if self._route is None or not self.decisions:
            self._route = None
            return
        route = self._route
        self.decisions[-1]["legs"].append(
            {"name": route["name"], "mo": route["mo"], "predicted": route["predicted"],
             "actual": round(t - route["start"], 3), "ok": ok, "replanned": ""})
        self._route = None


class _RecordFile:
    """A record written to one file, closed on every path (a context manager)."""

    def __init__(self, path: Path):
        self.file = open(path, "w", encoding="utf-8")

    def close(self) -> None:
        """Close the file."""
        self.file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class EventLog(_RecordFile):
    """``events.jsonl`` plus the ``mission/events`` publication, the terminal lines and the
    report builder.

    Args:
        path: the events file
        report: the report builder fed with every event
        publisher: the ``mission/events`` publisher (None: none)
        console: says the events on the terminal (None: quiet)
    """

    def __init__(self, path: Path, report: ReportBuilder, publisher=None,
                 console: Console | None = None):
        super().__init__(path)
        self.report = report
        self.publisher = publisher
        self.console = console
        self.clock: Callable[[], float] = lambda: 0.0
        self.publish_errors = 0
        #: also given every event as written (plain JSON data), e.g. the bag's recorder
        self.listeners: list[Callable[[dict], None]] = []

    def __call__(self, kind: str, **fields: Any) -> None:
        raw = {"t": round(self.clock(), 3), "event": kind, **fields}
        event = jsonable(raw)
        line = json.dumps(event, allow_nan=False)
        self.file.write(line + "\n")
        self.file.flush()
        self.report.event(raw)
        for listener in self.listeners:
            listener(event)
        if self.publisher is not None:
            try:
                self.publisher.put(line.encode())
            except zenoh.ZError as exc:  # the live view is best effort; the file is the record
                self.publish_errors += 1
                log.warning("mission/events not published (%d so far): %s", self.publish_errors, exc)
        if self.console is not None:
            self.console.event(event)



def tree_snapshot(root: py_trees.behaviour.Behaviour, labels: dict[str, str] | None = None) -> list[dict]:
    """Every node, parents before children, with its depth, status and feedback message (the
    ``bt/snapshot`` payload). ``node`` is the full name the parser gave (``mission.leg.x``),
    ``label`` the name a reader sees (:func:`namo_bt.observe.dumps.node_labels`)."""
    labels = labels if labels is not None else node_labels(root)
    out: list[dict] = []

    def visit(node, depth: int) -> None:
        out.append({"node": node.name, "label": labels[node.name],
                    "type": type(node).__name__, "status": node.status.value,
                    "feedback": node.feedback_message, "depth": depth})
        for child in node.children:
            visit(child, depth + 1)

    visit(root, 0)
    return out


class SnapshotLog(_RecordFile):
    """``snapshots.txt`` and ``bt/snapshot``: the tree after each tick that changed a status,
    as a :class:`~namo_bt.observe.groot2.StatusTrack` of the tree finds it.

    Args:
        path: the snapshots file
        publisher: the ``bt/snapshot`` publisher
        tree_name: the tree's ID, named in the file's header
    """

    def __init__(self, path: Path, publisher, tree_name: str = "") -> None:
        super().__init__(path)
        self.publisher = publisher
        self.track: StatusTrack | None = None
        self.running = ""
        self.labels: dict[str, str] = {}
        self.file.write(snapshots_header(tree_name))

    def record(self, root: py_trees.behaviour.Behaviour, tick: int, stamp: float,
               mission_time: float | None = None) -> bool:
        """Write the tree if a status changed since the last tick; True when it did.
        ``stamp`` is the robot clock, ``mission_time`` the time since the mission started [s]
        (the same when None)."""
        if self.track is None:  # a tree's nodes and names do not change while it runs
            self.track = StatusTrack(UidTree(None, root))
            self.labels = node_labels(root)
        if not self.track.changes():
            return False
        t = stamp if mission_time is None else mission_time
        text = snapshot_text(root, self.labels)
        self.file.write(f"--- tick {tick}  t={t:.2f} s (robot clock {stamp:.2f} s) ---\n{text}\n")
        snap = {"stamp": stamp, "mission_time": round(t, 3), "tick": tick,
                "nodes": tree_snapshot(root, self.labels)}
        self.publisher.put(json.dumps(jsonable(snap)).encode())
        running = [n.name for n in root.iterate() if n.status == Status.RUNNING and not n.children]
        self.running = running[0] if running else ""
        return True


class TruthRecorder:
    """Records ``truth/pose`` (the distance driven), ``truth/mos`` and ``truth/collisions`` for
    evaluation only (picture, contacts).

    Args:
        session: the executive's Zenoh session
        robot: the robot id
        sensing_key: the key the claimed robot signs its publications with: truth that does
            not verify is another publisher's, ignored and counted in :attr:`foreign` (None:
            a wire without signatures, everything is taken)
    """

    def __init__(self, session, robot: str, sensing_key: bytes | None = None):
        self.lock = threading.Lock()
        self.sensing_key = sensing_key
        self.foreign: collections.Counter[str] = collections.Counter()  # unsigned truth, by key
        self.mos: list = []
        self.first_mos: list | None = None  # the MOs as the mission found them
        self.collisions: dict = {}
        self.onsets: list[dict] = []
        self.dropped = 0
        self.true_distance: float | None = None  # [m] driven, as the robot process integrates it
        self.pose_stamp = float("-inf")  # [s] robot clock of the latest truth/pose
        #: the latest true pose ``(stamp [s], x [m], y [m], theta [rad])`` in the map frame, or None
        self.latest_pose: tuple[float, float, float, float] | None = None
        self._news = threading.Condition(self.lock)
        self.localisation: dict | None = None  # the localiser's score against the truth (sim/sensors)
        self._subs = [
            session.declare_subscriber(P.key(P.TRUTH_POSE, robot), self._guard(self._pose)),
            session.declare_subscriber(P.key(P.TRUTH_MOS, robot), self._guard(self._mos)),
            session.declare_subscriber(P.key(P.TRUTH_COLLISIONS, robot), self._guard(self._coll)),
        ]

    def _guard(self, handler):
        def cb(sample):
            try:
                data = sample.payload.to_bytes()
                if self.sensing_key is not None:
                    mac = sample.attachment
                    if not P.verify(self.sensing_key, data, None if mac is None else mac.to_bytes()):
                        with self.lock:  # not the claimed robot's: a fake contact count, a fake distance
                            self.foreign[str(sample.key_expr)] += 1
                        return
                handler(P.decode_json(data))
            except (P.DecodeError, KeyError, TypeError, ValueError) as exc:
                with self.lock:  # evaluation data only: a bad sample is counted, not recorded
                    self.dropped += 1
                log.debug("truth sample dropped: %s", exc)
        return cb

    def _pose(self, o: dict) -> None:
        distance = float(o["distance"])
        score = o.get("localisation")
        with self.lock:
            if math.isfinite(distance):
                self.true_distance = distance
            if isinstance(score, dict):
                self.localisation = score
            self.pose_stamp = max(self.pose_stamp, float(o["stamp"]))
            t, x, y, th = (o.get(k) for k in ("stamp", "x", "y", "theta"))
            if all(isinstance(v, (int, float)) and math.isfinite(v) for v in (t, x, y, th)):
                self.latest_pose = (float(t), float(x), float(y), float(th))  # type: ignore[arg-type]
            self._news.notify_all()

    def drop_report(self) -> dict[str, int]:
        """The truth not believed, as ``{"<key>:foreign": count}`` (merged into the report's
        ``dropped_messages``; empty when all verified)."""
        with self.lock:
            return {f"{key.split('/', 2)[-1]}:foreign": n for key, n in self.foreign.items()}

    def wait_for(self, stamp: float, timeout: float = 1.0) -> bool:
        """Wait at most ``timeout`` [s wall] for the truth/pose of robot time ``stamp`` [s]:
        the robot process publishes it after everything else of that tick, so the distance
        and the contacts recorded then are those of the mission's end (Zenoh delivers them
        apart from the sensing the executive stepped on). False when it did not come."""
        with self._news:
            return self._news.wait_for(lambda: self.pose_stamp >= stamp - 1e-9, timeout)

    def _mos(self, o: dict) -> None:
        with self.lock:
            self.mos = list(o["mos"])
            if self.first_mos is None:
                self.first_mos = list(o["mos"])

    def _coll(self, o: dict) -> None:
        with self.lock:
            before = int(self.collisions.get("total", 0))
            self.collisions = {k: v for k, v in o.items() if k not in ("schema", "seq", "stamp")}
            if int(self.collisions.get("total", 0)) > before:
                self.onsets.append({"stamp": float(o["stamp"]), "with": self.collisions.get("in_contact"),
                                    "walls": self.collisions.get("walls"), "mos": self.collisions.get("mos")})

    def contacts(self) -> int:
        """Contact onsets with walls and MOs so far (``total`` of ``truth/collisions``)."""
        with self.lock:
            return int(self.collisions.get("total", 0))

    def near_misses(self) -> int:
        """Onsets of coming within Bullet's contact threshold (about 1 cm) without touching."""
        with self.lock:
            return int(self.collisions.get("near", 0))
