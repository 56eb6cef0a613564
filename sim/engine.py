"""The simulator: a thin facade over its parts, advanced tick by tick.

Parts: :mod:`sim.physics` (the PyBullet client, 100 Hz), :mod:`sim.world_builder` (bodies from
the world file), :mod:`sim.base` (the differential drive, contacts), :mod:`sim.sensing` with
:mod:`sim.sensors` (localisation, lidar, camera + ArUco), :mod:`sim.actions` (load / unload).

No transport here: outputs go to an ``emit(name, message)`` callback (``name`` is a key
relative to ``namo/<robot>``; the message a :class:`~namo_bt.transport.protocol.Pose`,
``Scan``, ``Markers``, or a dict: an action status, the clock, the truth, the diagnostics). Each
wire of :mod:`sim.server` encodes it its own way (:func:`~namo_bt.transport.protocol.encode_publication`
on the namo wire, CDR on the ROS 2 one) and owns the clock.

The robot clock is ``tick * DT`` (stamps are exact multiples of 10 ms). Rates: state/pose and
truth/pose 20 Hz (localisation.rate), lidar 10 Hz, camera 5 Hz, truth/mos and sim/clock 10 Hz,
truth/collisions 10 Hz and at every change of contact, diagnostics 1 Hz, each published at the
tick it falls due; with ``images`` (``namo-sim --images``) also the camera's whole frame on
sensors/image at ``camera.image_rate`` (1 Hz), rendered only then. MOs weigh 40 kg (scenario ``mass``) on friction 0.8: the robot cannot shove
them (314 N > 200 N); removing one needs ``load``.
"""

from __future__ import annotations

import collections
from typing import Any, Callable

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt.config import RobotConfig
from .truth import RobotTruth, load_truth_config
from namo_bt.world import Mission, Scenario, World, draw_mission, load_scenario, load_world

from . import physics, world_builder
from .actions import Goal, Manipulator
from .base import DRIVE_STREAM, Base
from .physics import DT, PHYSICS_HZ
from .sensing import Sensing

STATUSES_KEPT = 8  # goals whose latest status a re-claim is told (one mission runs one goal at a time)
SEQ_NAMES = ("pose", "scan", "markers", "image", "truth", "mos", "collisions", "diagnostics")


class Counters:
    """Dropped / rejected input, published on ``diagnostics``."""

    def __init__(self) -> None:
        # foreign / no_lease: refused by the command authority (sim/authority.py)
        self.cmd_vel = {"accepted": 0, "malformed": 0, "nonfinite": 0, "oversized": 0,
                        "version": 0, "stale": 0, "clamped": 0, "foreign": 0, "no_lease": 0}
        self.goals = {"accepted": 0, "rejected": 0, "malformed": 0, "nonfinite": 0,
                      "oversized": 0, "version": 0, "foreign": 0, "no_lease": 0}
        self.queries = {"malformed": 0, "errors": 0, "cmd_wait_timeouts": 0, "foreign": 0}

    def as_dict(self) -> dict:
        """The counters as the ``diagnostics`` payload names them."""
        return {"cmd_vel": dict(self.cmd_vel), "goals": dict(self.goals), "queries": dict(self.queries)}


class Simulator:
    """The robot process's world, robot, sensors and actions; one scenario at a time.

    Args:
        robot_cfg: robot.yaml (the spec)
        truth: robot-truth.yaml (noise, drift, slip; default: the shipped file)
        gui: open PyBullet's window
        emit: ``emit(key, message)`` for every publication (key relative to ``namo/<robot>``)
        images: publish the camera's whole frame (JPEG) on ``sensors/image`` at
            ``camera.image_rate`` (off: no frame is rendered for it)

    With :attr:`defer_images` (the lockstep server's), an image that falls due is rendered
    later, by :meth:`flush_image`: at the start of the next tick, before anything moves, or
    when the server calls it after a step's reply, so the executive ticks meanwhile. Either way
    it shows the scene of the tick it fell due at.
    """

    def __init__(self, robot_cfg: RobotConfig, gui: bool = False,
                 emit: Callable[[str, Any], None] | None = None, images: bool = False,
                 truth: RobotTruth | None = None):
        self.cfg = robot_cfg
        self.truth = truth if truth is not None else load_truth_config()
        self.gui = gui
        self.images = bool(images)
        self.defer_images = False
        self._image_due: tuple[float, int] | None = None  # (stamp [s], seq) of an image not rendered yet
        self.pb = physics.connect(gui)
        self.emit = emit or (lambda name, data: None)
        self._hung = False  # fault injection: a hung manipulator (sim/faults.py mute-actions)
        self.step_statuses: list[dict] = []  # action statuses published during the current step
        # the latest status of the last few goals, told again to a holder that re-claims the
        # robot after an outage (it missed what was published meanwhile)
        self.statuses: collections.OrderedDict[str, dict] = collections.OrderedDict()
        self.diagnostics_extra: Callable[[], dict] = dict  # more diagnostics blocks (the server's authority)
        self.sensing = Sensing(robot_cfg, self.truth)
        self.counters = Counters()
        self.scenario: Scenario | None = None
        self.world: World | None = None
        self.mission: Mission | None = None
        self.period = {  # [ticks]
            "pose": max(1, int(round(PHYSICS_HZ / robot_cfg.localisation.rate))),
            "scan": max(1, int(round(PHYSICS_HZ / robot_cfg.lidar.rate))),
            "camera": max(1, int(round(PHYSICS_HZ / robot_cfg.camera.rate))),
            "image": max(1, int(round(PHYSICS_HZ / robot_cfg.camera.image_rate))),
            "diagnostics": PHYSICS_HZ,
            "truth": PHYSICS_HZ // 10,  # truth/mos, truth/collisions, sim/clock: 10 Hz
        }

    @property
    def hung_manipulator(self) -> bool:
        """``--faults mute-actions``: goals are accepted but never finish (see :class:`Manipulator`)."""
        return self._hung

    @hung_manipulator.setter
    def hung_manipulator(self, hung: bool) -> None:
        self._hung = bool(hung)
        if self.mission is not None:
            self.actions.hung = self._hung

    # ------------------------------------------------------------------ reset

    def reset(self, scenario: str | Scenario, seed: int) -> Mission:
        """Load ``scenario`` (name, file or object) with ``seed`` and publish the first sensing.

        Files are read and checked before the world is touched: raises ConfigError on a bad
        file and the running scenario continues unchanged."""
        sc = load_scenario(scenario) if not isinstance(scenario, Scenario) else scenario
        world = load_world(sc.world)
        mission = draw_mission(sc, seed, world)
        self.flush_image()  # of the old scene, before it goes
        physics.reset_world(self.pb)
        self.scene = world_builder.build(self.pb, world, mission, floor_visual=self.gui)
        self.counters = Counters()
        self.base = Base(self.pb, self.cfg, mission.start, self.counters.cmd_vel,
                         rng=np.random.default_rng([int(seed), DRIVE_STREAM]), truth=self.truth.base)
        self.scenario, self.world, self.mission, self.seed = sc, world, mission, int(seed)
        self.tick = 0
        self.actions = Manipulator(self.pb, self.cfg, world, self.scene, self.base, self.seed,
                                   self._report_status, hung=self._hung)
        self.seqs = {k: 0 for k in SEQ_NAMES}
        self.statuses.clear()
        self.sensing.reset(self.seed)
        self._publish_due(force=True)
        return mission

    @property
    def stamp(self) -> float:
        """The robot clock [s]."""
        return round(self.tick * DT, 9)

    # ------------------------------------------------------------------- input

    @property
    def cmd_seq_seen(self) -> int:
        """The highest ``cmd/vel`` seq received so far (accepted, stale or dropped)."""
        return self.base.cmd_seq_seen

    def on_cmd_vel(self, payload: bytes) -> None:
        """Validate and apply a ``cmd/vel`` payload; bad ones are dropped and counted."""
        self.base.on_cmd_vel(payload, self.stamp)

    def goal(self, action: str, payload: bytes) -> bytes:
        """Handle an ``actions/<action>/goal`` request; returns the reply payload."""
        return self.actions.goal(action, payload, self.stamp, self.counters.goals)

    def cancel(self, action: str, payload: bytes | None) -> bytes:
        """Handle an ``actions/<action>/cancel`` request; returns the reply payload."""
        try:
            req = P.decode_cancel(payload)
        except P.DecodeError as exc:
            self.counters.queries["malformed"] += 1
            return P.encode_goal_reply(False, None, f"bad cancel: {exc.reason}")
        return P.encode_goal_reply(*self.actions.cancel(action, req["goal_id"]))

    def _report_status(self, g: Goal) -> None:
        status = P.decode_status(P.encode_status(g.goal_id, g.state, g.reason, self.stamp))  # as a client reads it
        self.step_statuses.append(status)
        self.statuses[g.goal_id] = status
        self.statuses.move_to_end(g.goal_id)
        while len(self.statuses) > STATUSES_KEPT:
            self.statuses.popitem(last=False)
        self.emit(f"actions/{g.action}/status", status)

    def recent_statuses(self) -> list[dict]:
        """The latest status of each of the last :data:`STATUSES_KEPT` goals, oldest first."""
        return [dict(s) for s in self.statuses.values()]

    # ------------------------------------------------------------------- step

    def step(self, dt: float) -> float:
        """Advance ``dt`` [s] (rounded to whole physics ticks); returns the new stamp [s]."""
        for _ in range(int(round(dt / DT))):
            self.advance()
        return self.stamp

    def advance(self) -> None:
        """One physics tick: MO weights, drive, physics, contacts, actions, sensing due."""
        self.flush_image()  # an image due at the last tick: nothing has moved since
        carried = self.actions.carried
        self.scene.apply_weights(self.pb, carried)
        self.base.load_mass = self.scene.mos[carried].mass if carried is not None else 0.0
        self.base.drive(self.stamp, hold=self.actions.busy())
        self.pb.stepSimulation()
        self.tick += 1
        self.base.after_tick(self.scene, self.actions.carried_body())
        self.actions.update(self.stamp)
        self._publish_due()

    # ---------------------------------------------------------------- sensing

    def _publish_due(self, force: bool = False) -> None:
        """Publish what falls due at this tick; truth/pose goes last, so a client that has the
        truth/pose of a stamp has everything published before it at that stamp."""
        t, per = self.tick, self.period
        pose_due = force or t % per["pose"] == 0
        if pose_due:
            self._pub_pose()
        if force or t % per["scan"] == 0:
            self._pub_scan()
        if force or t % per["camera"] == 0:
            self._pub_markers()
        if self.images and (force or t % per["image"] == 0):
            self._pub_image()
        if force or t % per["truth"] == 0:
            self._pub_truth_world()
            self.emit(P.SIM_CLOCK, {"stamp": self.stamp})
        elif self.base.collisions_changed:
            self._pub_collisions()
        if force or t % per["diagnostics"] == 0:
            self.publish_diagnostics()
        if pose_due:
            self._pub_truth_pose(with_score=force or t % PHYSICS_HZ == 0)

    def _next(self, name: str) -> int:
        s = self.seqs[name]
        self.seqs[name] = s + 1
        return s

    def _pub_pose(self) -> None:
        ex, ey, eth, cov = self.sensing.pose_estimate(self.base, self.stamp)
        self.emit(P.POSE, P.Pose(self.stamp, self._next("pose"), ex, ey, eth, cov))

    def _pub_scan(self) -> None:
        r = self.sensing.scan(self.pb, self.base)
        lidar, lc = self.sensing.lidar, self.cfg.lidar
        self.emit(P.SCAN, P.Scan(self.stamp, self._next("scan"), lidar.angle_min, lidar.angle_increment,
                                 lc.range_min, lc.range_max, r))

    def visible_detections(self) -> list[P.Detection]:
        """The camera's ArUco detections now (range [m], bearing [rad] from base_link, cov)."""
        return self.sensing.detections(self.pb, self.base, self.scene, self.actions.carried)

    def _pub_markers(self) -> None:
        dets = self.visible_detections()
        self.emit(P.MARKERS, P.Markers(self.stamp, self._next("markers"), dets))

    def _pub_image(self) -> None:
        self._image_due = (self.stamp, self._next("image"))
        if not self.defer_images:
            self.flush_image()

    def flush_image(self) -> None:
        """Render and publish the image that fell due, if one waits (:attr:`defer_images`):
        call it before the scene changes."""
        due, self._image_due = self._image_due, None
        if due is not None:
            self.emit(P.IMAGE, self.sensing.image(self.pb, self.base, *due))

    def _pub_truth_pose(self, with_score: bool = False) -> None:
        x, y, th = self.base.pose()
        # the localiser's score costs a percentile over the mission: once a second only
        score = {"localisation": self.sensing.localiser.score()} if with_score else {}
        v, w = self.base.velocity()
        self.emit(P.TRUTH_POSE, {
            "stamp": self.stamp, "seq": self._next("truth"), "x": x, "y": y, "theta": th,
            "v": v, "w": w, "distance": self.base.distance, "carrying": self.actions.carried,
            **score})

    def _pub_collisions(self) -> None:
        b = self.base
        b.collisions_changed = False
        self.emit(P.TRUTH_COLLISIONS, {
            "stamp": self.stamp, "seq": self._next("collisions"), **b.collisions,
            "in_contact": sorted({k[1] for k in b.contacts_now})})

    def _pub_truth_world(self) -> None:
        mos = []
        for mid, mo in sorted(self.scene.mos.items()):
            mx, my, mz, myaw = self.scene.mo_pose(self.pb, mid)
            mos.append({"marker_id": mid, "region": mo.truth.region, "x": mx, "y": my, "z": mz,
                        "yaw": myaw, "size": mo.size, "success_rate": mo.truth.success_rate,
                        "carried": mid == self.actions.carried})
        self.emit(P.TRUTH_MOS, {"stamp": self.stamp, "seq": self._next("mos"), "mos": mos})
        self._pub_collisions()

    def publish_diagnostics(self) -> None:
        """Publish ``diagnostics``: input counters, camera work, watchdog, load draws."""
        cam = self.sensing.camera
        self.emit(P.DIAGNOSTICS, {
            "stamp": self.stamp, "seq": self._next("diagnostics"), **self.counters.as_dict(),
            "camera": {"frames": cam.frames, "skipped": cam.skipped, "reused": cam.reused, "pixels": cam.pixels,
                       "images": cam.images},
            "last_cmd_age": self.base.last_cmd_age(self.stamp),
            "watchdog": self.base.watchdog(self.stamp),
            "loads": self.actions.outcomes.draws, **self.diagnostics_extra()})

    def mission_reply(self) -> dict:
        """The ``sim/reset`` / ``sim/mission`` reply: the current mission and stamp."""
        assert self.mission is not None
        return {"ok": True, "stamp": self.stamp, **self.mission.to_dict()}

    def close(self) -> None:
        """Disconnect from PyBullet (idempotent)."""
        self.pb.disconnect()
