"""``namo-sim --wire ros2``: the same robot, served as a ROS 2 robot on rmw_zenoh's wire.

A ROS 2 node ``namo_sim`` (its liveliness tokens under ``@ros2_lv/``) publishes ``scan``
(sensor_msgs/LaserScan), ``amcl_pose`` (geometry_msgs/PoseWithCovarianceStamped), ``markers``
(namo_interfaces/MarkerDetections), ``load/status`` and ``unload/status``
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
from typing import Any, Callable

import zenoh

from namo_bt.transport import protocol as P
from namo_bt.transport import ros2 as R
from sim.server import QUERY_TIMEOUT, SENSING_SEQ, Request, Server, _attachment, _payload

log = logging.getLogger("namo-sim")


class Ros2Server(Server):
    """``namo-sim --wire ros2``: :class:`sim.server.Server` with rmw_zenoh's keys and payloads.

    Args:
        args: the parsed command line (:func:`sim.server.parse_args`)
    """

    def __init__(self, args):
        self.domain, self.namespace = args.domain_id, R.check_namespace(args.namespace)
        R.typestore()  # RuntimeError without rosbags: said before PyBullet loads
        self._ros2_cmd_seq = 0
        super().__init__(args)
        self.handlers.update({"ros2_cmd": self._on_ros2_cmd, "ros2_goal": self._on_ros2_goal,
                              "ros2_cancel": self._on_ros2_cancel})

    def _declare(self) -> None:
        s = self.session
        self.zid = str(s.info.zid())
        self._entities = 0
        self.tokens = [s.liveliness().declare_token(
            R.node_token(self.domain, self.zid, 0, R.NODE_ROBOT, self.namespace))]
        # namo stream name -> (ROS 2 name, type, encoder of the namo payload, QoS)
        self.routes: dict[str, tuple[str, str, Callable[[bytes], bytes], str]] = {
            P.POSE: (R.POSE, R.POSE_TYPE, lambda d: R.encode_pose(P.decode_pose(d)), R.QOS_DEFAULT),
            P.SCAN: (R.SCAN, R.SCAN_TYPE, lambda d: R.encode_scan(P.decode_scan(d)), R.QOS_SENSOR),
            P.MARKERS: (R.MARKERS, R.MARKERS_TYPE, lambda d: R.encode_markers(P.decode_markers(d)),
                        R.QOS_DEFAULT),
            P.SIM_CLOCK: (R.CLOCK, R.CLOCK_TYPE, lambda d: R.encode_clock(float(P.decode_json(d)["stamp"])),
                          R.QOS_DEFAULT),
        }
        for action in P.ACTIONS:
            self.routes[f"actions/{action}/status"] = (
                R.status_topic(action), R.STATUS_TYPE, lambda d: R.encode_status(P.decode_status(d)),
                R.QOS_DEFAULT)
        self.ros2_pubs: dict[str, tuple[Any, bytes, list[int]]] = {}
        for name, (topic, typ, _, qos) in self.routes.items():
            token = self._entity("MP", topic, typ, qos)
            cc = zenoh.CongestionControl.BLOCK if name.startswith("actions/") else zenoh.CongestionControl.DROP
            pub = s.declare_publisher(R.topic_key(self.domain, topic, typ, self.namespace), congestion_control=cc)
            self.ros2_pubs[name] = (pub, R.gid(token), [0])
        self._entity("MS", R.CMD_VEL, R.TWIST_TYPE, R.QOS_DEFAULT)
        self.subs = [s.declare_subscriber(R.topic_key(self.domain, R.CMD_VEL, R.TWIST_TYPE, self.namespace),
                                          self._on_ros2_twist)]
        self.queryables = [s.declare_queryable(P.key(P.SIM_MISSION, self.robot), self._query_cb("mission", None))]
        for action in P.ACTIONS:
            for service, typ, kind in ((R.goal_service(action), R.GOAL_SRVS[action], "ros2_goal"),
                                       (R.cancel_service(action), R.CANCEL_SRV, "ros2_cancel")):
                self._entity("SS", service, typ, R.QOS_DEFAULT)
                self.queryables.append(s.declare_queryable(
                    R.topic_key(self.domain, service, typ, self.namespace), self._service_cb(kind, action),
                    complete=True))
        self.token = self.tokens[0]

    def _entity(self, kind: str, name: str, typ: str, qos: str) -> str:
        """Declare one entity's liveliness token; returns its key (its GID is hashed from it)."""
        self._entities += 1
        token = R.entity_token(self.domain, self.zid, 0, self._entities, kind, R.NODE_ROBOT, name, typ,
                               self.namespace, qos)
        self.tokens.append(self.session.liveliness().declare_token(token))
        return token

    # ------------------------------------------------------------ zenoh side

    def _emit(self, name: str, data: bytes) -> None:
        """Sensing, clock and goal statuses in CDR on their ROS 2 topics; the rest (ground truth,
        diagnostics) on the namo keys."""
        route = self.routes.get(name) if self.session is not None else None
        if route is None:
            super()._emit(name, data)
            return
        pub, gid, count = self.ros2_pubs[name]
        try:
            cdr = route[2](data)
        except P.DecodeError as exc:  # the simulator's own payload: a bug, said, never raised
            log.error("cannot put %s in CDR: %s", name, exc.reason)
            return
        seq_name = SENSING_SEQ.get(name)
        seq = self.sim.seqs[seq_name] - 1 if seq_name else -1

        def put(d: bytes) -> None:
            # rmw_zenoh numbers a publisher's samples from 1; a duplicate keeps its number
            count[0] = seq + 1 if seq >= 0 else count[0] + 1
            pub.put(d, attachment=R.Attachment(count[0], time.time_ns(), gid).to_bytes())

        self.delivery.send(name, cdr, seq, put)

    def _on_ros2_twist(self, sample: Any) -> None:
        self.q.put(Request("ros2_cmd", None, _payload(sample), _attachment(sample)))

    def _service_cb(self, kind: str, action: str) -> Callable[[Any], None]:
        def cb(query: Any) -> None:
            req = Request(kind, action, _payload(query), _attachment(query))
            try:
                att = R.decode_attachment(req.mac)
            except P.DecodeError as exc:  # rmw_zenoh's clients always attach: not one of them
                self.sim.counters.queries["malformed"] += 1
                log.warning("%s request dropped: %s", kind, exc.reason)
                return
            self.q.put(req)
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
        counts = self.sim.counters.cmd_vel
        try:
            R.decode_attachment(req.mac)
            v, w = R.decode_twist(req.payload or b"")
        except P.DecodeError as exc:
            counts[exc.kind] += 1
            return
        self._ros2_cmd_seq += 1
        self.sim.on_cmd_vel(P.encode_cmd_vel(P.CmdVel(self._ros2_cmd_seq, v, w)))

    def _on_ros2_goal(self, req: Request) -> None:
        action = req.arg
        try:
            goal = R.goal_request_to_namo(action, req.payload or b"")
            reply = P.decode_goal_reply(self.sim.goal(action, goal))
        except P.DecodeError as exc:
            self.sim.counters.queries["malformed"] += 1
            reply = {"accepted": False, "goal_id": None, "reason": f"bad request: {exc.reason}"}
        except Exception as exc:  # answered in CDR: a ROS 2 client cannot read the namo error reply
            self.sim.counters.queries["errors"] += 1
            log.error("%s request failed", action, exc_info=True)
            reply = {"accepted": False, "goal_id": None, "reason": f"internal error: {exc}"}
        req.reply = R.encode_goal_response(action, reply)

    def _on_ros2_cancel(self, req: Request) -> None:
        try:
            cancel = R.cancel_request_to_namo(req.payload or b"")
            reply = P.decode_goal_reply(self.sim.cancel(req.arg, cancel))
        except P.DecodeError as exc:
            self.sim.counters.queries["malformed"] += 1
            reply = {"accepted": False, "reason": f"bad request: {exc.reason}"}
        except Exception as exc:  # answered in CDR, as a goal is
            self.sim.counters.queries["errors"] += 1
            log.error("%s cancel failed", req.arg, exc_info=True)
            reply = {"accepted": False, "reason": f"internal error: {exc}"}
        req.reply = R.encode_cancel_response(reply)

    def close(self) -> None:
        for pub, _, _ in getattr(self, "ros2_pubs", {}).values():
            try:
                pub.undeclare()
            except zenoh.ZError as exc:
                log.warning("undeclare at shutdown: %s", exc)
        for token in getattr(self, "tokens", [])[1:]:
            try:
                token.undeclare()
            except zenoh.ZError as exc:
                log.warning("undeclare at shutdown: %s", exc)
        super().close()
