"""``mission.mcap``: the mission as a rosbag2 bag (MCAP storage), and the same messages live.

The tick loop hands the recorder what it saw (:meth:`MissionRecorder.tick`), the event log its
events (:meth:`MissionRecorder.event`: plans, decisions, stock poses) and the status tracker
the tree's status changes (:meth:`MissionRecorder.status`). Each call turns what it needs into
ROS 2 messages (:mod:`namo_bt.observe.rosmsg`, about 0.3 ms a tick) and puts them on a queue;
one writer thread writes them into the bag (:mod:`namo_bt.observe.mcap_bag`) and to a live
Foxglove server (:mod:`namo_bt.observe.foxglove_live`). So:

- recording only observes: it takes no random draw, sends nothing to the robot and does not
  wait for anything in the tick loop (a lockstep mission is the same with and without it);
- it never harms the mission: a bag that cannot be opened or written is a warning and the
  mission goes on unrecorded (a queue that overflows drops messages, counted and said once);
- the writer thread is the only one that touches the file and it is never interrupted (Python
  delivers Ctrl-C and SIGTERM to the main thread), so the bag is finished, readable, after
  Ctrl-C and after a lost robot; a recorder nobody closed is closed when the interpreter exits.

Topics, on the robot clock (:data:`namo_bt.observe.rosmsg.TOPICS`): ``/tf`` (``odom ->
base_link`` of the pose estimate every tick, ``map -> base_link_truth`` of the robot process's
truth: evaluation only), ``/tf_static`` (``map -> odom`` identity, ``base_link -> laser``),
``/map`` (the prior map, once, latched), ``/explored`` (the camera's explored area, each second
it grew), ``/scan`` and ``/pose`` (each new one), ``/cmd_vel`` (the command of each tick),
``/plan`` (each planned path), ``/mos`` (each MO's belief, keep-out region and SR belief, stock
poses: at each change of an MO's state, else each second it changed), ``/decisions`` (each decision) and
``/bt/status`` (each tick that changed a node's status), JSON in ``std_msgs/String``; and
``/distance`` (``std_msgs/Float64``: the distance driven so far as the report counts it [m],
each time it grew, for the layout's plot of distance against mission time). With ``images``
(``--record-images``) also ``/camera/image/compressed`` (``sensor_msgs/CompressedImage``, JPEG,
each image the robot process published, about 1 Hz, stamped when it was taken, frame
``camera_optical_frame``) and the camera's static frames on ``/tf_static``.
"""

from __future__ import annotations

import atexit
import functools
import logging
import math
import queue
import sys
import threading
import traceback
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from namo_bt.observe import rosmsg as R

log = logging.getLogger("namo_bt.observe.bag")

BAG_FILE = "mission.mcap"
QUEUE_ITEMS = 4000  # items waiting for the writer thread; past it new ones are dropped (counted)
CHUNK_BYTES = 1 << 20  # [B] uncompressed messages per chunk (rosbag2's MCAP default is 768 KiB to 1 MiB)
CLOSE_TIMEOUT = 30.0  # [s wall] to let the writer thread finish the bag at the end
MOS_PERIOD = 1.0  # [s robot clock] /mos at least this often while MOs are known
EXPLORED_PERIOD = 1.0  # [s robot clock] /explored at most this often (when it grew)
BELIEF_POINTS = 32  # points of an outline (1.3 mm off the true ellipse of a 10 cm semi-axis)
STATUS_NAMES = {0: "IDLE", 1: "RUNNING", 2: "SUCCESS", 3: "FAILURE", 4: "SKIPPED"}
_STOP = ("stop",)
WARM_UP_TIMEOUT = 30.0  # [s wall] a recorder waits for the codec's warm-up at most this long
_warm_up_thread: threading.Thread | None = None  # the last warm_up(), waited for by a recorder


class LiveSink(Protocol):
    """Where the messages also go live (:class:`namo_bt.observe.foxglove_live.LiveServer`)."""

    def wants(self, topic: str) -> bool: ...

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None: ...

    def latch(self, topic: str, log_time_ns: int, data: bytes) -> None: ...

    def fresh(self, topic: str) -> bool: ...

    def close(self) -> None: ...


def warm_up() -> threading.Thread:
    """Prepare the bag's codec (:func:`namo_bt.observe.rosmsg.warm_up`) and import the bag
    writer's modules, in a daemon thread started now; the mission calls it before its robot
    process starts, which the main thread waits for anyway. A :class:`MissionRecorder` made
    after it waits for it (:data:`WARM_UP_TIMEOUT`). A failure here is met again, and said,
    when the bag is written."""

    def run() -> None:
        try:
            R.warm_up()
            import mcap.writer  # noqa: F401 - with zstandard: the writer thread then imports nothing

            from namo_bt.observe import mcap_bag  # noqa: F401
        except Exception as exc:  # noqa: BLE001 - only a head start: the recorder says what fails
            log.info("recording: warm-up failed: %s: %s", type(exc).__name__, exc)

    global _warm_up_thread
    thread = threading.Thread(target=run, name="mission-recorder-warm-up", daemon=True)
    thread.start()
    _warm_up_thread = thread
    return thread


def _wait_for_warm_up() -> None:
    """Let the warm-up thread (if one runs) finish before the writer thread starts and the
    tick loop encodes, so that no thread of the recorder imports a module while the mission
    runs. Why: Ctrl-C and SIGTERM raise in the main thread wherever it is, and Python 3.11's
    import locks are not safe against an exception raised while two threads import (CPython
    gh-91351 fixed races of that code in 3.12). A Ctrl-C once left the writer thread waiting
    for more than 30 s on a loaded machine (not reproduced); this is the likeliest cause the
    code shows, and the writer's stack is logged if it happens again (:meth:`close`)."""
    thread = _warm_up_thread
    if thread is not None and thread.is_alive():
        thread.join(WARM_UP_TIMEOUT)
        if thread.is_alive():
            log.warning("recording: the codec's warm-up still runs after %.0f s", WARM_UP_TIMEOUT)


def _never_raises(method):
    """A recorder method the mission calls: whatever goes wrong in it is said once (and logged)
    and the mission goes on; Ctrl-C (not an ``Exception``) still reaches the tick loop."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - recording never harms the mission
            log.warning("recording: %s failed", method.__name__, exc_info=True)
            if not self._broken:
                self._broken = True
                self._say(f"{method.__name__} failed ({type(exc).__name__}: {exc}); the mission goes on")
    return guarded


def _ns(stamp: float) -> int:
    """Robot-clock seconds as integer nanoseconds (MCAP log time)."""
    return max(int(round(stamp * 1e9)), 0)


class MissionRecorder:
    """Records the mission into ``path`` (None: no bag) and to ``live`` (None: no server).

    Args:
        path: the bag file (``<run directory>/mission.mcap``), or None
        live: the live server, or None
        warn: says a problem to the user (a console warning); called from any thread
        queue_items: items the writer thread may lag behind by
        images: record the camera images too (``--record-images``: the topic
            :data:`~namo_bt.observe.rosmsg.IMAGE_TOPIC` and the camera's static frames)
    """

    def __init__(self, path: Path | None, live: LiveSink | None = None,
                 warn: Callable[[str], None] = log.warning, queue_items: int = QUEUE_ITEMS,
                 images: bool = False):
        self.path = path
        self.live = live
        self.warn = warn
        self.images = bool(images)
        self.topics = R.topics(self.images)
        self.images_recorded = 0
        self.dropped = 0
        self.error: str | None = None
        self._bag: Any = None
        self._file: Any = None
        self._queue: queue.Queue = queue.Queue(maxsize=queue_items)
        self._closed = False
        self._broken = False  # a recorder method failed once (said once)
        # what the tick loop last handed on (read and written by the tick loop's thread only)
        self._pose_seq = self._scan_seq = -1
        self._truth_stamp = -math.inf
        self._mos_at = self._explored_at = -math.inf
        self._mos_key: tuple = ()
        self._mos_last: list = []
        self._mos_stock = 0
        self._explored_n = -1
        self._knowledge: Any = None
        self._truth: Any = None
        self._static_sent = False
        self._distance: float | None = None
        self._names: list[str] = []
        self._stock: list[tuple[int, float, float]] = []
        if path is not None:
            self._open(path)
        _wait_for_warm_up()
        # a daemon, finished by close() or at the latest when the interpreter exits (atexit
        # runs before daemon threads are stopped): a recorder never keeps a process alive
        self._thread = threading.Thread(target=self._run, name="mission-recorder", daemon=True)
        self._thread.start()
        atexit.register(self.close)

    # ------------------------------------------------------------------ the mission's side

    @_never_raises
    def attach(self, knowledge: Any, node_names: list[str], truth: Any = None) -> None:
        """The world model to read the map, MOs and explored area from, the name of each node
        by uid (from 1), and where the true pose is read (an object with ``latest_pose``:
        :class:`~namo_bt.observe.recording.TruthRecorder`; evaluation only)."""
        self._knowledge = knowledge
        self._names = list(node_names)
        self._truth = truth

    @_never_raises
    def tick(self, stamp: float, pose: Any, scan: Any, command: tuple[float, float] | None,
             distance: float | None = None, images: tuple = ()) -> None:
        """What the tick at robot time ``stamp`` [s] saw and did: the pose estimate and scan it
        ticked on (each recorded when new), the velocity command it left set ``(v [m/s],
        w [rad/s])`` and the distance driven so far [m] (as the report counts it, recorded when
        it grew); with them the latest true pose, and the camera images that came since the
        last tick (:class:`~namo_bt.transport.protocol.Image`, each at its own stamp; recorded
        with ``images`` only). The first tick also records the static messages (the prior map,
        the static frames)."""
        if self._closed:
            return
        k = self._knowledge
        if k is not None and not self._static_sent:
            self._static_sent = True
            static = k.static
            lidar_z = float(getattr(getattr(k.robot, "lidar", None), "height", 0.0) or 0.0)
            cam = getattr(k.robot, "camera", None) if self.images else None
            camera = None if cam is None else (float(cam.mount_x), float(cam.mount_height), float(cam.pitch))
            self._put(("static", stamp, static.occupied.copy(), static.resolution, static.origin, lidar_z,
                       camera))
        truth = getattr(self._truth, "latest_pose", None)
        new_pose = pose if pose is not None and pose.seq != self._pose_seq else None
        new_scan = scan if scan is not None and scan.seq != self._scan_seq else None
        new_truth = truth if truth is not None and float(truth[0]) > self._truth_stamp else None
        if new_pose is not None:
            self._pose_seq = pose.seq
        if new_scan is not None:
            self._scan_seq = scan.seq
        if new_truth is not None:
            self._truth_stamp = float(new_truth[0])
        new_distance = distance if distance is not None and distance != self._distance else None
        if new_distance is not None:
            self._distance = distance
        self._put(("tick", stamp, new_pose, new_scan, command, new_truth, new_distance))
        if self.images:
            for image in images:
                self._put(("image", image.stamp, image))
        if k is None:
            return
        key = tuple((mid, t.state) for mid, t in sorted(k.tracks.items()))
        if self.live is not None and self.live.fresh("/mos"):
            self._mos_key, self._mos_last = (), []  # a new viewer: the MOs again, changed or not
        if (k.tracks or self._stock) and (key != self._mos_key or stamp - self._mos_at >= MOS_PERIOD) \
                and self._wanted("/mos"):
            self._mos_key, self._mos_at = key, stamp
            tracks = [(mid, t.state, t.mean.copy(), t.cov.copy(), t.belief.alpha, t.belief.beta)
                      for mid, t in sorted(k.tracks.items())]
            if not _same_tracks(tracks, self._mos_last) or len(self._stock) != self._mos_stock:
                # markers stay drawn until the next array: an unchanged one need not be sent again
                self._mos_last, self._mos_stock = tracks, len(self._stock)
                self._put(("mos", stamp, tracks, list(self._stock), k.estimators.confidence,
                           k.mo_radius + k.clearance))
        if stamp - self._explored_at >= EXPLORED_PERIOD and self._wanted("/explored"):
            explored = k.explored.explored
            n = int(np.count_nonzero(explored))
            if n != self._explored_n:
                self._explored_n, self._explored_at = n, stamp
                self._put(("explored", stamp, k.static.occupied, explored.copy(), k.static.resolution,
                           k.static.origin))

    @_never_raises
    def event(self, e: dict) -> None:
        """A mission event as written to ``events.jsonl`` (plain JSON data): a successful
        ``plan`` is a ``/plan``, a ``decision`` a ``/decisions``, a ``stock`` pose joins ``/mos``."""
        kind = e.get("event")
        if kind == "plan" and e.get("ok") and e.get("vertices"):
            self._put(("plan", float(e["t"]), e["vertices"]))
        elif kind == "decision":
            self._put(("decision", float(e["t"]), {k: v for k, v in e.items() if k != "event"}))
        elif kind == "stock" and e.get("ok"):
            self._stock.append((int(e["mo"]), float(e["x"]), float(e["y"])))
            self._mos_key = ()  # drawn at the next tick

    @_never_raises
    def status(self, stamp: float, changes: list[tuple[int, int]]) -> None:
        """A :class:`~namo_bt.observe.groot2.StatusTrack` sink: the nodes whose status changed
        in the tick at ``stamp`` [s], ``(uid, BT.CPP status)``."""
        names = self._names
        self._put(("status", stamp, {"stamp": stamp, "changes": [
            {"uid": uid, "node": names[uid - 1] if 0 < uid <= len(names) else str(uid),
             "status": STATUS_NAMES.get(status, str(status))} for uid, status in changes]}))

    def close(self) -> None:
        """Let the writer thread write what is queued and finish the bag (at most
        :data:`CLOSE_TIMEOUT` of wall time); then the live server stops."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            self._queue.put(_STOP, timeout=CLOSE_TIMEOUT)
        except queue.Full:
            self._say(f"the recorder's queue stayed full: {self.path} may miss its end")
        self._thread.join(CLOSE_TIMEOUT)
        if self._thread.is_alive():  # a slow disk: waited for once more when the process exits
            atexit.register(self._thread.join, CLOSE_TIMEOUT)
            # where it waits, for the one who reads the log: seen once on a loaded machine after
            # a Ctrl-C, not reproduced
            frame = sys._current_frames().get(self._thread.ident or -1)
            log.warning("recording: the bag writer thread is still at:\n%s",
                        "".join(traceback.format_stack(frame)) if frame is not None else "(no frame)")
            self._say(f"the bag writer did not finish within {CLOSE_TIMEOUT:.0f} s: {self.path} "
                      "is finished when the process exits")
        if self.dropped:
            self._say(f"{self.dropped} batches of messages were not recorded: the bag writer fell behind")
        if self.images and self.images_recorded == 0 and self._static_sent:
            self._say(f"no camera image came to record on {R.IMAGE_TOPIC.name}: the robot publishes "
                      "them only when asked (namo-sim --images)")

    def __enter__(self) -> "MissionRecorder":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _say(self, message: str) -> None:
        try:
            self.warn(f"namo-mission: warning: recording: {message}")
        except Exception:  # noqa: BLE001 - a warning that cannot be said must not end the mission
            log.warning("recording: %s", message)

    def _open(self, path: Path) -> None:
        """Open the file now (a folder that cannot take it is said at once); the bag's header
        and schemas are written by the writer thread (:meth:`_start_bag`)."""
        try:
            self._file = open(path, "wb")
        except OSError as exc:
            self._fail(f"cannot open {path} ({exc}); the mission goes on without a bag")

    def _start_bag(self) -> None:
        """In the writer thread: the bag's header, schemas and channels. Loading the message
        definitions (rosbags' type store, about 0.5 s) happens here, beside the mission's
        start-up rather than in it."""
        from namo_bt.observe.mcap_bag import BagWriter

        try:
            self._bag = BagWriter(self._file, topics=self.topics, chunk_size=CHUNK_BYTES)
        except (OSError, ImportError, ValueError, RuntimeError) as exc:
            self._fail(f"cannot write {self.path} ({exc}); the mission goes on without a bag")

    def _fail(self, message: str) -> None:
        """The bag is given up (the mission goes on): said once, the file closed."""
        if self.error is None:
            self.error = message
            self._say(message)
        self._bag = None
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass
            self._file = None

    def _put(self, item: tuple) -> None:
        """Encode ``item`` now, in the caller's thread, and queue its messages for the writer.

        Encoding here costs the tick about 0.3 ms (CDR of the tick's four messages); done in
        the writer thread it cost more: that thread then held the interpreter lock when the
        tick loop's step reply (or Zenoh's callback) needed it, a wait of up to the switch
        interval (5 ms) each time. The writer thread keeps what may block: the file, zstd."""
        try:
            messages = list(self._messages(item))
        except Exception as exc:  # noqa: BLE001 - recording never harms the mission
            log.warning("recording: a %s item not recorded: %s: %s", item[0], type(exc).__name__, exc,
                        exc_info=True)
            return
        if not messages:
            return
        try:
            self._queue.put_nowait(messages)
        except queue.Full:
            self.dropped += 1
            if self.dropped == 1:
                self._say("the bag writer fell behind; messages are dropped until it catches up")

    def _run(self) -> None:
        """The writer thread: the queued messages into the bag and to the live server."""
        if self._file is not None:
            self._start_bag()
        while True:
            item = self._queue.get()
            if item is _STOP:
                break
            try:
                for topic, stamp, data in item:
                    self._write(topic, stamp, data)
            except Exception as exc:  # noqa: BLE001 - recording never harms the mission
                log.warning("recording: messages not recorded: %s: %s", type(exc).__name__, exc, exc_info=True)
        if self._bag is not None:
            try:
                self._bag.finish()
                self._file.close()
                self._file = None
            except OSError as exc:
                self._fail(f"cannot finish {self.path} ({exc}): the bag is incomplete")
        if self.live is not None:
            self.live.close()

    def _write(self, topic: str, stamp: float, data: bytes) -> None:
        ns = _ns(stamp)
        if self._bag is not None:
            try:
                self._bag.write(topic, ns, data)
            except OSError as exc:
                self._fail(f"cannot write {self.path} ({exc}); the mission goes on, the rest unrecorded")
        if self.live is not None:
            if topic in ("/map", "/tf_static"):
                self.live.latch(topic, ns, data)
            elif self.live.wants(topic):
                self.live.write(topic, ns, data)

    def _wanted(self, *topics: str) -> bool:
        """Whether a message on any of ``topics`` goes anywhere (skip encoding otherwise)."""
        bag = self._file is not None or self._bag is not None  # opened, or started by the writer
        return bag or (self.live is not None and any(self.live.wants(t) for t in topics))

    def _messages(self, item: tuple):
        """The (topic, robot time [s], CDR) of one queued item."""
        kind, stamp = item[0], item[1]
        if kind == "tick":
            _, _, pose, scan, command, truth, distance = item
            if not self._wanted("/tf", "/pose", "/scan", "/cmd_vel", "/distance"):
                return
            frames = []
            if pose is not None:
                frames.append(R.Frame(pose.stamp, R.ODOM, R.BASE, pose.x, pose.y, pose.theta))
            if truth is not None:
                frames.append(R.Frame(truth[0], R.MAP, R.TRUTH, truth[1], truth[2], truth[3]))
            if frames:
                yield "/tf", stamp, R.tf(frames)
            if pose is not None:
                yield "/pose", stamp, R.ros2.encode_pose(pose, R.MAP)
            if scan is not None:
                yield "/scan", stamp, R.ros2.encode_scan(scan, R.LASER)
            if command is not None:
                yield "/cmd_vel", stamp, R.twist_stamped(stamp, command[0], command[1])
            if distance is not None:
                yield "/distance", stamp, R.float64(distance)
        elif kind == "static":
            _, _, occupied, resolution, origin, lidar_z, camera = item
            frames = [R.Frame(stamp, R.MAP, R.ODOM, 0.0, 0.0, 0.0), R.Frame(stamp, R.BASE, R.LASER, 0.0, 0.0, 0.0, lidar_z)]
            if camera is not None:
                frames += R.camera_frames(stamp, *camera)
            yield "/tf_static", stamp, R.tf(frames)
            yield "/map", stamp, R.occupancy_grid(stamp, R.static_values(occupied), resolution, origin)
        elif kind == "explored":
            _, _, occupied, explored, resolution, origin = item
            if self._wanted("/explored"):
                yield "/explored", stamp, R.occupancy_grid(stamp, R.explored_values(occupied, explored),
                                                           resolution, origin)
        elif kind == "mos":
            _, _, tracks, stock, confidence, margin = item
            if self._wanted("/mos"):
                yield "/mos", stamp, R.mo_markers(stamp, _mo_views(tracks, confidence, margin), stock)
        elif kind == "plan":
            if self._wanted("/plan"):
                yield "/plan", stamp, R.path(stamp, item[2])
        elif kind == "decision":
            if self._wanted("/decisions"):
                yield "/decisions", stamp, R.string(item[2])
        elif kind == "status":
            if self._wanted("/bt/status"):
                yield "/bt/status", stamp, R.string(item[2])
        elif kind == "image":
            if self._wanted(R.IMAGE_TOPIC.name):
                self.images_recorded += 1
                yield R.IMAGE_TOPIC.name, stamp, R.ros2.encode_image(item[2], R.OPTICAL)


def _same_tracks(a: list, b: list) -> bool:
    """Whether two copies of the tracks (id, state, mean, cov, alpha, beta) are equal."""
    return len(a) == len(b) and all(
        x[0] == y[0] and x[1] == y[1] and x[4:] == y[4:] and np.array_equal(x[2], y[2])
        and np.array_equal(x[3], y[3]) for x, y in zip(a, b, strict=True))


@lru_cache(maxsize=256)
def _sr_interval(alpha: float, beta: float, confidence: float) -> tuple[float, float]:
    from namo_bt.estimators.removal import success_interval

    sr = success_interval(alpha, beta, confidence)
    return float(sr.lo), float(sr.hi)


def _mo_views(tracks: list, confidence: float, margin: float) -> list[R.MoView]:
    """The MOs' outlines and SR intervals (in the writer thread: the tick loop only copied)."""
    from namo_bt.estimators.observation import belief_ellipse

    views = []
    for mid, state, mean, cov, alpha, beta in tracks:
        e = belief_ellipse(mean, cov, confidence)
        views.append(R.MoView(int(mid), str(state), e.boundary(BELIEF_POINTS), e.boundary(BELIEF_POINTS, margin),
                              (float(mean[0]), float(mean[1])), float(alpha), float(beta),
                              _sr_interval(float(alpha), float(beta), float(confidence))))
    return views
