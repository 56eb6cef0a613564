"""The camera image of ``--record-images`` (issue 28): the robot's whole frame, JPEG-encoded,
on ``sensors/image``; its codec, the executive's admission of it (a malformed, replayed or
unsigned image is dropped and counted), the image in the bag, and that rendering it changes
nothing else the robot publishes."""

from __future__ import annotations

import math
import types

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bag_readers import STANDARD_TYPES, read_mcap, read_rosbags
from namo_bt.config import load_robot_config
from namo_bt.observe import rosmsg as R
from namo_bt.observe.bag import MissionRecorder
from namo_bt.transport import protocol as P
from namo_bt.transport.link import RobotLink
from namo_bt.transport.namo_wire import NamoWire

IMAGE_TOPIC = "/camera/image/compressed"


def _jpeg(w: int = 320, h: int = 240, seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    img = np.full((h, w, 3), 200, np.uint8)
    img[h // 3:, :] = rng.integers(0, 255, (h - h // 3, w, 3), dtype=np.uint8)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return buf.tobytes()


def _image(seq: int = 0, stamp: float = 1.0, data: bytes | None = None) -> P.Image:
    return P.Image(stamp, seq, 320, 240, "jpeg", _jpeg() if data is None else data)


# ---------------------------------------------------------------------------- codec


def test_an_image_goes_through_the_codec_byte_for_byte():
    img = _image(seq=7, stamp=12.34)
    back = P.decode_image(P.encode_image(img))
    assert back == img
    assert P.encode_publication(P.IMAGE, img) == P.encode_image(img)


@settings(max_examples=30, deadline=None)
@given(w=st.integers(1, 700), h=st.integers(1, 500), quality=st.integers(5, 100))
def test_the_jpeg_size_is_read_from_its_frame_header(w, h, quality):
    ok, buf = cv2.imencode(".jpg", np.zeros((h, w, 3), np.uint8), [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok and P.jpeg_size(buf.tobytes()) == (w, h)


def _header(**change) -> bytes:
    f = {"magic": P.IMAGE_MAGIC, "ver": P.SCHEMA_VERSION, "stamp": 1.0, "seq": 0, "w": 320, "h": 240,
         "fmt": b"jpeg"}
    f.update(change)
    body = change.pop("body", _jpeg())
    return P.IMAGE_HEADER.pack(f["magic"], f["ver"], 0, f["stamp"], f["seq"], f["w"], f["h"], f["fmt"],
                               change.get("size", len(body))) + body


@pytest.mark.parametrize("payload, kind, says", [
    (b"", "malformed", "shorter than its header"),
    (_header(magic=b"NSCN"), "malformed", "magic"),
    (_header(ver=P.SCHEMA_VERSION + 1), "version", "schema"),
    (_header(stamp=float("nan")), "nonfinite", "stamp"),
    (_header(w=0), "malformed", "0x240"),
    (_header(fmt=b"png\0"), "malformed", "format"),
    (_header(size=10), "malformed", "does not match"),
    (_header(body=b"\x89PNG\r\n\x1a\n" + bytes(100)), "malformed", "not a JPEG"),
    (_header(w=640), "malformed", "its JPEG (320, 240)"),
    (_header()[:-2], "malformed", "does not match"),  # truncated in flight
    (_header() + bytes(P.MAX_MESSAGE_BYTES), "oversized", "exceeds"),
])
def test_a_malformed_image_is_refused_with_its_reason(payload, kind, says):
    with pytest.raises(P.DecodeError) as err:
        P.decode_image(payload)
    assert err.value.kind == kind and says in err.value.reason, err.value.reason


def test_the_ros2_codec_carries_the_jpeg_and_its_stamp():
    img = _image(seq=3, stamp=5.25)
    back = R.ros2.decode_image(R.ros2.encode_image(img), seq=3)
    assert back == img
    bad = R.ros2.encode_image(P.Image(1.0, 0, 320, 240, "jpeg", b"\xff\xd8 not a jpeg \xff\xd9"))
    with pytest.raises(P.DecodeError):
        R.ros2.decode_image(bad, seq=0)


# ------------------------------------------------------------------------ admission


class _Wire(NamoWire):
    """The namo wire without its Zenoh session: the test hands samples to its callbacks."""

    def __init__(self):
        super().__init__(session=None)  # type: ignore[arg-type]
        self.grant = P.Grant("lease", b"c" * 32, b"s" * 32, 0.0)

    def open(self, link, claim_timeout):
        self._link = link

    def close(self, timeout):
        pass


def _sample(payload: bytes, key: bytes | None = b"s" * 32):
    att = None if key is None else types.SimpleNamespace(to_bytes=lambda: P.sign(key, payload))
    return types.SimpleNamespace(payload=types.SimpleNamespace(to_bytes=lambda: payload), attachment=att)


def test_the_link_admits_images_and_drops_and_counts_bad_ones():
    wire = _Wire()
    link = RobotLink(wire)
    on_image = wire._verified(P.IMAGE, wire._on_image)
    good = [_image(seq=i, stamp=float(i)) for i in range(3)]
    on_image(_sample(P.encode_image(good[0])))
    on_image(_sample(_header()[:-2]))  # malformed
    on_image(_sample(P.encode_image(good[0])))  # a repeat
    on_image(_sample(P.encode_image(good[1]), key=b"x" * 32))  # not signed by the robot
    on_image(_sample(P.encode_image(good[2])))
    taken = link.snapshot().images
    assert taken == (good[0], good[2])
    assert link.snapshot().images == ()  # handed out once
    report = link.drop_report()
    assert report[f"{P.IMAGE}:malformed"] == 1 and report[f"{P.IMAGE}:duplicate"] == 1
    assert report[f"{P.IMAGE}:foreign"] == 1 and link.snapshot().conflict == P.IMAGE
    assert link.received[P.IMAGE] == 2


# ---------------------------------------------------------------------------- bag


def _knowledge():
    from namo_bt.planning.grid import OccupancyGrid

    static = OccupancyGrid(np.zeros((20, 20), dtype=bool), 0.05, (0.0, 0.0))
    return types.SimpleNamespace(static=static, robot=load_robot_config(None), tracks={},
                                 estimators=types.SimpleNamespace(confidence=0.95), mo_radius=0.35,
                                 clearance=0.35, explored=types.SimpleNamespace(explored=np.zeros((20, 20), bool)))


def _record(path, images: bool, ticks: int = 30, warn=None) -> list[P.Image]:
    recorder = MissionRecorder(path, images=images, **({"warn": warn} if warn else {}))
    recorder.attach(_knowledge(), ["mission"])
    sent = []
    for i in range(ticks):
        t = 0.1 * i
        new = (_image(seq=len(sent), stamp=t, data=_jpeg(seed=i)),) if i % 10 == 0 else ()
        sent += new
        recorder.tick(t, P.Pose(t, i, 0.0, 0.0, 0.0), None, (0.0, 0.0), None, new)
    recorder.close()
    return sent


def _rotation(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_the_bag_holds_the_images_as_compressed_images_in_the_optical_frame(tmp_path):
    path = tmp_path / "mission.mcap"
    sent = _record(path, images=True)
    a, b = read_rosbags(path), read_mcap(path)
    for reading in (a, b):
        types_seen = {t: ty for t, ty, _, _ in reading}
        assert types_seen[IMAGE_TOPIC] == "sensor_msgs/msg/CompressedImage"
        assert set(types_seen) - {IMAGE_TOPIC} <= set(STANDARD_TYPES)
        got = [(ns, m) for t, _, ns, m in reading if t == IMAGE_TOPIC]
        assert [ns for ns, _ in got] == [round(i.stamp * 1e9) for i in sent]
        assert [bytes(m.data) for _, m in got] == [i.data for i in sent]
        assert {m.format for _, m in got} == {"jpeg"} and {m.header.frame_id for _, m in got} == {R.OPTICAL}
        decoded = cv2.imdecode(np.frombuffer(bytes(got[0][1].data), np.uint8), cv2.IMREAD_COLOR)
        assert decoded.shape == (240, 320, 3)
    static = [m for t, _, _, m in a if t == "/tf_static"][0]
    frames = {tf.child_frame_id: tf for tf in static.transforms}
    cam = load_robot_config(None).camera
    link_tf, optical_tf = frames[R.CAMERA], frames[R.OPTICAL]
    assert (link_tf.header.frame_id, optical_tf.header.frame_id) == (R.BASE, R.CAMERA)
    t = link_tf.transform.translation
    assert (t.x, t.y, t.z) == pytest.approx((cam.mount_x, 0.0, cam.mount_height))
    # the optical axis (z of the optical frame) looks ahead, pitched down; image x is the robot's right
    to_base = _rotation(link_tf.transform.rotation) @ _rotation(optical_tf.transform.rotation)
    assert to_base @ [0, 0, 1] == pytest.approx([math.cos(cam.pitch), 0.0, -math.sin(cam.pitch)], abs=1e-12)
    assert to_base @ [1, 0, 0] == pytest.approx([0.0, -1.0, 0.0], abs=1e-12)
    assert to_base @ [0, 1, 0] == pytest.approx([-math.sin(cam.pitch), 0.0, -math.cos(cam.pitch)], abs=1e-12)


def test_without_images_the_bag_has_no_image_topic_and_no_camera_frames(tmp_path):
    path = tmp_path / "mission.mcap"
    _record(path, images=False)
    a = read_rosbags(path)
    assert IMAGE_TOPIC not in {t for t, _, _, _ in a}
    static = [m for t, _, _, m in a if t == "/tf_static"][0]
    assert {tf.child_frame_id for tf in static.transforms} == {"odom", "laser"}


def test_a_recording_asked_for_images_that_got_none_says_so(tmp_path):
    said: list[str] = []
    recorder = MissionRecorder(tmp_path / "mission.mcap", warn=said.append, images=True)
    recorder.attach(_knowledge(), ["mission"])
    for i in range(5):  # a robot process started without --images: no image comes
        recorder.tick(0.1 * i, P.Pose(0.1 * i, i, 0.0, 0.0, 0.0), None, (0.0, 0.0))
    recorder.close()
    assert len(said) == 1 and "no camera image" in said[0] and "--images" in said[0], said
    said.clear()
    _record(tmp_path / "with.mcap", images=True, warn=said.append)  # images came: nothing to say
    assert said == []


@settings(max_examples=50, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), pitch=st.floats(-1.5, 1.5), roll=st.floats(-math.pi, math.pi))
def test_a_frames_quaternion_is_ros_rpy(yaw, pitch, roll):
    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    q = R._quat(yaw, pitch, roll)
    assert q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0)
    assert _rotation(q) == pytest.approx(rz(yaw) @ ry(pitch) @ rx(roll), abs=1e-9)


# ---------------------------------------------------------------------- the robot


def _publications(images: bool, defer: bool = False, seconds: float = 3.0) -> list[tuple[str, bytes]]:
    """What the robot publishes turning on the spot for ``seconds`` in steps of 0.3 s (an image
    falls due at a step's end, at 0, 3 s, and inside a step, at 1, 2 s); ``defer``: as the
    lockstep server renders images (after each step, or at the next tick)."""
    from namo_sim.engine import Simulator

    out: list[tuple[str, bytes]] = []
    sim = Simulator(load_robot_config(None), emit=lambda name, msg: out.append((name, P.encode_publication(name, msg))),
                    images=images)
    sim.defer_images = defer
    try:
        sim.reset("room", 1)
        sim.flush_image()
        for k in range(int(round(seconds / 0.3))):  # turning: the view changes every tick
            sim.on_cmd_vel(P.encode_cmd_vel(P.CmdVel(k, 0.0, 0.6)))
            sim.step(0.3)
            sim.flush_image()
    finally:
        sim.close()
    return out


def test_the_robot_renders_images_only_when_asked_and_they_change_nothing_else():
    off, on = _publications(False), _publications(True)
    images = [P.decode_image(d) for n, d in on if n == P.IMAGE]
    assert not any(n == P.IMAGE for n, _ in off)
    assert [i.stamp for i in images] == [0.0, 1.0, 2.0, 3.0] and [i.seq for i in images] == [0, 1, 2, 3]

    def others(pubs):  # diagnostics count the images rendered: the one difference allowed
        return [(n, d) for n, d in pubs if n not in (P.IMAGE, P.DIAGNOSTICS)]

    assert others(on) == others(off)  # byte for byte: same draws, same physics, same detections
    deferred = _publications(True, defer=True)
    assert others(deferred) == others(off)
    # rendered later, at the step's end or the next tick: still the scene of the tick it fell due
    assert [(n, d) for n, d in deferred if n == P.IMAGE] == [(n, d) for n, d in on if n == P.IMAGE]
    first = cv2.imdecode(np.frombuffer(images[0].data, np.uint8), cv2.IMREAD_COLOR)
    last = cv2.imdecode(np.frombuffer(images[-1].data, np.uint8), cv2.IMREAD_COLOR)
    assert first.shape == (240, 320, 3) and (images[0].width, images[0].height) == (320, 240)
    assert first.std() > 10  # walls, floor and the MO: not a blank frame
    assert np.abs(first.astype(int) - last.astype(int)).mean() > 1  # the robot turned: another view
