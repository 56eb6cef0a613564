"""The ROS 2 wire of the robot process (``namo-sim --wire ros2``): the same robot, served as a
ROS 2 robot on rmw_zenoh's wire.

A ROS 2 node ``namo_sim`` (its liveliness tokens under ``@ros2_lv/``) publishes ``scan``
(sensor_msgs/LaserScan), ``amcl_pose`` (geometry_msgs/PoseWithCovarianceStamped), ``markers``
(namo_interfaces/MarkerDetections), with ``--images`` ``camera/image/compressed``
(sensor_msgs/CompressedImage, JPEG), ``load/status`` and ``unload/status``
(namo_interfaces/GoalStatus) and ``/clock`` (rosgraph_msgs/Clock, for ``use_sim_time`` peers);
it subscribes ``cmd_vel`` (geometry_msgs/Twist) and serves ``load``, ``unload``
(namo_interfaces/Load, Unload) and ``load/cancel``, ``unload/cancel``
(namo_interfaces/CancelGoal). Names are under ``--namespace``, keys under ``--domain-id``.

What stays on the namo wire: ground truth (``truth/**``), ``diagnostics`` and ``sim/mission``,
for evaluation only, as a real robot has none of them. The realtime clock only: lockstep
stepping (``sim/step``) is the namo wire's. ROS 2 has no command authority: every ``cmd_vel``
and goal is taken, the latest command wins (the base's watchdog still stops the robot when
commands stop).
"""


from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any, Callable

import zenoh

from namo_bt.transport import protocol as P
from namo_bt.transport import ros2 as R
from .namo_wire import NamoWire
from .server import SENSING_SEQ, Request, attachment_of, payload_of

if TYPE_CHECKING:
    from .server import Server

log = logging.getLogger("namo-sim")

QUERY_TIMEOUT = 120.0  # [s wall] a ros2 service call waits at most this long for the main loop


class Ros2Wire:
    """The ROS 2 wire's side of a :class:`sim.server.Server`; what stays on the namo keys (the
    truth, ``diagnostics``, ``sim/mission``) goes through a :class:`~sim.namo_wire.NamoWire` of
    its own that serves only the mission.

    Args:
        server: the server it serves
        domain: ROS_DOMAIN_ID
        namespace: the robot's ROS namespace
    """

    def __init__(self, server: Server, domain: int, namespace: str):
        self.server = server
        self.domain, self.namespace = domain, R.check_namespace(namespace)
        self.namo = NamoWire(server, serves=("mission",), alive=False)
        self._cmd_seq = 0
        self._entities = 0
        self.tokens: list[Any] = []
        self.decls: list[Any] = []
        # namo stream name -> (ROS 2 name, type, CDR encoder of the message, QoS)
        self.routes: dict[str, tuple[str, str, Callable[[Any], bytes], str]] = {
            P.POSE: (R.POSE, R.POSE_TYPE, R.encode_pose, R.QOS_DEFAULT),
            P.SCAN: (R.SCAN, R.SCAN_TYPE, R.encode_scan, R.QOS_SENSOR),
            P.MARKERS: (R.MARKERS, R.MARKERS_TYPE, R.encode_markers, R.QOS_DEFAULT),
            P.SIM_CLOCK: (R.CLOCK, R.CLOCK_TYPE, lambda m: R.encode_clock(float(m["stamp"])), R.QOS_DEFAULT),
        }
        if getattr(server.args, "images", False):  # the topic only where it will carry images
            self.routes[P.IMAGE] = (R.IMAGE, R.IMAGE_TYPE, R.encode_image, R.QOS_SENSOR)
        for action in P.ACTIONS:
            self.routes[f"actions/{action}/status"] = (R.status_topic(action), R.STATUS_TYPE, R.encode_status,
                                                       R.QOS_DEFAULT)
        self.pubs: dict[str, tuple[Any, bytes, list[int]]] = {}
        self.handlers: dict[str, Callable[[Request], None]] = {
            **self.namo.handlers, "ros2_cmd": self._on_ros2_cmd, "ros2_goal": self._on_ros2_goal,
            "ros2_cancel": self._on_ros2_cancel}

    def diagnostics(self) -> dict:
        """The namo wire's blocks of ``diagnostics`` (its authority is nobody's here)."""
        return self.namo.diagnostics()

    def declare(self) -> None:
        """The node and its entities' liveliness tokens, the topics and the services."""
        s = self.server.session
        self.zid = str(s.info.zid())
        self.tokens.append(s.liveliness().declare_token(
            R.node_token(self.domain, self.zid, 0, R.NODE_ROBOT, self.namespace)))
        for name, (topic, typ, _, qos) in self.routes.items():
            token = self._entity("MP", topic, typ, qos)
            cc = zenoh.CongestionControl.BLOCK if name.startswith("actions/") else zenoh.CongestionControl.DROP
            pub = s.declare_publisher(R.topic_key(self.domain, topic, typ, self.namespace), congestion_control=cc)
            self.pubs[name] = (pub, R.gid(token), [0])
        self._entity("MS", R.CMD_VEL, R.TWIST_TYPE, R.QOS_DEFAULT)
        self.decls.append(s.declare_subscriber(R.topic_key(self.domain, R.CMD_VEL, R.TWIST_TYPE, self.namespace),
                                               self._on_ros2_twist))
        self.namo.declare()
        for action in P.ACTIONS:
            for service, typ, kind in ((R.goal_service(action), R.GOAL_SRVS[action], "ros2_goal"),
                                       (R.cancel_service(action), R.CANCEL_SRV, "ros2_cancel")):
                self._entity("SS", service, typ, R.QOS_DEFAULT)
                self.decls.append(s.declare_queryable(
                    R.topic_key(self.domain, service, typ, self.namespace), self._service_cb(kind, action),
                    complete=True))

    def _entity(self, kind: str, name: str, typ: str, qos: str) -> str:
        """Declare one entity's liveliness token; returns its key (its GID is hashed from it)."""
        self._entities += 1
        token = R.entity_token(self.domain, self.zid, 0, self._entities, kind, R.NODE_ROBOT, name, typ,
                               self.namespace, qos)
        self.tokens.append(self.server.session.liveliness().declare_token(token))
        return token

    # ------------------------------------------------------------ zenoh side

    def publication(self, name: str, msg: Any) -> tuple[bytes, Callable[[bytes], None]] | None:
        """Sensing, clock and goal statuses in CDR on their ROS 2 topics; the rest (ground
        truth, diagnostics) on the namo keys."""
        route = self.routes.get(name)
        if route is None:
            return self.namo.publication(name, msg)
        pub, gid, count = self.pubs[name]
        try:
            cdr = route[2](msg)
        except (P.DecodeError, ValueError, KeyError) as exc:  # the simulator's own message: a bug, said
            log.error("cannot put %s in CDR: %s", name, exc)
            return None
        seq_name = SENSING_SEQ.get(name)
        seq = self.server.sim.seqs[seq_name] - 1 if seq_name else -1

        def put(d: bytes) -> None:
            # rmw_zenoh numbers a publisher's samples from 1; a duplicate keeps its number
            count[0] = seq + 1 if seq >= 0 else count[0] + 1
            pub.put(d, attachment=R.Attachment(count[0], time.time_ns(), gid).to_bytes())
        return cdr, put

    def _on_ros2_twist(self, sample: Any) -> None:
        self.server.q.put(Request("ros2_cmd", None, payload_of(sample), attachment_of(sample)))

    def _service_cb(self, kind: str, action: str) -> Callable[[Any], None]:
        def cb(query: Any) -> None:
            req = Request(kind, action, payload_of(query), attachment_of(query))
            try:
                att = R.decode_attachment(req.mac)
            except P.DecodeError as exc:  # rmw_zenoh's clients always attach: not one of them
                self.server.sim.counters.queries["malformed"] += 1
                log.warning("%s request dropped: %s", kind, exc.reason)
                return
            self.server.q.put(req)
            if not req.done.wait(QUERY_TIMEOUT):
                log.warning("%s: the simulator did not answer", kind)
                return
            # the reply echoes the request's sequence number and client GID, with our time
            reply_att = R.Attachment(att.seq, time.time_ns(), att.gid).to_bytes()
            try:
                query.reply(query.key_expr, req.reply, attachment=reply_att)
            except zenoh.ZError as exc:
                log.warning("reply on %s not sent: %s", query.key_expr, exc)
        return cb

    # ------------------------------------------------------------- main loop

    def _on_ros2_cmd(self, req: Request) -> None:
        """A Twist: the base takes it as the newest command (ROS 2 has no leases)."""
        counts = self.server.sim.counters.cmd_vel
        try:
            R.decode_attachment(req.mac)
            v, w = R.decode_twist(req.payload or b"")
        except P.DecodeError as exc:
            counts[exc.kind] += 1
            return
        self._cmd_seq += 1
        self.server.sim.on_cmd_vel(P.encode_cmd_vel(P.CmdVel(self._cmd_seq, v, w)))

    def _on_ros2_goal(self, req: Request) -> None:
        action = req.arg
        try:
            goal = R.goal_request_to_namo(action, req.payload or b"")
            reply = P.decode_goal_reply(self.server.sim.goal(action, goal))
        except P.DecodeError as exc:
            self.server.sim.counters.queries["malformed"] += 1
            reply = {"accepted": False, "goal_id": None, "reason": f"bad request: {exc.reason}"}
        except Exception as exc:  # answered in CDR: a ROS 2 client cannot read the namo error reply
            self.server.sim.counters.queries["errors"] += 1
            log.error("%s request failed", action, exc_info=True)
            reply = {"accepted": False, "goal_id": None, "reason": f"internal error: {exc}"}
        req.reply = R.encode_goal_response(action, reply)

    def _on_ros2_cancel(self, req: Request) -> None:
        try:
            cancel = R.cancel_request_to_namo(req.payload or b"")
            reply = P.decode_goal_reply(self.server.sim.cancel(req.arg, cancel))
        except P.DecodeError as exc:
            self.server.sim.counters.queries["malformed"] += 1
            reply = {"accepted": False, "reason": f"bad request: {exc.reason}"}
        except Exception as exc:  # answered in CDR, as a goal is
            self.server.sim.counters.queries["errors"] += 1
            log.error("%s cancel failed", req.arg, exc_info=True)
            reply = {"accepted": False, "reason": f"internal error: {exc}"}
        req.reply = R.encode_cancel_response(reply)

    def tick(self) -> None:
        """Once a loop of the server: the namo part's leases (it serves no claims here)."""
        self.namo.tick()

    def close(self) -> None:
        """Withdraw the topics, services, entities and node, then the namo part."""
        for obj in [*(p for p, _, _ in self.pubs.values()), *self.decls, *reversed(self.tokens)]:
            try:
                obj.undeclare()
            except zenoh.ZError as exc:
                log.warning("undeclare at shutdown: %s", exc)
        self.pubs, self.decls, self.tokens = {}, [], []
        self.namo.close()
