"""The executive's link to a ROS 2 robot over rmw_zenoh's wire (``namo-mission --wire ros2``).

:class:`Ros2Link` is a :class:`namo_bt.transport.link.RobotLink` (the same cache, snapshot, streams and
drop counting, so the tree cannot tell the wires apart) whose Zenoh side is a ROS 2 node,
``namo_mission``: it subscribes ``scan``, ``amcl_pose``, ``markers``, ``/clock`` and the goal
statuses, publishes ``cmd_vel``, calls the ``load`` / ``unload`` / ``<action>/cancel``
services (:mod:`namo_bt.transport.ros2`), and declares its node's and entities' liveliness tokens,
so ROS 2's graph tools list it.

The robot is alive while a publisher of ``amcl_pose`` has its liveliness token; once the last
one goes the robot is lost (for good, as on the namo wire). ROS 2 has no leases: nothing is
claimed, nothing is signed. What stands in for the authority of the namo wire is the GID in
every sample's attachment: the first publisher heard on a topic is the robot's, and a sample
from another one is dropped, counted ``foreign`` and named in :attr:`Sensing.conflict` (the
mission fails on "conflicting sensing"). Samples without rmw_zenoh's attachment, and malformed
CDR, are dropped and counted ``malformed``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable

import zenoh

from namo_bt.transport import protocol as P
from namo_bt.transport import ros2 as R
from namo_bt.transport.link import GoalHandle, LinkError, RobotLink

log = logging.getLogger("namo_bt.transport.ros2_link")

STREAMS = (R.POSE, R.SCAN, R.MARKERS)  # counted for lost samples, as the namo wire's sensing


class Ros2Link(RobotLink):
    """Zenoh client of a ROS 2 robot (or ``namo-sim --wire ros2``).

    Args:
        connect: endpoint of the robot or of rmw_zenoh's router (``tcp/127.0.0.1:7447``)
        domain_id: ROS_DOMAIN_ID
        namespace: the robot's ROS namespace (``""``: none)
        robot: the namo robot id (ground truth and the mission's events stay on its namo keys)
        lease_ms: Zenoh lease [ms]
        query_timeout: how long a service call may take [s]
        zenoh_file: a Zenoh JSON5 file under the generated configuration
        open_timeout_ms: the Zenoh opening handshake's bound [ms] (see :class:`RobotLink`)
        claim_timeout: how long to wait for the robot's ``amcl_pose`` publisher [s, wall]
    """

    def __init__(self, connect: str, domain_id: int = 0, namespace: str = "",
                 robot: str = P.DEFAULT_ROBOT, lease_ms: int | None = 1000, query_timeout: float = 5.0,
                 zenoh_file: str | None = None, open_timeout_ms: int | None = None,
                 claim_timeout: float = 30.0):
        R.typestore()  # RuntimeError without rosbags, before any session
        self.robot = robot
        self.domain, self.namespace = R.check_domain(domain_id), R.check_namespace(namespace)
        self.query_timeout = query_timeout
        self._init_cache()
        self.grant = None  # type: ignore[assignment]  # no lease on this wire
        self._holder_token = None
        self._publishers: dict[str, bytes] = {}  # topic -> the GID of the robot's publisher
        self._robot_tokens: set[str] = set()
        self._call_seq = 0
        self._call_lock = threading.Lock()
        self._open_session(connect, lease_ms, open_timeout_ms, zenoh_file)
        try:
            self._declare_ros2()
            self._wait_robot(claim_timeout)
        except BaseException:
            self._close_session()
            raise

    def _declare_ros2(self) -> None:
        s, dom, ns = self.session, self.domain, self.namespace
        self.zid = str(s.info.zid())
        self._entities = 0
        self._token = s.liveliness().declare_token(R.node_token(dom, self.zid, 0, R.NODE_EXECUTIVE, ns))
        self._tokens: list[Any] = []
        pose_publishers = (f"@ros2_lv/{dom}/*/*/*/MP/*/{R.mangle(ns)}/*/{R.mangle(R.qualified(R.POSE, ns))}/"
                           f"{R.dds_type_name(R.POSE_TYPE)}/*/*")
        self._alive_sub = s.liveliness().declare_subscriber(pose_publishers, self._on_robot_token, history=True)
        subs: list[tuple[str, str, Callable[[bytes, int], None], str]] = [
            (R.POSE, R.POSE_TYPE, self._on_ros2_pose, R.QOS_DEFAULT),
            (R.SCAN, R.SCAN_TYPE, self._on_ros2_scan, R.QOS_SENSOR),
            (R.MARKERS, R.MARKERS_TYPE, self._on_ros2_markers, R.QOS_DEFAULT),
            (R.CLOCK, R.CLOCK_TYPE, self._on_ros2_clock, R.QOS_DEFAULT),
        ]
        subs += [(R.status_topic(a), R.STATUS_TYPE, self._on_ros2_status, R.QOS_DEFAULT) for a in P.ACTIONS]
        self._subs = []
        for topic, typ, handler, qos in subs:
            self._entity("MS", topic, typ, qos)
            self._subs.append(s.declare_subscriber(R.topic_key(dom, topic, typ, ns), self._sample(topic, handler)))
        self._cmd_gid = R.gid(self._entity("MP", R.CMD_VEL, R.TWIST_TYPE, R.QOS_DEFAULT))
        self._cmd_pub = s.declare_publisher(R.topic_key(dom, R.CMD_VEL, R.TWIST_TYPE, ns),
                                            congestion_control=zenoh.CongestionControl.DROP)
        self._client_gid = {}
        for action in P.ACTIONS:
            for service, typ in ((R.goal_service(action), R.GOAL_SRVS[action]),
                                 (R.cancel_service(action), R.CANCEL_SRV)):
                self._client_gid[service] = R.gid(self._entity("SC", service, typ, R.QOS_DEFAULT))

    def _entity(self, kind: str, name: str, typ: str, qos: str) -> str:
        self._entities += 1
        token = R.entity_token(self.domain, self.zid, 0, self._entities, kind, R.NODE_EXECUTIVE, name, typ,
                               self.namespace, qos)
        self._tokens.append(self.session.liveliness().declare_token(token))
        return token

    def _wait_robot(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not self.alive and time.monotonic() < deadline:
            time.sleep(0.02)
        if not self.alive:
            raise LinkError(f"no ROS 2 robot: no publisher of {R.qualified(R.POSE, self.namespace)} "
                            f"({R.POSE_TYPE}) in domain {self.domain} after {timeout:.0f} s")

    # ------------------------------------------------------------------ callbacks

    def _on_robot_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._robot_tokens.add(key)
                if not self._lost:
                    self._alive = True
            else:
                self._robot_tokens.discard(key)
                if self._alive and not self._robot_tokens:
                    self._alive, self._lost = False, True  # sticky, as on the namo wire
            self._clock_cv.notify_all()

    def _sample(self, topic: str, handler: Callable[[bytes, int], None]):
        def callback(sample: zenoh.Sample) -> None:
            with self._counting(topic):
                att = sample.attachment
                meta = R.decode_attachment(None if att is None else att.to_bytes())
                with self._lock:
                    first = self._publishers.setdefault(topic, meta.gid)
                if first != meta.gid:
                    self._foreign(topic)
                    return
                handler(sample.payload.to_bytes(), meta.seq)
                self.received[topic] += 1
        return callback

    def _on_ros2_pose(self, data: bytes, seq: int) -> None:
        pose = R.decode_pose(data, seq)
        with self._lock:
            self._admit(R.POSE, pose.seq, pose.stamp)
            self._pose = pose
            self._clock = max(self._clock, pose.stamp)

    def _on_ros2_scan(self, data: bytes, seq: int) -> None:
        scan = R.decode_scan(data, seq)
        with self._lock:
            self._admit(R.SCAN, scan.seq, scan.stamp)
            self._scan = scan

    def _on_ros2_markers(self, data: bytes, seq: int) -> None:
        markers = R.decode_markers(data, seq)
        with self._lock:
            self._admit(R.MARKERS, markers.seq, markers.stamp)
            self._markers.append(markers)

    def _on_ros2_clock(self, data: bytes, seq: int) -> None:
        stamp = R.decode_clock(data)
        with self._clock_cv:
            self._clock = max(self._clock, stamp)
            self._clock_cv.notify_all()

    def _on_ros2_status(self, data: bytes, seq: int) -> None:
        status = R.decode_status(data)
        with self._lock:
            self._keep_status(status)

    # --------------------------------------------------------------------- reading

    def drop_report(self) -> dict[str, int]:
        """As :meth:`RobotLink.drop_report`, by ROS 2 topic; ``lost``: the gaps in the
        attachment's sequence numbers."""
        with self._lock:
            out = {f"{name}:{reason}": n for (name, reason), n in self.dropped.items()}
            for name in STREAMS:
                stream = self._streams.get(name)
                if stream is not None and stream.lost:
                    out[f"{name}:lost"] = stream.lost
            return out

    # -------------------------------------------------------------------- commands

    def cmd_vel(self, v: float, w: float) -> None:
        """Publish a Twist on ``cmd_vel`` (:class:`LinkError` once the session is closed)."""
        self._cmd_seq += 1
        att = R.Attachment(self._cmd_seq, time.time_ns(), self._cmd_gid).to_bytes()
        try:
            self._cmd_pub.put(R.encode_twist(float(v), float(w)), attachment=att)
        except zenoh.ZError as exc:
            raise LinkError(f"cmd_vel: {exc}") from None

    def _call(self, service: str, srv_type: str, request: bytes) -> bytes:
        """One service call (rmw_zenoh: a get on the service's key, target ALL_COMPLETE, with
        the client's attachment); the reply must echo its sequence number and GID."""
        with self._call_lock:
            self._call_seq += 1
            seq = self._call_seq
        gid = self._client_gid[service]
        key = R.topic_key(self.domain, service, srv_type, self.namespace)
        deadline = time.monotonic() + self.query_timeout
        try:
            replies = self.session.get(key, payload=request,
                                       attachment=R.Attachment(seq, time.time_ns(), gid).to_bytes(),
                                       target=zenoh.QueryTarget.ALL_COMPLETE, timeout=self.query_timeout)
        except zenoh.ZError as exc:
            raise LinkError(f"{service}: call failed: {exc}") from None
        while time.monotonic() < deadline:
            try:
                reply = replies.try_recv()
            except zenoh.ZError:  # every reply has come
                break
            if reply is None:
                if self.lost:
                    raise LinkError(f"{service}: the robot is gone")
                time.sleep(0.001)
                continue
            if reply.ok is None:
                continue
            try:
                att = reply.ok.attachment
                meta = R.decode_attachment(None if att is None else att.to_bytes())
            except P.DecodeError as exc:
                self.dropped[(service, exc.kind)] += 1
                continue
            if meta.seq != seq or meta.gid != gid:
                self.dropped[(service, "foreign")] += 1  # an answer to another request
                continue
            return reply.ok.payload.to_bytes()
        raise LinkError(f"{service}: no reply (is the robot's {srv_type} server there?)")

    def send_goal(self, action: str, payload: bytes) -> GoalHandle:
        """Call ``load`` or ``unload`` with a request in CDR."""
        data = self._call(R.goal_service(action), R.GOAL_SRVS[action], payload)
        try:
            reply = R.decode_goal_response(action, data)
        except P.DecodeError as exc:
            self.dropped[(R.goal_service(action), exc.kind)] += 1
            raise LinkError(f"{action}: bad response: {exc.reason}") from None
        return GoalHandle(action, reply["goal_id"], reply["accepted"], reply["reason"])

    def load(self, marker_id: int) -> GoalHandle:
        """Start a load attempt on the MO carrying ``marker_id``."""
        return self.send_goal("load", R.encode_load_request(marker_id))

    def unload(self, x: float, y: float, theta: float | None = None) -> GoalHandle:
        """Start putting the carried MO down at (x, y) [m] in the map frame."""
        return self.send_goal("unload", R.encode_unload_request(x, y, theta))

    def cancel(self, handle: GoalHandle) -> None:
        """Cancel a running goal (no error when it already finished)."""
        if handle.goal_id is None:
            return
        try:
            self._call(R.cancel_service(handle.action), R.CANCEL_SRV, R.encode_cancel_request(handle.goal_id))
        except LinkError as exc:
            log.warning("cancel of %s failed: %s", handle.goal_id, exc)

    def step(self, dt: float) -> float:
        raise LinkError("the ros2 wire has no lockstep clock (sim/step is the namo wire's)")

    def reset(self, scenario: str, seed: int) -> dict:
        raise LinkError("the ros2 wire cannot reset the robot (sim/reset is the namo wire's)")

    def close(self, timeout: float | None = None) -> None:
        """Stop the robot, withdraw the entities' tokens, then as :meth:`RobotLink.close`."""
        try:
            self.stop()
        except LinkError as exc:
            log.debug("stop on close: %s", exc)
        for token in reversed(self._tokens):
            try:
                token.undeclare()
            except zenoh.ZError as exc:
                log.debug("entity token: %s", exc)
        self._tokens = []
        super().close(timeout)
