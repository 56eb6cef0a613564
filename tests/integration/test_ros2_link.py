"""The ros2 wire between real processes: an independent rmw_zenoh-wire peer (zenoh-ros2-sdk)
sees the executive's node, topics and cmd_vel; malformed and foreign samples are dropped and
counted; a cut link is ridden through and a restarted node is not trusted (issue 29); a whole
room mission runs on the ros2 wire against ``namo-sim --wire ros2``."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

from namo_bt.transport import protocol as P
from namo_bt.transport import ros2 as R
from namo_bt.mission import MissionOptions, run_mission
from namo_bt.robot_process import free_port
from namo_bt.transport.link import RobotReplaced
from namo_bt.transport.ros2_wire import ros2_link
from netfaults import LinkProxy
from peers import msg_definitions, wait_ready


def test_a_ros2_peer_sees_the_executive_its_topics_and_its_cmd_vel(tmp_path):
    """rmw_zenoh's deployment: a router; namo-sim --wire ros2 and the executive's link on it;
    zenoh-ros2-sdk as a ROS 2 node on it, with its own hashes of rosbags' definitions."""
    from zenoh_ros2_sdk import ROS2Subscriber, ZenohSession, get_topic_info
    from zenoh_ros2_sdk.utils import get_type_hash

    port = free_port()
    router_ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "namo_bt.transport.router", "--listen", router_ep],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    robot = link = sub = sdk = None
    try:
        wait_ready(router, "namo-router ready")
        robot = subprocess.Popen([str(Path(sys.executable).with_name("namo-sim")), "--scenario", "room",
                                  "--seed", "1", "--clock", "realtime", "--wire", "ros2",
                                  "--listen", f"tcp/127.0.0.1:{free_port()}", "--connect", router_ep],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wait_ready(robot, "namo-sim ready")
        link = ros2_link(router_ep)
        assert link.wait_ready(10.0), "no amcl_pose from namo-sim --wire ros2 through the router"

        sdk = ZenohSession.get_instance("127.0.0.1", port)
        twist_def, twist_deps = msg_definitions(get_typestore(Stores.ROS2_JAZZY), R.TWIST_TYPE)
        twist_hash = get_type_hash(R.TWIST_TYPE, msg_definition=twist_def, dependencies=twist_deps)
        def asked_until(ask, shows, timeout: float = 10.0):
            """``ask()`` again until ``shows`` its answer or ``timeout`` [s] of wall time has gone
            (the graph is a real peer's, on no robot clock; a loaded peer can answer late)."""
            deadline = time.monotonic() + timeout
            while True:
                answer = ask()
                if shows(answer) or time.monotonic() > deadline:
                    return answer
                time.sleep(0.2)

        def topic_info(topic: str):
            """``ros2 topic info -v`` by the SDK, until publisher and subscriber show."""
            return asked_until(lambda: get_topic_info(topic, router_ip="127.0.0.1", router_port=port,
                                                      timeout=1.0, verbose=True),
                               lambda info: info is not None and bool(info.publishers and info.subscribers))

        # the graph: the executive's node, and its cmd_vel publisher with the type and hash
        info = topic_info("/cmd_vel")
        assert info is not None and info.publishers, "the SDK sees no publisher of /cmd_vel"
        pub = info.publishers[0]
        assert (pub.node_name, pub.topic_type, pub.type_hash) == ("namo_mission", R.TWIST_TYPE, twist_hash)
        assert any(s.node_name == "namo_sim" for s in info.subscribers)
        def node_names() -> set[str]:
            """``ros2 node list`` by liveliness."""
            return {str(r.ok.key_expr).rsplit("/", 1)[-1]
                    for r in sdk.liveliness.get("@ros2_lv/0/*/*/*/NN/**", timeout=2.0) if r.ok is not None}

        both = {"namo_mission", "namo_sim"}
        assert both <= asked_until(node_names, lambda nodes: both <= nodes)
        pose_info = topic_info("/amcl_pose")
        pose_def, pose_deps = msg_definitions(get_typestore(Stores.ROS2_JAZZY), R.POSE_TYPE)
        assert {(p.node_name, p.type_hash) for p in pose_info.publishers} == \
            {("namo_sim", get_type_hash(R.POSE_TYPE, msg_definition=pose_def, dependencies=pose_deps))}
        assert any(s.node_name == "namo_mission" for s in pose_info.subscribers)

        # the executive's cmd_vel, as a ROS 2 subscriber receives it
        got: list = []
        heard = threading.Event()

        def on_twist(msg) -> None:
            got.append((msg.linear.x, msg.angular.z))
            heard.set()

        for dep, text in twist_deps.items():  # the SDK's own type store learns them from rosbags
            sdk.register_message_type(text, dep)
        sub = ROS2Subscriber("/cmd_vel", R.TWIST_TYPE, on_twist, msg_definition=twist_def,
                             router_ip="127.0.0.1", router_port=port, type_hash=twist_hash)
        deadline = time.monotonic() + 10.0
        while not heard.is_set() and time.monotonic() < deadline:
            link.cmd_vel(0.25, 0.1)
            heard.wait(0.1)
        assert heard.is_set(), "the SDK received no cmd_vel from the executive"
        assert got[0] == (0.25, 0.1)
        link.stop()
    finally:
        for closer in (sub, link, sdk):
            if closer is not None:
                closer.close()
        for p in (robot, router):
            if p is not None:
                p.terminate()
                p.wait(10)


class FakeRobot:
    """A ROS 2 robot in this process: a Zenoh peer on loopback with an ``amcl_pose`` publisher
    (its liveliness token and rmw_zenoh's attachment), to feed the link exact bytes."""

    def __init__(self, endpoint: str | None = None, lease_ms: int | None = None):
        self.endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
        self.session = zenoh.open(P.zenoh_session_config(P.zenoh_config(listen=[self.endpoint],
                                                                        lease_ms=lease_ms)))
        zid = str(self.session.info.zid())
        self.token_key = R.entity_token(0, zid, 0, 1, "MP", "fake_robot", R.POSE, R.POSE_TYPE)
        self.gid = R.gid(self.token_key)
        self.node = self.session.liveliness().declare_token(R.node_token(0, zid, 0, "fake_robot"))
        self.token = self.session.liveliness().declare_token(self.token_key)
        self.pub = self.session.declare_publisher(R.topic_key(0, R.POSE, R.POSE_TYPE))

    def put(self, payload: bytes, seq: int | None, gid: bytes | None = None) -> None:
        att = None if seq is None else R.Attachment(seq, time.time_ns(), gid or self.gid).to_bytes()
        self.pub.put(payload, attachment=att)

    def close(self) -> None:
        self.session.close()


def _wait(condition, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)
    return condition()


def test_malformed_unattached_and_foreign_samples_are_dropped_and_counted():
    robot = FakeRobot()
    link = None
    try:
        link = ros2_link(robot.endpoint, claim_timeout=10.0)
        assert link.alive
        good = R.encode_pose(P.Pose(1.0, 0, 2.0, 3.0, 0.5))
        seq = 0
        deadline = time.monotonic() + 5.0
        while link.snapshot().pose is None and time.monotonic() < deadline:
            seq += 1  # the subscription may take a moment to reach the robot's session
            robot.put(good, seq)
            time.sleep(0.05)
        assert link.snapshot().pose is not None
        link.dropped.clear()
        robot.put(good[:-9] + b"\xff", seq + 1)  # truncated CDR
        robot.put(b"\x00\x01\x00\x00" + b"\xff" * 40, seq + 2)  # a string length past the end
        robot.put(good, None)  # no attachment: rmw_zenoh drops it too
        assert _wait(lambda: link.drop_report().get("amcl_pose:malformed", 0) >= 3)
        assert link.snapshot().pose.x == 2.0 and not link.snapshot().conflict
        robot.put(R.encode_pose(P.Pose(2.0, 0, 9.0, 9.0, 0.0)), seq + 3, gid=bytes(16))  # another publisher
        assert _wait(lambda: link.drop_report().get("amcl_pose:foreign", 0) == 1)
        assert link.snapshot().conflict == R.POSE
        robot.put(R.encode_pose(P.Pose(3.0, 0, 4.0, 5.0, 0.0)), seq + 4)  # the robot again: taken
        assert _wait(lambda: link.snapshot().pose.x == 4.0)
        report = link.drop_report()
        assert report["amcl_pose:malformed"] == 3 and report["amcl_pose:foreign"] == 1
        assert link.alive
        robot.token.undeclare()  # the robot's publisher goes: the robot is lost
        assert _wait(lambda: link.lost)
    finally:
        if link is not None:
            link.close()
        robot.close()


def test_a_cut_link_is_ridden_through_and_a_restarted_node_is_not_trusted():
    """Through a TCP proxy that cuts the link (both sides with a 1 s Zenoh lease): the pose
    publisher's token goes at the lease; back after the cut with the key it had, it is the
    same node, and the link trusts it again. A new node answering after a second cut (its
    session, so its token key, is another) is a replaced robot."""
    robot = FakeRobot(lease_ms=1000)
    proxy = LinkProxy(int(robot.endpoint.rsplit(":", 1)[1]))
    link = None

    def pose_after(seq: int, x: float) -> bool:
        """Put poses from ``seq`` on until one at ``x`` [m] is read (bounded)."""
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            robot.put(R.encode_pose(P.Pose(float(seq), 0, x, 0.0, 0.0)), seq)
            seq += 1
            if _wait(lambda: (link.snapshot().pose or P.Pose(0, 0, -1, 0, 0)).x == x, 0.1):
                return True
        return False

    try:
        link = ros2_link(proxy.endpoint, lease_ms=1000, claim_timeout=10.0)
        assert link.can_rejoin
        assert pose_after(1, 1.0)
        proxy.cut()
        assert _wait(lambda: link.lost, 10.0), "the cut was not noticed at the lease"
        assert link.dead() == "", "a cut link is not a dead robot (the proxy still accepts)"
        time.sleep(0.5)
        proxy.restore()
        assert link.wait_back(15.0), "the pose publisher's token did not come back"
        outage = link.rejoin(5.0)
        assert 0.5 < outage < 15.0 and link.alive and not link.lost
        assert pose_after(1000, 2.0), "no pose read after the rejoin"

        proxy.cut()  # a second outage, in which the robot process is replaced
        assert _wait(lambda: link.lost, 10.0)
        robot.close()
        robot = FakeRobot(endpoint=robot.endpoint, lease_ms=1000)
        proxy.restore()
        assert link.wait_back(15.0), "the new node's token did not come"
        with pytest.raises(RobotReplaced):
            link.rejoin(5.0)
        assert "new /amcl_pose publisher" in link.dead() and link.lost
    finally:
        if link is not None:
            link.close()
        robot.close()
        proxy.close()


def test_room_mission_on_the_ros2_wire(tmp_path):
    """The whole room mission: namo-mission --wire ros2 against namo-sim --wire ros2 (its own
    robot process), realtime at 4x; with the camera images (camera/image/compressed) recorded."""
    import cv2
    import numpy as np

    from bag_readers import read_mcap

    result = run_mission(MissionOptions(scenario="room", strategy="namounc", seed=1, clock="realtime", rtf=4.0,
                                        wire="ros2", out=tmp_path / "run", quiet=True, record_images=True))
    r = result.report
    assert r["success"], r["reason"]
    assert r["load_attempts"] >= 1  # the Load service and the goal status topic were used
    assert not any(k.endswith(":malformed") or k.endswith(":foreign") for k in r["dropped_messages"])
    assert (tmp_path / "run" / "report.json").is_file()
    images = [m for t, _, _, m in read_mcap(tmp_path / "run" / "mission.mcap") if t == "/camera/image/compressed"]
    # 1 Hz of robot time over the mission (the realtime robot's clock also ran before it started)
    assert len(images) >= r["mission_time"] - 2, (len(images), r["mission_time"])
    img = cv2.imdecode(np.frombuffer(bytes(images[-1].data), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (240, 320, 3)
