"""The simulator: PyBullet world, robot, sensors and actions, advanced tick by tick.

No transport here: outputs go to an ``emit(name, payload_bytes)`` callback (``name`` is a key
relative to ``namo/<robot>``). :mod:`sim.server` wires it to Zenoh and owns the clock.

Physics runs at ``PHYSICS_HZ`` (100 Hz, dt = 10 ms; the robot clock is ``tick * dt`` so stamps
are exact multiples of 10 ms). Rates: state/pose and truth/pose 20 Hz (localisation.rate), lidar
10 Hz, camera 5 Hz, truth/mos and sim/clock 10 Hz, truth/collisions 10 Hz and at every change
of contact, diagnostics 1 Hz, each published at the tick it falls due.

Gravity: PyBullet's gravity is zero; the weight of each MO on the floor is applied as an
external force every tick, so the robot's drive constraint (whose ``maxForce`` bounds every
row, vertical too) needs no force to hold the robot up, and ``base.max_push_force`` is exactly
the horizontal force it can exert. MOs weigh 40 kg (scenario ``mass``) on friction 0.8: the
robot cannot shove them (314 N > 200 N); removing one needs ``load``.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import sys
from typing import Callable

import numpy as np

from namo_bt import protocol as P
from namo_bt.config import RobotConfig
from namo_bt.world import Mission, Scenario, World, draw_mission, load_scenario, load_world

from sim import world_builder
from sim.actions import ActionServer, LoadOutcomes
from sim.assets_gen import MARKER_FRACTION, robot_urdf
from sim.sensors import Camera, Lidar, localisation

PHYSICS_HZ = 100
SOLVER_ITERATIONS = 10  # contacts and the drive constraint converge well within this at 100 Hz
DT = 1.0 / PHYSICS_HZ
GRAVITY = 9.81
WATCHDOG = 0.5  # [s] robot clock
WINDUP_XY = 0.05  # [m] max lead of the drive target over the actual pose
WINDUP_TH = 0.1  # [rad]
CARRY_GAP = 0.03  # [m] between the top of the base and a carried MO (before lifting)
CARRY_X = -0.08  # [m] a carried MO's centre along base_link x (robot.yaml base.carry_offset)
BASE_TOP = 0.27  # [m] top of the base's collision cylinder
DRIVE_ERP = 0.9  # error reduction of the drive constraint: the base lags its target by ~v*dt/erp


class _Client:
    """pybullet bound to one physics client (like pybullet_utils.BulletClient, with the bound
    functions cached: BulletClient builds a partial on every attribute access)."""

    def __init__(self, module, client: int):
        self._module, self._client = module, client

    def __getattr__(self, name: str):
        attr = getattr(self._module, name)
        if callable(attr) and name not in ("getQuaternionFromEuler", "getEulerFromQuaternion"):
            attr = functools.partial(attr, physicsClientId=self._client)
        setattr(self, name, attr)
        return attr

    def disconnect(self) -> None:
        self._module.disconnect(physicsClientId=self._client)


@contextlib.contextmanager
def _quiet_stdout():
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


_UNIT = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)])


def _cube_corners(x: float, y: float, z: float, yaw: float, size: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    p = _UNIT * size
    return np.stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1], z + p[:, 2]], 1)


_FACES = [((1, 0, 0), (0, 1, 0), (0, 0, 1)), ((-1, 0, 0), (0, 1, 0), (0, 0, 1)),
          ((0, 1, 0), (1, 0, 0), (0, 0, 1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
          ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (1, 0, 0), (0, 1, 0))]
_QUAD = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
_UNIT_QUADS = np.array([[np.multiply(n, 0.5) + 0.5 * MARKER_FRACTION * (a * np.array(u) + b * np.array(v))
                         for a, b in _QUAD] for n, u, v in _FACES])  # (6, 4, 3) for a unit cube
_UNIT_NORMALS = np.array([f[0] for f in _FACES], float)


def _cube_geometry(x: float, y: float, z: float, yaw: float, size: float):
    """(8 corners, 6 marker quads, 6 outward normals) of an upright cube, map frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    quads = (_UNIT_QUADS * size) @ rot.T + [x, y, z]
    return _cube_corners(x, y, z, yaw, size), quads, _UNIT_NORMALS @ rot.T


def _mean_polar(ests: list) -> tuple[float, float]:
    if len(ests) == 1:
        return ests[0]
    xs = [r * math.cos(b) for r, b in ests]
    ys = [r * math.sin(b) for r, b in ests]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return math.hypot(mx, my), math.atan2(my, mx)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class Counters:
    """Dropped / rejected input, published on ``diagnostics``."""

    def __init__(self) -> None:
        self.cmd_vel = {"accepted": 0, "malformed": 0, "nonfinite": 0, "oversized": 0,
                        "version": 0, "stale": 0, "clamped": 0}
        self.goals = {"accepted": 0, "rejected": 0, "malformed": 0, "nonfinite": 0,
                      "oversized": 0, "version": 0}
        self.queries = {"malformed": 0, "errors": 0, "cmd_wait_timeouts": 0}

    def as_dict(self) -> dict:
        return {"cmd_vel": dict(self.cmd_vel), "goals": dict(self.goals), "queries": dict(self.queries)}


class Simulator:
    def __init__(self, robot_cfg: RobotConfig, gui: bool = False,
                 emit: Callable[[str, bytes], None] | None = None):
        import pybullet

        self.cfg = robot_cfg
        self.gui = gui
        with _quiet_stdout():  # pybullet prints banners on fd 1; keep stdout for the ready line
            self.pb = _Client(pybullet, pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT))
        self.emit = emit or (lambda name, data: None)
        self.mute_actions = False  # fault injection (sim/faults.py)
        self.step_statuses: list[dict] = []  # action statuses published during the current step
        self.lidar = Lidar(robot_cfg)
        self.camera = Camera(robot_cfg)
        self.counters = Counters()
        self.scenario: Scenario | None = None
        self.world: World | None = None
        self.mission: Mission | None = None
        p = int(round(PHYSICS_HZ / robot_cfg.localisation.rate))
        self.period = {
            "pose": max(1, p),
            "scan": max(1, int(round(PHYSICS_HZ / robot_cfg.lidar.rate))),
            "camera": max(1, int(round(PHYSICS_HZ / robot_cfg.camera.rate))),
            "diagnostics": PHYSICS_HZ,
            "truth": PHYSICS_HZ // 10,  # truth/mos, truth/collisions, sim/clock: 10 Hz
        }

    # ------------------------------------------------------------------ reset

    def reset(self, scenario: str | Scenario, seed: int) -> Mission:
        """Load ``scenario`` (name, file or object) with ``seed``; raises ConfigError on bad files."""
        sc = load_scenario(scenario) if not isinstance(scenario, Scenario) else scenario
        world = load_world(sc.world)
        mission = draw_mission(sc, seed, world)
        pb = self.pb
        pb.resetSimulation()
        pb.setGravity(0, 0, 0)
        pb.setTimeStep(DT)
        pb.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, deterministicOverlappingPairs=1)
        if hasattr(pb, "configureDebugVisualizer"):
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0)
        self.scene = world_builder.build(pb, world, mission, floor_visual=self.gui)
        sx, sy, sth = mission.start
        self.robot = pb.loadURDF(str(robot_urdf(self.cfg.base.radius, self.cfg.base.lift_travel)), [sx, sy, 0.0], pb.getQuaternionFromEuler([0, 0, sth]),
                                 flags=pb.URDF_USE_INERTIA_FROM_FILE)
        self.lift_joint = 0
        pb.changeDynamics(self.robot, -1, lateralFriction=0.0, linearDamping=0.0, angularDamping=0.0)
        for j in range(pb.getNumJoints(self.robot)):
            pb.setJointMotorControl2(self.robot, j, pb.POSITION_CONTROL, targetPosition=0.0, force=2000)
        # PyBullet's base frame is the inertial frame (the URDF puts it 0.15 m above base_link):
        # pivots and local rays are given relative to it, so that base_link stays at z = 0
        self.com_z = pb.getDynamicsInfo(self.robot, -1)[3][2]
        self.drive = pb.createConstraint(self.robot, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, -self.com_z],
                                         [sx, sy, 0.0], childFrameOrientation=pb.getQuaternionFromEuler([0, 0, sth]))
        pb.changeConstraint(self.drive, [sx, sy, 0.0], pb.getQuaternionFromEuler([0, 0, sth]),
                            maxForce=self.cfg.base.max_push_force, erp=DRIVE_ERP)
        self.scenario, self.world, self.mission, self.seed = sc, world, mission, int(seed)
        self.tick = 0
        self.target = [sx, sy, sth]
        self.v = self.w = 0.0  # commanded profile after limits
        self.cmd = (0.0, 0.0)
        self.last_cmd_stamp = -math.inf
        self.last_cmd_seq = -1
        self.cmd_seq_seen = -1  # highest decodable cmd/vel seq received (accepted or stale)
        self.rng_loc = np.random.default_rng([self.seed, 10])
        self.rng_lidar = np.random.default_rng([self.seed, 11])
        self.rng_cam = np.random.default_rng([self.seed, 12])
        self.outcomes = LoadOutcomes(self.seed)
        self.actions = ActionServer()
        self.carried: int | None = None  # marker id
        self.carry_constraint: int | None = None
        self.contacts_now: set = set()
        self.collisions = {"walls": 0, "mos": 0, "total": 0}
        self.seqs = {k: 0 for k in ("pose", "scan", "markers", "truth", "mos", "collisions", "diagnostics")}
        self.collisions_changed = False
        self.distance = 0.0
        self._last_xy = (sx, sy)
        self.counters = Counters()
        self.camera.frames = self.camera.skipped = self.camera.pixels = self.camera.reused = 0
        self._last_frame = (None, {})
        self._publish_due(force=True)
        return mission

    @property
    def stamp(self) -> float:
        return round(self.tick * DT, 9)

    # ------------------------------------------------------------------- input

    def on_cmd_vel(self, payload) -> None:
        """Validate and apply a ``cmd/vel`` payload; bad ones are dropped and counted."""
        try:
            c = P.decode_cmd_vel(payload)
        except P.DecodeError as exc:
            self.counters.cmd_vel[exc.kind] = self.counters.cmd_vel.get(exc.kind, 0) + 1
            self._note_seq(payload)
            return
        self.cmd_seq_seen = max(self.cmd_seq_seen, c.seq)
        if c.seq <= self.last_cmd_seq:
            self.counters.cmd_vel["stale"] += 1
            return
        b = self.cfg.base
        v = min(max(c.v, -b.max_linear_speed), b.max_linear_speed)
        w = min(max(c.w, -b.max_angular_speed), b.max_angular_speed)
        if v != c.v or w != c.w:
            self.counters.cmd_vel["clamped"] += 1
        self.counters.cmd_vel["accepted"] += 1
        self.last_cmd_seq = c.seq
        self.cmd = (v, w)
        self.last_cmd_stamp = self.stamp

    def _note_seq(self, payload) -> None:
        """A dropped command still counts as arrived for ``sim/step``'s ``cmd_seq`` wait."""
        try:
            if len(payload) <= P.MAX_COMMAND_BYTES:
                seq = json.loads(payload).get("seq")
                if isinstance(seq, int) and not isinstance(seq, bool):
                    self.cmd_seq_seen = max(self.cmd_seq_seen, seq)
        except Exception:
            pass

    # ----------------------------------------------------------------- truth

    def true_pose(self) -> tuple[float, float, float]:
        pos, orn = self.pb.getBasePositionAndOrientation(self.robot)
        yaw = self.pb.getEulerFromQuaternion(orn)[2]
        return pos[0], pos[1], yaw

    def mo_pose(self, marker_id: int) -> tuple[float, float, float, float]:
        pos, orn = self.pb.getBasePositionAndOrientation(self.scene.mos[marker_id].body)
        return pos[0], pos[1], pos[2], self.pb.getEulerFromQuaternion(orn)[2]

    # ------------------------------------------------------------------- step

    def step(self, dt: float) -> float:
        """Advance ``dt`` seconds (rounded to whole physics ticks); returns the new stamp."""
        n = int(round(dt / DT))
        for _ in range(n):
            self._tick()
        return self.stamp

    def _tick(self) -> None:
        pb = self.pb
        for mid, mo in self.scene.mos.items():
            if mid != self.carried:
                pos, _ = pb.getBasePositionAndOrientation(mo.body)
                pb.applyExternalForce(mo.body, -1, [0, 0, -mo.mass * GRAVITY], pos, pb.WORLD_FRAME)
        self._drive()
        pb.stepSimulation()
        self.tick += 1
        x, y, _ = self.true_pose()
        self.distance += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
        self._last_xy = (x, y)
        self._contacts()
        self._actions()
        self._publish_due()

    def _drive(self) -> None:
        b = self.cfg.base
        watchdog = self.stamp - self.last_cmd_stamp > WATCHDOG
        v_c, w_c = (0.0, 0.0) if (watchdog or self.actions.busy()) else self.cmd
        dv = min(max(v_c - self.v, -b.max_linear_accel * DT), b.max_linear_accel * DT)
        dw = min(max(w_c - self.w, -b.max_angular_accel * DT), b.max_angular_accel * DT)
        self.v += dv
        self.w += dw
        if abs(self.v) < 1e-9:
            self.v = 0.0
        if abs(self.w) < 1e-9:
            self.w = 0.0
        tx, ty, tth = self.target
        mid = tth + 0.5 * self.w * DT
        tx += self.v * math.cos(mid) * DT
        ty += self.v * math.sin(mid) * DT
        tth = _wrap(tth + self.w * DT)
        # anti wind-up: when the base is blocked, the target stays close to the actual pose
        x, y, th = self.true_pose()
        ex, ey = tx - x, ty - y
        e = math.hypot(ex, ey)
        if e > WINDUP_XY:
            tx, ty = x + ex * WINDUP_XY / e, y + ey * WINDUP_XY / e
        eth = _wrap(tth - th)
        if abs(eth) > WINDUP_TH:
            tth = _wrap(th + math.copysign(WINDUP_TH, eth))
        self.target = [tx, ty, tth]
        self.pb.changeConstraint(self.drive, [tx, ty, 0.0], self.pb.getQuaternionFromEuler([0, 0, tth]),
                                 maxForce=b.max_push_force, erp=DRIVE_ERP)

    def _contacts(self) -> None:
        pb = self.pb
        now = set()
        carried_body = self.scene.mos[self.carried].body if self.carried is not None else None
        bodies = [self.robot] + ([carried_body] if carried_body is not None else [])
        mo_bodies = {m.body: mid for mid, m in self.scene.mos.items()}
        for who in bodies:
            for c in pb.getContactPoints(bodyA=who):
                other = c[2]
                if other in (self.robot, carried_body, self.scene.floor):
                    continue
                if other in self.scene.static:
                    now.add((who, "walls", other))
                elif other in mo_bodies:
                    now.add((who, "mos", other))
        for key in now - self.contacts_now:  # onsets only
            self.collisions[key[1]] += 1
            self.collisions["total"] += 1
        if now != self.contacts_now:
            self.collisions_changed = True
        self.contacts_now = now

    # ----------------------------------------------------------------- actions

    def _status(self, g) -> None:
        if self.mute_actions and g.state == "running":
            return
        payload = P.encode_status(g.goal_id, g.state, g.reason, self.stamp)
        self.step_statuses.append(P.decode_status(payload))
        self.emit(f"actions/{g.action}/status", payload)

    def goal(self, action: str, payload) -> bytes:
        """Handle a goal request; returns the reply payload."""
        try:
            params = P.decode_goal(action, payload)
        except P.DecodeError as exc:
            self.counters.goals[exc.kind] = self.counters.goals.get(exc.kind, 0) + 1
            return P.encode_goal_reply(False, None, f"bad goal: {exc.reason}")
        reason = self._check_goal(action, params)
        if reason:
            self.counters.goals["rejected"] += 1
            return P.encode_goal_reply(False, None, reason)
        dur = self.cfg.base.load_duration if action == "load" else self.cfg.base.unload_duration
        g = self.actions.start(action, params, self.stamp, dur)
        self.counters.goals["accepted"] += 1
        self._status(g)
        if dur <= 0:
            self._actions()
        return P.encode_goal_reply(True, g.goal_id, "")

    def _check_goal(self, action: str, params: dict) -> str:
        b = self.cfg.base
        if self.actions.busy():
            return f"busy: goal {self.actions.current.goal_id} is running"
        x, y, th = self.true_pose()
        if action == "load":
            if self.carried is not None:
                return f"already carrying marker {self.carried}"
            mid = params["marker_id"]
            if mid not in self.scene.mos:
                return f"marker {mid} is not within reach"
            mx, my, _, _ = self.mo_pose(mid)
            d = math.hypot(mx - x, my - y)
            bearing = _wrap(math.atan2(my - y, mx - x) - th)
            if d > b.load_reach:
                return f"marker {mid} is not within reach: {d:.2f} m > load_reach {b.load_reach} m"
            if abs(bearing) > b.load_bearing_tolerance:
                return (f"marker {mid} is not in front: bearing {bearing:.2f} rad, tolerance "
                        f"{b.load_bearing_tolerance} rad")
            return ""
        if self.carried is None:
            return "nothing carried"
        size = self.scene.mos[self.carried].size
        ux, uy = params["x"], params["y"]
        d = math.hypot(ux - x, uy - y)
        if d < b.radius + size / 2:
            return f"unload pose overlaps the robot: {d:.2f} m < {b.radius + size / 2:.2f} m"
        if d > b.load_reach + size / 2:
            return f"unload pose out of reach: {d:.2f} m > {b.load_reach + size / 2:.2f} m"
        clear = float(self.world.clearance(np.array([[ux, uy]]))[0])
        if clear < size / 2:
            return f"unload pose too close to a static obstacle: clearance {clear:.2f} m < {size / 2:.2f} m"
        b2 = self.world.bounds
        if not (b2.x_min < ux < b2.x_max and b2.y_min < uy < b2.y_max):
            return "unload pose outside the world"
        for mid, mo in self.scene.mos.items():
            if mid == self.carried:
                continue
            mx, my, _, _ = self.mo_pose(mid)
            need = (mo.size + size) / 2 * math.sqrt(2)
            if math.hypot(mx - ux, my - uy) < need:
                return f"unload pose overlaps marker {mid}"
        return ""

    def cancel(self, action: str, payload) -> bytes:
        try:
            req = P.decode_cancel(payload)
        except P.DecodeError as exc:
            self.counters.queries["malformed"] += 1
            return P.encode_goal_reply(False, None, f"bad cancel: {exc.reason}")
        g = self.actions.current
        if g is not None and g.action != action:
            return P.encode_goal_reply(False, req["goal_id"], f"running goal {g.goal_id} is not a {action}")
        ok, gid, reason = self.actions.cancel(req["goal_id"])
        if ok:
            self._status(self.actions.history[-1])
        return P.encode_goal_reply(ok, gid, reason)

    def _actions(self) -> None:
        if self.mute_actions:  # fault injection: a hung manipulator never finishes a goal
            return
        g = self.actions.due(self.stamp)
        if g is None:
            return
        if g.action == "load":
            mid = g.params["marker_id"]
            if self.outcomes.draw(self.scene.mos[mid].truth.success_rate):
                self._attach(mid)
                self.actions.finish("succeeded", "")
            else:
                self.actions.finish("failed", "load attempt failed (MO slipped)")
        else:
            self._place(g.params)
            self.actions.finish("succeeded", "")
        self._status(g)

    def _carry_offset(self, size: float) -> tuple[list, float]:
        """Carry pose in base_link: on the lift above the base, raised by lift_travel, a little
        behind the centre so that it neither hides the forward camera nor the lidar plane."""
        b = self.cfg.base
        return [getattr(b, "carry_offset", CARRY_X), 0.0, BASE_TOP + CARRY_GAP + b.lift_travel + size / 2], size

    def _attach(self, mid: int) -> None:
        pb = self.pb
        mo = self.scene.mos[mid]
        off, _ = self._carry_offset(mo.size)
        x, y, th = self.true_pose()
        c, s = math.cos(th), math.sin(th)
        pos = [x + c * off[0] - s * off[1], y + s * off[0] + c * off[1], off[2]]
        pb.resetBasePositionAndOrientation(mo.body, pos, pb.getQuaternionFromEuler([0, 0, th]))
        pb.resetBaseVelocity(mo.body, [0, 0, 0], [0, 0, 0])
        pb.setCollisionFilterPair(self.robot, mo.body, -1, -1, 0)
        pb.setCollisionFilterPair(self.robot, mo.body, 0, -1, 0)
        self.carry_constraint = pb.createConstraint(self.robot, -1, mo.body, -1, pb.JOINT_FIXED, [0, 0, 0],
                                                    [off[0], off[1], off[2] - self.com_z], [0, 0, 0])
        pb.changeConstraint(self.carry_constraint, maxForce=20000)
        pb.setJointMotorControl2(self.robot, self.lift_joint, pb.POSITION_CONTROL,
                                 targetPosition=self.cfg.base.lift_travel, force=2000)
        self.carried = mid

    def _place(self, params: dict) -> None:
        pb = self.pb
        mid = self.carried
        mo = self.scene.mos[mid]
        pb.removeConstraint(self.carry_constraint)
        self.carry_constraint = None
        th = params.get("theta", self.true_pose()[2])
        pb.resetBasePositionAndOrientation(mo.body, [params["x"], params["y"], mo.size / 2 + 1e-4],
                                           pb.getQuaternionFromEuler([0, 0, th]))
        pb.resetBaseVelocity(mo.body, [0, 0, 0], [0, 0, 0])
        pb.setCollisionFilterPair(self.robot, mo.body, -1, -1, 1)
        pb.setCollisionFilterPair(self.robot, mo.body, 0, -1, 1)
        pb.setJointMotorControl2(self.robot, self.lift_joint, pb.POSITION_CONTROL, targetPosition=0.0, force=2000)
        self.carried = None

    # ---------------------------------------------------------------- sensing

    def _publish_due(self, force: bool = False) -> None:
        """Publish what falls due at this tick; truth/pose goes last, so a client that has the
        truth/pose of a stamp has everything published before it at that stamp."""
        t = self.tick
        per = self.period
        pose_due = force or t % per["pose"] == 0
        if pose_due:
            self._pub_pose()
        if force or t % per["scan"] == 0:
            self._pub_scan()
        if force or t % per["camera"] == 0:
            self._pub_markers()
        if force or t % per["truth"] == 0:
            self._pub_truth_world()
            self.emit(P.SIM_CLOCK, P.encode_json({"stamp": self.stamp}))
        elif self.collisions_changed:
            self._pub_collisions()
        if force or t % per["diagnostics"] == 0:
            self.publish_diagnostics()
        if pose_due:
            self._pub_truth_pose()

    def _next(self, name: str) -> int:
        s = self.seqs[name]
        self.seqs[name] = s + 1
        return s

    def _pub_pose(self) -> None:
        x, y, th = self.true_pose()
        ex, ey, eth, cov = localisation(self.rng_loc, self.cfg, x, y, th)
        self.emit(P.POSE, P.encode_pose(P.Pose(self.stamp, self._next("pose"), ex, ey, eth, cov)))

    def _pub_scan(self) -> None:
        r = self.lidar.scan(self.pb, self.rng_lidar, self.robot, self.com_z)
        lc = self.cfg.lidar
        self.emit(P.SCAN, P.encode_scan(P.Scan(self.stamp, self._next("scan"), self.lidar.angle_min,
                                               self.lidar.angle_increment, lc.range_min, lc.range_max, r)))

    def visible_detections(self) -> list:
        x, y, th = self.true_pose()
        spheres, sizes = [], {}
        for mid, mo in self.scene.mos.items():
            if mid == self.carried:
                continue
            mx, my, mz, myaw = self.mo_pose(mid)
            spheres.append(_cube_geometry(mx, my, mz, myaw, mo.size))
            sizes[mid] = mo.size
        wins = self.camera.windows(x, y, th, spheres) if spheres else []
        if not wins:
            self.camera.skipped += 1
            return []
        # the renderer is deterministic: an unchanged scene gives the same image, so the
        # image-based estimate of the last frame is reused (fresh noise is still drawn)
        key = self._scene_key()
        if key == self._last_frame[0]:
            found = self._last_frame[1]
            self.camera.reused += 1
        else:
            found = {}
            for win in wins:
                rgb, depth, offset = self.camera.render(self.pb, x, y, th, win)
                for mid, est in self.camera.detect(rgb, depth, sizes, offset).items():
                    found.setdefault(mid, []).append(est)
            found = {mid: _mean_polar(ests) for mid, ests in found.items()}
            self._last_frame = (key, found)
        dets = []
        for mid in sorted(found):
            rng_m, bearing = found[mid]
            if rng_m > self.cfg.camera.range_max:
                continue
            r, b, cov = self.camera.noisy(self.rng_cam, rng_m, bearing)
            dets.append(P.Detection(mid, r, b, cov))
        return dets

    def _scene_key(self) -> tuple:
        """The poses that the camera image depends on, to 10 µm / 10 µrad (a pixel at 1 m is
        4 mm): the solver's sub-micron jitter of bodies at rest does not count as a change."""
        pb = self.pb
        vals = [*pb.getBasePositionAndOrientation(self.robot)[0], *pb.getBasePositionAndOrientation(self.robot)[1],
                pb.getJointState(self.robot, self.lift_joint)[0]]
        for _, mo in sorted(self.scene.mos.items()):
            pos, orn = pb.getBasePositionAndOrientation(mo.body)
            vals += [*pos, *orn]
        return (self.carried, tuple(round(v * 1e5) for v in vals))

    def _pub_markers(self) -> None:
        dets = self.visible_detections()
        self.emit(P.MARKERS, P.encode_markers(P.Markers(self.stamp, self._next("markers"), dets)))

    def _pub_truth_pose(self) -> None:
        x, y, th = self.true_pose()
        lin, ang = self.pb.getBaseVelocity(self.robot)
        self.emit(P.TRUTH_POSE, P.encode_json({
            "stamp": self.stamp, "seq": self._next("truth"), "x": x, "y": y, "theta": th,
            "v": lin[0] * math.cos(th) + lin[1] * math.sin(th), "w": ang[2],
            "distance": self.distance, "carrying": self.carried}))

    def _pub_collisions(self) -> None:
        self.collisions_changed = False
        self.emit(P.TRUTH_COLLISIONS, P.encode_json({
            "stamp": self.stamp, "seq": self._next("collisions"), **self.collisions,
            "in_contact": sorted({k[1] for k in self.contacts_now})}))

    def _pub_truth_world(self) -> None:
        mos = []
        for mid, mo in sorted(self.scene.mos.items()):
            mx, my, mz, myaw = self.mo_pose(mid)
            mos.append({"marker_id": mid, "region": mo.truth.region, "x": mx, "y": my, "z": mz,
                        "yaw": myaw, "size": mo.size, "success_rate": mo.truth.success_rate,
                        "carried": mid == self.carried})
        self.emit(P.TRUTH_MOS, P.encode_json({"stamp": self.stamp, "seq": self._next("mos"), "mos": mos}))
        self._pub_collisions()

    def publish_diagnostics(self) -> None:
        self.emit(P.DIAGNOSTICS, P.encode_json({
            "stamp": self.stamp, "seq": self._next("diagnostics"), **self.counters.as_dict(),
            "camera": {"frames": self.camera.frames, "skipped": self.camera.skipped,
                       "reused": self.camera.reused, "pixels": self.camera.pixels},
            "last_cmd_age": (self.stamp - self.last_cmd_stamp) if math.isfinite(self.last_cmd_stamp) else None,
            "watchdog": self.stamp - self.last_cmd_stamp > WATCHDOG,
            "loads": self.outcomes.draws}))

    def mission_reply(self) -> dict:
        d = self.mission.to_dict()
        return {"ok": True, "stamp": self.stamp, **d}

    def close(self) -> None:
        try:
            self.pb.disconnect()
        except Exception:
            pass
