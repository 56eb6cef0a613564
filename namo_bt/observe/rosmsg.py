"""The mission's record as standard ROS 2 messages, in CDR: the topics of ``mission.mcap``.

Every message is built with the project's one ROS 2 codec, :mod:`namo_bt.transport.ros2`
(rosbags' Jazzy type store: the same CDR and message definitions the ``ros2`` wire uses), and
the scan and the pose (and the camera image) are its wire encoders themselves. Frames follow REP-103/105:
``map`` (x east, y north, z up), ``odom`` (coincides with ``map``: the robot publishes a
map-frame estimate and no odometry of its own), ``base_link`` (x forward, y left), ``laser``
(the lidar's scan plane), ``camera_link`` (the camera: x along its optical axis, pitched down)
with ``camera_optical_frame`` (REP-103's optical convention: x right, y down, z forward; the
image's frame), and ``base_link_truth`` (the robot process's true pose, evaluation only).
Stamps are the robot clock [s]. Lengths in metres, angles in radians.

:data:`TOPICS` is the list of topics with their types and whether they are latched (QoS
durability transient local, as ``/map`` and ``/tf_static`` are in ROS 2);
:func:`message_definition` is the ``ros2msg`` schema text of a type (its dependencies
concatenated after lines of 80 ``=``, as rosbag2 writes them).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterable, Sequence

import numpy as np

from namo_bt.transport import ros2

# frames (REP-105); TRUTH is evaluation only: the executive never sees it
MAP, ODOM, BASE, LASER, TRUTH = "map", "odom", "base_link", "laser", "base_link_truth"
CAMERA, OPTICAL = "camera_link", "camera_optical_frame"

TF_TYPE = "tf2_msgs/msg/TFMessage"
GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
PATH_TYPE = "nav_msgs/msg/Path"
MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"
STRING_TYPE = "std_msgs/msg/String"
TWIST_STAMPED_TYPE = "geometry_msgs/msg/TwistStamped"
FLOAT_TYPE = "std_msgs/msg/Float64"


@dataclass(frozen=True)
class Topic:
    """One topic of the recording: its name, ROS 2 type, and whether it is latched."""

    name: str
    type: str
    latched: bool = False


TOPICS: tuple[Topic, ...] = (
    Topic("/tf", TF_TYPE),
    Topic("/tf_static", TF_TYPE, latched=True),
    Topic("/map", GRID_TYPE, latched=True),
    Topic("/explored", GRID_TYPE),
    Topic("/scan", ros2.SCAN_TYPE),
    Topic("/pose", ros2.POSE_TYPE),
    Topic("/cmd_vel", TWIST_STAMPED_TYPE),
    Topic("/plan", PATH_TYPE),
    Topic("/mos", MARKERS_TYPE),
    Topic("/decisions", STRING_TYPE),
    Topic("/bt/status", STRING_TYPE),
    # the distance driven so far [m], as report.json counts it (the layout's plot)
    Topic("/distance", FLOAT_TYPE),
)
#: the camera's whole frame, JPEG, about 1 Hz: only with ``--record-images`` (off by default)
IMAGE_TOPIC = Topic("/camera/image/compressed", ros2.IMAGE_TYPE)
#: every topic a recording may have
TOPIC_TYPES = {t.name: t.type for t in (*TOPICS, IMAGE_TOPIC)}


def topics(images: bool = False) -> tuple[Topic, ...]:
    """The topics of a recording: :data:`TOPICS`, and :data:`IMAGE_TOPIC` with ``images``."""
    return (*TOPICS, IMAGE_TOPIC) if images else TOPICS


@lru_cache(maxsize=None)
def message_definition(ros_type: str) -> str:
    """The ``ros2msg`` text of ``ros_type`` with every type it uses after it, each after a
    line of 80 ``=`` and ``MSG: pkg/Name`` (rosbag2's and Foxglove's schema format)."""
    text, _ = ros2.typestore().generate_msgdef(ros_type, ros_version=2)
    return text


def _m(ros_type: str, **fields: Any) -> Any:
    return ros2.message(ros_type, **fields)


def _header(stamp: float, frame_id: str) -> Any:
    return _m("std_msgs/msg/Header", stamp=ros2.to_time(stamp), frame_id=frame_id)


def _quat(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> Any:
    """The quaternion of a rotation by ``yaw`` [rad] about z, then ``pitch`` about the new y,
    then ``roll`` about the newest x (ROS's RPY)."""
    if pitch == 0.0 and roll == 0.0:  # the planar frames: exactly as before
        return _m("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    return _m("geometry_msgs/msg/Quaternion", x=sr * cp * cy - cr * sp * sy, y=cr * sp * cy + sr * cp * sy,
              z=cr * cp * sy - sr * sp * cy, w=cr * cp * cy + sr * sp * sy)


def _point(x: float, y: float, z: float = 0.0) -> Any:
    return _m("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z))


def _pose(x: float, y: float, yaw: float = 0.0, z: float = 0.0) -> Any:
    return _m("geometry_msgs/msg/Pose", position=_point(x, y, z), orientation=_quat(yaw))


def _transform(stamp: float, parent: str, child: str, x: float, y: float, yaw: float, z: float = 0.0,
               pitch: float = 0.0, roll: float = 0.0) -> Any:
    vec = _m("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))
    return _m("geometry_msgs/msg/TransformStamped", header=_header(stamp, parent), child_frame_id=child,
              transform=_m("geometry_msgs/msg/Transform", translation=vec, rotation=_quat(yaw, pitch, roll)))


@dataclass(frozen=True)
class Frame:
    """A transform ``parent -> child`` at ``stamp`` [s]: (x, y) [m], z [m], yaw [rad], and for
    the camera's frames pitch and roll [rad] (ROS's RPY: yaw about z, then pitch, then roll)."""

    stamp: float
    parent: str
    child: str
    x: float
    y: float
    yaw: float
    z: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0


def tf(frames: Iterable[Frame]) -> bytes:
    """tf2_msgs/TFMessage of the transforms."""
    return ros2.serialise(TF_TYPE, _m(TF_TYPE, transforms=[
        _transform(f.stamp, f.parent, f.child, f.x, f.y, f.yaw, f.z, f.pitch, f.roll) for f in frames]))


def camera_frames(stamp: float, mount_x: float, mount_height: float, pitch: float) -> list[Frame]:
    """The camera's static frames: ``base_link -> camera_link`` (``mount_x`` [m] ahead,
    ``mount_height`` [m] up, pitched down by ``pitch`` [rad]) and ``camera_link ->
    camera_optical_frame`` (REP-103's fixed turn to x right, y down, z forward)."""
    return [Frame(stamp, BASE, CAMERA, mount_x, 0.0, 0.0, mount_height, pitch=pitch),
            Frame(stamp, CAMERA, OPTICAL, 0.0, 0.0, -math.pi / 2.0, roll=-math.pi / 2.0)]


def occupancy_grid(stamp: float, values: np.ndarray, resolution: float, origin: Sequence[float],
                   frame_id: str = MAP) -> bytes:
    """nav_msgs/OccupancyGrid of ``values`` (rows, cols) int8: 0 free, 100 occupied, -1 unknown;
    row 0 is the lowest y, as in :class:`namo_bt.planning.grid.OccupancyGrid` and ROS (row-major
    from the cell at ``origin`` (x, y) [m]); ``resolution`` [m/cell]."""
    rows, cols = values.shape
    meta = _m("nav_msgs/msg/MapMetaData", map_load_time=ros2.to_time(stamp), resolution=float(resolution),
              width=int(cols), height=int(rows), origin=_pose(origin[0], origin[1]))
    return ros2.serialise(GRID_TYPE, _m(GRID_TYPE, header=_header(stamp, frame_id), info=meta,
                                        data=np.ascontiguousarray(values, dtype=np.int8).ravel()))


def static_values(occupied: np.ndarray) -> np.ndarray:
    """The prior map's cells: 100 occupied, 0 free."""
    return np.where(occupied, 100, 0).astype(np.int8)


def explored_values(occupied: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """The camera's explored area: the prior map's value where the camera has seen the cell,
    -1 (unknown) where it has not."""
    return np.where(explored, np.where(occupied, 100, 0), -1).astype(np.int8)


def path(stamp: float, vertices: Sequence[Sequence[float]], frame_id: str = MAP) -> bytes:
    """nav_msgs/Path through ``vertices`` [(x, y)] [m], each pose facing the next vertex."""
    pts = np.asarray(vertices, dtype=float).reshape(-1, 2)
    poses = []
    for i, (x, y) in enumerate(pts):
        j = min(i + 1, len(pts) - 1)
        k = j - 1 if j == i else i
        yaw = math.atan2(pts[j][1] - pts[k][1], pts[j][0] - pts[k][0]) if len(pts) > 1 else 0.0
        poses.append(_m("geometry_msgs/msg/PoseStamped", header=_header(stamp, frame_id), pose=_pose(x, y, yaw)))
    return ros2.serialise(PATH_TYPE, _m(PATH_TYPE, header=_header(stamp, frame_id), poses=poses))


def twist_stamped(stamp: float, v: float, w: float, frame_id: str = BASE) -> bytes:
    """geometry_msgs/TwistStamped: v [m/s] along base_link x, w [rad/s] about z."""
    vec = "geometry_msgs/msg/Vector3"
    return ros2.serialise(TWIST_STAMPED_TYPE, _m(
        TWIST_STAMPED_TYPE, header=_header(stamp, frame_id),
        twist=_m("geometry_msgs/msg/Twist", linear=_m(vec, x=float(v), y=0.0, z=0.0),
                 angular=_m(vec, x=0.0, y=0.0, z=float(w)))))


def float64(value: float) -> bytes:
    """std_msgs/Float64."""
    return ros2.serialise(FLOAT_TYPE, _m(FLOAT_TYPE, data=float(value)))


def string(data: Any) -> bytes:
    """std_msgs/String of ``data`` as strict JSON (infinities as ``"inf"``, as in events.jsonl)."""
    from namo_bt.observe.plain import jsonable

    return ros2.serialise(STRING_TYPE, _m(STRING_TYPE, data=json.dumps(jsonable(data), allow_nan=False)))


# ----------------------------------------------------------------------------- MOs

#: RGBA of a track's belief by its state (the colours of trajectory.png)
STATE_RGBA = {"seen": (1.0, 0.5, 0.05), "bypassed": (0.58, 0.4, 0.74), "removed": (0.17, 0.63, 0.17),
              "carried": (0.17, 0.63, 0.17)}
MARKER_ARROW, MARKER_SPHERE, MARKER_LINE_STRIP, MARKER_TEXT = 0, 2, 4, 9
ACTION_ADD, ACTION_DELETEALL = 0, 3


@dataclass(frozen=True)
class MoView:
    """One MO as the executive believed it at a moment (copied out of the world model).

    Args:
        marker_id: the MO's id
        state: ``seen``, ``bypassed``, ``carried`` or ``removed``
        belief: the 95% belief ellipse's outline (N, 2) in the map frame [m]
        keep_out: the outline the robot's centre keeps out of (the ellipse dilated by the MO
            radius plus the planner's clearance) (N, 2) [m]
        mean: the fused position (x, y) [m]
        alpha, beta: the Beta belief of its load success rate
        sr_interval: the success rate's 95% interval (lo, hi)
    """

    marker_id: int
    state: str
    belief: np.ndarray
    keep_out: np.ndarray
    mean: tuple[float, float]
    alpha: float
    beta: float
    sr_interval: tuple[float, float]


def _colour(rgb: Sequence[float], a: float = 1.0) -> Any:
    return _m("std_msgs/msg/ColorRGBA", r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


def _marker(stamp: float, ns: str, mid: int, kind: int, *, points: np.ndarray | None = None,
            pose: Any = None, scale: Sequence[float] = (0.03, 0.03, 0.03), rgba: Sequence[float] = (1, 1, 1, 1),
            text: str = "", action: int = ACTION_ADD) -> Any:
    pts = [] if points is None else [_point(x, y, 0.02) for x, y in points]
    return _m("visualization_msgs/msg/Marker", header=_header(stamp, MAP), ns=ns, id=int(mid), type=kind,
              action=action, pose=pose if pose is not None else _pose(0.0, 0.0),
              scale=_m("geometry_msgs/msg/Vector3", x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
              color=_colour(rgba[:3], rgba[3]), lifetime=_m("builtin_interfaces/msg/Duration", sec=0, nanosec=0),
              frame_locked=False, points=pts, colors=[], texture_resource="",
              texture=_m("sensor_msgs/msg/CompressedImage", header=_header(stamp, ""), format="",
                         data=np.zeros(0, dtype=np.uint8)),
              uv_coordinates=[], text=text, mesh_resource="",
              mesh_file=_m("visualization_msgs/msg/MeshFile", filename="", data=np.zeros(0, dtype=np.uint8)),
              mesh_use_embedded_materials=False)


def mo_markers(stamp: float, mos: Sequence[MoView], stock: Sequence[tuple[int, float, float]] = ()) -> bytes:
    """visualization_msgs/MarkerArray of the MOs: a DELETEALL first (markers of an MO no longer
    drawn go), then per MO its 95% belief ellipse (``belief``, a closed line), the region the
    robot's centre keeps out of (``keep_out``), a label with its id, state and SR belief
    (``label``); and each stock pose taken (``stock``: ``(mo, x, y)`` [m], a sphere)."""
    markers = [_marker(stamp, "", 0, MARKER_SPHERE, action=ACTION_DELETEALL)]
    for mo in mos:
        rgb = STATE_RGBA.get(mo.state, STATE_RGBA["seen"])
        ring = np.vstack([mo.belief, mo.belief[:1]])
        markers.append(_marker(stamp, "belief", mo.marker_id, MARKER_LINE_STRIP, points=ring,
                               scale=(0.03, 0, 0), rgba=(*rgb, 1.0)))
        if mo.state != "carried":
            ring = np.vstack([mo.keep_out, mo.keep_out[:1]])
            markers.append(_marker(stamp, "keep_out", mo.marker_id, MARKER_LINE_STRIP, points=ring,
                                   scale=(0.015, 0, 0), rgba=(*rgb, 0.6)))
        lo, hi = mo.sr_interval
        text = (f"MO {mo.marker_id} {mo.state}: SR Beta({mo.alpha:g}, {mo.beta:g}) "
                f"mean {mo.alpha / (mo.alpha + mo.beta):.2f} [{lo:.2f}, {hi:.2f}]")
        markers.append(_marker(stamp, "label", mo.marker_id, MARKER_TEXT,
                               pose=_pose(mo.mean[0], mo.mean[1], 0.0, 0.6), scale=(0, 0, 0.18),
                               rgba=(*rgb, 1.0), text=text))
    for i, (mo_id, x, y) in enumerate(stock):
        markers.append(_marker(stamp, "stock", i, MARKER_SPHERE, pose=_pose(x, y, 0.0, 0.05),
                               scale=(0.15, 0.15, 0.15), rgba=(0.17, 0.63, 0.17, 0.9)))
        markers.append(_marker(stamp, "stock_label", i, MARKER_TEXT, pose=_pose(x, y, 0.0, 0.4),
                               scale=(0, 0, 0.15), rgba=(0.17, 0.63, 0.17, 1.0), text=f"stock pose for MO {mo_id}"))
    return ros2.serialise(MARKERS_TYPE, _m(MARKERS_TYPE, markers=markers))


def warm_up() -> None:
    """Load the type store and have rosbags generate the CDR serialiser of every type the bag
    uses (its first message of a type costs milliseconds, the store about 0.5 s): called in a
    thread of its own while the robot process starts, so the mission's first ticks do not pay."""
    from namo_bt.transport import protocol as P

    for t in topics(images=True):
        message_definition(t.type)
    ring = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tf([Frame(0.0, MAP, ODOM, 0.0, 0.0, 0.0)])
    occupancy_grid(0.0, np.zeros((1, 1), dtype=np.int8), 0.05, (0.0, 0.0))
    path(0.0, [[0.0, 0.0], [1.0, 0.0]])
    twist_stamped(0.0, 0.0, 0.0)
    string({})
    float64(0.0)
    mo_markers(0.0, [MoView(0, "seen", ring, ring, (0.0, 0.0), 1.0, 1.0, (0.0, 1.0))], [(0, 0.0, 0.0)])
    ros2.encode_pose(P.Pose(0.0, 0, 0.0, 0.0, 0.0), MAP)
    ros2.encode_scan(P.Scan(0.0, 0, 0.0, 0.1, 0.1, 1.0, np.ones(3)), LASER)
    ros2.encode_image(P.Image(0.0, 0, 1, 1, "jpeg", b"\xff\xd8\xff\xd9"), OPTICAL)
