"""The executive's Zenoh client of one robot process (``namo-sim`` or a real robot driver).

It opens one Zenoh session in client mode, connected to the given endpoint (the robot process
or a Zenoh router; a router brokers between clients, not between peers), keeps the
latest pose, scan and marker detections with their stamps, publishes ``cmd/vel``, runs action
goals (send, poll status, cancel), steps the lockstep clock and watches the robot's liveliness
token. Zenoh callbacks run on Zenoh's threads: every cache write holds one lock, and
:meth:`RobotLink.snapshot` hands the tree one consistent copy per tick.

Command authority (``docs/operations.md``): the link claims the robot when it opens
(:func:`claim`), signs every command with the lease's key, and believes only messages signed by
the robot process it claimed. A message on a robot key that does not verify comes from another
publisher: it is dropped, counted ``foreign``, and :attr:`Sensing.conflict` names the key (the
mission fails on it, "conflicting sensing"). The robot's ``diagnostics`` say who holds it; when
that is no longer this link, or the robot refused its commands, :attr:`Sensing.refused` says
why (the mission fails on it too).

Malformed, non-finite, oversized, stale or duplicate messages are dropped and counted in
:attr:`RobotLink.dropped` (by key and reason), and so are the messages that never came (gaps in
``seq``: ``lost``); a callback never raises.
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import os
import secrets
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

import zenoh

from namo_bt.transport import protocol as P

log = logging.getLogger("namo_bt.transport.link")

ZENOH_OPEN_TIMEOUT_MS = 10_000  # Zenoh's default transport/unicast/open_timeout


class LinkError(RuntimeError):
    """The robot process did not answer, refused a request, or is gone."""


class AuthorityError(LinkError):
    """The robot is held by another executive (the claim was refused).

    Args:
        message: the robot's reason
        holder: who holds the robot (None when the robot did not say)
    """

    def __init__(self, message: str, holder: str | None = None):
        super().__init__(message)
        self.holder = holder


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


def executive_name() -> str:
    """How this executive names itself to the robot and to other operators."""
    return f"namo-mission pid {os.getpid()} on {socket.gethostname()}"


def _token_not_seen_yet(answer: dict) -> bool:
    """A refusal because the robot has not (yet) seen the claimant's liveliness token."""
    return answer.get("holder") is None and "no liveliness token" in str(answer.get("error", ""))


def claim(session: zenoh.Session, robot: str = P.DEFAULT_ROBOT, holder: str | None = None,
          take_over: bool = False, timeout: float = 5.0) -> tuple[P.Grant, Any]:
    """Claim the robot: declare the liveliness token ``authority/holder/<token>`` that keeps the
    lease alive, then query ``authority/claim``. Returns the grant and the token (undeclare it,
    or close the session, to give the robot up).

    Every robot process on the key answers (``QueryTarget.ALL``, no consolidation): more than
    one answer means a second process pretends to be the robot, and nothing is claimed. A query
    right after connecting may find no route yet: it is repeated until ``timeout`` [s].

    Raises :class:`AuthorityError` when another executive holds the robot, :class:`LinkError`
    when nobody answers or two processes do.
    """
    token_id = secrets.token_hex(8)
    token = session.liveliness().declare_token(f"{P.key(P.HOLDER_TOKEN, robot)}/{token_id}")
    payload = P.encode_claim(holder or executive_name(), token_id, take_over)
    deadline = time.monotonic() + timeout
    try:
        while True:
            left = max(0.1, deadline - time.monotonic())
            replies = list(session.get(P.key(P.AUTHORITY_CLAIM, robot), payload=payload,
                                       target=zenoh.QueryTarget.ALL,
                                       consolidation=zenoh.ConsolidationMode.NONE,
                                       timeout=min(left, 2.0)))
            answers = []
            for reply in replies:
                if reply.ok is None:
                    continue
                try:
                    answers.append(P.decode_json(reply.ok.payload.to_bytes()))
                except P.DecodeError:
                    continue
            if len(answers) > 1:
                raise LinkError(f"{len(answers)} processes answer {P.AUTHORITY_CLAIM}: another session "
                                "pretends to be the robot; nothing claimed")
            if answers:
                answer = answers[0]
                if answer.get("ok") is not True and _token_not_seen_yet(answer) and time.monotonic() < deadline:
                    # through a router the robot may hear of our token after our query: ask again
                    time.sleep(0.1)
                    continue
                if answer.get("ok") is not True:
                    holder_name = answer.get("holder")
                    raise AuthorityError(str(answer.get("error", "claim refused")),
                                         holder_name if isinstance(holder_name, str) else None)
                try:
                    return P.decode_grant(answer), token
                except P.DecodeError as exc:
                    raise LinkError(f"{P.AUTHORITY_CLAIM}: bad reply: {exc.reason}") from None
            if time.monotonic() >= deadline:
                raise LinkError(f"{P.AUTHORITY_CLAIM}: no reply (is the robot process there?)")
            time.sleep(0.1)
    except BaseException:
        try:
            token.undeclare()
        except zenoh.ZError:  # the session is closing
            pass
        raise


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
        clock: robot clock [s] (latest ``sim/clock`` or sensing stamp)
        pose: latest ``state/pose`` (None before the first)
        scan: latest ``sensors/scan``
        markers: every marker message received since the previous snapshot, oldest first
        alive: the robot's liveliness token is present
        statuses: latest action status per goal id
        conflict: a robot key on which messages came that the claimed robot did not sign
            (another publisher: "" while there is none)
        refused: why the robot no longer obeys this link ("" while it does): taken over,
            the lease lapsed, or commands refused
    """

    clock: float
    pose: P.Pose | None
    scan: P.Scan | None
    markers: tuple
    alive: bool
    statuses: dict = field(default_factory=dict)
    conflict: str = ""
    refused: str = ""


class _Stream:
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


class _Replies:
    """The replies of one query, handed from Zenoh's callback thread to the waiting one: the
    payloads of the ok replies in arrival order, then :attr:`END` once the query is finished."""

    NONE = object()  # nothing arrived within the wait
    END = object()  # the query is over: no more replies

    def __init__(self) -> None:
        self._items: collections.deque = collections.deque()
        self._cv = threading.Condition()

    def reply(self, reply: Any) -> None:
        """Zenoh's reply callback: keep an ok reply's payload and wake the waiter."""
        if reply.ok is None:  # an error reply: as before, skipped
            return
        data = reply.ok.payload.to_bytes()
        with self._cv:
            self._items.append(data)
            self._cv.notify()

    def done(self) -> None:
        """Zenoh's drop callback: the query is over."""
        with self._cv:
            self._items.append(self.END)
            self._cv.notify()

    def next(self, timeout: float) -> Any:
        """The next payload (bytes), :attr:`END`, or :attr:`NONE` after ``timeout`` [s]."""
        with self._cv:
            if not self._items:
                self._cv.wait(timeout)
            return self._items.popleft() if self._items else self.NONE


class RobotLink:
    """Zenoh client of the robot process.

    Args:
        connect: endpoint of the robot process or a Zenoh router (``tcp/127.0.0.1:7447``)
        robot: robot id, the key prefix is ``namo/<robot>``
        lease_ms: Zenoh lease; a hung peer is noticed after it [ms]
        query_timeout: how long a goal, cancel, reset or step query may take [s]
        zenoh_file: a Zenoh JSON5 file under the generated configuration (TLS, credentials;
            see ``configs/zenoh/``)
        take_over: claim the robot even when another live executive holds it (an operator's
            deliberate act: ``namo-mission --take-over``)
        claim_timeout: how long to wait for the robot's liveliness token and the claim's reply
            [s, wall clock]
        open_timeout_ms: how long the Zenoh opening handshake with the robot may take [ms];
            default the lease (a robot that cannot answer a handshake within a lease would be
            declared gone anyway), Zenoh's 10 s without one. It also bounds :meth:`close` after
            a hung robot: once its lease expired the client reconnects, the stopped process's
            kernel still accepts the TCP connection, and closing the session waits for that
            handshake to time out.
    """

    def __init__(self, connect: str, robot: str = P.DEFAULT_ROBOT, lease_ms: int | None = 1000,
                 query_timeout: float = 5.0, zenoh_file: str | None = None,
                 open_timeout_ms: int | None = None, take_over: bool = False,
                 claim_timeout: float = 30.0):
        self.robot = robot
        self.query_timeout = query_timeout
        self._init_cache()
        self._open_session(connect, lease_ms, open_timeout_ms, zenoh_file)
        self._declare(take_over, claim_timeout)

    def _open_session(self, connect: str, lease_ms: int | None, open_timeout_ms: int | None,
                      zenoh_file: str | None) -> None:
        """A Zenoh client session to ``connect`` (``LinkError`` when it cannot be opened,
        ``ValueError`` for a bad ``zenoh_file``: bad input)."""
        if open_timeout_ms is None:
            open_timeout_ms = lease_ms if lease_ms is not None else ZENOH_OPEN_TIMEOUT_MS
        self.open_timeout = open_timeout_ms / 1000.0
        cfg = P.zenoh_config(listen=[], connect=[connect], mode="client", lease_ms=lease_ms)
        cfg.setdefault("transport", {}).setdefault("unicast", {})["open_timeout"] = int(open_timeout_ms)
        config = P.zenoh_session_config(cfg, zenoh_file)
        try:
            self.session = zenoh.open(config)
        except zenoh.ZError as exc:  # nobody at the endpoint, a refused handshake, a bad endpoint
            raise LinkError(f"cannot open Zenoh session to {connect}: {P.zenoh_error(exc)}") from None

    def _init_cache(self) -> None:
        """The caches, streams and counters, before any callback can run."""
        self._lock = threading.Lock()
        self._clock_cv = threading.Condition(self._lock)
        self._pose: P.Pose | None = None
        self._scan: P.Scan | None = None
        self._markers: collections.deque = collections.deque(maxlen=256)
        self._statuses: dict[str, dict] = {}
        self._clock = 0.0
        self._lockstep = False
        self._alive = False
        self._lost = False
        self._streams: collections.defaultdict[str, _Stream] = collections.defaultdict(_Stream)
        self.dropped: collections.Counter[tuple[str, str]] = collections.Counter()
        self.received: collections.Counter[str] = collections.Counter()
        self._cmd_seq = 0
        self._conflict = ""
        self._refused = ""
        self._closing = False  # our own token is going: the lapse that follows is ours
        self._announce_seq = 0  # diagnostics from this seq on name this link's lease
        self._published: dict[str, int] = {}  # the robot's next seq per sensing key, as last heard

    def _declare(self, take_over: bool, claim_timeout: float) -> None:
        """The namo wire: watch the robot's token, claim it, subscribe, declare our token."""
        robot = self.robot

        def k(name: str) -> str:
            return P.key(name, robot)

        self._alive_sub = self.session.liveliness().declare_subscriber(
            k(P.ALIVE), self._on_liveliness, history=True)
        self._holder_token = None
        try:
            self.grant = self._claim(take_over, claim_timeout)
        except BaseException:
            self._close_session()
            raise
        # subscribed after the claim: the sensing key it brings verifies every message
        # zenoh-python's default threads here, not direct(): a sample is only dropped by its
        # sender when this process cannot keep up, and a direct callback waits for the GIL on
        # Zenoh's receiving thread (a burst, or a realtime robot publishing while the tree
        # deliberates, would back up to the sender)
        self._subs = [
            self.session.declare_subscriber(k(P.POSE), self._guard(P.POSE, self._on_pose)),
            self.session.declare_subscriber(k(P.SCAN), self._guard(P.SCAN, self._on_scan)),
            self.session.declare_subscriber(k(P.MARKERS), self._guard(P.MARKERS, self._on_markers)),
            self.session.declare_subscriber(k(P.SIM_CLOCK), self._guard(P.SIM_CLOCK, self._on_clock)),
            self.session.declare_subscriber(k(P.DIAGNOSTICS), self._guard(P.DIAGNOSTICS, self._on_diagnostics)),
        ]
        for action in P.ACTIONS:
            self._subs.append(self.session.declare_subscriber(
                P.action_key(action, "status", robot), self._guard("status", self._on_status)))
        # DROP: a command the transport cannot take now is stale by the next tick anyway, and
        # a hung robot must not block the executive (the robot's watchdog stops it)
        self._cmd_pub = self.session.declare_publisher(
            k(P.CMD_VEL), congestion_control=zenoh.CongestionControl.DROP)
        self._token = self.session.liveliness().declare_token(k(P.EXECUTIVE_ALIVE))

    def _claim(self, take_over: bool, timeout: float) -> P.Grant:
        """Wait (bounded) for the robot's token, then claim it; keeps the holder token."""
        deadline = time.monotonic() + timeout
        while not self.alive and time.monotonic() < deadline:
            time.sleep(0.02)
        if not self.alive:
            raise LinkError(f"no robot {self.robot} (no liveliness token after {timeout:.0f} s)")
        grant, self._holder_token = claim(self.session, self.robot, take_over=take_over,
                                          timeout=max(1.0, min(self.query_timeout, deadline - time.monotonic())))
        self._announce_seq = grant.announce_seq
        for name, next_seq in grant.published.items():
            self._streams[name].expect(next_seq)
        if grant.previous:
            log.warning("took the robot over from %s", grant.previous)
        log.info("lease %s of robot %s", grant.lease, self.robot)
        return grant

    @property
    def lease(self) -> str:
        """This link's lease id (named in its commands)."""
        return self.grant.lease

    def _signed(self, payload: bytes) -> bytes:
        """The attachment of a command: its signature under the lease's key."""
        return P.sign(self.grant.command_key, payload)

    # ------------------------------------------------------------------ callbacks

    def _guard(self, name: str, handler: Callable[[bytes], None]):
        key = self.grant.sensing_key

        def callback(sample: zenoh.Sample) -> None:
            with self._counting(name):
                data = sample.payload.to_bytes()
                mac = sample.attachment
                if not P.verify(key, data, None if mac is None else mac.to_bytes()):
                    self._foreign(name)
                    return
                handler(data)
                self.received[name] += 1
        return callback

    @contextlib.contextmanager
    def _counting(self, name: str) -> Iterator[None]:
        """Around a sample callback's body: a malformed sample is dropped and counted by its
        kind, anything else unexpected counted as ``error`` and logged; nothing raises into Zenoh."""
        try:
            yield
        except P.DecodeError as exc:
            self.dropped[(name, exc.kind)] += 1
            log.debug("dropped %s: %s", name, exc.reason)
        except Exception as exc:  # a callback must never raise into Zenoh: counted, logged
            self.dropped[(name, "error")] += 1
            log.warning("dropped %s: unexpected %s: %s", name, type(exc).__name__, exc, exc_info=True)

    def _foreign(self, name: str) -> None:
        """A message on ``name`` that the claimed robot did not sign: another publisher."""
        with self._lock:
            self.dropped[(name, "foreign")] += 1
            first = not self._conflict
            if first:
                self._conflict = name
        if first:
            log.warning("a message on %s not signed by the claimed robot: another publisher", name)

    def _admit(self, name: str, seq: int, stamp: float) -> None:
        """Called with the lock held: drop repeats, then wake a waiting :meth:`step`."""
        stream = self._streams[name]
        reason = stream.accept(seq, stamp)
        if reason is not None:
            raise P.DecodeError(f"{name} seq {seq}: {reason}", reason)
        self._clock_cv.notify_all()

    def _on_diagnostics(self, data: bytes) -> None:
        """The robot's ``authority`` block: does it still take this link's commands?"""
        diag = P.decode_json(data)
        seq, auth = diag.get("seq"), diag.get("authority")
        if not isinstance(seq, int) or not isinstance(auth, dict):
            raise P.DecodeError("diagnostics without seq or authority")
        published = P.decode_published(diag.get("published"))
        with self._lock:
            if seq < self._announce_seq or self._closing:
                return  # from before the grant (or a reset), or after we let go: says nothing
            self._published = published
            if self._refused:
                return
            if auth.get("lease") != self.grant.lease:
                holder = auth.get("holder")
                self._refused = (f"the robot was taken over by {holder}" if holder
                                 else "the lease lapsed (the robot no longer counts this executive alive)")
            elif isinstance(auth.get("stale"), int) and auth["stale"] > 0:
                self._refused = f"{auth['stale']} commands refused as stale"
        if self._refused:
            log.warning("the robot no longer obeys: %s", self._refused)

    def _on_pose(self, data: bytes) -> None:
        pose = P.decode_pose(data)
        with self._lock:
            self._admit(P.POSE, pose.seq, pose.stamp)
            self._pose = pose
            self._clock = max(self._clock, pose.stamp)

    def _on_scan(self, data: bytes) -> None:
        scan = P.decode_scan(data)
        with self._lock:
            self._admit(P.SCAN, scan.seq, scan.stamp)
            self._scan = scan

    def _on_markers(self, data: bytes) -> None:
        markers = P.decode_markers(data)
        with self._lock:
            self._admit(P.MARKERS, markers.seq, markers.stamp)
            self._markers.append(markers)

    def _on_clock(self, data: bytes) -> None:
        stamp = P.decode_json(data).get("stamp")
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or stamp != stamp:
            raise P.DecodeError(f"clock stamp {stamp!r}")
        with self._clock_cv:
            # In lockstep the step replies drive the clock: a sim/clock message still in flight
            # from before a reset must not carry the old run's time into the new one.
            if not self._lockstep:
                self._clock = max(self._clock, float(stamp))
            self._clock_cv.notify_all()

    def _on_status(self, data: bytes) -> None:
        status = P.decode_status(data)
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

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT and not self._lost:
                self._alive = True
            elif sample.kind != zenoh.SampleKind.PUT:
                # sticky: a robot process that comes back is a new process whose world and clock
                # this executive cannot trust, so a lost robot stays lost for this link
                self._alive, self._lost = False, True
            self._clock_cv.notify_all()

    # --------------------------------------------------------------------- reading

    @property
    def alive(self) -> bool:
        """The robot's liveliness token is present (and has never gone since it appeared)."""
        with self._lock:
            return self._alive

    @property
    def lost(self) -> bool:
        """The robot's token was there and has gone."""
        with self._lock:
            return self._lost

    def snapshot(self) -> Sensing:
        """A consistent copy of the cache; marker messages are handed out once."""
        with self._lock:
            markers = tuple(self._markers)
            self._markers.clear()
            return Sensing(self._clock, self._pose, self._scan, markers, self._alive,
                           dict(self._statuses), self._conflict, self._refused)

    def drop_report(self) -> dict[str, int]:
        """Every message dropped or never received, as ``{"<key>:<reason>": count}`` (the
        report's ``dropped_messages``): the decoders' and the streams' reasons, ``foreign``
        for what the claimed robot did not sign, and ``lost`` for the seqs that never came:
        the gaps, and those the robot's latest ``diagnostics`` say it published after the last
        one received (counted from the claim, or from a reset)."""
        with self._lock:
            out = {f"{name}:{reason}": n for (name, reason), n in self.dropped.items()}
            for name in (P.POSE, P.SCAN, P.MARKERS):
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

    def cmd_vel(self, v: float, w: float) -> None:
        """Publish a velocity command: v [m/s] forward, w [rad/s] counter-clockwise.

        Raises :class:`LinkError` once the session is closed."""
        self._cmd_seq += 1
        payload = P.encode_cmd_vel(P.CmdVel(self._cmd_seq, float(v), float(w), self.grant.lease))
        try:
            self._cmd_pub.put(payload, attachment=self._signed(payload))
        except zenoh.ZError as exc:  # the session is closed
            raise LinkError(f"cmd/vel: {exc}") from None

    def stop(self) -> None:
        """Command zero velocity (:class:`LinkError` once the session is closed)."""
        self.cmd_vel(0.0, 0.0)

    def _query(self, key_expr: str, payload: bytes) -> dict:
        """One request-reply; gives up at ``query_timeout`` or as soon as the robot's liveliness
        token goes (a hung robot loses it at its Zenoh lease), whichever comes first.

        The replies come to a callback that wakes this thread (no polling: a lockstep mission
        makes one of these a tick, and a poll's sleep was most of the wire's time)."""
        deadline = time.monotonic() + self.query_timeout
        waiter = _Replies()
        try:
            self.session.get(key_expr, payload=payload, attachment=self._signed(payload),
                             timeout=self.query_timeout,
                             handler=direct(waiter.reply, waiter.done))
        except zenoh.ZError as exc:  # the session is closed
            raise LinkError(f"{key_expr}: query failed: {exc}") from None
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            item = waiter.next(min(left, 0.05))
            if item is _Replies.NONE:  # nothing yet
                if self.lost:
                    raise LinkError(f"{key_expr}: the robot's liveliness token is gone")
                continue
            if item is _Replies.END:  # every reply has been received
                break
            try:
                answer = P.decode_json(item)
            except P.DecodeError as exc:
                self.dropped[(key_expr, exc.kind)] += 1
                continue
            if answer.get("ok") is False:
                holder = answer.get("holder")
                if isinstance(holder, str):  # another executive holds the robot now
                    raise AuthorityError(f"{key_expr}: {answer.get('error', 'refused')}", holder)
                raise LinkError(f"{key_expr}: {answer.get('error', 'refused')}")
            return answer
        raise LinkError(f"{key_expr}: no reply (robot gone or hung?)")

    def send_goal(self, action: str, payload: bytes) -> GoalHandle:
        """Start an action; the robot answers at once whether it accepted the goal."""
        answer = self._query(P.action_key(action, "goal", self.robot), payload)
        reply = P.decode_goal_reply(P.encode_json(answer))
        return GoalHandle(action, reply["goal_id"], reply["accepted"], reply["reason"])

    def load(self, marker_id: int) -> GoalHandle:
        """Start a load attempt on the MO carrying ``marker_id``."""
        return self.send_goal("load", P.encode_load_goal(marker_id, self.grant.lease))

    def unload(self, x: float, y: float, theta: float | None = None) -> GoalHandle:
        """Start putting the carried MO down at (x, y) [m] in the map frame."""
        return self.send_goal("unload", P.encode_unload_goal(x, y, theta, self.grant.lease))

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
        payload = json.dumps({"goal_id": handle.goal_id}).encode()
        try:
            self._query(P.action_key(handle.action, "cancel", self.robot), payload)
        except LinkError as exc:
            log.warning("cancel of %s failed: %s", handle.goal_id, exc)

    def step(self, dt: float) -> float:
        """Advance a lockstep robot by ``dt`` [s]; return once its sensing for that step arrived.

        The request carries the seq of the last ``cmd/vel`` sent, so the robot applies that
        command before stepping (a put may arrive after a later query). The reply names the last
        seq the robot published on each sensing key during the step (``last``); waiting for
        those makes the next snapshot hold exactly that step's sensing, whatever order Zenoh's
        callback threads run in, so seeded runs repeat.
        """
        self._lockstep = True
        answer = self._query(P.key(P.SIM_STEP, self.robot), P.encode_step(dt, self._cmd_seq or None))
        stamp = answer.get("stamp")
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float)):
            raise LinkError(f"sim/step reply without stamp: {answer}")
        last = answer.get("last") if isinstance(answer.get("last"), dict) else None
        self._step_statuses(answer.get("statuses"))
        deadline = time.monotonic() + self.query_timeout
        with self._clock_cv:
            while self._alive and not self._step_complete(stamp, last):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise LinkError(f"sensing for t={stamp} did not arrive")
                self._clock_cv.wait(min(left, 0.05))
            self._clock = max(self._clock, float(stamp))
        return float(stamp)

    def _step_statuses(self, statuses) -> None:
        """The action statuses a step reply carries; a malformed one is dropped and counted."""
        if not isinstance(statuses, list):
            return
        for item in statuses:
            try:
                status = P.decode_status(P.encode_json(item) if isinstance(item, dict) else b"")
            except (P.DecodeError, TypeError, ValueError) as exc:
                self.dropped[("step status", getattr(exc, "kind", "malformed"))] += 1
                continue
            with self._lock:
                self._keep_status(status)

    def _step_complete(self, stamp: float, last: dict | None) -> bool:
        if last is not None:
            return all(self._streams[name].seq >= seq for name, seq in last.items()
                       if name in (P.POSE, P.SCAN, P.MARKERS) and isinstance(seq, int) and seq >= 0)
        return self._clock >= stamp

    def reset(self, scenario: str, seed: int) -> dict:
        """Load another scenario or seed in the robot process; returns its mission description."""
        with self._lock:  # before the query: the robot publishes its new state before replying
            self._pose, self._scan = None, None
            self._markers.clear()
            self._statuses.clear()
            self._streams.clear()
            self._clock = 0.0
            self._announce_seq = 0  # the robot's counters restart: its next diagnostics name us
            self._published = {}
            for name in (P.POSE, P.SCAN, P.MARKERS):
                self._streams[name].expect(0)  # every seq restarts at 0 and is published from there
        answer = self._query(P.key(P.SIM_RESET, self.robot), P.encode_reset(scenario, seed))
        with self._lock:
            self._clock = float(answer.get("stamp", 0.0))
        return answer

    def close(self, timeout: float | None = None) -> None:
        """Stop the robot, withdraw the executive's token and close the session; never raises
        for a robot that is gone, and closing twice is harmless.

        Closing a session to a hung robot waits for the reconnection handshake in flight (up to
        ``open_timeout_ms``), so the close runs on its own thread and is given ``timeout`` [s]
        (default: the open timeout and half a second) before the executive goes on. The thread
        is not a daemon: a Zenoh call still running while the interpreter finalises aborts the
        process ("FATAL: exception not rethrown", exit -6); at exit Python waits for it instead,
        at most the open timeout."""
        try:
            self.stop()
        except LinkError as exc:  # closed twice: nothing left to stop
            log.debug("stop on close: %s", exc)
        finally:
            with self._lock:
                self._closing = True
            for token in (self._token, self._holder_token):
                if token is None:
                    continue
                try:
                    token.undeclare()  # the holder token going ends the lease at once
                except zenoh.ZError as exc:  # the session is closed already
                    log.debug("executive token: %s", exc)
            closer = threading.Thread(target=self._close_session, name="zenoh-close")
            closer.start()
            closer.join(self.open_timeout + 0.5 if timeout is None else timeout)
            if closer.is_alive():
                log.warning("the Zenoh session is still closing (robot hung?); exit waits for it")

    def _close_session(self) -> None:
        try:
            self.session.close()
        except zenoh.ZError as exc:  # "close operation timed out": the peer never answered
            log.warning("closing the Zenoh session: %s", exc)

    def __enter__(self) -> "RobotLink":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

