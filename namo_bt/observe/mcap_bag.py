"""A rosbag2 bag in MCAP storage, written with the ``mcap`` package.

What makes an MCAP file a rosbag2 bag (rosbag2_storage_mcap, ROS 2 Iron and later; the MCAP
``ros2`` profile): the header's profile ``ros2``; a schema per type named ``pkg/msg/Name`` with
encoding ``ros2msg`` (its ``.msg`` text, dependencies after lines of 80 ``=``); a channel per
topic with message encoding ``cdr`` and its ``offered_qos_profiles`` (YAML) in the channel's
metadata; and a metadata record ``rosbag2`` whose ``serialized_metadata`` is the bag's
``metadata.yaml`` (``rosbag2_bagfile_information``), so that ``ros2 bag info mission.mcap``
needs no file beside it. Chunks are compressed with zstd and indexed, with a summary at the
end: a reader seeks straight to a topic or a time.

Log times are nanoseconds of the robot clock (rosbag2's receive time is the recorder's clock,
here the robot's: a lockstep mission's robot clock starts at 0).
"""

from __future__ import annotations

from typing import IO

from namo_bt.observe.rosmsg import TOPICS, Topic, message_definition

LIBRARY = "namo-bt"
ROS_DISTRO = "jazzy"  # the type store the definitions come from (rosbags' ROS2_JAZZY)

# rmw QoS enums as rosbag2 serialises them: history 1 keep last, reliability 1 reliable,
# durability 1 transient local (latched) / 2 volatile, liveliness 1 automatic
_QOS = """- history: 1
  depth: {depth}
  reliability: 1
  durability: {durability}
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: 1
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false
"""


def offered_qos(topic: Topic) -> str:
    """The ``offered_qos_profiles`` YAML of a topic: reliable, keep last; a latched topic is
    transient local (a late subscriber gets the last message), every other volatile."""
    return _QOS.format(depth=1 if topic.latched else 10, durability=1 if topic.latched else 2)


class BagWriter:
    """Writes the topics of :data:`namo_bt.observe.rosmsg.TOPICS` into one MCAP stream.

    Args:
        stream: a binary file open for writing (the writer does not close it)
        topics: the topics (default: all of :data:`TOPICS`)
        chunk_size: uncompressed bytes per chunk before it is compressed and written [B]
    """

    def __init__(self, stream: IO[bytes], topics: tuple[Topic, ...] = TOPICS, chunk_size: int = 1 << 20):
        from mcap.writer import CompressionType, Writer

        self.topics = {t.name: t for t in topics}
        self._writer = Writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=LIBRARY)
        schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        for t in topics:
            if t.type not in schemas:
                schemas[t.type] = self._writer.register_schema(
                    name=t.type, encoding="ros2msg", data=message_definition(t.type).encode())
            self._channels[t.name] = self._writer.register_channel(
                topic=t.name, message_encoding="cdr", schema_id=schemas[t.type],
                metadata={"offered_qos_profiles": offered_qos(t)})
        self.counts = {t.name: 0 for t in topics}
        self.first_ns: int | None = None
        self.last_ns = 0
        self.finished = False

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """One CDR message on ``topic`` at ``log_time_ns`` [ns, robot clock]."""
        seq = self.counts[topic]
        self._writer.add_message(self._channels[topic], log_time=log_time_ns, data=data,
                                 publish_time=log_time_ns, sequence=seq)
        self.counts[topic] = seq + 1
        if self.first_ns is None:
            self.first_ns = log_time_ns
        self.last_ns = max(self.last_ns, log_time_ns)

    def finish(self) -> None:
        """Write the rosbag2 metadata record, the last chunk, the indexes and the summary."""
        if self.finished:
            return
        self.finished = True
        self._writer.add_metadata("rosbag2", {"serialized_metadata": self.metadata_yaml()})
        self._writer.finish()

    def metadata_yaml(self) -> str:
        """``rosbag2_bagfile_information`` (rosbag2's metadata.yaml, version 8: each topic's
        QoS profiles as one YAML string) of what was written so far."""
        import yaml

        start = self.first_ns or 0
        duration = {"nanoseconds": max(self.last_ns - start, 0)}
        total = sum(self.counts.values())
        info = {
            "version": 8, "storage_identifier": "mcap", "duration": duration,
            "starting_time": {"nanoseconds_since_epoch": start}, "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": offered_qos(t), "type_description_hash": ""},
                 "message_count": self.counts[name]} for name, t in self.topics.items()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": ["mission.mcap"],
            "files": [{"path": "mission.mcap", "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": duration, "message_count": total}],
            "custom_data": {}, "ros_distro": ROS_DISTRO,
        }
        return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
