"""The executive's link to one robot, over either wire: one :class:`RobotLink` over a :class:`Wire`.

The link owns what does not depend on the wire, once: the sensing cache (latest pose, scan,
marker detections, camera images, clock, goal statuses), its streams (repeats and gaps by ``seq``), the drop
counters, the robot's liveliness, the commands (``cmd_vel``, load, unload, cancel), the wait
for replies and the wait for the robot. Zenoh callbacks run on Zenoh's threads: every cache
write holds one lock, and :meth:`RobotLink.snapshot` hands the tree one consistent copy per
tick.

A wire is what differs: its keys, payloads, identity checks and liveliness.

- :class:`~namo_bt.transport.namo_wire.NamoWire` (``--wire namo``, :func:`~namo_bt.transport.namo_wire.namo_link`):
  this project's keys, the claim and lease, signatures both ways, ``diagnostics``, and the
  lockstep clock (``sim/step``, ``sim/reset``);
- :class:`~namo_bt.transport.ros2_wire.Ros2Wire` (``--wire ros2``, :func:`~namo_bt.transport.ros2_wire.ros2_link`):
  rmw_zenoh's topics and services in CDR, its graph tokens, the GID checks; no lockstep.

Network faults (``robot.yaml`` ``link.grace``): the robot's liveliness token going is a link
*down*, not yet a lost robot. :meth:`RobotLink.dead` asks the wire whether the robot process was
seen to die (its own connection closed and its endpoint refuses: a ``kill -9`` over a direct
link); otherwise the tick loop waits (:meth:`RobotLink.wait_back`) for the token to come back
and :meth:`RobotLink.rejoin` trusts it again once the wire has told the same robot process from
a new one (``can_rejoin``): the namo wire re-claims with the same holder token (the grant's
sensing key names the process), the ROS 2 wire checks that the pose publisher's token is back
with the key it had (the key names its Zenoh session).

The wire feeds the link through its ``on_*`` methods, inside :meth:`RobotLink.counting`:
malformed, non-finite, oversized, stale or duplicate messages are dropped and counted in
:attr:`RobotLink.dropped` (by key and reason), and so are the messages that never came (gaps in
``seq``: ``lost``); a callback never raises.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Protocol

import zenoh

from namo_bt.transport import protocol as P

log = logging.getLogger("namo_bt.link")

IMAGES_KEPT = 8  # camera images held for the next snapshot (1 Hz: eight seconds of them)


class LinkError(RuntimeError):
    """The robot process did not answer, refused a request, or is gone."""


class RobotReplaced(LinkError):
    """Another robot process answers where the claimed one was (restarted: its world and clock
    are not this mission's)."""


class AuthorityError(LinkError):
    """The robot is held by another executive (the claim was refused).

    Args:
        message: the robot's reason
        holder: who holds the robot (None when the robot did not say)
    """

    def __init__(self, message: str, holder: str | None = None):
        super().__init__(message)
        self.holder = holder


@dataclass(frozen=True)
class GoalHandle:
    """An accepted (or refused) action goal.

    Args:
        action: ``load`` or ``unload``
        goal_id: the robot's id for the goal (None when refused)
        accepted: whether the robot took the goal
        reason: the robot's reason for a refusal
    """

    action: str
    goal_id: str | None
    accepted: bool
    reason: str = ""


@dataclass(frozen=True)
class Sensing:
    """One consistent view of the robot, taken once per tick.

    Args:
        clock: robot clock [s] (latest clock message or sensing stamp)
        pose: latest pose (None before the first)
        scan: latest scan
        markers: every marker message received since the previous snapshot, oldest first
        alive: the robot's liveliness token is present
        statuses: latest action status per goal id
        conflict: a robot key on which messages came that the robot did not send
            (another publisher: "" while there is none)
        refused: why the robot no longer obeys this link ("" while it does): taken over,
            the lease lapsed, or commands refused
        images: every camera image received since the previous snapshot, oldest first (only
            a robot process asked for them publishes any: ``namo-sim --images``); recorded,
            never looked at by the tree
    """

    clock: float
    pose: P.Pose | None
    scan: P.Scan | None
    markers: tuple
    alive: bool
    statuses: dict = field(default_factory=dict)
    conflict: str = ""
    refused: str = ""
    images: tuple = ()


class Link(Protocol):
    """What the tree's leaves use of a link (a fake in a unit test needs only this)."""

    def cmd_vel(self, v: float, w: float) -> None: ...

    def stop(self) -> None: ...

    def load(self, marker_id: int) -> GoalHandle: ...

    def unload(self, x: float, y: float, theta: float | None = None) -> GoalHandle: ...

    def cancel(self, handle: GoalHandle) -> None: ...

    def goal_status(self, handle: GoalHandle) -> dict | None: ...

    def clock(self) -> float: ...

    def snapshot(self) -> Sensing: ...


class SteppedLink(Link, Protocol):
    """What the mission's tick loop uses beside the leaves' part: the robot's liveliness (and
    riding through its loss) and its lockstep clock."""

    @property
    def alive(self) -> bool: ...

    @property
    def lost(self) -> bool: ...

    @property
    def can_rejoin(self) -> bool: ...

    def wait_alive(self, timeout: float) -> bool: ...

    def step(self, dt: float) -> float: ...

    def dead(self) -> str: ...

    def wait_lost(self, timeout: float) -> bool: ...

    def wait_pose_after(self, stamp: float, timeout: float) -> bool: ...

    def down_for(self) -> float: ...

    def wait_back(self, timeout: float) -> bool: ...

    def rejoin(self, timeout: float | None = None) -> float: ...


class Lockstep(Protocol):
    """A wire's lockstep clock: one query a step, one a reset (the namo wire's ``sim/*``)."""

    def step_query(self, dt: float, cmd_seq: int | None) -> dict: ...

    def reset_query(self, scenario: str, seed: int) -> dict: ...


class Wire(Protocol):
    """One wire's side of the link: its keys, payloads and identity checks.

    ``open`` declares the wire's subscriptions, which feed the link's ``on_*`` methods, waits
    for the robot (:meth:`RobotLink.wait_alive`) and claims it where the wire has claims.
    """

    name: str  # "namo" or "ros2"
    robot: str  # the namo robot id (ground truth and mission events stay on its namo keys)
    session: zenoh.Session
    streams: tuple[str, str, str]  # the names of the pose, scan and markers streams (for counts)
    lockstep: Lockstep | None  # None: this wire has no lockstep clock

    def open(self, link: RobotLink, claim_timeout: float) -> None: ...

    def put_cmd_vel(self, seq: int, v: float, w: float) -> None: ...

    def load_request(self, marker_id: int) -> bytes: ...

    def unload_request(self, x: float, y: float, theta: float | None) -> bytes: ...

    def call_goal(self, action: str, request: bytes) -> dict: ...

    def call_cancel(self, action: str, goal_id: str) -> None: ...

    def close(self, timeout: float | None) -> None: ...

    @property
    def sensing_key(self) -> bytes | None: ...  # what the robot signs its publications with (None: unsigned)

    # riding through a network fault (RobotLink.dead, RobotLink.rejoin)
    can_rejoin: bool  # whether rejoin() can tell the same robot process from a new one

    def peer_dead(self) -> str: ...

    def rejoin(self, timeout: float) -> None: ...


def direct(callback: Callable[[Any], None], drop: Callable[[], None] | None = None) -> Any:
    """``callback`` as a Zenoh handler run on Zenoh's receiving thread itself, not handed to a
    Python thread of its own (zenoh-python's default, ``indirect=True``): that hand-off was
    most of a ``sim/step`` round trip (1.6 ms against 0.3 ms, measured here). Only for short
    callbacks of rare messages (a query's reply): the callback waits for the GIL on Zenoh's
    receiving thread, which receives nothing else meanwhile. Falls back to the plain callback
    where zenoh-python has no such option (it is marked unstable)."""
    try:
        return zenoh.handlers.Callback(callback, drop, indirect=False)
    except TypeError:
        return zenoh.handlers.Callback(callback, drop)


def open_session(connect: str, lease_ms: int | None, open_timeout_ms: int, zenoh_file: str | None) -> zenoh.Session:
    """A Zenoh client session to ``connect``, either wire's (``LinkError`` when it cannot be
    opened, ``ValueError`` for a bad ``zenoh_file``: bad input)."""
    cfg = P.zenoh_config(listen=[], connect=[connect], mode="client", lease_ms=lease_ms)
    cfg.setdefault("transport", {}).setdefault("unicast", {})["open_timeout"] = int(open_timeout_ms)
    config = P.zenoh_session_config(cfg, zenoh_file)
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:  # nobody at the endpoint, a refused handshake, a bad endpoint
        raise LinkError(f"cannot open Zenoh session to {connect}: {P.zenoh_error(exc)}") from None


def close_session(session: zenoh.Session, timeout: float) -> None:
    """Close ``session`` on a thread of its own, waiting at most ``timeout`` [s].

    Closing a session to a hung robot waits for the reconnection handshake in flight (up to
    the open timeout). The thread is not a daemon: a Zenoh call still running while the
    interpreter finalises aborts the process ("FATAL: exception not rethrown", exit -6); at exit
    Python waits for it instead, at most the open timeout."""

    def close() -> None:
        try:
            session.close()
        except zenoh.ZError as exc:  # "close operation timed out": the peer never answered
            log.warning("closing the Zenoh session: %s", exc)

    closer = threading.Thread(target=close, name="zenoh-close")
    closer.start()
    closer.join(timeout)
    if closer.is_alive():
        log.warning("the Zenoh session is still closing (robot hung?); exit waits for it")


class Stream:
    """Drops repeated or reordered messages by ``seq`` (and ``stamp`` going backwards), and
    counts the seqs skipped (``lost``); one that comes later after all is taken off ``lost``
    (and counted ``reordered``: it is dropped, its news is old)."""

    MISSING_KEPT = 256  # skipped seqs remembered, so a late one is not counted twice

    def __init__(self):
        self.seq = -1
        self.stamp = float("-inf")
        self.started = False
        self.lost = 0
        self.missing: collections.deque[int] = collections.deque(maxlen=self.MISSING_KEPT)

    def expect(self, next_seq: int) -> None:
        """The robot's next message here will have ``next_seq``: count from there."""
        if not self.started:
            self.seq, self.started = next_seq - 1, True

    def accept(self, seq: int, stamp: float) -> str | None:
        """None when the message is news; else why it is dropped."""
        if seq <= self.seq:
            if seq in self.missing:
                self.missing.remove(seq)
                self.lost -= 1
                return "reordered"
            return "duplicate" if seq == self.seq else "reordered"
        if stamp < self.stamp:
            return "stale"
        if self.started and seq > self.seq + 1:
            self.lost += seq - self.seq - 1
            self.missing.extend(range(max(self.seq + 1, seq - self.MISSING_KEPT), seq))
        self.seq, self.stamp, self.started = seq, stamp, True
        return None


class Replies:
    """The replies of one query, handed from Zenoh's callback thread to the waiting one: each ok
    reply as ``(payload, attachment)`` bytes in arrival order, then :attr:`END` once the query
    is finished."""

    NONE = object()  # nothing arrived within the wait
    END = object()  # the query is over: no more replies

    def __init__(self) -> None:
        self._items: collections.deque = collections.deque()
        self._cv = threading.Condition()

    def reply(self, reply: Any) -> None:
        """Zenoh's reply callback: keep an ok reply's payload and attachment, wake the waiter."""
        if reply.ok is None:  # an error reply: skipped
            return
        att = reply.ok.attachment
        item = (reply.ok.payload.to_bytes(), None if att is None else att.to_bytes())
        with self._cv:
            self._items.append(item)
            self._cv.notify()

    def done(self) -> None:
        """Zenoh's drop callback: the query is over."""
        with self._cv:
            self._items.append(self.END)
            self._cv.notify()

    def next(self, timeout: float) -> Any:
        """The next ``(payload, attachment)``, :attr:`END`, or :attr:`NONE` after ``timeout`` [s]."""
        with self._cv:
            if not self._items:
                self._cv.wait(timeout)
            return self._items.popleft() if self._items else self.NONE


def await_reply(what: str, send: Callable[[Any], None], accept: Callable[[bytes, bytes | None], Any],
                timeout: float, lost: Callable[[], bool], missing: str = "no reply (robot gone or hung?)") -> Any:
    """One request-reply, either wire's: ``send(handler)`` starts the query; each ok reply goes
    to ``accept(payload, attachment)``, which returns the answer, or None to wait for another.
    Gives up (:class:`LinkError`) at ``timeout`` [s], once the query ended without an answer
    (``missing`` says so), or as soon as ``lost()`` (a hung robot loses its token at its lease).

    The replies come to a callback that wakes this thread (no polling: a lockstep mission makes
    one of these a tick, and a poll's sleep was most of the wire's time)."""
    deadline = time.monotonic() + timeout
    waiter = Replies()
    try:
        send(direct(waiter.reply, waiter.done))
    except zenoh.ZError as exc:  # the session is closed
        raise LinkError(f"{what}: query failed: {exc}") from None
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        item = waiter.next(min(left, 0.05))
        if item is Replies.NONE:  # nothing yet
            if lost():
                raise LinkError(f"{what}: the robot's liveliness token is gone")
            continue
        if item is Replies.END:  # every reply has been received
            break
        answer = accept(*item)
        if answer is not None:
            return answer
    raise LinkError(f"{what}: {missing}")


class Controller:
    """Sends the base's latest command at a fixed rate, whatever the tree is doing (realtime).

    The tree sets the command (:meth:`set`) when it ticks; this thread puts it every ``period``
    [s wall], so a decision that keeps the tree busy delays no command. Its own deadline: a
    command not set again within ``hold`` [s wall] is replaced by zero (a stalled tree must not
    keep the robot driving on its last command; the robot's watchdog still stops it when
    nothing comes at all).

    Args:
        put: publishes one command ``(v [m/s], w [rad/s])``
        period: time between two commands [s, wall clock]
        hold: how long a command set is sent before it is taken as stale [s, wall clock]
    """

    def __init__(self, put: Callable[[float, float], None], period: float, hold: float):
        self._put, self.period, self.hold = put, float(period), float(hold)
        self._lock = threading.Lock()
        self._cmd, self._set_at = (0.0, 0.0), -math.inf
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cmd-vel", daemon=True)
        self._thread.start()

    def set(self, v: float, w: float) -> None:
        """The command to send from now on."""
        with self._lock:
            self._cmd, self._set_at = (v, w), time.monotonic()

    def _run(self) -> None:
        next_at = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                v, w = self._cmd if time.monotonic() - self._set_at <= self.hold else (0.0, 0.0)
            try:
                self._put(v, w)
            except LinkError:  # the session is closed: nothing more to send
                return
            self.sent += 1
            next_at = max(next_at + self.period, time.monotonic())  # no burst after a stall
            self._stop.wait(next_at - time.monotonic())

    def close(self) -> None:
        """Stop sending (bounded wait for the thread)."""
        self._stop.set()
        self._thread.join(max(1.0, 2 * self.period))


class RobotLink:
    """The executive's client of one robot, over ``wire`` (see the module docstring).

    Build it with :func:`~namo_bt.transport.namo_wire.namo_link` or
    :func:`~namo_bt.transport.ros2_wire.ros2_link`.

    Args:
        wire: the wire, its session open, not yet declared
        query_timeout: how long a goal, cancel, reset or step may take [s]
        claim_timeout: how long to wait for the robot's liveliness token (and the claim's reply,
            where the wire has claims) [s, wall clock]
        close_timeout: how long :meth:`close` waits for the session to close [s] (see
            :func:`close_session`)
    """

    def __init__(self, wire: Wire, query_timeout: float = 5.0, claim_timeout: float = 30.0,
                 close_timeout: float = 1.5):
        self.wire = wire
        self.robot = wire.robot
        self.query_timeout = query_timeout
        self.close_timeout = close_timeout
        self._lock = threading.Lock()
        self._clock_cv = threading.Condition(self._lock)
        self._pose: P.Pose | None = None
        self._scan: P.Scan | None = None
        self._markers: collections.deque = collections.deque(maxlen=256)
        # a few seconds of images at 1 Hz: a snapshot takes them every tick; a mission that
        # records none (a robot publishing for someone else) keeps only the newest
        self._images: collections.deque = collections.deque(maxlen=IMAGES_KEPT)
        self._statuses: dict[str, dict] = {}
        self._clock = 0.0
        self._stepping = False
        self._alive = False
        self._lost = False  # the token went and the link has not rejoined since
        self._back = False  # the token came again during an outage: rejoin() decides
        self._down_since: float | None = None  # [s, monotonic] when the token went
        self._dead = ""  # why the robot process is known to be gone ("" while it may come back)
        self._streams: collections.defaultdict[str, Stream] = collections.defaultdict(Stream)
        self.dropped: collections.Counter[tuple[str, str]] = collections.Counter()
        self.received: collections.Counter[str] = collections.Counter()
        self._cmd_seq = 0
        self._cmd_lock = threading.Lock()  # the tree's thread and the controller's both send
        #: the velocity last commanded, ``(v [m/s], w [rad/s])`` (None before the first): recorded
        self.command: tuple[float, float] | None = None
        self._controller: Controller | None = None
        self._conflict = ""
        self._refused = ""
        self._published: dict[str, int] = {}  # the robot's next seq per sensing stream, as it said
        try:
            wire.open(self, claim_timeout)
        except BaseException:
            wire.close(self.close_timeout)
            raise

    @property
    def session(self) -> zenoh.Session:
        """The wire's Zenoh session (ground truth and mission events are declared on it)."""
        return self.wire.session

    @property
    def sensing_key(self) -> bytes | None:
        """The key the robot signs what it publishes with (None where the wire has none): the
        ground truth is believed only when it verifies, like the sensing."""
        return self.wire.sensing_key

    # ------------------------------------------------------- what the wire feeds

    @contextlib.contextmanager
    def counting(self, name: str) -> Iterator[None]:
        """Around a sample callback's body: a malformed sample is dropped and counted by its
        kind, anything else unexpected counted as ``error`` and logged; nothing raises into
        Zenoh; a sample that went through is counted ``received``."""
        try:
            yield
            self.received[name] += 1
        except P.DecodeError as exc:
            self.dropped[(name, exc.kind)] += 1
            log.debug("dropped %s: %s", name, exc.reason)
        except Exception as exc:  # a callback must never raise into Zenoh: counted, logged
            self.dropped[(name, "error")] += 1
            log.warning("dropped %s: unexpected %s: %s", name, type(exc).__name__, exc, exc_info=True)

    def on_foreign(self, name: str) -> None:
        """A message on ``name`` that the robot did not send: another publisher (the first such
        key goes into :attr:`Sensing.conflict`). Raises :class:`P.DecodeError` to drop it."""
        with self._lock:
            first = not self._conflict
            if first:
                self._conflict = name
        if first:
            log.warning("a message on %s not sent by the robot: another publisher", name)
        raise P.DecodeError(f"{name}: not sent by the robot", "foreign")

    def _admit(self, name: str, seq: int, stamp: float) -> None:
        """Called with the lock held: drop repeats, then wake a waiting :meth:`step`."""
        reason = self._streams[name].accept(seq, stamp)
        if reason is not None:
            raise P.DecodeError(f"{name} seq {seq}: {reason}", reason)
        self._clock_cv.notify_all()

    def on_pose(self, name: str, pose: P.Pose) -> None:
        """A pose on the stream ``name``: the newest, and the clock when it is later."""
        with self._lock:
            self._admit(name, pose.seq, pose.stamp)
            self._pose = pose
            self._clock = max(self._clock, pose.stamp)

    def on_scan(self, name: str, scan: P.Scan) -> None:
        """A scan on the stream ``name``: the newest."""
        with self._lock:
            self._admit(name, scan.seq, scan.stamp)
            self._scan = scan

    def on_markers(self, name: str, markers: P.Markers) -> None:
        """Marker detections on the stream ``name``: kept until the next snapshot."""
        with self._lock:
            self._admit(name, markers.seq, markers.stamp)
            self._markers.append(markers)

    def on_image(self, name: str, image: P.Image) -> None:
        """A camera image on the stream ``name``: kept until the next snapshot."""
        with self._lock:
            self._admit(name, image.seq, image.stamp)
            self._images.append(image)

    def on_clock(self, stamp: float) -> None:
        """The robot's clock message [s]. While stepping, the step replies drive the clock: a
        clock message still in flight from before a reset must not carry the old run's time
        into the new one."""
        with self._clock_cv:
            if not self._stepping:
                self._clock = max(self._clock, float(stamp))
            self._clock_cv.notify_all()

    def on_status(self, status: dict) -> None:
        """An action status (from its topic, or a step reply)."""
        with self._lock:
            self._keep_status(status)

    def _keep_status(self, status: dict) -> None:
        """Keep the newest status per goal (caller holds the lock): the same status comes both
        as a put and in the step reply, in either order; a finished goal stays finished."""
        old = self._statuses.get(status["goal_id"])
        if old is not None and (status["stamp"] < old["stamp"]
                                or (old["state"] != "running" and status["state"] == "running")):
            return
        self._statuses[status["goal_id"]] = status

    def on_statuses(self, name: str, statuses: Any) -> None:
        """The action statuses a reply carries (a step's, a grant's: ``name`` counts its
        drops), each as an ``actions/<name>/status`` payload; a malformed one is dropped and
        counted."""
        if not isinstance(statuses, list):
            return
        for item in statuses:
            try:
                status = P.decode_status(P.encode_json(item) if isinstance(item, dict) else b"")
            except (P.DecodeError, TypeError, ValueError) as exc:
                self.dropped[(name, getattr(exc, "kind", "malformed"))] += 1
                continue
            with self._lock:
                self._keep_status(status)

    def on_alive(self, present: bool) -> None:
        """The robot's liveliness: its token came, or went. A token that went is a link down;
        one that comes back is not trusted by itself (it may be a new process, whose world and
        clock are not this mission's): :meth:`rejoin` re-claims and checks it is the same."""
        with self._lock:
            if present and not self._lost:
                self._alive = True
            elif present:
                self._back = not self._dead
            else:
                self._alive, self._back = False, False
                if not self._lost:
                    self._lost, self._down_since = True, time.monotonic()
            self._clock_cv.notify_all()

    def on_published(self, published: dict[str, int]) -> None:
        """The robot's next seq per sensing stream, as it says (the tail of ``lost``)."""
        with self._lock:
            self._published = published

    def on_refused(self, reason: str) -> None:
        """The robot no longer obeys this link (the first reason stays)."""
        with self._lock:
            if self._refused:
                return
            self._refused = reason
        log.warning("the robot no longer obeys: %s", reason)

    def expect(self, name: str, next_seq: int) -> None:
        """The robot's next message on the stream ``name`` will have ``next_seq``."""
        with self._lock:
            self._streams[name].expect(next_seq)

    # --------------------------------------------------------------------- reading

    @property
    def alive(self) -> bool:
        """The robot's liveliness token is present (and has never gone since it appeared)."""
        with self._lock:
            return self._alive

    @property
    def lost(self) -> bool:
        """The robot's token was there and has gone (and the link has not rejoined since)."""
        with self._lock:
            return self._lost

    @property
    def can_rejoin(self) -> bool:
        """Whether this link's wire can ride through an outage (:meth:`rejoin`)."""
        return self.wire.can_rejoin

    def dead(self) -> str:
        """Why the robot process is known to be gone ("" while the link is merely down): asked
        of the wire once an outage (a closed connection to a refusing endpoint), kept after."""
        with self._lock:
            if self._dead or not self._lost:
                return self._dead
        reason = self.wire.peer_dead()
        with self._lock:
            if reason and not self._dead:
                self._dead, self._back = reason, False
            return self._dead

    def _wait(self, until: Callable[[], bool], timeout: float,
              answer: Callable[[], bool] | None = None) -> bool:
        """Wait (wall clock, bounded by ``timeout`` [s]: network waits, which the robot clock
        does not measure while the link is down) until ``until()``, re-checked at each change of
        the link's state and every 50 ms; returns ``answer()`` (default ``until()``), read
        under the lock as the wait ends."""
        deadline = time.monotonic() + timeout
        with self._clock_cv:
            while not until():
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._clock_cv.wait(min(left, 0.05))
            return bool((answer or until)())

    def wait_lost(self, timeout: float) -> bool:
        """Wait (wall clock, bounded by ``timeout`` [s]) for the robot's token to go: a query
        that ended unanswered because the connection closed comes a moment before the token's
        loss is delivered (another Zenoh thread)."""
        return self._wait(lambda: self._lost, timeout)

    def wait_pose_after(self, stamp: float, timeout: float) -> bool:
        """Wait (wall clock, bounded by ``timeout`` [s]) for a pose stamped after ``stamp`` [s]
        (a realtime robot back from an outage: its clock ran on, its first fresh pose is a
        moment away)."""
        return self._wait(lambda: self._pose is not None and self._pose.stamp > stamp, timeout)

    def down_for(self) -> float:
        """How long the link has been down [s, wall clock] (0 while it is up)."""
        with self._lock:
            return 0.0 if self._down_since is None or not self._lost else time.monotonic() - self._down_since

    def wait_back(self, timeout: float) -> bool:
        """Wait (wall clock, bounded by ``timeout`` [s]) for the robot's token to come back
        during an outage; False at the timeout or once the robot is known dead."""
        return self._wait(lambda: not self._lost or self._back or bool(self._dead), timeout,
                          answer=lambda: not self._lost or (self._back and not self._dead))

    def rejoin(self, timeout: float | None = None) -> float:
        """Re-claim the robot whose token came back (same holder token; the wire checks it is
        the same process) within ``timeout`` [s, default the query timeout] and trust it again;
        returns the outage's length [s, wall clock].
        Raises :class:`RobotReplaced` for a new process (then :meth:`dead` says so),
        :class:`AuthorityError` when another executive holds it now, :class:`LinkError` when it
        did not answer (the caller may try again within the grace)."""
        try:
            self.wire.rejoin(self.query_timeout if timeout is None else timeout)
        except RobotReplaced as exc:
            with self._lock:
                self._dead, self._back = str(exc), False
            raise
        with self._lock:
            outage = 0.0 if self._down_since is None else time.monotonic() - self._down_since
            self._alive, self._lost, self._back, self._down_since = True, False, False, None
            self._clock_cv.notify_all()
        return outage

    @property
    def refused(self) -> str:
        """Why the robot no longer obeys this link ("" while it does)."""
        with self._lock:
            return self._refused

    def snapshot(self) -> Sensing:
        """A consistent copy of the cache; marker messages and images are handed out once."""
        with self._lock:
            markers, images = tuple(self._markers), tuple(self._images)
            self._markers.clear()
            self._images.clear()
            return Sensing(self._clock, self._pose, self._scan, markers, self._alive,
                           dict(self._statuses), self._conflict, self._refused, images)

    def drop_report(self) -> dict[str, int]:
        """Every message dropped or never received, as ``{"<key>:<reason>": count}`` (the
        report's ``dropped_messages``): the decoders' and the streams' reasons, ``foreign``
        for what the robot did not send, and ``lost`` for the seqs that never came: the gaps,
        and those the robot says it published after the last one received (counted from the
        claim, or from a reset)."""
        with self._lock:
            out = {f"{name}:{reason}": n for (name, reason), n in self.dropped.items()}
            for name in self.wire.streams:
                stream = self._streams.get(name)
                if stream is None:
                    continue
                tail = self._published[name] - 1 - stream.seq if name in self._published and stream.started else 0
                if stream.lost + max(0, tail):
                    out[f"{name}:lost"] = stream.lost + max(0, tail)
            return out

    def clock(self) -> float:
        """The robot clock [s] as last heard."""
        with self._lock:
            return self._clock

    def wait_alive(self, timeout: float) -> bool:
        """Wait (wall clock, bounded by ``timeout`` [s]) for the robot's liveliness token."""
        return self._wait(lambda: self._alive or self._lost, timeout, answer=lambda: self._alive)

    def wait_ready(self, timeout: float = 10.0, step: float | None = None) -> bool:
        """Wait (wall clock, bounded) until the robot is alive and a pose arrived.

        A lockstep robot publishes only when stepped: pass ``step`` [s] to advance it by that
        much while waiting for the first pose.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                alive, pose = self._alive, self._pose
            if alive and pose is not None:
                return True
            if alive and step is not None:
                self.step(step)
            else:
                time.sleep(0.01)
        return False

    # -------------------------------------------------------------------- commands

    def start_controller(self, period: float, hold: float) -> None:
        """From now on :meth:`cmd_vel` sets the command a :class:`Controller` sends every
        ``period`` [s wall] (realtime robots; a lockstep robot gets one command a step, sent
        by the tree itself)."""
        if self._controller is None:
            self._controller = Controller(self._put, period, hold)

    def cmd_vel(self, v: float, w: float) -> None:
        """Command a velocity: v [m/s] forward, w [rad/s] counter-clockwise; published now, or
        by the controller at its rate once one runs.

        Raises :class:`LinkError` once the session is closed."""
        self.command = (float(v), float(w))
        if self._controller is not None:
            self._controller.set(float(v), float(w))
            return
        self._put(float(v), float(w))

    def _put(self, v: float, w: float) -> None:
        with self._cmd_lock:
            self._cmd_seq += 1
            self.wire.put_cmd_vel(self._cmd_seq, v, w)

    def stop(self) -> None:
        """Command zero velocity, published at once also with a controller (:class:`LinkError`
        once the session is closed)."""
        self.command = (0.0, 0.0)
        if self._controller is not None:
            self._controller.set(0.0, 0.0)
        self._put(0.0, 0.0)

    def _goal(self, action: str, request: bytes) -> GoalHandle:
        """Start an action; the robot answers at once whether it accepted the goal."""
        reply = self.wire.call_goal(action, request)
        return GoalHandle(action, reply["goal_id"], reply["accepted"], reply["reason"])

    def load(self, marker_id: int) -> GoalHandle:
        """Start a load attempt on the MO carrying ``marker_id``."""
        return self._goal("load", self.wire.load_request(marker_id))

    def unload(self, x: float, y: float, theta: float | None = None) -> GoalHandle:
        """Start putting the carried MO down at (x, y) [m] in the map frame."""
        return self._goal("unload", self.wire.unload_request(x, y, theta))

    def goal_status(self, handle: GoalHandle) -> dict | None:
        """Latest status of ``handle`` (``{state, reason, stamp}``) or None before the first."""
        if handle.goal_id is None:  # a refused goal has no status
            return None
        with self._lock:
            return self._statuses.get(handle.goal_id)

    def cancel(self, handle: GoalHandle) -> None:
        """Cancel a running goal (no error when it already finished)."""
        if handle.goal_id is None:
            return
        try:
            self.wire.call_cancel(handle.action, handle.goal_id)
        except LinkError as exc:
            log.warning("cancel of %s failed: %s", handle.goal_id, exc)

    # -------------------------------------------------------------------- lockstep

    @property
    def can_step(self) -> bool:
        """Whether this link's wire has a lockstep clock (:meth:`step`, :meth:`reset`)."""
        return self.wire.lockstep is not None

    def _lockstep(self) -> Lockstep:
        if self.wire.lockstep is None:
            raise LinkError(f"the {self.wire.name} wire has no lockstep clock (sim/step is the namo wire's)")
        return self.wire.lockstep

    def step(self, dt: float) -> float:
        """Advance a lockstep robot by ``dt`` [s]; return once its sensing for that step arrived.

        The request carries the seq of the last ``cmd/vel`` sent, so the robot applies that
        command before stepping (a put may arrive after a later query). The reply names the last
        seq the robot published on each sensing stream during the step (``last``); waiting for
        those makes the next snapshot hold exactly that step's sensing, whatever order Zenoh's
        callback threads run in, so seeded runs repeat.
        """
        lockstep = self._lockstep()
        self._stepping = True
        answer = lockstep.step_query(dt, self._cmd_seq or None)
        stamp = answer.get("stamp")
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float)):
            raise LinkError(f"sim/step reply without stamp: {answer}")
        last = answer.get("last") if isinstance(answer.get("last"), dict) else None
        self.on_statuses("step status", answer.get("statuses"))
        deadline = time.monotonic() + self.query_timeout
        with self._clock_cv:
            while self._alive and not self._step_complete(stamp, last):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise LinkError(f"sensing for t={stamp} did not arrive")
                self._clock_cv.wait(min(left, 0.05))
            self._clock = max(self._clock, float(stamp))
        return float(stamp)


    def _step_complete(self, stamp: float, last: dict | None) -> bool:
        if last is not None:
            return all(self._streams[name].seq >= seq for name, seq in last.items()
                       if name in self.wire.streams and isinstance(seq, int) and seq >= 0)
        return self._clock >= stamp

    def reset(self, scenario: str, seed: int) -> dict:
        """Load another scenario or seed in the robot process; returns its mission description."""
        lockstep = self._lockstep()
        with self._lock:  # before the query: the robot publishes its new state before replying
            self._pose, self._scan = None, None
            self._markers.clear()
            self._statuses.clear()
            self._streams.clear()
            self._clock = 0.0
            self._published = {}
            for name in self.wire.streams:
                self._streams[name].expect(0)  # every seq restarts at 0 and is published from there
        answer = lockstep.reset_query(scenario, seed)
        with self._lock:
            self._clock = float(answer.get("stamp", 0.0))
        return answer

    def close(self, timeout: float | None = None) -> None:
        """Stop the robot, let the wire withdraw its tokens and close the session (given
        ``timeout`` [s], default :attr:`close_timeout`); never raises for a robot that is
        gone, and closing twice is harmless."""
        if self._controller is not None:
            self._controller.close()
        try:
            self.stop()
        except LinkError as exc:  # closed twice: nothing left to stop
            log.debug("stop on close: %s", exc)
        finally:
            self.wire.close(self.close_timeout if timeout is None else timeout)

    def __enter__(self) -> "RobotLink":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
