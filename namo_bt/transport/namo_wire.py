"""The namo wire (``--wire namo``): this project's keys under ``namo/<robot>`` (docs/protocol.md).

:func:`namo_link` opens one Zenoh session in client mode, connected to the robot process or a
Zenoh router (a router brokers between clients, not between peers), and builds the
:class:`~namo_bt.transport.link.RobotLink` over a :class:`NamoWire`.

Command authority (``docs/operations.md``): the wire claims the robot when it opens
(:func:`claim`), signs every command with the lease's key, and believes only messages signed by
the robot process it claimed. A message on a robot key that does not verify comes from another
publisher: it is dropped, counted ``foreign``, and :attr:`Sensing.conflict` names the key (the
mission fails on it, "conflicting sensing"). The robot's ``diagnostics`` say who holds it; when
that is no longer this link, or the robot refused its commands, :attr:`Sensing.refused` says
why (the mission fails on it too).

The lockstep clock is this wire's: ``sim/step`` and ``sim/reset`` (:attr:`NamoWire.lockstep`).
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import socket
import threading
import time
from typing import Any, Callable

import zenoh

from namo_bt.transport import protocol as P
from namo_bt.transport.link import (AuthorityError, LinkError, Lockstep, Replies, RobotLink, RobotReplaced,
                                    await_reply, close_session, direct, open_session)

log = logging.getLogger("namo_bt.link")

ZENOH_OPEN_TIMEOUT_MS = 10_000  # Zenoh's default transport/unicast/open_timeout


def executive_name() -> str:
    """How this executive names itself to the robot and to other operators."""
    return f"namo-mission pid {os.getpid()} on {socket.gethostname()}"


def _token_not_seen_yet(answer: dict) -> bool:
    """A refusal because the robot has not (yet) seen the claimant's liveliness token."""
    return answer.get("holder") is None and "no liveliness token" in str(answer.get("error", ""))


def request_claim(session: zenoh.Session, robot: str, token_id: str, holder: str | None = None,
                  take_over: bool = False, timeout: float = 5.0) -> tuple[P.Grant, str | None]:
    """The ``authority/claim`` query for the holder token ``authority/holder/<token_id>``
    (declared already); returns the grant and the Zenoh id of the robot's session (None where
    Zenoh does not say).

    Every robot process on the key answers (``QueryTarget.ALL``, no consolidation): more than
    one answer means a second process pretends to be the robot, and nothing is claimed. A query
    right after connecting may find no route yet: it is repeated until ``timeout`` [s]; so is a
    claim the robot refuses while it keeps a lease for a holder cut off by an outage (it lapses
    at the grace's end, ``grace_left`` [s] in the refusal).

    Raises :class:`AuthorityError` when another executive holds the robot, :class:`LinkError`
    when nobody answers or two processes do.
    """
    payload = P.encode_claim(holder or executive_name(), token_id, take_over)
    deadline = time.monotonic() + timeout
    said_waiting = False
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
                answers.append((P.decode_json(reply.ok.payload.to_bytes()), _replier_zid(reply)))
            except P.DecodeError:
                continue
        if len(answers) > 1:
            raise LinkError(f"{len(answers)} processes answer {P.AUTHORITY_CLAIM}: another session "
                            "pretends to be the robot; nothing claimed")
        if answers:
            answer, zid = answers[0]
            if answer.get("ok") is not True and _token_not_seen_yet(answer) and time.monotonic() < deadline:
                # through a router the robot may hear of our token after our query: ask again
                time.sleep(0.1)
                continue
            grace_left = answer.get("grace_left")
            if (answer.get("ok") is not True and isinstance(grace_left, (int, float))
                    and not isinstance(grace_left, bool) and time.monotonic() + grace_left < deadline):
                if not said_waiting:
                    log.warning("%s; its lease is kept %.1f s more for it (its link is down): waiting",
                                answer.get("error"), grace_left)
                    said_waiting = True
                time.sleep(min(max(grace_left, 0.05), 0.5))
                continue
            if answer.get("ok") is not True:
                holder_name = answer.get("holder")
                raise AuthorityError(str(answer.get("error", "claim refused")),
                                     holder_name if isinstance(holder_name, str) else None)
            try:
                return P.decode_grant(answer), zid
            except P.DecodeError as exc:
                raise LinkError(f"{P.AUTHORITY_CLAIM}: bad reply: {exc.reason}") from None
        if time.monotonic() >= deadline:
            raise LinkError(f"{P.AUTHORITY_CLAIM}: no reply (is the robot process there?)")
        time.sleep(0.1)


def _replier_zid(reply: Any) -> str | None:
    """The Zenoh id of the session that sent ``reply`` (None where Zenoh does not say)."""
    replier = getattr(reply, "replier_id", None)
    zid = getattr(replier, "zid", None)
    return None if zid is None else str(zid)


def claim(session: zenoh.Session, robot: str = P.DEFAULT_ROBOT, holder: str | None = None,
          take_over: bool = False, timeout: float = 5.0) -> tuple[P.Grant, Any]:
    """Claim the robot: declare the liveliness token ``authority/holder/<token>`` that keeps the
    lease alive, then query ``authority/claim`` (:func:`request_claim`). Returns the grant and
    the token (undeclare it, or close the session, to give the robot up).

    Raises :class:`AuthorityError` when another executive holds the robot, :class:`LinkError`
    when nobody answers or two processes do.
    """
    token_id = secrets.token_hex(8)
    token = session.liveliness().declare_token(f"{P.key(P.HOLDER_TOKEN, robot)}/{token_id}")
    try:
        grant, _zid = request_claim(session, robot, token_id, holder, take_over, timeout)
        return grant, token
    except BaseException:
        try:
            token.undeclare()
        except zenoh.ZError:  # the session is closing
            pass
        raise


def endpoint_refuses(endpoint: str | None, timeout: float = 0.5) -> bool:
    """Whether nothing listens at ``endpoint`` (``tcp/host:port``, ``tls/...``): a TCP connect
    refused at once. A stopped process's kernel still accepts, a cut network does not answer,
    so only a process that is gone (on a host that is up) refuses."""
    if not endpoint or "/" not in endpoint:
        return False
    proto, _, address = endpoint.partition("/")
    address = address.split("#", 1)[0].split("?", 1)[0]
    if proto not in ("tcp", "tls", "quic", "ws") or ":" not in address:
        return False
    host, _, port = address.rpartition(":")
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return False
    except ConnectionRefusedError:
        return True
    except (OSError, ValueError):  # unreachable, timed out, a bad address: cannot tell
        return False


def transport_zids(session: zenoh.Session) -> set[str]:
    """The Zenoh ids of the sessions ``session`` has a transport to now (its router or peer)."""
    try:
        return {str(t.zid) for t in session.info.transports()}
    except zenoh.ZError:  # the session is closed
        return set()


def direct_peer_dead(session: zenoh.Session, zid: str, endpoint: str | None, close_wait: float) -> str:
    """Why the robot process whose session ``zid`` is ``session``'s direct peer is known to be
    gone, once its liveliness token went ("" when it may be a lost link): its connection closed
    (within ``close_wait`` [s wall]) while its ``endpoint`` refuses connections (``kill -9``, a
    crash: the kernel closed the socket and nothing listens), or its token went while its
    connection stayed open (it withdrew it: it shut down). A hung robot (the kernel still
    accepts) and a cut network look the same from here: a lost link, ridden through the grace."""
    deadline = time.monotonic() + close_wait
    while zid in transport_zids(session):
        if time.monotonic() >= deadline:
            return "it withdrew its liveliness token (it shut down)"
        time.sleep(0.01)
    if endpoint_refuses(endpoint):
        return f"its connection closed and nothing listens at {endpoint} any more: the process is gone"
    return ""


def namo_link(connect: str, robot: str = P.DEFAULT_ROBOT, lease_ms: int | None = 1000,
              query_timeout: float = 5.0, zenoh_file: str | None = None,
              open_timeout_ms: int | None = None, take_over: bool = False,
              claim_timeout: float = 30.0) -> RobotLink:
    """The link to a robot process on the namo wire.

    Args:
        connect: endpoint of the robot process or a Zenoh router (``tcp/127.0.0.1:7447``)
        robot: robot id, the key prefix is ``namo/<robot>``
        lease_ms: Zenoh lease; a hung peer is noticed after it [ms]
        query_timeout: how long a goal, cancel, reset or step query may take [s]
        zenoh_file: a Zenoh JSON5 file under the generated configuration (TLS, credentials;
            see ``configs/zenoh/``)
        open_timeout_ms: how long the Zenoh opening handshake with the robot may take [ms];
            default the lease (a robot that cannot answer a handshake within a lease would be
            declared gone anyway), Zenoh's 10 s without one. It also bounds the close after
            a hung robot: once its lease expired the client reconnects, the stopped process's
            kernel still accepts the TCP connection, and closing the session waits for that
            handshake to time out.
        take_over: claim the robot even when another live executive holds it (an operator's
            deliberate act: ``namo-mission --take-over``)
        claim_timeout: how long to wait for the robot's liveliness token and the claim's reply
            [s, wall clock]
    """
    if open_timeout_ms is None:
        open_timeout_ms = lease_ms if lease_ms is not None else ZENOH_OPEN_TIMEOUT_MS
    session = open_session(connect, lease_ms, open_timeout_ms, zenoh_file)
    wire = NamoWire(session, robot, query_timeout, take_over, endpoint=connect)
    return RobotLink(wire, query_timeout=query_timeout, claim_timeout=claim_timeout,
                     close_timeout=open_timeout_ms / 1000.0 + 0.5)


class NamoWire:
    """The namo wire's side of a :class:`~namo_bt.transport.link.RobotLink`.

    Args:
        session: an open Zenoh session
        robot: robot id
        query_timeout: how long a query may take [s]
        take_over: claim the robot even when another live executive holds it
        endpoint: where the session connects (the robot, or a router): probed when the robot's
            connection closes, to tell a dead robot from a lost link (None: never probed)
    """

    name = "namo"
    streams = (P.POSE, P.SCAN, P.MARKERS)
    can_rejoin = True  # the re-claim's sensing key tells the same robot process from a new one
    DIRECT_CLOSE_WAIT = 0.5  # [s wall] for a direct robot's connection to close after its token went

    def __init__(self, session: zenoh.Session, robot: str = P.DEFAULT_ROBOT, query_timeout: float = 5.0,
                 take_over: bool = False, endpoint: str | None = None):
        self.session = session
        self.endpoint = endpoint
        self.robot_zid: str | None = None  # the robot session's Zenoh id (the claim's replier)
        self.direct = False  # whether this session connects to the robot itself (no router between)
        self._holder_id = ""  # the last chunk of our holder token: a rejoin claims with it again
        self.robot = robot
        self.query_timeout = query_timeout
        self.take_over = take_over
        self.lockstep: Lockstep | None = self
        self.grant: P.Grant | None = None
        self._link: RobotLink | None = None
        self._tokens: list[Any] = []  # ours, undeclared at close: the holder token ends the lease at once
        self._subs: list[Any] = []
        self._cmd_pub: Any = None
        self._lock = threading.Lock()
        self._closing = False  # our own token is going: the lapse that follows is ours
        self._announce_seq = 0  # diagnostics from this seq on name this link's lease

    def _key(self, name: str) -> str:
        return P.key(name, self.robot)

    @property
    def link(self) -> RobotLink:
        assert self._link is not None, "the wire is not open"
        return self._link

    def open(self, link: RobotLink, claim_timeout: float) -> None:
        """Watch the robot's token, claim it, subscribe, declare our token."""
        self._link = link
        self._subs.append(self.session.liveliness().declare_subscriber(
            self._key(P.ALIVE), self._on_liveliness, history=True))
        self.grant = self._claim(claim_timeout)
        # subscribed after the claim: the sensing key it brings verifies every message
        # zenoh-python's default threads here, not direct(): a sample is only dropped by its
        # sender when this process cannot keep up, and a direct callback waits for the GIL on
        # Zenoh's receiving thread (a burst, or a realtime robot publishing while the tree
        # deliberates, would back up to the sender)
        for name, handler in ((P.POSE, self._on_pose), (P.SCAN, self._on_scan), (P.MARKERS, self._on_markers),
                              (P.IMAGE, self._on_image), (P.SIM_CLOCK, self._on_clock),
                              (P.DIAGNOSTICS, self._on_diagnostics)):
            self._subs.append(self.session.declare_subscriber(self._key(name), self._verified(name, handler)))
        for action in P.ACTIONS:
            self._subs.append(self.session.declare_subscriber(
                P.action_key(action, "status", self.robot), self._verified("status", self._on_status)))
        # DROP: a command the transport cannot take now is stale by the next tick anyway, and
        # a hung robot must not block the executive (the robot's watchdog stops it)
        self._cmd_pub = self.session.declare_publisher(
            self._key(P.CMD_VEL), congestion_control=zenoh.CongestionControl.DROP)
        self._tokens.append(self.session.liveliness().declare_token(self._key(P.EXECUTIVE_ALIVE)))

    def _claim(self, timeout: float) -> P.Grant:
        """Wait (bounded) for the robot's token, then claim it; keeps the holder token."""
        deadline = time.monotonic() + timeout
        if not self.link.wait_alive(timeout):
            raise LinkError(f"no robot {self.robot} (no liveliness token after {timeout:.0f} s)")
        self._holder_id = secrets.token_hex(8)
        holder_token = self.session.liveliness().declare_token(f"{self._key(P.HOLDER_TOKEN)}/{self._holder_id}")
        self._tokens.append(holder_token)  # undeclared by close(), also when the claim fails
        grant, self.robot_zid = request_claim(
            self.session, self.robot, self._holder_id, take_over=self.take_over,
            timeout=max(1.0, min(self.query_timeout, deadline - time.monotonic())))
        self.direct = self.robot_zid is not None and self.robot_zid in transport_zids(self.session)
        self._granted(grant)
        if grant.previous:
            log.warning("took the robot over from %s", grant.previous)
        log.info("lease %s of robot %s (%s)", grant.lease, self.robot,
                 "a direct link" if self.direct else "through a router")
        return grant

    def _granted(self, grant: P.Grant) -> None:
        """Count from the grant: its announcing diagnostics, the robot's next seqs; and keep
        the statuses it tells (after an outage: how the goal that ran meanwhile ended, whose
        status put was lost with the link)."""
        with self._lock:
            self._announce_seq = grant.announce_seq
        for name, next_seq in grant.published.items():
            self.link.expect(name, next_seq)
        self.link.on_statuses("claim status", grant.statuses)

    # ------------------------------------------------------------ network faults

    def peer_dead(self) -> str:
        """Why the robot process is known to be gone, once its token went ("" when it may be a
        lost link). Only a direct link can tell (:func:`direct_peer_dead`); a closed connection
        to a router looks like a lost link."""
        if not self.direct or self.robot_zid is None:
            return ""
        return direct_peer_dead(self.session, self.robot_zid, self.endpoint, self.DIRECT_CLOSE_WAIT)

    def rejoin(self, timeout: float) -> None:
        """Claim again with the same holder token once the robot's token is back: the robot
        renews the lease it kept through the grace (or grants a fresh one once it lapsed). The
        grant's sensing key must be the one of the process claimed: another key is a new robot
        process (:class:`RobotReplaced`)."""
        assert self.grant is not None
        grant, zid = request_claim(self.session, self.robot, self._holder_id, timeout=max(0.2, timeout))
        if grant.sensing_key != self.grant.sensing_key:
            raise RobotReplaced("a new robot process answers (its sensing key is not the claimed one's): "
                                "its world and clock are not this mission's")
        if grant.lease != self.grant.lease:
            log.warning("the robot let the lease %s lapse during the outage: lease %s now",
                        self.grant.lease, grant.lease)
        self.grant = grant
        self.robot_zid = zid or self.robot_zid
        self.direct = self.robot_zid is not None and self.robot_zid in transport_zids(self.session)
        self._granted(grant)

    @property
    def sensing_key(self) -> bytes | None:
        """The key the claimed robot signs everything it publishes with (the grant's)."""
        return None if self.grant is None else self.grant.sensing_key

    @property
    def lease(self) -> str:
        """This link's lease id (named in its commands)."""
        assert self.grant is not None
        return self.grant.lease

    def _signed(self, payload: bytes) -> bytes:
        """The attachment of a command: its signature under the lease's key."""
        assert self.grant is not None
        return P.sign(self.grant.command_key, payload)

    # ------------------------------------------------------------------ callbacks

    def _verified(self, name: str, handler: Callable[[bytes], None]):
        """A sample callback: only what the claimed robot signed reaches ``handler``."""
        assert self.grant is not None
        key, link = self.grant.sensing_key, self.link

        def callback(sample: zenoh.Sample) -> None:
            with link.counting(name):
                data = sample.payload.to_bytes()
                mac = sample.attachment
                if not P.verify(key, data, None if mac is None else mac.to_bytes()):
                    link.on_foreign(name)
                handler(data)
        return callback

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        self.link.on_alive(sample.kind == zenoh.SampleKind.PUT)

    def _on_pose(self, data: bytes) -> None:
        self.link.on_pose(P.POSE, P.decode_pose(data))

    def _on_scan(self, data: bytes) -> None:
        self.link.on_scan(P.SCAN, P.decode_scan(data))

    def _on_markers(self, data: bytes) -> None:
        self.link.on_markers(P.MARKERS, P.decode_markers(data))

    def _on_image(self, data: bytes) -> None:
        self.link.on_image(P.IMAGE, P.decode_image(data))

    def _on_clock(self, data: bytes) -> None:
        stamp = P.decode_json(data).get("stamp")
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or stamp != stamp:
            raise P.DecodeError(f"clock stamp {stamp!r}")
        self.link.on_clock(float(stamp))

    def _on_status(self, data: bytes) -> None:
        self.link.on_status(P.decode_status(data))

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
        self.link.on_published(published)
        if auth.get("lease") != self.lease:
            holder = auth.get("holder")
            self.link.on_refused(f"the robot was taken over by {holder}" if holder
                                 else "the lease lapsed (the robot no longer counts this executive alive)")
        elif isinstance(auth.get("stale"), int) and auth["stale"] > 0:
            self.link.on_refused(f"{auth['stale']} commands refused as stale")

    # -------------------------------------------------------------------- commands

    def put_cmd_vel(self, seq: int, v: float, w: float) -> None:
        """Publish a signed ``cmd/vel`` (:class:`LinkError` once the session is closed)."""
        payload = P.encode_cmd_vel(P.CmdVel(seq, v, w, self.lease))
        try:
            self._cmd_pub.put(payload, attachment=self._signed(payload))
        except zenoh.ZError as exc:  # the session is closed
            raise LinkError(f"cmd/vel: {exc}") from None

    def query(self, key_expr: str, payload: bytes) -> dict:
        """One signed request-reply; the first ok JSON answer (a malformed one is dropped and
        counted; a refusal raises :class:`AuthorityError` when it names another holder,
        :class:`LinkError` otherwise)."""
        link = self.link

        def send(handler: Any) -> None:
            self.session.get(key_expr, payload=payload, attachment=self._signed(payload),
                             timeout=self.query_timeout, handler=handler)

        def accept(data: bytes, attachment: bytes | None) -> dict | None:
            try:
                answer = P.decode_json(data)
            except P.DecodeError as exc:
                link.dropped[(key_expr, exc.kind)] += 1
                return None
            if answer.get("ok") is False:
                holder = answer.get("holder")
                if isinstance(holder, str):  # another executive holds the robot now
                    raise AuthorityError(f"{key_expr}: {answer.get('error', 'refused')}", holder)
                raise LinkError(f"{key_expr}: {answer.get('error', 'refused')}")
            return answer

        return await_reply(key_expr, send, accept, self.query_timeout, lambda: link.lost)

    def load_request(self, marker_id: int) -> bytes:
        """A load goal, in the lease's name."""
        return P.encode_load_goal(marker_id, self.lease)

    def unload_request(self, x: float, y: float, theta: float | None) -> bytes:
        """An unload goal at (x, y) [m], in the lease's name."""
        return P.encode_unload_goal(x, y, theta, self.lease)

    def call_goal(self, action: str, request: bytes) -> dict:
        """Send a goal; ``{goal_id, accepted, reason}``."""
        answer = self.query(P.action_key(action, "goal", self.robot), request)
        return P.decode_goal_reply(P.encode_json(answer))

    def call_cancel(self, action: str, goal_id: str) -> None:
        """Cancel a goal."""
        self.query(P.action_key(action, "cancel", self.robot), json.dumps({"goal_id": goal_id}).encode())

    # -------------------------------------------------------------------- lockstep

    def step_query(self, dt: float, cmd_seq: int | None) -> dict:
        """``sim/step``: advance the robot by ``dt`` [s] after applying ``cmd/vel`` ``cmd_seq``."""
        return self.query(self._key(P.SIM_STEP), P.encode_step(dt, cmd_seq))

    def reset_query(self, scenario: str, seed: int) -> dict:
        """``sim/reset``: another scenario or seed; the robot's counters restart."""
        with self._lock:
            self._announce_seq = 0  # its next diagnostics name us
        return self.query(self._key(P.SIM_RESET), P.encode_reset(scenario, seed))

    RELEASE_TIMEOUT = 1.0  # [s wall] for the robot's answer to authority/release at close

    def release(self) -> None:
        """Give the robot up at once (``authority/release``): a holder token that merely goes
        would keep the lease through the robot's grace, and refuse the next executive."""
        if self.grant is None or self._link is None or self._link.lost:
            return
        payload = P.encode_json({"lease": self.grant.lease})
        replies = Replies()
        try:
            self.session.get(self._key(P.AUTHORITY_RELEASE), payload=payload, attachment=self._signed(payload),
                             timeout=self.RELEASE_TIMEOUT, handler=direct(replies.reply, replies.done))
        except zenoh.ZError as exc:  # the session is closed
            log.debug("release: %s", exc)
            return
        deadline = time.monotonic() + self.RELEASE_TIMEOUT
        while time.monotonic() < deadline:  # the first answer, or the query's end (no robot there)
            if replies.next(deadline - time.monotonic()) is not Replies.NONE:
                return

    def close(self, timeout: float | None) -> None:
        """Release the lease, withdraw our tokens, then close the session within ``timeout`` [s]."""
        with self._lock:
            self._closing = True
        self.release()
        for token in reversed(self._tokens):
            try:
                token.undeclare()
            except zenoh.ZError as exc:  # the session is closed already
                log.debug("executive token: %s", exc)
        self._tokens = []
        close_session(self.session, 1.5 if timeout is None else timeout)
