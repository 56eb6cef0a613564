"""The ROS 2 wire (``namo-mission --wire ros2``): a ROS 2 robot on rmw_zenoh's wire.

:func:`ros2_link` builds the :class:`~namo_bt.transport.link.RobotLink` over a
:class:`Ros2Wire`, whose Zenoh side is a ROS 2 node, ``namo_mission``: it subscribes ``scan``,
``amcl_pose``, ``markers``, ``camera/image/compressed`` (only a robot asked for images
publishes it), ``/clock`` and the goal statuses, publishes ``cmd_vel``, calls the
``load`` / ``unload`` / ``<action>/cancel`` services (CDR: :mod:`namo_bt.transport.ros2`), and
declares its node's and entities' liveliness tokens, so ROS 2's graph tools list it.

The robot is alive while a publisher of ``amcl_pose`` has its liveliness token; once the last
one goes the link is down. A network outage is ridden through ``robot.yaml`` ``link.grace`` as
on the namo wire (:meth:`Ros2Wire.rejoin`): an rmw_zenoh token names its Zenoh session and
entity, so the publisher's token coming back with the key it had is the same node in the same
process, and one with another key is a restarted node (:class:`RobotReplaced`); over a direct
link a robot seen to die is lost at once (:func:`~namo_bt.transport.namo_wire.direct_peer_dead`).
ROS 2 has no leases: nothing is claimed, nothing is signed, and there is no lockstep clock. What stands in for the authority of
the namo wire is the GID in every sample's attachment: the first publisher heard on a topic is
the robot's, and a sample from another one is dropped, counted ``foreign`` and named in
:attr:`Sensing.conflict` (the mission fails on "conflicting sensing"). Samples without
rmw_zenoh's attachment, and malformed CDR, are dropped and counted ``malformed``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable

import zenoh

from namo_bt.transport import protocol as P
from namo_bt.transport import ros2 as R
from namo_bt.transport.link import (LinkError, Lockstep, RobotLink, RobotReplaced, await_reply, close_session,
                                    open_session)
from namo_bt.transport.namo_wire import ZENOH_OPEN_TIMEOUT_MS, NamoWire, direct_peer_dead, transport_zids

log = logging.getLogger("namo_bt.ros2_link")


def ros2_link(connect: str, domain_id: int = 0, namespace: str = "", robot: str = P.DEFAULT_ROBOT,
              lease_ms: int | None = 1000, query_timeout: float = 5.0, zenoh_file: str | None = None,
              open_timeout_ms: int | None = None, claim_timeout: float = 30.0) -> RobotLink:
    """The link to a ROS 2 robot (or ``namo-sim --wire ros2``).

    Args:
        connect: endpoint of the robot or of rmw_zenoh's router (``tcp/127.0.0.1:7447``)
        domain_id: ROS_DOMAIN_ID
        namespace: the robot's ROS namespace (``""``: none)
        robot: the namo robot id (ground truth and the mission's events stay on its namo keys)
        lease_ms: Zenoh lease [ms]
        query_timeout: how long a service call may take [s]
        zenoh_file: a Zenoh JSON5 file under the generated configuration
        open_timeout_ms: the Zenoh opening handshake's bound [ms] (see
            :func:`~namo_bt.transport.namo_wire.namo_link`)
        claim_timeout: how long to wait for the robot's ``amcl_pose`` publisher [s, wall]
    """
    R.typestore()  # RuntimeError without rosbags, before any session
    domain, namespace = R.check_domain(domain_id), R.check_namespace(namespace)
    if open_timeout_ms is None:
        open_timeout_ms = lease_ms if lease_ms is not None else ZENOH_OPEN_TIMEOUT_MS
    session = open_session(connect, lease_ms, open_timeout_ms, zenoh_file)
    wire = Ros2Wire(session, domain, namespace, robot, query_timeout, endpoint=connect)
    return RobotLink(wire, query_timeout=query_timeout, claim_timeout=claim_timeout,
                     close_timeout=open_timeout_ms / 1000.0 + 0.5)


class Ros2Wire:
    """The ROS 2 wire's side of a :class:`~namo_bt.transport.link.RobotLink`.

    Args:
        session: an open Zenoh session
        domain: ROS_DOMAIN_ID (checked)
        namespace: the robot's ROS namespace (checked)
        robot: the namo robot id
        query_timeout: how long a service call may take [s]
        endpoint: where the session connects (the robot, or a router): probed when the robot's
            connection closes, to tell a dead robot from a lost link (None: never probed)
    """

    name = "ros2"
    streams = (R.POSE, R.SCAN, R.MARKERS)
    lockstep: Lockstep | None = None  # ROS 2 robots run on their own clock
    # no claim, but the publisher's token key names its session: the same key back is the same node
    can_rejoin = True
    sensing_key: bytes | None = None  # ROS 2 nodes sign nothing (the truth's namo keys neither, here)

    def __init__(self, session: zenoh.Session, domain: int, namespace: str, robot: str = P.DEFAULT_ROBOT,
                 query_timeout: float = 5.0, endpoint: str | None = None):
        self.session = session
        self.endpoint = endpoint
        self.robot_zid: str | None = None  # the Zenoh id of the robot's session (its first pose publisher's token)
        self.direct = False  # whether this session connects to the robot itself (no router between)
        self._known_tokens: set[str] = set()  # the robot's pose publishers' tokens seen while the link was up
        self.domain, self.namespace = domain, namespace
        self.robot = robot
        self.query_timeout = query_timeout
        self.zid = str(session.info.zid())
        self._link: RobotLink | None = None
        self._tokens: list[Any] = []
        self._subs: list[Any] = []
        self._entities = 0
        self._publishers: dict[str, bytes] = {}  # topic -> the GID of the robot's publisher
        self._robot_tokens: set[str] = set()
        self._lock = threading.Lock()
        self._call_seq = 0
        self._client_gid: dict[str, bytes] = {}
        self._cmd_gid = b""
        self._cmd_pub: Any = None

    @property
    def link(self) -> RobotLink:
        assert self._link is not None, "the wire is not open"
        return self._link

    def open(self, link: RobotLink, claim_timeout: float) -> None:
        """Declare the node, its subscriptions, publisher and service clients; wait for the
        robot's ``amcl_pose`` publisher."""
        self._link = link
        s, dom, ns = self.session, self.domain, self.namespace
        self._tokens.append(s.liveliness().declare_token(R.node_token(dom, self.zid, 0, R.NODE_EXECUTIVE, ns)))
        pose_publishers = (f"@ros2_lv/{dom}/*/*/*/MP/*/{R.mangle(ns)}/*/{R.mangle(R.qualified(R.POSE, ns))}/"
                           f"{R.dds_type_name(R.POSE_TYPE)}/*/*")
        self._subs.append(s.liveliness().declare_subscriber(pose_publishers, self._on_robot_token, history=True))
        subs: list[tuple[str, str, Callable[[bytes, int], None], str]] = [
            (R.POSE, R.POSE_TYPE, self._on_pose, R.QOS_DEFAULT),
            (R.SCAN, R.SCAN_TYPE, self._on_scan, R.QOS_SENSOR),
            (R.MARKERS, R.MARKERS_TYPE, self._on_markers, R.QOS_DEFAULT),
            (R.IMAGE, R.IMAGE_TYPE, self._on_image, R.QOS_SENSOR),
            (R.CLOCK, R.CLOCK_TYPE, self._on_clock, R.QOS_DEFAULT),
        ]
        subs += [(R.status_topic(a), R.STATUS_TYPE, self._on_status, R.QOS_DEFAULT) for a in P.ACTIONS]
        for topic, typ, handler, qos in subs:
            self._entity("MS", topic, typ, qos)
            self._subs.append(s.declare_subscriber(R.topic_key(dom, topic, typ, ns), self._from_robot(topic, handler)))
        self._cmd_gid = R.gid(self._entity("MP", R.CMD_VEL, R.TWIST_TYPE, R.QOS_DEFAULT))
        self._cmd_pub = s.declare_publisher(R.topic_key(dom, R.CMD_VEL, R.TWIST_TYPE, ns),
                                            congestion_control=zenoh.CongestionControl.DROP)
        for action in P.ACTIONS:
            for service, typ in ((R.goal_service(action), R.GOAL_SRVS[action]),
                                 (R.cancel_service(action), R.CANCEL_SRV)):
                self._client_gid[service] = R.gid(self._entity("SC", service, typ, R.QOS_DEFAULT))
        if not link.wait_alive(claim_timeout):
            raise LinkError(f"no ROS 2 robot: no publisher of {R.qualified(R.POSE, ns)} "
                            f"({R.POSE_TYPE}) in domain {dom} after {claim_timeout:.0f} s")
        with self._lock:
            self.direct = self.robot_zid is not None and self.robot_zid in transport_zids(s)

    def _entity(self, kind: str, name: str, typ: str, qos: str) -> str:
        """Declare one entity's liveliness token; returns its key (its GID is hashed from it)."""
        self._entities += 1
        token = R.entity_token(self.domain, self.zid, 0, self._entities, kind, R.NODE_EXECUTIVE, name, typ,
                               self.namespace, qos)
        self._tokens.append(self.session.liveliness().declare_token(token))
        return token

    # ------------------------------------------------------------------ callbacks

    def _on_robot_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._robot_tokens.add(key)
                if not self.link.lost:  # the robot's own; one that comes during an outage is judged by rejoin()
                    self._known_tokens.add(key)
                    if self.robot_zid is None:
                        self.robot_zid = R.token_session(key)
                present: bool | None = True
            else:
                self._robot_tokens.discard(key)
                # lost once the last publisher went, and only if one had come
                present = False if not self._robot_tokens and self.link.alive else None
        if present is not None:
            self.link.on_alive(present)

    def _from_robot(self, topic: str, handler: Callable[[bytes, int], None]):
        """A sample callback: only what the topic's first publisher sends reaches ``handler``."""
        link = self.link

        def callback(sample: zenoh.Sample) -> None:
            with link.counting(topic):
                att = sample.attachment
                meta = R.decode_attachment(None if att is None else att.to_bytes())
                with self._lock:
                    first = self._publishers.setdefault(topic, meta.gid)
                if first != meta.gid:
                    link.on_foreign(topic)
                handler(sample.payload.to_bytes(), meta.seq)
        return callback

    def _on_pose(self, data: bytes, seq: int) -> None:
        self.link.on_pose(R.POSE, R.decode_pose(data, seq))

    def _on_scan(self, data: bytes, seq: int) -> None:
        self.link.on_scan(R.SCAN, R.decode_scan(data, seq))

    def _on_markers(self, data: bytes, seq: int) -> None:
        self.link.on_markers(R.MARKERS, R.decode_markers(data, seq))

    def _on_image(self, data: bytes, seq: int) -> None:
        self.link.on_image(R.IMAGE, R.decode_image(data, seq))

    def _on_clock(self, data: bytes, seq: int) -> None:
        self.link.on_clock(R.decode_clock(data))

    def _on_status(self, data: bytes, seq: int) -> None:
        self.link.on_status(R.decode_status(data))

    # -------------------------------------------------------------------- commands

    def put_cmd_vel(self, seq: int, v: float, w: float) -> None:
        """Publish a Twist on ``cmd_vel`` (:class:`LinkError` once the session is closed)."""
        att = R.Attachment(seq, time.time_ns(), self._cmd_gid).to_bytes()
        try:
            self._cmd_pub.put(R.encode_twist(v, w), attachment=att)
        except zenoh.ZError as exc:
            raise LinkError(f"cmd_vel: {exc}") from None

    def call(self, service: str, srv_type: str, request: bytes) -> bytes:
        """One service call (rmw_zenoh: a get on the service's key, target ALL_COMPLETE, with
        the client's attachment); the reply must echo its sequence number and GID."""
        with self._lock:
            self._call_seq += 1
            seq = self._call_seq
        gid = self._client_gid[service]
        key = R.topic_key(self.domain, service, srv_type, self.namespace)
        link = self.link

        def send(handler: Any) -> None:
            self.session.get(key, payload=request, attachment=R.Attachment(seq, time.time_ns(), gid).to_bytes(),
                             target=zenoh.QueryTarget.ALL_COMPLETE, timeout=self.query_timeout, handler=handler)

        def accept(data: bytes, attachment: bytes | None) -> bytes | None:
            try:
                meta = R.decode_attachment(attachment)
            except P.DecodeError as exc:
                link.dropped[(service, exc.kind)] += 1
                return None
            if meta.seq != seq or meta.gid != gid:
                link.dropped[(service, "foreign")] += 1  # an answer to another request
                return None
            return data

        return await_reply(service, send, accept, self.query_timeout, lambda: link.lost,
                           missing=f"no reply (is the robot's {srv_type} server there?)")

    def load_request(self, marker_id: int) -> bytes:
        """A Load request in CDR."""
        return R.encode_load_request(marker_id)

    def unload_request(self, x: float, y: float, theta: float | None) -> bytes:
        """An Unload request at (x, y) [m] in CDR."""
        return R.encode_unload_request(x, y, theta)

    def call_goal(self, action: str, request: bytes) -> dict:
        """Call ``load`` or ``unload``; ``{goal_id, accepted, reason}``."""
        data = self.call(R.goal_service(action), R.GOAL_SRVS[action], request)
        try:
            return R.decode_goal_response(action, data)
        except P.DecodeError as exc:
            self.link.dropped[(R.goal_service(action), exc.kind)] += 1
            raise LinkError(f"{action}: bad response: {exc.reason}") from None

    def call_cancel(self, action: str, goal_id: str) -> None:
        """Call ``<action>/cancel``."""
        self.call(R.cancel_service(action), R.CANCEL_SRV, R.encode_cancel_request(goal_id))

    def peer_dead(self) -> str:
        """Why the robot process is known to be gone, once its token went ("" when it may be a
        lost link): only a direct link can tell (:func:`direct_peer_dead`)."""
        if not self.direct or self.robot_zid is None:
            return ""
        return direct_peer_dead(self.session, self.robot_zid, self.endpoint, NamoWire.DIRECT_CLOSE_WAIT)

    def rejoin(self, timeout: float) -> None:
        """Trust the robot again once its pose publisher's token is back (``timeout`` [s]: how
        long to wait for it): the same token key is the same node in the same Zenoh session
        (its topics' GIDs, hashed from their tokens, are the ones pinned); only other keys are a
        restarted node (:class:`RobotReplaced`: its clock and odometry are not this mission's).
        Nothing to re-claim: ROS 2 has no leases."""
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                present = set(self._robot_tokens)
                same = bool(present & self._known_tokens)
            if same:
                return
            if present:
                raise RobotReplaced(f"a new {R.qualified(R.POSE, self.namespace)} publisher answers (its liveliness "
                                    "token is not the one before the outage: a restarted node), whose clock and "
                                    "odometry are not this mission's")
            if time.monotonic() >= deadline:
                raise LinkError(f"no {R.qualified(R.POSE, self.namespace)} publisher is back")
            time.sleep(0.01)

    def close(self, timeout: float | None) -> None:
        """Withdraw the node's and entities' tokens, then close the session within ``timeout`` [s]."""
        for token in reversed(self._tokens):
            try:
                token.undeclare()
            except zenoh.ZError as exc:
                log.debug("entity token: %s", exc)
        self._tokens = []
        close_session(self.session, 1.5 if timeout is None else timeout)
