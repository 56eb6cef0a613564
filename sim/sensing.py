"""The sensors' glue to the scene: what the localiser, the lidar and the camera report now.

:mod:`sim.sensors` holds the sensor models (noise, ray geometry, rendering, ArUco detection);
this module feeds them the robot's true pose and the MOs' true geometry and keeps the seeded
noise streams (``default_rng([seed, 10])`` localisation, ``[seed, 11]`` lidar, ``[seed, 12]``
camera), so a lockstep run with one seed reports the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt.config import RobotConfig
from .truth import RobotTruth

from .assets_gen import MARKER_FRACTION
from .base import Base
from .physics import BulletClient
from .sensors import Camera, Lidar, Localiser
from .world_builder import Scene

LOC_STREAM, LIDAR_STREAM, CAMERA_STREAM = 10, 11, 12

_UNIT = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)])
_FACES = [((1, 0, 0), (0, 1, 0), (0, 0, 1)), ((-1, 0, 0), (0, 1, 0), (0, 0, 1)),
          ((0, 1, 0), (1, 0, 0), (0, 0, 1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
          ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (1, 0, 0), (0, 1, 0))]
_QUAD = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
_UNIT_QUADS = np.array([[np.multiply(n, 0.5) + 0.5 * MARKER_FRACTION * (a * np.array(u) + b * np.array(v))
                         for a, b in _QUAD] for n, u, v in _FACES])  # (6, 4, 3) for a unit cube
_UNIT_NORMALS = np.array([f[0] for f in _FACES], float)


def cube_corners(x: float, y: float, z: float, yaw: float, size: float) -> np.ndarray:
    """The 8 corners (8, 3) [m] in map of an upright cube of edge ``size`` [m] centred at
    (x, y, z) [m] with ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    p = _UNIT * size
    return np.stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1], z + p[:, 2]], 1)


def cube_geometry(x: float, y: float, z: float, yaw: float,
                  size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(8 corners, 6 marker quads (6, 4, 3), 6 outward normals) of an upright cube, map frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    quads = (_UNIT_QUADS * size) @ rot.T + [x, y, z]
    return cube_corners(x, y, z, yaw, size), quads, _UNIT_NORMALS @ rot.T


def mean_polar(ests: list[tuple[float, float]]) -> tuple[float, float]:
    """The mean of (range [m], bearing [rad]) estimates, averaged as Cartesian points."""
    if len(ests) == 1:
        return ests[0]
    xs = [r * math.cos(b) for r, b in ests]
    ys = [r * math.sin(b) for r, b in ests]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return math.hypot(mx, my), math.atan2(my, mx)


class Sensing:
    """The robot's sensors in one scene, with their seeded noise.

    Args:
        cfg: robot.yaml (rates, lidar and camera geometry)
        truth: robot-truth.yaml (the localisation, lidar and camera noise)
    """

    def __init__(self, cfg: RobotConfig, truth: RobotTruth):
        self.cfg, self.truth = cfg, truth
        self.lidar = Lidar(cfg, truth)
        self.camera = Camera(cfg, truth)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """A new mission: restart the noise streams and the camera's counters and cache."""
        self.rng_loc = np.random.default_rng([seed, LOC_STREAM])
        self.localiser = Localiser(self.truth, self.rng_loc)
        self.rng_lidar = np.random.default_rng([seed, LIDAR_STREAM])
        self.rng_cam = np.random.default_rng([seed, CAMERA_STREAM])
        self.camera.frames = self.camera.skipped = self.camera.pixels = self.camera.reused = 0
        self.camera.images = 0
        self._last_frame: tuple[tuple | None, dict] = (None, {})

    def pose_estimate(self, base: Base, stamp: float) -> tuple[float, float, float, list]:
        """The localiser's estimate ``(x [m], y [m], theta [rad], cov 3x3)`` of base_link in map
        at robot time ``stamp`` [s]."""
        x, y, th = base.pose()
        return self.localiser.estimate(x, y, th, stamp)

    def scan(self, pb: BulletClient, base: Base) -> np.ndarray:
        """One lidar scan: float32 ranges [m] from base_link, counter-clockwise from
        ``lidar.angle_min`` (-pi, behind the robot); ``+inf`` where nothing is within range."""
        return self.lidar.scan(pb, self.rng_lidar, base.body, base.com_z)

    def detections(self, pb: BulletClient, base: Base, scene: Scene, carried: int | None) -> list[P.Detection]:
        """The ArUco detections of the camera now: range [m] and bearing [rad] (from base_link,
        counter-clockwise from its x axis) of each MO seen, with the stated noise and its cov."""
        x, y, th = base.pose()
        cubes, sizes = [], {}
        for mid, mo in scene.mos.items():
            if mid == carried:
                continue
            mx, my, mz, myaw = scene.mo_pose(pb, mid)
            cubes.append(cube_geometry(mx, my, mz, myaw, mo.size))
            sizes[mid] = mo.size
        wins = self.camera.windows(x, y, th, cubes) if cubes else []
        if not wins:
            self.camera.skipped += 1
            return []
        # the renderer is deterministic: an unchanged scene gives the same image, so the
        # image-based estimate of the last frame is reused (fresh noise is still drawn)
        key = self._scene_key(pb, base, scene, carried)
        if key == self._last_frame[0]:
            found = self._last_frame[1]
            self.camera.reused += 1
        else:
            seen: dict[int, list] = {}
            for win in wins:
                rgb, depth, offset = self.camera.render(pb, x, y, th, win)
                for mid, est in self.camera.detect(rgb, depth, sizes, offset).items():
                    seen.setdefault(mid, []).append(est)
            found = {mid: mean_polar(ests) for mid, ests in seen.items()}
            self._last_frame = (key, found)
        dets = []
        for mid in sorted(found):
            rng_m, bearing = found[mid]
            if rng_m > self.cfg.camera.range_max:
                continue
            r, b, cov = self.camera.noisy(self.rng_cam, rng_m, bearing)
            dets.append(P.Detection(mid, r, b, cov))
        return dets

    def image(self, pb: BulletClient, base: Base, stamp: float, seq: int) -> P.Image:
        """The camera's whole image now, JPEG (``sensors/image``): taken at robot time
        ``stamp`` [s], message ``seq``. It draws no noise and leaves the detector's cache alone."""
        x, y, th = base.pose()
        cam = self.camera
        return P.Image(stamp, seq, cam.w, cam.h, "jpeg", cam.jpeg(pb, x, y, th))

    @staticmethod
    def _scene_key(pb: BulletClient, base: Base, scene: Scene, carried: int | None) -> tuple:
        """The poses that the camera image depends on, to 10 µm / 10 µrad (a pixel at 1 m is
        4 mm): the solver's sub-micron jitter of bodies at rest does not count as a change."""
        pos, orn = pb.getBasePositionAndOrientation(base.body)
        vals = [*pos, *orn, base.lift_position()]
        for _, mo in sorted(scene.mos.items()):
            pos, orn = pb.getBasePositionAndOrientation(mo.body)
            vals += [*pos, *orn]
        return (carried, tuple(round(v * 1e5) for v in vals))
