"""The ``ros2`` wire: rmw_zenoh's conventions, so the executive and ``namo-sim`` speak to ROS 2.

rmw_zenoh (ROS 2 Jazzy and later, ``docs/design.md`` of ros2/rmw_zenoh) maps every topic and
service onto one Zenoh key expression, ``<domain_id>/<fully qualified name without its leading
/>/<DDS type name>/<RIHS01 type hash>``, puts the message in CDR (little-endian, with its 4-byte
encapsulation header) and attaches to every sample 33 bytes: int64 LE sequence number, int64 LE
source timestamp [ns since the UNIX epoch], one byte 16, and the 16-byte GID of the publisher
(or client). Every node and entity declares a liveliness token under ``@ros2_lv/`` that ROS 2's
graph tools (``ros2 node list``, ``ros2 topic list``) read.

This module holds those conventions and the codecs between the ROS 2 messages and the namo
wire's dataclasses (:mod:`namo_bt.transport.protocol`), for both the executive (:mod:`namo_bt.transport.ros2_link`)
and the robot process (:mod:`sim.ros2_wire`). Messages are serialised with ``rosbags`` (the
``ros2`` extra: pure Python, no ROS install); the standard types come from its Jazzy type store,
the project's own (markers, load, unload, goal status) from the ``.msg`` / ``.srv`` files of
``namo_bt/interfaces/namo_interfaces`` (``docs/protocol.md``). No zenoh import here.

Every decoder raises :class:`namo_bt.transport.protocol.DecodeError` for a payload it cannot take; a
receiver drops it and counts it, as on the namo wire.
"""

from __future__ import annotations

import hashlib
import math
import struct
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from namo_bt.transport import protocol as P

ROS2_EXTRA = "the ros2 wire needs rosbags: pip install 'namo-bt[ros2]'"
INTERFACES = Path(__file__).resolve().parents[1] / "interfaces"  # namo_bt/interfaces
PACKAGE = "namo_interfaces"

# ROS 2 types of each stream
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
POSE_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"
TWIST_TYPE = "geometry_msgs/msg/Twist"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
MARKERS_TYPE = f"{PACKAGE}/msg/MarkerDetections"
IMAGE_TYPE = "sensor_msgs/msg/CompressedImage"
STATUS_TYPE = f"{PACKAGE}/msg/GoalStatus"
LOAD_SRV = f"{PACKAGE}/srv/Load"
UNLOAD_SRV = f"{PACKAGE}/srv/Unload"
CANCEL_SRV = f"{PACKAGE}/srv/CancelGoal"
GOAL_SRVS = {"load": LOAD_SRV, "unload": UNLOAD_SRV}

# topic and service names, relative (resolved under --namespace) except /clock, which ROS 2
# nodes with use_sim_time read at the root
SCAN = "scan"
POSE = "amcl_pose"
CMD_VEL = "cmd_vel"
CLOCK = "/clock"
MARKERS = "markers"
IMAGE = "camera/image/compressed"  # image_transport's name of a compressed image topic
NODE_EXECUTIVE = "namo_mission"
NODE_ROBOT = "namo_sim"


def goal_service(action: str) -> str:
    """``load`` or ``unload``: the service that starts a goal."""
    _check_action(action)
    return action


def cancel_service(action: str) -> str:
    """``load/cancel`` or ``unload/cancel``."""
    _check_action(action)
    return f"{action}/cancel"


def status_topic(action: str) -> str:
    """``load/status`` or ``unload/status``: :data:`STATUS_TYPE` at every change of a goal."""
    _check_action(action)
    return f"{action}/status"


def _check_action(action: str) -> None:
    if action not in P.ACTIONS:
        raise ValueError(f"unknown action {action!r}; known: {P.ACTIONS}")


GOAL_STATES = ("running", "succeeded", "failed", "canceled")  # GoalStatus.state 0..3

# rmw_zenoh's QoS chunk of a liveliness token (qos_to_keyexpr: fields equal to its default
# are left empty): reliable, volatile, keep last 10; and the sensor-data profile (best effort,
# keep last 5) a ROS 2 lidar driver publishes with
QOS_DEFAULT = "::,10:,:,:,,"
QOS_SENSOR = "2::,5:,:,:,,"

# ------------------------------------------------------------------------ names


def check_domain(domain_id: int) -> int:
    """A ROS domain id: 0..232 (ROS 2's range), else ValueError."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValueError(f"bad ROS domain id {domain_id!r}: use 0..232")
    return domain_id


def check_namespace(namespace: str) -> str:
    """A ROS namespace as given (``""``, ``robot1``, ``/robot1``, ``/a/b``) in its absolute
    form (``""`` for none), else ValueError."""
    ns = namespace.strip("/")
    for part in ns.split("/") if ns else []:
        if not part or not (part[0].isalpha() or part[0] == "_") or \
                any(not (c.isalnum() or c == "_") for c in part):
            raise ValueError(f"bad ROS namespace {namespace!r}: use /name/name of letters, digits, '_'")
    return f"/{ns}" if ns else ""


def qualified(name: str, namespace: str = "") -> str:
    """The fully qualified name: ``/clock`` stays, ``scan`` under ``/robot1`` is ``/robot1/scan``."""
    if name.startswith("/"):
        return name
    return f"{check_namespace(namespace)}/{name}"


def dds_type_name(ros_type: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_`` (how DDS and
    rmw_zenoh name a type in CDR)."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def topic_key(domain_id: int, name: str, ros_type: str, namespace: str = "",
              type_hash: str | None = None) -> str:
    """The key expression of a topic or service, e.g.
    ``0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45...``."""
    fq = qualified(name, namespace).strip("/")
    return f"{check_domain(domain_id)}/{fq}/{dds_type_name(ros_type)}/{type_hash or rihs01(ros_type)}"


def mangle(name: str) -> str:
    """A name in a liveliness token: every ``/`` written ``%``, and ``%`` for none."""
    return name.replace("/", "%") if name else "%"


ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")  # node, publisher, subscription, service, client


def node_token(domain_id: int, session_id: str, node_id: int, node_name: str,
               namespace: str = "", enclave: str = "") -> str:
    """``@ros2_lv/<domain>/<session>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>``."""
    return (f"@ros2_lv/{check_domain(domain_id)}/{session_id}/{node_id}/{node_id}/NN/"
            f"{mangle(enclave)}/{mangle(check_namespace(namespace))}/{node_name}")


def entity_token(domain_id: int, session_id: str, node_id: int, entity_id: int, kind: str,
                 node_name: str, name: str, ros_type: str, namespace: str = "",
                 qos: str = QOS_DEFAULT, enclave: str = "", type_hash: str | None = None) -> str:
    """The token of a publisher (MP), subscription (MS), service server (SS) or client (SC):
    the node's chunks, then the mangled qualified name, the DDS type, its hash and the QoS."""
    if kind not in ENTITY_KINDS[1:]:
        raise ValueError(f"bad entity kind {kind!r}; known: {ENTITY_KINDS[1:]}")
    return (f"@ros2_lv/{check_domain(domain_id)}/{session_id}/{node_id}/{entity_id}/{kind}/"
            f"{mangle(enclave)}/{mangle(check_namespace(namespace))}/{node_name}/"
            f"{mangle(qualified(name, namespace))}/{dds_type_name(ros_type)}/"
            f"{type_hash or rihs01(ros_type)}/{qos}")


def token_session(token: str) -> str:
    """The Zenoh session id a node's or entity's liveliness token names (its third chunk)."""
    parts = token.split("/")
    return parts[2] if len(parts) > 2 else ""


def gid(token: str) -> bytes:
    """An entity's 16-byte GID, derived from its liveliness token as rmw_zenoh does (it uses
    XXH3-128; any stable 16-byte hash of the token serves: a GID only has to be unique)."""
    return hashlib.blake2b(token.encode(), digest_size=16).digest()


# ------------------------------------------------------------------- attachment

ATTACHMENT = struct.Struct("<qqB16s")
assert ATTACHMENT.size == 33
GID_BYTES = 16


@dataclass(frozen=True)
class Attachment:
    """rmw_zenoh's attachment of a sample, query or reply.

    Args:
        seq: the publisher's (client's) sequence number
        stamp_ns: source timestamp [ns since the UNIX epoch]
        gid: the publisher's (client's) 16-byte GID
    """

    seq: int
    stamp_ns: int
    gid: bytes

    def to_bytes(self) -> bytes:
        if len(self.gid) != GID_BYTES:
            raise ValueError(f"a GID has {GID_BYTES} bytes, not {len(self.gid)}")
        return ATTACHMENT.pack(self.seq, self.stamp_ns, GID_BYTES, self.gid)


def decode_attachment(data: bytes | None) -> Attachment:
    """The 33-byte attachment; DecodeError for none or any other layout (rmw_zenoh drops
    samples without one too)."""
    if data is None:
        raise P.DecodeError("no attachment (rmw_zenoh attaches seq, timestamp and GID)")
    if len(data) != ATTACHMENT.size:
        raise P.DecodeError(f"attachment of {len(data)} bytes, not {ATTACHMENT.size}")
    seq, stamp_ns, n, g = ATTACHMENT.unpack(data)
    if n != GID_BYTES:
        raise P.DecodeError(f"attachment GID length {n}, not {GID_BYTES}")
    if seq < 0:
        raise P.DecodeError(f"attachment sequence number {seq} < 0")
    return Attachment(seq, stamp_ns, g)


# --------------------------------------------------------------------- type store


def _normalise(typedefs: dict) -> dict:
    """rosbags names a service's parts ``pkg/srv/msg/Name_Request``; ROS 2 (and the type
    hash) ``pkg/srv/Name_Request``."""
    def name(n: str) -> str:
        return n.replace("/srv/msg/", "/srv/")

    def field(desc):
        kind, val = desc
        if kind.name == "NAME":
            return kind, name(val)
        if kind.name in ("ARRAY", "SEQUENCE"):
            return kind, (field(val[0]), val[1])
        return desc

    return {name(k): (consts, [(n, field(d)) for n, d in fields]) for k, (consts, fields) in typedefs.items()}


def _service_types(srv: str, text: str) -> dict:
    """The four types of a service as REP-2016 describes it: ``_Request``, ``_Response``,
    ``_Event`` (info, request[<=1], response[<=1]) and the service itself (request_message,
    response_message, event_message): its RIHS01 hash is that of the last."""
    from rosbags.typesys import get_types_from_msg

    request, response = text.split("\n---\n", 1) if "\n---\n" in text else (text, "")
    types: dict = {}
    types.update(get_types_from_msg(request, f"{srv}_Request"))
    types.update(get_types_from_msg(response, f"{srv}_Response"))
    types.update(get_types_from_msg(
        f"service_msgs/msg/ServiceEventInfo info\n{srv}_Request[<=1] request\n{srv}_Response[<=1] response",
        f"{srv}_Event"))
    types.update(get_types_from_msg(
        f"{srv}_Request request_message\n{srv}_Response response_message\n{srv}_Event event_message", srv))
    return _normalise(types)


@lru_cache(maxsize=None)
def typestore(interfaces: Path = INTERFACES):
    """rosbags' Jazzy type store with the project's interface package (and
    ``example_interfaces/srv/AddTwoInts``, the design document's example service) registered.

    A ``.msg`` ``char`` is a ``uint8`` in ROS 2's IDL, so in its type hash too (rosbags keeps
    it ``char``: the hash of every service, whose event carries ``char[16] client_gid``, would
    differ from rosidl's); it is written ``uint8`` here, the same one byte in CDR."""
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        from rosbags.typesys.store import Nodetype
    except ImportError:
        raise RuntimeError(ROS2_EXTRA) from None
    store = get_typestore(Stores.ROS2_JAZZY)
    char_free = {}
    for typ, (consts, fields) in store.fielddefs.items():
        if any("('char'" in repr(d) for _, d in fields):
            char_free[typ] = (consts, [(n, _uint8_for_char(d, Nodetype)) for n, d in fields])
    store.fielddefs.update(char_free)
    types: dict = {}
    for path in sorted((interfaces / PACKAGE / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), f"{PACKAGE}/msg/{path.stem}"))
    for path in sorted((interfaces / PACKAGE / "srv").glob("*.srv")):
        types.update(_service_types(f"{PACKAGE}/srv/{path.stem}", path.read_text(encoding="utf-8")))
    types.update(_service_types("example_interfaces/srv/AddTwoInts", "int64 a\nint64 b\n---\nint64 sum"))
    store.register(types)
    return store


def _uint8_for_char(desc, Nodetype):
    kind, val = desc
    if kind == Nodetype.BASE and val[0] == "char":
        return kind, ("uint8", 0)
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return kind, (_uint8_for_char(val[0], Nodetype), val[1])
    return desc


@lru_cache(maxsize=None)
def rihs01(ros_type: str) -> str:
    """The REP-2016 type hash, ``RIHS01_<64 hex digits>``, of a message or service type."""
    return typestore().hash_rihs01(ros_type)


def serialise(ros_type: str, msg: Any) -> bytes:
    """CDR (little-endian, with its encapsulation header) of a rosbags message."""
    return bytes(typestore().serialize_cdr(msg, ros_type))


def deserialise(ros_type: str, data: bytes, max_bytes: int = P.MAX_MESSAGE_BYTES) -> Any:
    """A rosbags message from CDR; DecodeError for an oversized, truncated or malformed one."""
    if len(data) > max_bytes:
        raise P.DecodeError(f"{ros_type} of {len(data)} bytes exceeds {max_bytes}", "oversized")
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise P.DecodeError(f"{ros_type}: no CDR encapsulation header")
    try:
        return typestore().deserialize_cdr(data, ros_type)
    except Exception as exc:  # noqa: BLE001 - rosbags raises struct, index, value, unicode errors alike
        raise P.DecodeError(f"{ros_type}: bad CDR: {type(exc).__name__}: {exc}") from None


def message(ros_type: str, **fields: Any) -> Any:
    """A rosbags message of ``ros_type`` (its class from the type store)."""
    return typestore().types[ros_type](**fields)


# ------------------------------------------------------------------------ codecs


def to_time(stamp: float):
    """builtin_interfaces/Time of ``stamp`` [s]."""
    sec = math.floor(stamp)
    nanosec = int(round((stamp - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return message("builtin_interfaces/msg/Time", sec=int(sec), nanosec=nanosec)


def from_time(t: Any, name: str = "stamp") -> float:
    if not 0 <= t.nanosec < 1_000_000_000:
        raise P.DecodeError(f"{name}.nanosec {t.nanosec} out of range")
    return t.sec + t.nanosec * 1e-9


def _header(stamp: float, frame_id: str):
    return message("std_msgs/msg/Header", stamp=to_time(stamp), frame_id=frame_id)


def _finite(value: float, name: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise P.DecodeError(f"{name} must be finite, got {value!r}", "nonfinite")
    return v


def encode_scan(scan: P.Scan, frame_id: str = "base_link") -> bytes:
    """sensor_msgs/LaserScan of a namo scan (no intensities)."""
    r = np.asarray(scan.ranges, dtype=np.float32)
    n = len(r)
    return serialise(SCAN_TYPE, message(
        SCAN_TYPE, header=_header(scan.stamp, frame_id), angle_min=float(scan.angle_min),
        angle_max=float(scan.angle_min + scan.angle_increment * max(n - 1, 0)),
        angle_increment=float(scan.angle_increment), time_increment=0.0, scan_time=0.0,
        range_min=float(scan.range_min), range_max=float(scan.range_max), ranges=r,
        intensities=np.zeros(0, dtype=np.float32)))


def decode_scan(data: bytes, seq: int) -> P.Scan:
    """A namo scan of a LaserScan. REP-117: ``+inf`` no return, ``-inf`` closer than
    range_min (taken as range_min), ``NaN`` an erroneous reading (taken as no return)."""
    m = deserialise(SCAN_TYPE, data, P.SCAN_HEADER.size + 4 * P.MAX_SCAN_RAYS + 1024)
    ranges = np.asarray(m.ranges, dtype=float)
    if len(ranges) > P.MAX_SCAN_RAYS:
        raise P.DecodeError(f"scan of {len(ranges)} rays", "oversized")
    stamp = from_time(m.header.stamp)
    fields = {k: _finite(getattr(m, k), k) for k in ("angle_min", "angle_increment", "range_min", "range_max")}
    ranges = np.where(np.isnan(ranges), np.inf, ranges)
    ranges = np.where(np.isneginf(ranges), fields["range_min"], ranges)
    if (ranges < 0).any():
        raise P.DecodeError("scan has negative ranges")
    return P.Scan(stamp, seq, fields["angle_min"], fields["angle_increment"], fields["range_min"],
                  fields["range_max"], ranges)


def encode_image(image: P.Image, frame_id: str = "camera_optical_frame") -> bytes:
    """sensor_msgs/CompressedImage of a namo image (``format`` ``jpeg``, as image_transport's
    compressed plugin names it), in the camera's optical frame (REP-103: x right, y down,
    z forward)."""
    return serialise(IMAGE_TYPE, message(IMAGE_TYPE, header=_header(image.stamp, frame_id), format=image.format,
                                         data=np.frombuffer(image.data, dtype=np.uint8)))


def decode_image(data: bytes, seq: int) -> P.Image:
    """A namo image of a CompressedImage: only JPEG (``format`` ``jpeg`` or image_transport's
    ``rgb8; jpeg compressed bgr8``); its size from the JPEG's own frame header."""
    m = deserialise(IMAGE_TYPE, data)
    fmt = str(m.format)
    if fmt != "jpeg" and not fmt.endswith("jpeg compressed bgr8"):
        raise P.DecodeError(f"image format {fmt!r}: only jpeg is taken")
    body = bytes(np.asarray(m.data, dtype=np.uint8).tobytes())
    w, h = P.jpeg_size(body)
    if not (0 < w <= P.MAX_IMAGE_SIDE and 0 < h <= P.MAX_IMAGE_SIDE):
        raise P.DecodeError(f"image of {w}x{h} px")
    return P.Image(_finite(from_time(m.header.stamp), "stamp"), seq, w, h, "jpeg", body)


# indices of x, y, yaw in ROS 2's 6x6 pose covariance (x, y, z, rotation about x, y, z)
_POSE_COV = (0, 1, 5)


def encode_pose(pose: P.Pose, frame_id: str = "map") -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped of a namo pose (planar: z, roll, pitch 0)."""
    cov = np.zeros((6, 6))
    c = np.asarray(pose.cov, dtype=float)
    for i, a in enumerate(_POSE_COV):
        for j, b in enumerate(_POSE_COV):
            cov[a, b] = c[i, j]
    half = pose.theta / 2.0
    geometry = message(
        "geometry_msgs/msg/Pose",
        position=message("geometry_msgs/msg/Point", x=float(pose.x), y=float(pose.y), z=0.0),
        orientation=message("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)))
    return serialise(POSE_TYPE, message(
        POSE_TYPE, header=_header(pose.stamp, frame_id),
        pose=message("geometry_msgs/msg/PoseWithCovariance", pose=geometry, covariance=cov.ravel())))


def decode_pose(data: bytes, seq: int) -> P.Pose:
    """A namo pose of a PoseWithCovarianceStamped: yaw from the quaternion, the covariance of
    (x, y, yaw) from the 6x6 one."""
    m = deserialise(POSE_TYPE, data)
    p, q = m.pose.pose.position, m.pose.pose.orientation
    x, y = _finite(p.x, "x"), _finite(p.y, "y")
    qx, qy, qz, qw = (_finite(v, "orientation") for v in (q.x, q.y, q.z, q.w))
    if qx * qx + qy * qy + qz * qz + qw * qw < 1e-12:
        raise P.DecodeError("orientation is a zero quaternion")
    theta = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    full = np.asarray(m.pose.covariance, dtype=float)
    if full.shape != (36,):
        raise P.DecodeError(f"covariance of {full.size} values, not 36")
    if not np.isfinite(full).all():
        raise P.DecodeError("covariance not finite", "nonfinite")
    full = full.reshape(6, 6)
    cov = [[float(full[a, b]) for b in _POSE_COV] for a in _POSE_COV]
    return P.Pose(from_time(m.header.stamp), seq, x, y, theta, cov)


def encode_twist(v: float, w: float) -> bytes:
    """geometry_msgs/Twist: v [m/s] along base_link x, w [rad/s] about z."""
    vec = "geometry_msgs/msg/Vector3"
    return serialise(TWIST_TYPE, message(TWIST_TYPE, linear=message(vec, x=float(v), y=0.0, z=0.0),
                                         angular=message(vec, x=0.0, y=0.0, z=float(w))))


def decode_twist(data: bytes) -> tuple[float, float]:
    """(v, w) of a Twist; the other components (a planar base cannot follow them) are ignored."""
    m = deserialise(TWIST_TYPE, data, P.MAX_COMMAND_BYTES)
    return _finite(m.linear.x, "linear.x"), _finite(m.angular.z, "angular.z")


def encode_clock(stamp: float) -> bytes:
    """rosgraph_msgs/Clock of the robot clock [s]."""
    return serialise(CLOCK_TYPE, message(CLOCK_TYPE, clock=to_time(stamp)))


def decode_clock(data: bytes) -> float:
    return from_time(deserialise(CLOCK_TYPE, data).clock, "clock")


def encode_markers(markers: P.Markers, frame_id: str = "base_link") -> bytes:
    """namo_interfaces/MarkerDetections of a namo marker message."""
    dets = [message(f"{PACKAGE}/msg/MarkerDetection", id=int(d.id), range=float(d.range),
                    bearing=float(d.bearing), covariance=np.asarray(d.cov, dtype=float).ravel())
            for d in markers.detections]
    return serialise(MARKERS_TYPE, message(MARKERS_TYPE, header=_header(markers.stamp, frame_id),
                                           detections=dets))


def decode_markers(data: bytes, seq: int) -> P.Markers:
    m = deserialise(MARKERS_TYPE, data)
    if len(m.detections) > 1000:
        raise P.DecodeError(f"{len(m.detections)} detections (<= 1000)", "oversized")
    out = []
    for d in m.detections:
        rng = _finite(d.range, "range")
        if rng < 0:
            raise P.DecodeError("range must be >= 0")
        cov = np.asarray(d.covariance, dtype=float)
        if not np.isfinite(cov).all():
            raise P.DecodeError("covariance not finite", "nonfinite")
        if d.id < 0:
            raise P.DecodeError(f"marker id {d.id} < 0")
        out.append(P.Detection(int(d.id), rng, _finite(d.bearing, "bearing"), cov.reshape(2, 2).tolist()))
    return P.Markers(from_time(m.header.stamp), seq, out)


def encode_status(status: dict) -> bytes:
    """namo_interfaces/GoalStatus of a namo status ``{goal_id, state, reason, stamp}``."""
    return serialise(STATUS_TYPE, message(STATUS_TYPE, stamp=to_time(status["stamp"]),
                                          goal_id=status["goal_id"],
                                          state=GOAL_STATES.index(status["state"]),
                                          reason=status["reason"]))


def decode_status(data: bytes) -> dict:
    """A namo status of a GoalStatus."""
    m = deserialise(STATUS_TYPE, data)
    if m.state >= len(GOAL_STATES):
        raise P.DecodeError(f"bad goal state {m.state}")
    if len(m.goal_id) > 256 or not m.goal_id:
        raise P.DecodeError("goal_id empty or longer than 256")
    return {"goal_id": m.goal_id, "state": GOAL_STATES[m.state], "reason": m.reason,
            "stamp": from_time(m.stamp)}


def encode_load_request(marker_id: int) -> bytes:
    return serialise(f"{LOAD_SRV}_Request", message(f"{LOAD_SRV}_Request", marker_id=int(marker_id)))


def encode_unload_request(x: float, y: float, theta: float | None = None) -> bytes:
    return serialise(f"{UNLOAD_SRV}_Request", message(
        f"{UNLOAD_SRV}_Request", x=float(x), y=float(y),
        theta=0.0 if theta is None else float(theta), has_theta=theta is not None))


def goal_request_to_namo(action: str, data: bytes) -> bytes:
    """A Load / Unload request as the namo wire's goal payload (:func:`protocol.decode_goal`
    checks it further)."""
    m = deserialise(f"{GOAL_SRVS[action]}_Request", data, P.MAX_GOAL_BYTES)
    if action == "load":
        return P.encode_load_goal(int(m.marker_id))
    return P.encode_unload_goal(_finite(m.x, "x"), _finite(m.y, "y"),
                                _finite(m.theta, "theta") if m.has_theta else None)


def encode_goal_response(action: str, reply: dict) -> bytes:
    """A Load / Unload response of the namo wire's goal reply ``{accepted, goal_id, reason}``."""
    typ = f"{GOAL_SRVS[action]}_Response"
    return serialise(typ, message(typ, accepted=bool(reply["accepted"]),
                                  goal_id=reply["goal_id"] or "", reason=str(reply["reason"])))


def decode_goal_response(action: str, data: bytes) -> dict:
    """``{accepted, goal_id, reason}`` of a Load / Unload response (goal_id None when refused)."""
    m = deserialise(f"{GOAL_SRVS[action]}_Response", data, P.MAX_GOAL_BYTES)
    if m.accepted and not m.goal_id:
        raise P.DecodeError("an accepted goal without goal_id")
    return {"accepted": bool(m.accepted), "goal_id": m.goal_id or None, "reason": m.reason}


def encode_cancel_request(goal_id: str | None) -> bytes:
    return serialise(f"{CANCEL_SRV}_Request", message(f"{CANCEL_SRV}_Request", goal_id=goal_id or ""))


def cancel_request_to_namo(data: bytes) -> bytes:
    m = deserialise(f"{CANCEL_SRV}_Request", data, P.MAX_COMMAND_BYTES)
    return P.encode_json({"goal_id": m.goal_id or None})


def encode_cancel_response(reply: dict) -> bytes:
    typ = f"{CANCEL_SRV}_Response"
    return serialise(typ, message(typ, accepted=bool(reply["accepted"]), reason=str(reply["reason"])))


def decode_cancel_response(data: bytes) -> dict:
    m = deserialise(f"{CANCEL_SRV}_Response", data, P.MAX_COMMAND_BYTES)
    return {"accepted": bool(m.accepted), "reason": m.reason}
