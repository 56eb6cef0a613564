"""What the executive knows of the world: the prior static map, the MOs seen so far, the explored map.

Only sensing reaches it: marker detections (range, bearing and their covariance) with the pose
estimate they were taken at become MO tracks by :func:`namo_bt.estimators.observation.observe`
and :func:`~namo_bt.estimators.observation.fuse`; each track's 95% belief ellipse, dilated by
the MO radius plus the robot radius, is drawn into the planning grid (design section 4). The
camera's view cones mark the explored map for the blockage estimate.

An MO's radius is the circumscribed radius of a cube with the mean MO diameter l_MO
(``mo_size.mu`` of ``configs/estimators.yaml``): mu / sqrt(2) [m], since a cube's yaw is unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from namo_bt.config import EstimatorConfig, RobotConfig
from namo_bt.estimators import observation
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.planning.explored import ExploredMap
from namo_bt.planning.grid import OccupancyGrid, occupied_box, region_mask, with_added
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import RoutesTo, routes_to

SEEN, BYPASSED, CARRIED, REMOVED = "seen", "bypassed", "carried", "removed"
UNKNOWN_STATIC_MARGIN = 0.15  # [m] lidar returns this close to the static map are the map
UNKNOWN_RANGE = 3.0  # [m] lidar returns farther than this do not mark the obstacle layer


@dataclass
class MoTrack:
    """One MO as the executive believes it to be.

    Args:
        marker_id: the ArUco id on its faces
        mean: fused position (2,) in the map frame [m]
        cov: its covariance (2, 2) [m²]
        belief: Beta belief of the load success rate
        n_obs: observations fused
        last_seen: robot-clock stamp of the last observation [s]
        state: ``seen``, ``bypassed``, ``carried`` or ``removed`` (put down off the path)
        attempts: load attempts made on it
        moved_at: robot-clock stamp of its last pick-up or put-down [s]
        cov_camera: with a shared pose error, the fused camera part of ``cov`` [m²]; ``cov`` is
            it plus the pose part of the latest sighting
    """

    marker_id: int
    mean: np.ndarray
    cov: np.ndarray
    belief: SuccessBelief
    n_obs: int = 1
    last_seen: float = 0.0
    state: str = SEEN
    attempts: int = 0
    moved_at: float = -math.inf
    cov_camera: np.ndarray | None = None  # the camera's part of ``cov``, fused (shared pose error)
    # (mean bytes, cov bytes, confidence) -> Ellipse: the path check asks for every track's
    # ellipse at every tick, and a belief changes only when a sighting is fused
    _ellipses: dict = field(default_factory=dict, repr=False, compare=False)

    def moved(self, stamp: float) -> None:
        """The MO was picked up or put down at ``stamp``: older observations no longer apply."""
        self.moved_at = stamp

    def ellipse(self, confidence: float) -> observation.Ellipse:
        """The belief region at ``confidence`` (before dilation)."""
        key = (self.mean.tobytes(), self.cov.tobytes(), confidence)
        ellipse = self._ellipses.get(key)
        if ellipse is None:
            if len(self._ellipses) > 8:
                self._ellipses.clear()
            ellipse = self._ellipses[key] = observation.belief_ellipse(self.mean, self.cov, confidence)
        return ellipse

    def to_dict(self, confidence: float) -> dict:
        e = self.ellipse(confidence)
        return {"marker_id": self.marker_id, "x": float(self.mean[0]), "y": float(self.mean[1]),
                "cov": self.cov.tolist(), "semi_axes": [float(v) for v in e.semi_axes],
                "angle": float(e.angle), "n_obs": self.n_obs, "state": self.state,
                "alpha": self.belief.alpha, "beta": self.belief.beta}


def _leaving_cleared(inside: np.ndarray, distance: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """``inside`` (N,) with its leading run cleared when the points' ``distance`` [m] to the
    region does not decrease along it (the path leaves the region it starts in); unchanged when
    the path goes deeper in first."""
    n = int(np.argmin(inside)) if not inside.all() else len(inside)
    lead = distance[:n]
    if len(lead) > 1 and np.any(np.diff(lead) < -tol):
        return inside
    out = inside.copy()
    out[:n] = False
    return out


@dataclass
class Knowledge:
    """The executive's world model.

    Args:
        static: the prior static occupancy grid (not inflated)
        robot: robot configuration
        estimators: NAMOUnc parameters
        prior: Beta(alpha, beta) prior of a newly seen MO's success rate
        store: learned Beta counts of earlier missions (``namo_bt.belief_store.BeliefStore``) or None
    """

    static: OccupancyGrid
    robot: RobotConfig
    estimators: EstimatorConfig
    prior: tuple[float, float]
    tracks: dict[int, MoTrack] = field(default_factory=dict)
    store: Any = None  # namo_bt.belief_store.BeliefStore, beliefs learned in earlier missions

    def __post_init__(self) -> None:
        self.robot_radius = self.robot.base.radius
        # the planner keeps this much more clearance than the footprint needs (tracking error)
        self.clearance = self.robot_radius + self.robot.base.inflation_margin
        self.mo_radius = self.estimators.mo_size.mu / math.sqrt(2.0)
        self._inflations: dict[float, OccupancyGrid] = {}
        self._regions: dict[tuple, tuple] = {}
        self._static_routes: dict[tuple, RoutesTo | None] = {}
        self.inflated = self._inflated_by(self.clearance)
        self.explored = ExploredMap.from_config(self.static, self.robot)
        # lidar obstacle layer: returns where the static map is free and no known MO stands
        self.unknown = np.zeros(self.static.shape, dtype=bool)
        self._grown: dict[float, np.ndarray] = {}
        self._near_static = self.static.inflate(UNKNOWN_STATIC_MARGIN).occupied
        cells = (~self.static.occupied).sum()
        self.free_area = float(cells) * self.static.resolution ** 2  # A of p(pt_i) [m²]

    # ------------------------------------------------------------------ sensing

    def observe(self, pose, detections: Iterable, stamp: float) -> list[int]:
        """Fuse detections taken at ``pose`` (a ``protocol.Pose``); returns the ids updated."""
        robot_pose = np.array([pose.x, pose.y, pose.theta])
        robot_cov = np.asarray(pose.cov, dtype=float)
        updated = []
        shared = self.estimators.observation.shared_pose_error
        for det in detections:
            measurement, meas_cov = (det.range, det.bearing), np.asarray(det.cov, dtype=float)
            mean, cov = observation.observe(robot_pose, robot_cov, measurement, meas_cov)
            camera = observation.observe(robot_pose, np.zeros((3, 3)), measurement, meas_cov)[1] if shared else None
            track = self.tracks.get(det.id)
            if track is None:
                counts = self.store.belief(det.id, self.prior) if self.store is not None else self.prior
                self.tracks[det.id] = MoTrack(det.id, mean, cov, SuccessBelief(*counts),
                                              last_seen=stamp, cov_camera=camera)
            elif track.state != CARRIED and stamp > track.moved_at:
                if camera is not None and track.cov_camera is not None:
                    # the pose error is common to the sightings: only the camera's errors average out
                    track.mean, track.cov_camera = observation.fuse(track.mean, track.cov_camera, mean, camera)
                    track.cov = track.cov_camera + (cov - camera)
                else:
                    track.mean, track.cov = observation.fuse(track.mean, track.cov, mean, cov)
                track.n_obs += 1
                track.last_seen = stamp
            updated.append(det.id)
        if updated:
            self._forget_known()
        return updated

    def look(self, pose) -> None:
        """Mark the camera's current view explored."""
        self.explored.update((pose.x, pose.y, pose.theta))

    def scan(self, pose, scan) -> None:
        """Update the lidar obstacle layer from one scan taken at ``pose``.

        A return within ``UNKNOWN_RANGE`` that the static map does not explain and that is not
        on a known MO marks its cell: something unseen by the camera stands there (an MO whose
        marker is out of view). Cells the rays pass through are cleared, so the layer forgets
        what has gone. Like a costmap's obstacle layer, but only for what the map lacks.
        """
        r = np.asarray(scan.ranges, dtype=float)
        ang = pose.theta + scan.angle_min + scan.angle_increment * np.arange(len(r))
        reach = np.where(np.isfinite(r), np.minimum(r, UNKNOWN_RANGE), UNKNOWN_RANGE)
        res = self.static.resolution
        steps = np.arange(0.0, UNKNOWN_RANGE, res)
        free = steps[None, :] < reach[:, None] - 2 * res
        cos, sin = np.cos(ang), np.sin(ang)
        px = pose.x + cos[:, None] * steps[None, :]
        py = pose.y + sin[:, None] * steps[None, :]
        rows, cols = self.static.cells_of(px[free], py[free])
        inside = self.static.in_bounds(rows, cols)
        np.put(self.unknown, self.static.flat_index(rows[inside], cols[inside]), False)
        self._grown.clear()
        hit = np.isfinite(r) & (r < UNKNOWN_RANGE)
        ends = np.stack([pose.x + r[hit] * cos[hit], pose.y + r[hit] * sin[hit]], axis=1)
        rows, cols = self.static.world_to_cell(ends)
        ok = self.static.in_bounds(rows, cols)
        rows, cols, ends = rows[ok], cols[ok], ends[ok]
        ok = ~self._near_static[rows, cols]
        for t in self.tracks.values():
            if t.state != CARRIED:
                ok &= np.hypot(ends[:, 0] - t.mean[0], ends[:, 1] - t.mean[1]) > self.mo_radius + 0.1
        self.unknown[rows[ok], cols[ok]] = True
        self._grown.clear()
        self._forget_known()

    def _forget_known(self) -> None:
        """Clear the obstacle layer where known MOs stand: their returns are explained now."""
        if not self.unknown.any():
            return
        rows, cols = np.nonzero(self.unknown)
        pts = self.static.cell_to_world(rows, cols)
        explained = np.zeros(len(rows), dtype=bool)
        for t in self.tracks.values():
            explained |= np.hypot(pts[:, 0] - t.mean[0], pts[:, 1] - t.mean[1]) <= self.mo_radius + 0.1
        self.unknown[rows[explained], cols[explained]] = False
        self._grown.clear()

    # ----------------------------------------------------------------- planning

    def obstacles(self, exclude: Iterable[int] = ()) -> list[MoTrack]:
        """Tracks that are obstacles on the floor (not carried), less ``exclude``."""
        skip = set(exclude)
        return [t for t in self.tracks.values() if t.state != CARRIED and t.marker_id not in skip]

    def planning_grid(self, exclude: Iterable[int] = (), extra_radius: float = 0.0,
                      lidar: bool = True) -> OccupancyGrid:
        """Static map inflated by the robot radius with the known MOs' dilated belief regions
        and (with ``lidar``) the lidar's obstacle layer.

        ``extra_radius`` [m] grows the robot (a carried MO enlarges the footprint).
        """
        base = self.inflated if extra_radius <= 0 else self._inflated_by(self.clearance + extra_radius)
        # the planner keeps the clearance margin from MOs too, so that a belief drifting by a few
        # centimetres after planning does not report the path as blocked at once (see blocking)
        margin = self.mo_radius + self.clearance + extra_radius
        occupied = base.occupied.copy()
        boxes = []
        if lidar and self.unknown.any():
            grown = self._grown_unknown(self.clearance + extra_radius)
            occupied |= grown
            box = occupied_box(grown)
            boxes += [box] if box is not None else []
        for track in self.obstacles(exclude):
            rows, cols, inside = self._region_mask(track, margin)
            occupied[rows, cols] |= inside
            boxes.append((rows, cols))
        return with_added(base, occupied, boxes)

    def _region_mask(self, track: MoTrack, margin: float):
        """The cells of one track's dilated belief region, computed once per belief and margin."""
        key = (track.marker_id, round(margin, 4), track.mean.tobytes(), track.cov.tobytes())
        mask = self._regions.get(key)
        if mask is None:
            if len(self._regions) > 256:
                self._regions.clear()
            mask = region_mask(self.inflated, track.ellipse(self.estimators.confidence), margin)
            self._regions[key] = mask
        return mask

    def _inflated_by(self, radius: float) -> OccupancyGrid:
        """The static map inflated by ``radius`` [m], computed once per radius."""
        key = round(radius, 4)
        if key not in self._inflations:
            self._inflations[key] = self.static.inflate(radius)
        return self._inflations[key]

    def static_routes_to(self, xy) -> "RoutesTo | None":
        """Shortest routes to ``xy`` on the static map alone (no MOs): a lower bound on every
        route; the one to the goal is computed once per goal."""
        key = (round(float(xy[0]), 3), round(float(xy[1]), 3))
        if key not in self._static_routes:
            if len(self._static_routes) > 4:
                self._static_routes.clear()
            self._static_routes[key] = routes_to(GridPlanner(self.inflated), xy, remember=False)
        return self._static_routes[key]

    def removal_lower_bound(self, track: MoTrack, here, to_goal: "RoutesTo") -> float:
        """A lower bound [m] on any way from ``here`` to the goal through ``track``'s region.

        A way that removing this MO opens must cross its (dilated) region; none is shorter than
        the best, over the region's cells, of the straight distance from here plus the static-map
        distance to the goal (the static map has fewer obstacles than any planning grid).
        """
        rows, cols, inside = self._region_mask(track, self.mo_radius + self.clearance)
        if inside.size == 0 or not inside.any():
            return 0.0
        rr, cc = np.meshgrid(np.arange(rows.start, rows.stop), np.arange(cols.start, cols.stop),
                             indexing="ij")
        pts = self.static.cell_to_world(rr[inside], cc[inside])
        straight = np.hypot(pts[:, 0] - here[0], pts[:, 1] - here[1])
        total = straight + to_goal.cum[rows, cols][inside] * self.static.resolution
        return float(total.min())

    def _grown_unknown(self, radius: float) -> np.ndarray:
        """The obstacle layer inflated by ``radius`` [m], kept until the layer changes (planning
        asks for it many times per decision, the detector once per tick)."""
        key = round(radius, 4)
        if key not in self._grown:
            self._grown[key] = self.static.with_occupied(self.unknown).inflate(radius).occupied
        return self._grown[key]

    def unknown_on(self, points: np.ndarray) -> bool:
        """Whether the lidar obstacle layer, grown by the robot radius, meets ``points``."""
        if not self.unknown.any() or len(points) == 0:
            return False
        grown = self.static.with_occupied(self._grown_unknown(self.robot_radius))
        return bool(grown.is_occupied(np.asarray(points, dtype=float).reshape(-1, 2)).any())

    def blocking(self, points: np.ndarray, candidates: Iterable[int] | None = None,
                 margin_slack: float = 0.0) -> int | None:
        """The first MO (along ``points``) whose dilated belief region meets the path, or None.

        ``margin_slack`` [m] shrinks the dilation, so that a path planned on the grid (exact to
        a cell) around a region is not reported as meeting it. A path that starts inside a
        region and leads straight out of it (the robot beside the MO it has just put down, or a
        belief that moved onto the robot) does not meet that region until it comes back in.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(points) == 0:
            return None
        first, best = None, len(points)
        margin = self.mo_radius + self.robot_radius - margin_slack
        for track in self.obstacles():
            if candidates is not None and track.marker_id not in candidates:
                continue
            ellipse = track.ellipse(self.estimators.confidence)
            inside = ellipse.contains(points, margin)
            if inside[0]:
                inside = _leaving_cleared(inside, ellipse.distance(points))
            hit = np.flatnonzero(inside)
            if len(hit) and hit[0] < best:
                first, best = track.marker_id, int(hit[0])
        return first
