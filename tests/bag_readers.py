"""Two independent readers of ``mission.mcap``, for the tests: neither uses the project's code.

- :func:`read_rosbags`: rosbags' rosbag2 reader (``AnyReader``) with an empty type store, so it
  learns every type from the bag's own ``ros2msg`` schemas and decodes CDR with its own code;
- :func:`read_mcap`: the ``mcap`` package's reader with ``mcap-ros2-support``'s decoder (its
  own schema parser and CDR reader).

Each returns ``[(topic, type, log_time_ns, message)]`` in the file's log-time order.
"""

from __future__ import annotations

from pathlib import Path

#: the topics and standard ROS 2 types of the recording (issue 28, design section 10)
STANDARD_TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
    "/map": "nav_msgs/msg/OccupancyGrid", "/explored": "nav_msgs/msg/OccupancyGrid",
    "/scan": "sensor_msgs/msg/LaserScan", "/pose": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "/cmd_vel": "geometry_msgs/msg/TwistStamped", "/plan": "nav_msgs/msg/Path",
    "/mos": "visualization_msgs/msg/MarkerArray", "/decisions": "std_msgs/msg/String",
    "/bt/status": "std_msgs/msg/String", "/distance": "std_msgs/msg/Float64",
}
#: the camera image's topic, recorded with ``--record-images`` only
IMAGE_TYPES = {"/camera/image/compressed": "sensor_msgs/msg/CompressedImage"}


def read_rosbags(path: Path) -> list[tuple[str, str, int, object]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, stamp, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, stamp, reader.deserialize(raw, conn.msgtype)))
    return out


def read_mcap(path: Path) -> list[tuple[str, str, int, object]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2", header
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            assert schema is not None and schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            out.append((channel.topic, schema.name, message.log_time, decoded))
    return out


def rosbag2_metadata(path: Path) -> str:
    """The ``serialized_metadata`` of the bag's ``rosbag2`` metadata record."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == "rosbag2":
                return record.metadata["serialized_metadata"]
    raise AssertionError("no rosbag2 metadata record")


def yaw(q) -> float:
    """The yaw [rad] of a planar quaternion message."""
    import math

    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
