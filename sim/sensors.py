"""Sensors: localisation estimate, 360-ray lidar, forward camera with ArUco detection.

- Localisation: truth + a drifting (Gauss-Markov) error of stationary covariance
  diag(sigma_xy^2, sigma_xy^2, sigma_theta^2) and correlation time ``correlation_time`` (0: white
  noise), the covariance it reports (``localisation`` of robot-truth.yaml); :class:`Localiser`.
- Lidar: ``rayTestBatch`` in the plane z = ``lidar.height``; rays start just outside the
  robot's footprint, ranges are measured from the base_link origin, + N(0, sigma^2) (robot-truth.yaml); no
  return within ``range_max`` is ``+inf``.
- Camera: 320x240 ER_TINY_RENDERER image (pinhole, horizontal FOV ``camera.horizontal_fov``,
  square pixels) from ``camera.mount_x`` ahead of the base centre at ``camera.mount_height``,
  looking along the heading, pitched down by ``camera.pitch``. The detector is OpenCV's ``ArucoDetector`` (DICT_4X4_50,
  subpixel corner refinement) on the rendered grey image; each detected face's pose comes from
  ``solvePnP(SOLVEPNP_IPPE_SQUARE)``, refined with the rendered depth at the marker's
  corners (an RGB-D camera, like the paper's stereo camera); the MO centre is the face centre
  pushed half an edge along the inward normal, averaged over the faces seen. Then the stated
  noise model (robot-truth.yaml ``camera``) is added: range + N(0, σ_d²) with σ_d = sigma_range_base + sigma_range_per_m·d,
  bearing + N(0, σ_φ²), and reported as cov = diag(σ_d², σ_φ²). Detections beyond
  ``camera.range_max`` are dropped.
- Only the pixel window of the 320x240 image that holds each MO
  (the projection of its 8 corners, plus a margin) is rendered, with the off-axis frustum of exactly those pixels; the render
  is skipped when no MO is in the view within range or when no marker of an MO can lie wholly
  inside the image (ArUco cannot detect a cut marker). Markers exist only on MOs, so the
  detector sees the same thing as on the whole image, at a fraction of the cost. An MO whose
  marker spans more than ``BIN_MARKER_PX`` pixels is rendered with 2x2 binning (its marker is
  then still over 32 rendered pixels wide, corner accuracy ~1 px of the full image).
- The full frame (``namo-sim --images``, :meth:`Camera.jpeg`) is rendered only to be looked at:
  the whole 320x240 image of the same camera, JPEG-encoded; the detector never sees it.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from namo_bt.config import RobotConfig
from .truth import RobotTruth
from namo_bt.geometry import wrap_angle

from .assets_gen import ARUCO_DICT, MARKER_FRACTION

NEAR, FAR_MARGIN = 0.05, 1.0
WINDOW_MARGIN = 6  # [px] around an MO's projection
#: 95% quantile of chi-square with 2 degrees of freedom, -2 ln(1 - 0.95) (as in
#: namo_bt.estimators.observation.belief_ellipse): the published 95% region's edge
CHI2_2_95 = -2.0 * math.log(1.0 - 0.95)
BIN_MARKER_PX = 64  # [px] a marker larger than this is rendered with 2x2 binning (>= 32 px left)
JPEG_QUALITY = 85  # cv2.IMWRITE_JPEG_QUALITY of the full frames (about 10 kB a 320x240 frame)


class Localiser:
    """The localisation estimate: truth plus a drifting error, as a real localiser's (AMCL's
    error is correlated over seconds, not fresh every message).

    The error ``e`` (x [m], y [m], theta [rad], in map) is a first-order Gauss-Markov process:
    ``e_k = phi e_(k-1) + sqrt(1 - phi^2) sigma xi_k`` with ``phi = exp(-dt / tau)``, so its
    stationary standard deviations are ``sigma_xy``, ``sigma_theta`` whatever the rate, and its
    autocorrelation after ``dt`` is ``phi``; white jitter is added on top. ``tau = 0`` is white
    noise (the ideal localiser). The covariance reported is the stationary one, which the
    error really has: the truth lies in the reported 95% region 95% of the time.

    Args:
        truth: robot-truth.yaml (``localisation``)
        rng: the seeded localisation stream
    """

    def __init__(self, truth: RobotTruth, rng: np.random.Generator):
        self.cfg = truth.localisation
        self.rng = rng
        lc = self.cfg
        self.sigma = np.array([lc.sigma_xy, lc.sigma_xy, lc.sigma_theta])
        self.jitter = np.array([lc.jitter_xy, lc.jitter_xy, lc.jitter_theta])
        self.error: np.ndarray | None = None
        self.stamp = 0.0
        self.errors: list[tuple[float, float, float]] = []  # (x [m], y [m], theta [rad]) published
        var = self.sigma ** 2 + self.jitter ** 2
        self.cov = [[float(var[0]), 0.0, 0.0], [0.0, float(var[1]), 0.0], [0.0, 0.0, float(var[2])]]

    def estimate(self, x: float, y: float, th: float, stamp: float) -> tuple[float, float, float, list[list[float]]]:
        """The estimate of the true pose (x [m], y [m], th [rad]) at ``stamp`` [s]:
        ``(x, y, theta, cov)`` with the 3x3 covariance it reports ([m^2], [rad^2])."""
        tau = self.cfg.correlation_time
        xi = self.rng.normal(0.0, 1.0, 3)
        if self.error is None or tau <= 0.0:
            e = xi * self.sigma
        else:
            phi = math.exp(-max(stamp - self.stamp, 0.0) / tau)
            e = phi * self.error + math.sqrt(1.0 - phi * phi) * self.sigma * xi
        self.error, self.stamp = e, stamp
        n = e + (self.rng.normal(0.0, 1.0, 3) * self.jitter if self.jitter.any() else 0.0)
        est_th = wrap_angle(th + float(n[2]))
        self.errors.append((float(n[0]), float(n[1]), float(n[2])))
        return x + float(n[0]), y + float(n[1]), est_th, self.cov

    def score(self) -> dict:
        """How the estimates published so far met the truth (evaluation only): ``n``,
        ``inside_95`` (share whose true position lies in the published 95% region),
        ``p95_position_error`` [m] and ``p95_heading_error`` [rad]."""
        if not self.errors:
            return {"n": 0, "inside_95": None, "p95_position_error": None, "p95_heading_error": None}
        e = np.asarray(self.errors)
        inv = np.linalg.inv(np.asarray(self.cov)[:2, :2])
        d2 = np.einsum("ij,jk,ik->i", e[:, :2], inv, e[:, :2])
        return {"n": len(e), "inside_95": round(float(np.mean(d2 <= CHI2_2_95)), 4),
                "p95_position_error": round(float(np.percentile(np.hypot(e[:, 0], e[:, 1]), 95)), 4),
                "p95_heading_error": round(float(np.percentile(np.abs(e[:, 2]), 95)), 5)}


class Lidar:
    """The 360-ray planar lidar at ``lidar.height`` [m], centred on base_link.

    Args:
        cfg: robot.yaml (``lidar`` rays, range_min / range_max [m]; ``base.radius``)
        truth: robot-truth.yaml (``lidar.sigma`` [m], the range noise)
    """

    def __init__(self, cfg: RobotConfig, truth: RobotTruth):
        lc = cfg.lidar
        self.cfg = lc
        self.sigma = truth.lidar.sigma
        self.n = lc.rays
        self.angle_min = -math.pi
        self.angle_increment = 2 * math.pi / lc.rays
        a = self.angle_min + self.angle_increment * np.arange(lc.rays)
        self.cos, self.sin = np.cos(a), np.sin(a)
        self.r0 = cfg.base.radius + 0.02
        self._rays: tuple[list, list, float] | None = None

    def scan(self, pb: Any, rng: np.random.Generator, robot: int, frame_z: float = 0.0) -> np.ndarray:
        """One scan: float32 ranges [m] from base_link, ray i at ``angle_min + i *
        angle_increment`` [rad] counter-clockwise from base_link x; ``+inf`` for no return.

        Rays are given in the robot's base frame (``parentObjectUniqueId``), so the ray lists
        are built once. ``frame_z``: height of that frame above the floor [m]."""
        if self._rays is None or self._rays[2] != frame_z:
            h, R = self.cfg.height - frame_z, self.cfg.range_max
            self._rays = (np.stack([self.r0 * self.cos, self.r0 * self.sin, np.full(self.n, h)], 1).tolist(),
                          np.stack([R * self.cos, R * self.sin, np.full(self.n, h)], 1).tolist(), frame_z)
        R = self.cfg.range_max
        res = pb.rayTestBatch(self._rays[0], self._rays[1], parentObjectUniqueId=robot,
                              parentLinkIndex=-1, numThreads=1)
        frac = np.fromiter((r[2] if r[0] >= 0 else np.inf for r in res), float, self.n)
        rng_m = self.r0 + frac * (R - self.r0)
        noise = rng.normal(0.0, self.sigma, self.n) if self.sigma > 0 else 0.0
        out = np.where(np.isfinite(rng_m), np.maximum(rng_m + noise, self.cfg.range_min), np.inf)
        out[out > R] = np.inf
        return out.astype(np.float32)


class Camera:
    """The forward RGB-D camera and its ArUco detector (see the module's notes).

    Args:
        cfg: robot.yaml (``camera`` width / height [px], horizontal_fov [rad], mount_height
            and mount_x [m], pitch [rad], range_max [m])
        truth: robot-truth.yaml (``camera``: the range and bearing noise the detections have and state)
    """

    def __init__(self, cfg: RobotConfig, truth: RobotTruth):
        cc = cfg.camera
        self.cfg = cc
        self.noise = truth.camera
        self.w, self.h = cc.width, cc.height
        self.fx = (self.w / 2) / math.tan(cc.horizontal_fov / 2)
        self.fovy = 2 * math.atan((self.h / 2) / self.fx)
        self.cx, self.cy = (self.w - 1) / 2, (self.h - 1) / 2  # pixel centres at integer coordinates
        self.K = np.array([[self.fx, 0, self.cx], [0, self.fx, self.cy], [0, 0, 1]], float)
        self.far = cc.range_max + FAR_MARGIN
        self.mount_x, self.pitch = cc.mount_x, cc.pitch
        d = cv2.aruco.getPredefinedDictionary(ARUCO_DICT)
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self.detector = cv2.aruco.ArucoDetector(d, params)
        self.frames = 0
        self.skipped = 0
        self.reused = 0
        self.pixels = 0
        self.images = 0  # full frames rendered for sensors/image (namo-sim --images)

    def eye(self, x: float, y: float, th: float) -> tuple[float, float, float]:
        """The camera's optical centre [m] in map for the robot pose (x [m], y [m], th [rad])."""
        return x + self.mount_x * math.cos(th), y + self.mount_x * math.sin(th), self.cfg.mount_height

    def to_optical(self, x: float, y: float, th: float, px: float, py: float,
                   pz: float) -> tuple[float, float, float]:
        """A map point in the camera's optical frame (x right, y down, z forward)."""
        ex, ey, ez = self.eye(x, y, th)
        c, s = math.cos(th), math.sin(th)
        dx, dy, dz = px - ex, py - ey, pz - ez
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        return -lat, -(sp * fwd + cp * dz), cp * fwd - sp * dz

    def _optical(self, x: float, y: float, th: float, pts: np.ndarray) -> tuple[Any, Any, Any]:
        ex, ey, ez = self.eye(x, y, th)
        c, s = math.cos(th), math.sin(th)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        d = np.asarray(pts, float) - [ex, ey, ez]
        fwd, lat = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
        return -lat, -(sp * fwd + cp * d[..., 2]), cp * fwd - sp * d[..., 2]

    def marker_may_fit(self, x: float, y: float, th: float, quads: np.ndarray, normals: np.ndarray) -> float:
        """Can any marker be detected at all: a face turned towards the camera whose marker's
        four corners all project inside the image? (quads (F, 4, 3), outward normals (F, 3).)
        ArUco needs a marker's whole quad in the image, so rendering is useless otherwise.
        Returns the shortest projected side [px] of the largest such marker, 0 if none."""
        ex, ey, ez = self.eye(x, y, th)
        centres = quads.mean(axis=1)
        facing = np.einsum("fk,fk->f", normals, centres - [ex, ey, ez]) < 0
        if not facing.any():
            return 0.0
        X, Y, Z = self._optical(x, y, th, quads[facing])
        ok = (Z > NEAR).all(axis=1)
        Zs = np.where(Z > NEAR, Z, 1.0)
        u, v = self.cx + self.fx * X / Zs, self.cy + self.fx * Y / Zs
        ok &= (u >= 0).all(axis=1) & (u <= self.w - 1).all(axis=1) & (v >= 0).all(axis=1) & (v <= self.h - 1).all(axis=1)
        if not ok.any():
            return 0.0
        side = np.hypot(np.diff(u, axis=1, append=u[:, :1]), np.diff(v, axis=1, append=v[:, :1])).min(axis=1)
        return float(side[ok].max())

    def windows(self, x: float, y: float, th: float, objects: Any) -> list[tuple[int, ...]]:
        """Pixel windows (u0, v0, u1, v1, scale) of the full image holding each object in view
        within range, plus a margin; overlapping windows are merged. An object is an (N, 3)
        array of its corners in the map frame (a cube's 8), or a tuple (corners, marker quads,
        face normals), then skipped when no marker can fit in the image
        (:meth:`marker_may_fit`), and rendered with 2x2 binning (scale 2) when its marker's
        sides span more than ``BIN_MARKER_PX`` pixels. Empty when nothing is in view."""
        boxes = []
        for obj in objects:
            pts, quads, normals = obj if isinstance(obj, tuple) else (obj, None, None)
            X, Y, Z = self._optical(x, y, th, pts)
            if Z.max() < NEAR or Z.min() > self.cfg.range_max:
                continue
            scale = 1
            if quads is not None:
                side = self.marker_may_fit(x, y, th, quads, normals)
                if side <= 0:
                    continue
                scale = 2 if side > BIN_MARKER_PX else 1
            th_u, th_v = (self.cx + 1) / self.fx, (self.cy + 1) / self.fx  # side planes of the frustum
            if (X > Z * th_u).all() or (X < -Z * th_u).all() or (Y > Z * th_v).all() or (Y < -Z * th_v).all():
                continue
            if Z.min() <= NEAR * 2:
                b = [0, 0, self.w, self.h]
            else:
                u, v = self.cx + self.fx * X / Z, self.cy + self.fx * Y / Z
                b = [max(0, int(math.floor(u.min() - WINDOW_MARGIN))),
                     max(0, int(math.floor(v.min() - WINDOW_MARGIN))),
                     min(self.w, int(math.ceil(u.max() + WINDOW_MARGIN))),
                     min(self.h, int(math.ceil(v.max() + WINDOW_MARGIN)))]
            if b[2] - b[0] >= 8 and b[3] - b[1] >= 8:
                boxes.append(b + [scale])
        merged = True
        while merged and len(boxes) > 1:
            merged = False
            for i in range(len(boxes)):
                for j in range(i + 1, len(boxes)):
                    a, b = boxes[i], boxes[j]
                    if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                        boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]),
                                    min(a[4], b[4])]
                        del boxes[j]
                        merged = True
                        break
                if merged:
                    break
        return [tuple(b) for b in boxes]

    def render(self, pb: Any, x: float, y: float, th: float, window: Any = None,
               count: bool = True) -> tuple[Any, Any, tuple]:
        """Render the pixel window (u0, v0, u1, v1[, scale]) (default: the whole image) of the
        320x240 camera; returns (rgb, depth, (u0, v0, scale)).

        A window is rendered with the off-axis frustum of exactly those pixels of the full
        image (same pixel grid), so the crop costs what its area costs; with scale 2 each
        rendered pixel covers 2x2 pixels of the full image (binning). ``count``: the frame
        counts in the detector's work (``frames``, ``pixels`` of ``diagnostics``)."""
        u0, v0, u1, v1, *rest = window or (0, 0, self.w, self.h)
        scale = rest[0] if rest else 1
        w, h = -(-(u1 - u0) // scale), -(-(v1 - v0) // scale)
        u1, v1 = u0 + w * scale, v0 + h * scale
        ex, ey, ez = self.eye(x, y, th)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        c, s = math.cos(th), math.sin(th)
        view = pb.computeViewMatrix([ex, ey, ez], [ex + c * cp, ey + s * cp, ez - sp], [c * sp, s * sp, cp])
        k = NEAR / self.fx
        proj = pb.computeProjectionMatrix(k * (u0 - self.w / 2), k * (u1 - self.w / 2),
                                          k * (self.h / 2 - v1), k * (self.h / 2 - v0), NEAR, self.far)
        _, _, rgb, depth, _ = pb.getCameraImage(
            w, h, view, proj, renderer=pb.ER_TINY_RENDERER, flags=pb.ER_NO_SEGMENTATION_MASK, shadow=0)
        rgb = np.asarray(rgb, np.uint8).reshape(h, w, 4)
        depth = np.asarray(depth, np.float32).reshape(h, w)
        if count:
            self.frames += 1
            self.pixels += w * h
        return rgb, depth, (u0, v0, scale)

    def jpeg(self, pb: Any, x: float, y: float, th: float) -> bytes:
        """The whole image of the camera at the robot pose (x [m], y [m], th [rad]) as JPEG
        bytes (``JPEG_QUALITY``). Rendering reads the scene and draws no random number, so it
        changes nothing the detector or the physics sees; it is counted in ``images``, not in
        the detector's ``frames``."""
        rgb, _, _ = self.render(pb, x, y, th, count=False)
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb[:, :, :3], cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise RuntimeError("cv2.imencode could not encode the camera image as JPEG")
        self.images += 1
        return buf.tobytes()

    def _metric_depth(self, d: np.ndarray) -> np.ndarray:
        return self.far * NEAR / (self.far - (self.far - NEAR) * d)

    def detect(self, rgb: np.ndarray, depth: np.ndarray, sizes: dict[int, float],
               offset: tuple[int, int] = (0, 0)) -> dict[int, tuple[float, float]]:
        """Marker id -> (range, bearing) of the MO centre in base_link, noise-free estimate.

        ``rgb`` / ``depth`` are the rendered window whose top-left pixel is ``offset`` in the
        full image."""
        gray = cv2.cvtColor(rgb[:, :, :3], cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self.detector.detectMarkers(gray)
        if ids is None:
            return {}
        centres: dict[int, list[np.ndarray]] = {}
        for c, raw_id in zip(corners, ids.ravel(), strict=True):
            mid = int(raw_id)
            if mid not in sizes:
                continue
            size = sizes[mid]
            L = size * MARKER_FRACTION
            obj = np.array([[-L / 2, L / 2, 0], [L / 2, L / 2, 0], [L / 2, -L / 2, 0], [-L / 2, -L / 2, 0]],
                           np.float32)
            sc = offset[2] if len(offset) > 2 else 1
            img_pts = (c.reshape(4, 2).astype(np.float32) + 0.5) * sc - 0.5 + np.array(offset[:2], np.float32)
            ok, rvec, tvec = cv2.solvePnP(obj, img_pts, self.K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if not ok:
                continue
            R, _ = cv2.Rodrigues(rvec)
            normal = R[:, 2]  # out of the face, towards the camera
            centre_face = tvec.ravel()
            pts3 = self._backproject(img_pts, depth, offset)
            if pts3 is not None:
                n = np.cross(pts3[2] - pts3[0], pts3[3] - pts3[1])
                nn = np.linalg.norm(n)
                if nn > 1e-9:
                    n = n / nn
                    if np.dot(n, centre_face) > 0:
                        n = -n
                    normal = n
                    centre_face = pts3.mean(axis=0)
            centre = centre_face - normal * size / 2
            # optical frame (x right, y down, z forward) -> base_link (x forward, y left)
            xb = self.mount_x - math.sin(self.pitch) * centre[1] + math.cos(self.pitch) * centre[2]
            yb = -centre[0]
            centres.setdefault(mid, []).append(np.array([xb, yb]))
        out = {}
        for mid, cs in centres.items():
            m = np.mean(cs, axis=0)
            out[mid] = (float(math.hypot(m[0], m[1])), float(math.atan2(m[1], m[0])))
        return out

    def _backproject(self, pts: np.ndarray, depth: np.ndarray, offset: tuple = (0, 0, 1)) -> np.ndarray | None:
        """3D optical-frame points of image points, from the depth buffer (None if off-image)."""
        centre = pts.mean(axis=0)
        out = []
        for p in pts:
            q = p + 0.15 * (centre - p)  # just inside the marker, still on the face
            sc = offset[2] if len(offset) > 2 else 1
            lu = int(round((q[0] - offset[0] + 0.5) / sc - 0.5))
            lv = int(round((q[1] - offset[1] + 0.5) / sc - 0.5))
            if not (0 <= lu < depth.shape[1] and 0 <= lv < depth.shape[0]):
                return None
            u, v = offset[0] + (lu + 0.5) * sc - 0.5, offset[1] + (lv + 0.5) * sc - 0.5  # sample centre
            z = float(self._metric_depth(depth[lv, lu]))
            if not math.isfinite(z) or z <= NEAR or z >= self.far - 1e-3:
                return None
            out.append([(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fx, z])
        return np.array(out)

    def noisy(self, rng: np.random.Generator, rng_m: float,
              bearing: float) -> tuple[float, float, list[list[float]]]:
        """The stated noise model on a noise-free (range [m], bearing [rad]): returns
        ``(range, bearing, cov)`` with cov = diag(sigma_d^2 [m^2], sigma_phi^2 [rad^2])."""
        cc = self.noise
        sd = cc.sigma_range_base + cc.sigma_range_per_m * rng_m
        sb = cc.sigma_bearing
        r = max(0.0, rng_m + float(rng.normal(0.0, sd)))
        b = bearing + float(rng.normal(0.0, sb))
        b = wrap_angle(b)
        cov = [[sd * sd, 0.0], [0.0, sb * sb]]
        return r, b, cov
