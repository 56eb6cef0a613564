"""Grid shortest paths and path smoothing for NAMOUnc (paper section 4.2, the bypass detour).

The planner runs ``skimage.graph.MCP_Geometric`` (compiled Dijkstra, 8-connected, diagonal
steps weighted sqrt(2): octile-exact lengths) on an *inflated* :class:`OccupancyGrid` (the
robot is a point there), then makes the result independent of the planner's tie-breaking:

1. line-of-sight shortcutting: from each anchor the farthest later vertex of the grid path
   whose straight segment touches only free cells (exact cell traversal, vectorised);
2. resampling of the shortcut polyline at a fixed spacing [m] (default
   ``blockage.waypoint_spacing`` = 0.25 m of ``configs/estimators.yaml``);
3. poses (x, y, heading) for ``bypass.trajectory_features``.

Start and goal inside an obstacle (e.g. a robot standing at the edge of an MO's belief
region): they are snapped to the nearest free cell centre within ``snap_radius`` [m]
(default 0.3 m); with no free cell there, or no connection, the planner returns ``None``
(the caller prices that option ``inf``) and logs the reason at DEBUG level.

Units: metres [m], radians [rad].
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from skimage.graph import MCP_Geometric

from namo_bt.planning.clearance import DEFAULT_BAND, keep_clear
from namo_bt.planning.collision import segments_free
from namo_bt.planning.grid import OccupancyGrid

log = logging.getLogger(__name__)

DEFAULT_SPACING = 0.25  # [m] configs/estimators.yaml blockage.waypoint_spacing
DEFAULT_SNAP_RADIUS = 0.3  # [m]


@dataclass(frozen=True, eq=False)
class Path:
    """A planned path.

    Follow ``vertices`` (the collision-free polyline with its true corners); ``waypoints`` and
    ``poses`` are fixed-spacing samples on it for the bypass-time features and the blockage
    estimate (each lies in free space, but a chord between two of them may cut a corner).

    Attributes:
        waypoints: (N, 2) [m] resampled at ``spacing`` (last gap may be shorter); N >= 1
        poses: (N, 3) [m, m, rad] waypoints with headings along the path (unwrapped, so
            consecutive differences are the true turns)
        vertices: (K, 2) [m] the shortcut polyline the waypoints lie on
        length: length of ``vertices`` [m]
        grid_length: octile length of the grid path [m] (>= ``length``)
        start, goal: (2,) [m] the (possibly snapped) end points
        start_snapped, goal_snapped: whether they were moved to a free cell
    """

    waypoints: np.ndarray
    poses: np.ndarray
    vertices: np.ndarray
    length: float
    grid_length: float
    start: np.ndarray
    goal: np.ndarray
    start_snapped: bool = False
    goal_snapped: bool = False


# ---------------------------------------------------------------------- geometry helpers


def path_length(points: Any) -> float:
    """Polyline length [m] of (N, 2) points."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return 0.0
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def resample(points: Any, spacing: float = DEFAULT_SPACING) -> np.ndarray:
    """Points every ``spacing`` [m] of arc length along a polyline, plus its last point."""
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 0:
        raise ValueError("empty polyline")
    seg = np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)
    keep = np.concatenate([[True], seg > 1e-12])
    p = p[keep]
    s = np.concatenate([[0.0], np.cumsum(seg[seg > 1e-12])])
    total = s[-1]
    if total <= 1e-12:
        return p[:1].copy()
    stations = np.arange(0.0, total, spacing)
    if total - stations[-1] > 1e-9 * max(1.0, total):
        stations = np.append(stations, total)
    else:
        stations[-1] = total
    return np.stack([np.interp(stations, s, p[:, 0]), np.interp(stations, s, p[:, 1])], axis=1)


def headings(points: Any) -> np.ndarray:
    """Heading [rad] at each point: towards the next point (the last repeats), unwrapped."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return np.zeros(len(p))
    d = np.diff(p, axis=0)
    th = np.arctan2(d[:, 1], d[:, 0])
    return np.unwrap(np.append(th, th[-1]))


def poses_from_points(points: Any) -> np.ndarray:
    """(N, 3) poses (x, y, heading) from (N, 2) points."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.column_stack([p, headings(p)])


# ---------------------------------------------------------------------- smoothing


def shortcut(grid: OccupancyGrid, points: Any, chunk: int = 48, first: int = 12) -> np.ndarray:
    """Line-of-sight shortcutting of a collision-free polyline on ``grid``.

    Greedy: from the anchor, walk forward along the points while the straight segment from
    the anchor stays free (checked in batches, vectorised: ``first`` candidates, then twice as
    many each time up to ``chunk``); the last point before the first blocked one becomes the
    next anchor. If even the next point is not visible (not for :class:`GridPlanner` paths,
    whose consecutive points are always joined by free segments), step to it anyway.
    The batch sizes change only how much is checked beyond the first blocked point, never
    which point that is. Returns the kept points (K, 2).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(p)
    if n <= 2:
        return p.copy()
    keep = [0]
    i = 0
    while i < n - 1:
        j = n - 1
        pos = i + 1
        # the first blocked point is mostly a few ahead of the anchor: a small first batch
        # spares checking the long segments beyond it (12: the fastest of 4-48 on the
        # warehouse decision's paths, where a call's fixed cost outweighs its cells)
        size = min(first, chunk)
        while pos < n:
            cand = np.arange(pos, min(pos + size, n))
            free = segments_free(grid, np.repeat(p[i : i + 1], len(cand), axis=0), p[cand])
            if not free.all():
                j = max(int(cand[np.argmin(free)]) - 1, i + 1)
                break
            pos += size
            size = min(2 * size, chunk)
        keep.append(j)
        i = j
    return p[keep]


# ---------------------------------------------------------------------- the planner


def _turns(cells: np.ndarray, every: int = 3) -> np.ndarray:
    """Indices of a cell path's ends, of the cells where its step changes, and of every
    ``every``-th cell (so that the shortcut can still leave a straight run part-way)."""
    if len(cells) <= 2:
        return np.arange(len(cells))
    step = np.diff(cells, axis=0)
    change = np.flatnonzero(np.any(step[1:] != step[:-1], axis=1)) + 1
    return np.unique(np.concatenate([[0], change, np.arange(0, len(cells), every), [len(cells) - 1]]))


def snap_to_free(grid: OccupancyGrid, xy: Any, radius: float) -> np.ndarray | None:
    """The point itself if free, else the nearest free cell centre within ``radius`` [m]."""
    p = np.asarray(xy, dtype=float).reshape(2)
    if bool(grid.is_free(p)[0]):
        return p
    (r,), (c,) = grid.world_to_cell(p)
    k = int(math.ceil(radius / grid.resolution)) + 1
    r0, r1 = max(r - k, 0), min(r + k + 1, grid.shape[0])
    c0, c1 = max(c - k, 0), min(c + k + 1, grid.shape[1])
    if r1 <= r0 or c1 <= c0:
        return None
    rr, cc = np.mgrid[r0:r1, c0:c1]
    rr, cc = rr.ravel(), cc.ravel()
    free = ~grid.occupied[rr, cc]
    if not free.any():
        return None
    centres = grid.cell_to_world(rr[free], cc[free])
    d = np.hypot(*(centres - p).T)
    best = int(np.argmin(d))
    if d[best] > radius:
        return None
    return centres[best]


class GridPlanner:
    """Shortest paths on one inflated grid; build once per grid, query many times.

    Not thread-safe (the MCP search state is reused): one planner per thread.

    Args:
        grid: the planning grid (static map inflated by the robot radius, MOs drawn)
        spacing: waypoint spacing [m]
        snap_radius: how far [m] an occupied start or goal may be moved to a free cell
        band: clearance [m] a path keeps beyond the inflated grid where the free space allows
            (:func:`namo_bt.planning.clearance.keep_clear`; 0: the shortest path, tangent to corners)
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        spacing: float = DEFAULT_SPACING,
        snap_radius: float = DEFAULT_SNAP_RADIUS,
        band: float = DEFAULT_BAND,
    ):
        self.grid = grid
        self.spacing = float(spacing)
        self.snap_radius = float(snap_radius)
        self.band = float(band)
        self._mcp_instance: MCP_Geometric | None = None

    @cached_property
    def costs(self) -> np.ndarray:
        """The search's cell costs: 1 free, inf occupied (made on first use: a planner that only
        smooths a traced route needs none)."""
        return np.where(self.grid.occupied, np.inf, 1.0)

    @property
    def _mcp(self) -> MCP_Geometric:
        """The search graph, built on first use (a planner used only for routes_to needs none)."""
        if self._mcp_instance is None:
            self._mcp_instance = MCP_Geometric(self.costs, fully_connected=True)
        return self._mcp_instance

    def cell_path(self, start_cell: tuple[int, int], goal_cell: tuple[int, int]) -> tuple[np.ndarray, float] | None:
        """8-connected cell path (K, 2) [row, col] and its octile length [cells], or None."""
        cum, _ = self._mcp.find_costs([start_cell], [goal_cell])
        cost = float(cum[goal_cell])
        if not math.isfinite(cost):
            return None
        return np.asarray(self._mcp.traceback(goal_cell), dtype=np.int64), cost

    def distances_from(self, xy: Any) -> np.ndarray | None:
        """Octile geodesic distance [m] from ``xy`` to every cell (inf: unreachable)."""
        p = snap_to_free(self.grid, xy, self.snap_radius)
        if p is None:
            return None
        (r,), (c,) = self.grid.world_to_cell(p)
        cum, _ = self._mcp.find_costs([(int(r), int(c))])
        return cum * self.grid.resolution

    def reaches(self, start: Any, goal: Any) -> bool:
        """Whether :meth:`plan` would find a path from ``start`` to ``goal`` (the search alone,
        without the smoothing: for a caller that only asks whether a way exists)."""
        s = snap_to_free(self.grid, start, self.snap_radius)
        g = snap_to_free(self.grid, goal, self.snap_radius)
        if s is None or g is None:
            return False
        (sr,), (sc,) = self.grid.world_to_cell(s)
        (gr,), (gc,) = self.grid.world_to_cell(g)
        return self.cell_path((int(sr), int(sc)), (int(gr), int(gc))) is not None

    def plan(self, start: Any, goal: Any) -> Path | None:
        """Shortest smoothed path from ``start`` to ``goal`` (world (x, y) [m]), or None."""
        grid = self.grid
        s_in = np.asarray(start, dtype=float).reshape(2)
        g_in = np.asarray(goal, dtype=float).reshape(2)
        s = snap_to_free(grid, s_in, self.snap_radius)
        g = snap_to_free(grid, g_in, self.snap_radius)
        if s is None or g is None:
            which = "start" if s is None else "goal"
            log.debug("no path: %s %s is occupied with no free cell within %.2f m",
                      which, s_in if s is None else g_in, self.snap_radius)
            return None
        (sr,), (sc,) = grid.world_to_cell(s)
        (gr,), (gc,) = grid.world_to_cell(g)
        found = self.cell_path((int(sr), int(sc)), (int(gr), int(gc)))
        if found is None:
            log.debug("no path: goal %s unreachable from start %s", g, s)
            return None
        cells, cost = found
        return self.build(cells, cost, s, g, s_in, g_in)

    def build(self, cells: np.ndarray, cost: float, s: np.ndarray, g: np.ndarray,
              s_in: np.ndarray, g_in: np.ndarray) -> Path:
        """The smoothed path from a cell path (K, 2) [row, col] of octile length ``cost``
        [cells] between the free points ``s`` and ``g`` (snapped from ``s_in``, ``g_in``)."""
        grid = self.grid
        # exact end points joined to their cells' centres (a segment inside one cell is free);
        # between them the cells where the step direction changes and every third one: a
        # straight run of 8-connected steps is a free segment, and the shortcut checks fewer
        cells = cells[_turns(cells)]
        pts = np.vstack([s, grid.cell_to_world(cells[:, 0], cells[:, 1]), g])
        vertices = keep_clear(grid, shortcut(grid, pts), self.band)
        waypoints = resample(vertices, self.spacing)
        return Path(
            waypoints=waypoints,
            poses=poses_from_points(waypoints),
            vertices=vertices,
            length=path_length(vertices),
            grid_length=cost * grid.resolution,
            start=s,
            goal=g,
            start_snapped=not np.array_equal(s, s_in),
            goal_snapped=not np.array_equal(g, g_in),
        )


def plan_path(
    grid: OccupancyGrid,
    start: Any,
    goal: Any,
    spacing: float = DEFAULT_SPACING,
    snap_radius: float = DEFAULT_SNAP_RADIUS,
    band: float = DEFAULT_BAND,
) -> Path | None:
    """One query: :class:`GridPlanner` ``(grid, spacing, snap_radius, band).plan(start, goal)``."""
    return GridPlanner(grid, spacing, snap_radius, band).plan(start, goal)
