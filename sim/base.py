"""The robot's differential-drive base: commands, limits, constraint-driven motion, contacts.

Frames follow REP-103: the ``map`` frame is the world file's frame (x, y on the floor, z up,
yaw counter-clockwise from +x); ``base_link`` is the robot centre on the floor, x forward,
y left. Poses are ``(x [m], y [m], theta [rad])`` of base_link in map.

Motion: every tick the commanded ``(v [m/s], w [rad/s])`` (zero when the ``cmd/vel`` watchdog
expired or an action holds the base) is brought within the acceleration limits of
``robot.yaml`` and integrated (midpoint heading) into a target pose; a fixed constraint pulls
the base to that target with at most ``base.max_push_force`` [N], so the base cannot drive
through walls or shove an MO that weighs more than it can push. When the base is blocked the
target stays within ``WINDUP_XY`` / ``WINDUP_TH`` of the actual pose (anti wind-up).
Contacts of the base (and of a carried MO) with walls and MOs are counted at their onset.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt.config import RobotConfig
from .truth import BaseTruth
from namo_bt.geometry import wrap_angle

from .assets_gen import robot_urdf
from .physics import DT, ROBOT_GROUP, ROBOT_MASK, BulletClient
from .world_builder import Scene

WATCHDOG = 0.5  # [s robot clock] the base stops when no cmd/vel came for this long
WINDUP_XY = 0.05  # [m] max lead of the drive target over the actual pose
WINDUP_TH = 0.1  # [rad]
DRIVE_ERP = 0.9  # error reduction of the drive constraint: the base lags its target by ~v*dt/erp
JOINT_FORCE = 2000  # [N] the lift's position motor
DRIVE_STREAM = 14  # seeded stream of the drive imperfection (default_rng([seed, 14]))
TOUCH_DISTANCE = 0.0  # [m] Bullet contact distance at or below which two bodies touch


class Base:
    """The robot body in PyBullet, driven by a fixed constraint; built at the mission's start.

    Args:
        pb: the physics client (freshly reset, the scene already built)
        cfg: robot.yaml
        start: start pose ``(x [m], y [m], theta [rad])`` in map
        counts: the ``cmd/vel`` counters (accepted, stale, clamped, malformed, ...) to update
        rng: the seeded stream of the drive's imperfection (robot-truth.yaml
            ``base.speed_scale_sigma``, ``yaw_rate_bias_sigma``): each drive, from rest to rest,
            tracks its commands with its own speed scale and yaw-rate bias; a carried MO slows
            it by ``slip_per_kg``
        truth: robot-truth.yaml (``base``; default: an exact drive)
    """

    def __init__(self, pb: BulletClient, cfg: RobotConfig, start: tuple[float, float, float],
                 counts: dict[str, int], rng: np.random.Generator | None = None,
                 truth: BaseTruth | None = None):
        self.pb, self.cfg, self.counts = pb, cfg, counts
        self.truth = truth or BaseTruth(speed_scale_sigma=0.0, yaw_rate_bias_sigma=0.0, slip_per_kg=0.0)
        self.rng = rng
        self.speed_scale, self.yaw_rate_bias = 1.0, 0.0  # of the current drive
        self.load_mass = 0.0  # [kg] carried now
        sx, sy, sth = start
        orn = pb.getQuaternionFromEuler([0, 0, sth])
        self.body = pb.loadURDF(str(robot_urdf(cfg.base.radius, cfg.base.lift_travel)), [sx, sy, 0.0], orn,
                                flags=pb.URDF_USE_INERTIA_FROM_FILE)
        self.lift_joint = 0
        pb.changeDynamics(self.body, -1, lateralFriction=0.0, linearDamping=0.0, angularDamping=0.0)
        pb.setCollisionFilterGroupMask(self.body, -1, ROBOT_GROUP, ROBOT_MASK)  # rays skip it
        for j in range(pb.getNumJoints(self.body)):
            pb.setJointMotorControl2(self.body, j, pb.POSITION_CONTROL, targetPosition=0.0, force=JOINT_FORCE)
        # PyBullet's base frame is the inertial frame (the URDF puts it 0.15 m above base_link):
        # pivots and local rays are given relative to it, so that base_link stays at z = 0
        self.com_z = pb.getDynamicsInfo(self.body, -1)[3][2]  # [m]
        self.drive_constraint = pb.createConstraint(self.body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, -self.com_z],
                                         [sx, sy, 0.0], childFrameOrientation=orn)
        pb.changeConstraint(self.drive_constraint, [sx, sy, 0.0], orn, maxForce=cfg.base.max_push_force, erp=DRIVE_ERP)
        self.target = [sx, sy, sth]
        self.v = self.w = 0.0  # commanded profile after limits [m/s], [rad/s]
        self.cmd = (0.0, 0.0)
        self.last_cmd_stamp = -math.inf  # [s robot clock]
        self.last_cmd_seq = -1
        self.cmd_seq_seen = -1  # highest decodable cmd/vel seq received (accepted or stale)
        self.contacts_now: set = set()
        self.collisions = {"walls": 0, "mos": 0, "total": 0, "near": 0}
        self.near_now: set = set()
        self.collisions_changed = False
        self.distance = 0.0  # [m] driven (true pose)
        self._last_xy = (sx, sy)

    # ------------------------------------------------------------------ truth

    def pose(self) -> tuple[float, float, float]:
        """The true pose ``(x [m], y [m], theta [rad])`` of base_link in map."""
        pos, orn = self.pb.getBasePositionAndOrientation(self.body)
        return pos[0], pos[1], self.pb.getEulerFromQuaternion(orn)[2]

    def velocity(self) -> tuple[float, float]:
        """The true ``(v [m/s] along the heading, w [rad/s])``."""
        lin, ang = self.pb.getBaseVelocity(self.body)
        th = self.pose()[2]
        return lin[0] * math.cos(th) + lin[1] * math.sin(th), ang[2]

    def lift_position(self) -> float:
        """The lift joint's position [m]."""
        return self.pb.getJointState(self.body, self.lift_joint)[0]

    # ----------------------------------------------------------------- cmd/vel

    def on_cmd_vel(self, payload: bytes, stamp: float) -> None:
        """Validate a ``cmd/vel`` payload received at ``stamp`` [s]; clamp it to the speed
        limits and keep it. Bad ones are dropped and counted, stale seqs too."""
        try:
            c = P.decode_cmd_vel(payload)
        except P.DecodeError as exc:
            self.counts[exc.kind] = self.counts.get(exc.kind, 0) + 1
            self._note_seq(payload)
            return
        self.cmd_seq_seen = max(self.cmd_seq_seen, c.seq)
        if c.seq <= self.last_cmd_seq:
            self.counts["stale"] += 1
            return
        b = self.cfg.base
        v = min(max(c.v, -b.max_linear_speed), b.max_linear_speed)
        w = min(max(c.w, -b.max_angular_speed), b.max_angular_speed)
        if v != c.v or w != c.w:
            self.counts["clamped"] += 1
        self.counts["accepted"] += 1
        self.last_cmd_seq = c.seq
        self.cmd = (v, w)
        self.last_cmd_stamp = stamp

    def new_lease(self) -> None:
        """Another executive (or none) holds the robot now: stop, and restart the seq (seqs are
        per lease, so nobody's high numbers can lock a later holder out)."""
        self.cmd = (0.0, 0.0)
        self.last_cmd_stamp = -math.inf
        self.last_cmd_seq = -1
        self.cmd_seq_seen = -1

    def _note_seq(self, payload: Any) -> None:
        """A dropped command still counts as arrived for ``sim/step``'s ``cmd_seq`` wait."""
        if not isinstance(payload, (bytes, bytearray, str)) or len(payload) > P.MAX_COMMAND_BYTES:
            return
        try:
            msg = json.loads(payload)
        except (ValueError, RecursionError):  # not JSON (UnicodeDecodeError is a ValueError), too deep
            return
        seq = msg.get("seq") if isinstance(msg, dict) else None
        if isinstance(seq, int) and not isinstance(seq, bool):
            self.cmd_seq_seen = max(self.cmd_seq_seen, seq)

    def watchdog(self, stamp: float) -> bool:
        """True when no ``cmd/vel`` was accepted within ``WATCHDOG`` [s] before ``stamp``."""
        return stamp - self.last_cmd_stamp > WATCHDOG

    def last_cmd_age(self, stamp: float) -> float | None:
        """Robot seconds since the last accepted ``cmd/vel`` (None before the first)."""
        return (stamp - self.last_cmd_stamp) if math.isfinite(self.last_cmd_stamp) else None

    # ------------------------------------------------------------------ motion

    def drive(self, stamp: float, hold: bool) -> None:
        """Before a physics tick at ``stamp`` [s]: ramp (v, w) toward the command (zero when
        ``hold`` or the watchdog expired) within the acceleration limits and move the drive
        constraint's target by one tick."""
        b = self.cfg.base
        v_c, w_c = (0.0, 0.0) if (hold or self.watchdog(stamp)) else self.cmd
        if self.v == 0.0 and self.w == 0.0 and (v_c != 0.0 or w_c != 0.0):
            self._new_drive()
        self.v += min(max(v_c - self.v, -b.max_linear_accel * DT), b.max_linear_accel * DT)
        self.w += min(max(w_c - self.w, -b.max_angular_accel * DT), b.max_angular_accel * DT)
        if abs(self.v) < 1e-9:
            self.v = 0.0
        if abs(self.w) < 1e-9:
            self.w = 0.0
        v, w = self._tracked(self.v, self.w)
        tx, ty, tth = self.target
        mid = tth + 0.5 * w * DT
        tx += v * math.cos(mid) * DT
        ty += v * math.sin(mid) * DT
        self.target = self._limit_windup(tx, ty, wrap_angle(tth + w * DT))
        tx, ty, tth = self.target
        self.pb.changeConstraint(self.drive_constraint, [tx, ty, 0.0], self.pb.getQuaternionFromEuler([0, 0, tth]),
                                 maxForce=b.max_push_force, erp=DRIVE_ERP)

    def _new_drive(self) -> None:
        """The robot sets off from rest: this drive's speed scale and yaw-rate bias."""
        b = self.truth
        if self.rng is None or (b.speed_scale_sigma == 0.0 and b.yaw_rate_bias_sigma == 0.0):
            return
        scale, bias = self.rng.normal(0.0, 1.0, 2)
        self.speed_scale = max(1.0 + b.speed_scale_sigma * float(scale), 0.5)
        self.yaw_rate_bias = b.yaw_rate_bias_sigma * float(bias)

    def _tracked(self, v: float, w: float) -> tuple[float, float]:
        """The velocities ``(v [m/s], w [rad/s])`` the wheels really give for the commanded
        profile: scaled, slowed by the load, with the drive's yaw-rate bias while moving."""
        if v == 0.0 and w == 0.0:
            return v, w
        slip = max(1.0 - self.truth.slip_per_kg * self.load_mass, 0.2)
        return v * self.speed_scale * slip, w + self.yaw_rate_bias

    def _limit_windup(self, tx: float, ty: float, tth: float) -> list[float]:
        """Keep the target within WINDUP_XY [m] / WINDUP_TH [rad] of the actual pose."""
        x, y, th = self.pose()
        ex, ey = tx - x, ty - y
        e = math.hypot(ex, ey)
        if e > WINDUP_XY:
            tx, ty = x + ex * WINDUP_XY / e, y + ey * WINDUP_XY / e
        eth = wrap_angle(tth - th)
        if abs(eth) > WINDUP_TH:
            tth = wrap_angle(th + math.copysign(WINDUP_TH, eth))
        return [tx, ty, tth]

    def after_tick(self, scene: Scene, carried_body: int | None) -> None:
        """After a physics tick: add the distance driven and count new contacts."""
        x, y, _ = self.pose()
        self.distance += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
        self._last_xy = (x, y)
        self._contacts(scene, carried_body)

    def _contacts(self, scene: Scene, carried_body: int | None) -> None:
        """Contacts of the base and of the carried MO with walls and other MOs; onsets count.

        A contact is a touch (contact distance <= 0); Bullet also reports pairs closer than its
        contact threshold (about 1 cm) that do not touch: those count apart, as ``near``."""
        now: set[tuple[int, str, int]] = set()
        near: set[tuple[int, str, int]] = set()
        bodies = [self.body] + ([carried_body] if carried_body is not None else [])
        mo_bodies = {m.body: mid for mid, m in scene.mos.items()}
        for who in bodies:
            for c in self.pb.getContactPoints(bodyA=who):
                other = c[2]
                if other in (self.body, carried_body, scene.floor):
                    continue
                kind = "walls" if other in scene.static else "mos" if other in mo_bodies else None
                if kind is not None:
                    (now if c[8] <= TOUCH_DISTANCE else near).add((who, kind, other))
        for key in now - self.contacts_now:  # onsets only
            self.collisions[key[1]] += 1
            self.collisions["total"] += 1
        near -= now
        self.collisions["near"] += len(near - self.near_now - self.contacts_now)
        if now != self.contacts_now:
            self.collisions_changed = True
        self.contacts_now, self.near_now = now, near
