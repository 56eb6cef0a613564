"""The ros2 wire byte by byte: key expressions and liveliness tokens against the examples of
rmw_zenoh's docs/design.md, the 33-byte attachment, RIHS01 hashes, and one message of each type
against rosbags' own serialisation (a fresh Jazzy type store, not the wire module's)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from namo_bt.transport import protocol as P
from namo_bt.transport import ros2 as R
from peers import msg_definitions

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


# ------------------------------------------------- design.md's examples, verbatim


def test_topic_and_service_keys_are_the_design_documents_examples():
    assert R.topic_key(0, "chatter", "std_msgs/msg/String") == \
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert R.topic_key(0, "chatter", "std_msgs/msg/String", namespace="/robot1") == \
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert R.topic_key(2, "add_two_ints", "example_interfaces/srv/AddTwoInts") == \
        f"2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}"


def test_liveliness_tokens_are_the_design_documents_examples():
    assert R.node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener") == \
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    assert R.entity_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 10, "MS", "listener", "chatter",
                          "std_msgs/msg/String", qos="::,10:,:,:,,") == \
        ("@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
         f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,")
    assert R.entity_token(2, "8b20917502ee955ac4476e0266340d5c", 0, 10, "MP", "talker", "chatter",
                          "std_msgs/msg/String", qos="::,7:,:,:,,") == \
        ("@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
         f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,")
    assert R.entity_token(2, "f9980ee0495eaafb3e38f0d19e2eae12", 0, 10, "SS", "add_two_ints_server",
                          "add_two_ints", "example_interfaces/srv/AddTwoInts") == \
        ("@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/%add_two_ints/"
         f"example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}/::,10:,:,:,,")
    assert R.entity_token(2, "e1dc8d1b45ae8717fce78689cc655685", 0, 10, "SC", "add_two_ints_client",
                          "add_two_ints", "example_interfaces/srv/AddTwoInts") == \
        ("@ros2_lv/2/e1dc8d1b45ae8717fce78689cc655685/0/10/SC/%/%/add_two_ints_client/%add_two_ints/"
         f"example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}/::,10:,:,:,,")


def test_a_namespace_is_mangled_in_tokens_and_prefixed_in_keys():
    token = R.entity_token(0, "z", 0, 3, "MP", "namo_sim", "scan", R.SCAN_TYPE, namespace="robot1/base")
    assert "/%robot1%base/namo_sim/%robot1%base%scan/sensor_msgs::msg::dds_::LaserScan_/" in token
    assert R.topic_key(0, "scan", R.SCAN_TYPE, "/robot1/base").startswith("0/robot1/base/scan/")
    assert R.topic_key(0, R.CLOCK, R.CLOCK_TYPE, "/robot1").startswith("0/clock/")  # absolute
    for bad in ("robot 1", "1robot", "a//b"):
        with pytest.raises(ValueError):
            R.check_namespace(bad)
    with pytest.raises(ValueError):
        R.check_domain(233)


def test_the_project_topics_have_the_issue_s_key_layout():
    twist = R.topic_key(0, R.CMD_VEL, R.TWIST_TYPE)
    assert twist == ("0/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
                     "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
    assert R.topic_key(0, R.POSE, R.POSE_TYPE).startswith(
        "0/amcl_pose/geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/RIHS01_")
    assert R.topic_key(0, R.goal_service("load"), R.LOAD_SRV).startswith(
        "0/load/namo_interfaces::srv::dds_::Load_/RIHS01_")


# ------------------------------------------------------------------ hashes


def test_rihs01_hashes_agree_with_an_independent_implementation():
    """zenoh-ros2-sdk computes REP-2016 hashes itself; it is given the definitions rosbags has."""
    from zenoh_ros2_sdk.utils import compute_service_type_hash, get_type_hash

    fresh = get_typestore(Stores.ROS2_JAZZY)
    for typ in (R.TWIST_TYPE, R.SCAN_TYPE, R.POSE_TYPE, R.CLOCK_TYPE):
        main, deps = msg_definitions(fresh, typ)
        assert R.rihs01(typ) == get_type_hash(typ, msg_definition=main, dependencies=deps), typ
    for name in ("Load", "Unload", "CancelGoal"):
        text = (R.INTERFACES / R.PACKAGE / "srv" / f"{name}.srv").read_text()
        request, response = text.split("\n---\n")
        assert R.rihs01(f"{R.PACKAGE}/srv/{name}") == compute_service_type_hash(
            f"{R.PACKAGE}/srv/{name}", _strip(request), _strip(response)), name
    assert R.rihs01("example_interfaces/srv/AddTwoInts") == ADD_TWO_INTS_HASH


def test_interface_message_hashes_agree_with_the_independent_implementation():
    from zenoh_ros2_sdk.utils import get_type_hash

    msgs = {n: _strip((R.INTERFACES / R.PACKAGE / "msg" / f"{n}.msg").read_text())
            for n in ("MarkerDetection", "MarkerDetections", "GoalStatus")}
    fresh = get_typestore(Stores.ROS2_JAZZY)
    deps = {f"{R.PACKAGE}/msg/MarkerDetection": msgs["MarkerDetection"]}
    deps.update(msg_definitions(fresh, "std_msgs/msg/Header")[1])
    deps["std_msgs/msg/Header"] = msg_definitions(fresh, "std_msgs/msg/Header")[0]
    assert R.rihs01(R.MARKERS_TYPE) == get_type_hash(R.MARKERS_TYPE, msgs["MarkerDetections"], deps)
    assert R.rihs01(R.STATUS_TYPE) == get_type_hash(
        R.STATUS_TYPE, msgs["GoalStatus"], msg_definitions(fresh, "std_msgs/msg/Header")[1])


def _strip(text: str) -> str:
    """A .msg text without comments and blank lines (the SDK's parser wants fields only)."""
    lines = [line.split("#", 1)[0].rstrip() for line in text.splitlines()]
    return "\n".join(line for line in lines if line.strip())


# -------------------------------------------------------------- attachment


def test_the_attachment_is_33_bytes_seq_stamp_16_gid():
    gid = bytes(range(16))
    data = R.Attachment(7, 1_700_000_000_123_456_789, gid).to_bytes()
    assert len(data) == 33
    assert data == struct.pack("<q", 7) + struct.pack("<q", 1_700_000_000_123_456_789) + b"\x10" + gid
    back = R.decode_attachment(data)
    assert (back.seq, back.stamp_ns, back.gid) == (7, 1_700_000_000_123_456_789, gid)
    for bad in (None, data[:32], data + b"\x00", data[:16] + b"\x0f" + gid):
        with pytest.raises(P.DecodeError):
            R.decode_attachment(bad)


def test_a_gid_is_16_bytes_and_differs_per_entity():
    a, b = R.gid("@ros2_lv/0/z/0/1/MP/%/%/n/%a/T_/H/q"), R.gid("@ros2_lv/0/z/0/2/MP/%/%/n/%a/T_/H/q")
    assert len(a) == len(b) == 16 and a != b


# ------------------------------------------ one message of each type, byte by byte


@pytest.fixture(scope="module")
def rosbags_store():
    """rosbags' Jazzy store with the interface package read from its .msg / .srv text here."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((R.INTERFACES / R.PACKAGE / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{R.PACKAGE}/msg/{path.stem}"))
    for path in sorted((R.INTERFACES / R.PACKAGE / "srv").glob("*.srv")):
        request, response = path.read_text().split("\n---\n")
        types.update(get_types_from_msg(request, f"{R.PACKAGE}/srv/{path.stem}_Request"))
        types.update(get_types_from_msg(response, f"{R.PACKAGE}/srv/{path.stem}_Response"))
    store.register(types)
    return store


def _time(store, sec, nanosec):
    return store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _header(store, sec, nanosec, frame):
    return store.types["std_msgs/msg/Header"](stamp=_time(store, sec, nanosec), frame_id=frame)


def test_twist_bytes_by_hand_and_by_rosbags(rosbags_store):
    data = R.encode_twist(0.25, -0.5)
    # CDR little-endian: encapsulation 00 01 00 00, then six float64 (linear xyz, angular xyz)
    assert data == b"\x00\x01\x00\x00" + struct.pack("<6d", 0.25, 0, 0, 0, 0, -0.5)
    V = rosbags_store.types["geometry_msgs/msg/Vector3"]
    msg = rosbags_store.types[R.TWIST_TYPE](linear=V(x=0.25, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=-0.5))
    assert data == bytes(rosbags_store.serialize_cdr(msg, R.TWIST_TYPE))
    assert R.decode_twist(data) == (0.25, -0.5)


def test_laser_scan_bytes(rosbags_store):
    ranges = np.array([1.5, np.inf, 0.25], dtype=np.float32)
    scan = P.Scan(12.5, 3, -0.5, 0.5, 0.05, 8.0, ranges)
    expected = rosbags_store.types[R.SCAN_TYPE](
        header=_header(rosbags_store, 12, 500_000_000, "base_link"), angle_min=-0.5, angle_max=0.5,
        angle_increment=0.5, time_increment=0.0, scan_time=0.0, range_min=0.05, range_max=8.0,
        ranges=ranges, intensities=np.zeros(0, dtype=np.float32))
    data = R.encode_scan(scan)
    assert data == bytes(rosbags_store.serialize_cdr(expected, R.SCAN_TYPE))
    back = R.decode_scan(data, 9)
    assert (back.stamp, back.seq) == (12.5, 9) and np.array_equal(back.ranges, ranges.astype(float))


def test_laser_scan_rep117_readings():
    scan = P.Scan(1.0, 0, 0.0, 0.1, 0.05, 8.0, np.array([np.nan, -np.inf, 2.0]))
    back = R.decode_scan(R.encode_scan(scan), 0)
    assert back.ranges[0] == np.inf and back.ranges[1] == pytest.approx(0.05) and back.ranges[2] == 2.0


def test_pose_with_covariance_bytes(rosbags_store):
    cov3 = [[0.01, 0.002, 0.0], [0.002, 0.02, 0.0], [0.0, 0.0, 0.003]]
    pose = P.Pose(3.25, 4, 1.0, -2.0, math.pi / 2, cov3)
    s = rosbags_store.types
    full = np.zeros(36)
    for i, a in enumerate((0, 1, 5)):
        for j, b in enumerate((0, 1, 5)):
            full[6 * a + b] = cov3[i][j]
    expected = s[R.POSE_TYPE](
        header=_header(rosbags_store, 3, 250_000_000, "map"),
        pose=s["geometry_msgs/msg/PoseWithCovariance"](
            pose=s["geometry_msgs/msg/Pose"](
                position=s["geometry_msgs/msg/Point"](x=1.0, y=-2.0, z=0.0),
                orientation=s["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(math.pi / 4),
                                                              w=math.cos(math.pi / 4))),
            covariance=full))
    data = R.encode_pose(pose)
    assert data == bytes(rosbags_store.serialize_cdr(expected, R.POSE_TYPE))
    back = R.decode_pose(data, 4)
    assert back.theta == pytest.approx(math.pi / 2) and back.cov == cov3 and (back.x, back.y) == (1.0, -2.0)


def test_clock_bytes(rosbags_store):
    expected = rosbags_store.types[R.CLOCK_TYPE](clock=_time(rosbags_store, 42, 100_000_000))
    data = R.encode_clock(42.1)
    assert data == bytes(rosbags_store.serialize_cdr(expected, R.CLOCK_TYPE))
    assert data == b"\x00\x01\x00\x00" + struct.pack("<iI", 42, 100_000_000)
    assert R.decode_clock(data) == pytest.approx(42.1)


def test_marker_detections_bytes(rosbags_store):
    s = rosbags_store.types
    markers = P.Markers(7.0, 2, [P.Detection(7, 1.25, -0.1, [[0.01, 0.0], [0.0, 0.002]])])
    expected = s[R.MARKERS_TYPE](
        header=_header(rosbags_store, 7, 0, "base_link"),
        detections=[s[f"{R.PACKAGE}/msg/MarkerDetection"](id=7, range=1.25, bearing=-0.1,
                                                         covariance=np.array([0.01, 0.0, 0.0, 0.002]))])
    data = R.encode_markers(markers)
    assert data == bytes(rosbags_store.serialize_cdr(expected, R.MARKERS_TYPE))
    assert R.decode_markers(data, 2) == markers


def test_goal_status_bytes(rosbags_store):
    expected = rosbags_store.types[R.STATUS_TYPE](stamp=_time(rosbags_store, 5, 0), goal_id="load-3",
                                                  state=2, reason="slipped")
    status = {"goal_id": "load-3", "state": "failed", "reason": "slipped", "stamp": 5.0}
    data = R.encode_status(status)
    assert data == bytes(rosbags_store.serialize_cdr(expected, R.STATUS_TYPE))
    assert R.decode_status(data) == status


def test_service_request_and_response_bytes(rosbags_store):
    s = rosbags_store.types
    load = s[f"{R.PACKAGE}/srv/msg/Load_Request"](marker_id=7)
    assert R.encode_load_request(7) == bytes(rosbags_store.serialize_cdr(load, f"{R.PACKAGE}/srv/msg/Load_Request"))
    unload = s[f"{R.PACKAGE}/srv/msg/Unload_Request"](x=1.0, y=2.0, theta=0.5, has_theta=True)
    assert R.encode_unload_request(1.0, 2.0, 0.5) == bytes(
        rosbags_store.serialize_cdr(unload, f"{R.PACKAGE}/srv/msg/Unload_Request"))
    reply = s[f"{R.PACKAGE}/srv/msg/Load_Response"](accepted=True, goal_id="g1", reason="")
    data = R.encode_goal_response("load", {"accepted": True, "goal_id": "g1", "reason": ""})
    assert data == bytes(rosbags_store.serialize_cdr(reply, f"{R.PACKAGE}/srv/msg/Load_Response"))
    assert R.decode_goal_response("load", data) == {"accepted": True, "goal_id": "g1", "reason": ""}
    assert P.decode_goal("unload", R.goal_request_to_namo("unload", R.encode_unload_request(1.0, 2.0))) == \
        {"x": 1.0, "y": 2.0}
    cancel = s[f"{R.PACKAGE}/srv/msg/CancelGoal_Request"](goal_id="g1")
    assert R.encode_cancel_request("g1") == bytes(
        rosbags_store.serialize_cdr(cancel, f"{R.PACKAGE}/srv/msg/CancelGoal_Request"))


# ---------------------------------------------------------------- malformed


@pytest.mark.parametrize("decode", [
    lambda d: R.decode_pose(d, 0), lambda d: R.decode_scan(d, 0), lambda d: R.decode_markers(d, 0),
    R.decode_twist, R.decode_clock, R.decode_status])
def test_malformed_cdr_raises_decode_error(decode):
    good = R.encode_pose(P.Pose(1.0, 0, 0.0, 0.0, 0.0))
    for bad in (b"", b"junk", good[:7], b"\x00\x01\x00\x00" + b"\xff" * 40):
        with pytest.raises(P.DecodeError):
            decode(bad)


def test_non_finite_fields_are_dropped_as_nonfinite():
    pose = bytearray(R.encode_pose(P.Pose(1.0, 0, 0.0, 0.0, 0.0)))
    x_at = 4 + 8 + 4 + 4  # header: stamp (8), frame_id "map" (4-byte length + 4 bytes), padding
    pose[x_at:x_at + 8] = struct.pack("<d", math.nan)
    with pytest.raises(P.DecodeError) as err:
        R.decode_pose(bytes(pose), 0)
    assert err.value.kind == "nonfinite"
    with pytest.raises(P.DecodeError) as err:
        R.decode_twist(R.encode_twist(math.inf, 0.0))
    assert err.value.kind == "nonfinite"


# -------------------------------------------------------------- bad input


def test_the_ros2_wire_refuses_lockstep_and_bad_names_as_bad_input(tmp_path, capsys):
    from namo_bt.config import ConfigError
    from namo_bt.mission import MissionOptions, run_mission
    from namo_sim.server import parse_args

    for argv, said in ((["--wire", "ros2"], "--clock realtime"),
                       (["--wire", "ros2", "--clock", "realtime", "--domain-id", "300"], "domain id"),
                       (["--wire", "ros2", "--clock", "realtime", "--namespace", "bad name"], "namespace")):
        with pytest.raises(SystemExit) as exit_:
            parse_args(argv)
        assert exit_.value.code == 2 and said in capsys.readouterr().err
    with pytest.raises(ConfigError) as err:
        run_mission(MissionOptions(scenario="room", wire="ros2", clock="lockstep", out=tmp_path / "r"))
    assert "realtime" in str(err.value)
    with pytest.raises(ConfigError):
        run_mission(MissionOptions(scenario="room", wire="ros2", clock="realtime", connect="tcp/127.0.0.1:1",
                                   reset=True, out=tmp_path / "r"))
