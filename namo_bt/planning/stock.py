"""Stock-region search: where to put a removed MO (NAMOUnc paper section 4.3, design section 4).

Removing an MO means carrying it to a *stock region*: free space near the MO, reachable from
the MO's approach point, off the planned path (so the dropped MO does not block the way it was
removed from) and out of narrow passages (so it does not create a new blockage). With no such
place, removal is infeasible and the option costs ``inf``.

Search, on a square window of ``search_radius`` around the MO (all vectorised):

1. candidate drop points: cell centres within ``search_radius`` of the MO that are free on the
   planning grid (static map inflated by the robot radius, other known MOs drawn, this MO
   *not* drawn), so the carrying robot fits there and the MO clears the walls;
2. reachable: finite geodesic (octile, ``MCP_Geometric``) distance from the approach point;
3. off the path: Euclidean distance to the planned path polyline (distance transform of its
   rasterised cells) >= ``path_clearance`` (default MO radius + robot radius + 0.15 m);
4. out of narrow passages: the narrowest chord through the point (ray casting in 4 directions
   on the static, non-inflated map) >= ``min_width`` (default l_MO + 4 r, the width beyond
   which the paper's blockage model gives zero blockage probability for an MO there), and the
   clearance to the static map (Euclidean distance transform) >= ``wall_clearance`` (default
   MO radius + robot diameter), so that the dropped MO leaves a robot-wide gap on every side
   and cannot close a passage (a junction of narrow aisles has long chords but no such room).

Among the candidates the one with the smallest carry distance + distance back to the path is
chosen (ties by cell order, deterministic), unless the caller's ``accept`` turns it down (the
removal plan's: the robot must have a way on from its unload stand once the MO is down).

Units: metres [m], radians [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import cv2
import numpy as np
from skimage.graph import MCP_Geometric

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.collision import crossed_cells
from namo_bt.planning.paths import snap_to_free
from namo_bt.planning.widths import ray_distances

_CHORDS = np.array([0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4])


@dataclass(frozen=True)
class CarrySearch:
    """The geodesic search from the approach point over the stock window, kept so that the
    carry path to any point of the window is a traceback, not another search.

    Attributes:
        start: the (snapped) approach point the search is rooted at [m]
        window: the searched sub-grid; ``mcp`` and ``cum`` index its cells
        r_off, c_off: the window's offset in the full grid [cells]
    """

    start: np.ndarray
    window: OccupancyGrid
    mcp: Any
    cum: np.ndarray
    r_off: int
    c_off: int

    def cells_to(self, xy: Any) -> tuple[np.ndarray, float] | None:
        """Full-grid cells (K, 2) [row, col] from ``start`` to the window cell of ``xy`` and
        their length [cells], or None outside the window or where unreachable in it."""
        (r,), (c,) = self.window.world_to_cell(xy)
        if not self.window.in_bounds(r, c) or not math.isfinite(float(self.cum[r, c])):
            return None
        cells = np.asarray(self.mcp.traceback((int(r), int(c))), dtype=np.int64)
        return cells + np.array([self.r_off, self.c_off]), float(self.cum[r, c])


@dataclass(frozen=True)
class StockPose:
    """Where to unload an MO.

    Attributes:
        x, y: drop position of the MO's centre [m]
        theta: heading [rad] of the carry, from the approach point towards the drop point
        carry_distance: geodesic distance approach point -> drop point [m]
        path_distance: Euclidean distance from the drop point to the planned path [m]
        width: narrowest passage chord through the drop point [m]
        clearance: distance from the drop point to the static map [m]
        search: the carry search it was found with (None when made by hand)
    """

    x: float
    y: float
    theta: float
    carry_distance: float
    path_distance: float
    width: float
    clearance: float
    search: CarrySearch | None = field(default=None, compare=False, repr=False)

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


def narrowest_chord(static_grid: OccupancyGrid, points: Any, max_range: float) -> np.ndarray:
    """Narrowest of 4 chords (0, 45, 90, 135 deg) through each point (N, 2) [m]."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(p)
    if n == 0:
        return np.zeros(0)
    ang = np.concatenate([_CHORDS, _CHORDS + np.pi])  # 8 rays = 4 chords
    o = np.repeat(p, len(ang), axis=0)
    a = np.tile(ang, n)
    d = ray_distances(static_grid, o, a, max_range).reshape(n, 2, len(_CHORDS))
    return (d[:, 0, :] + d[:, 1, :]).min(axis=1)


def path_distance_field(window: OccupancyGrid, path_points: Any) -> np.ndarray:
    """Distance [m] from each window cell centre to the nearest cell the path crosses."""
    p = np.asarray(path_points, dtype=float).reshape(-1, 2)
    mask = np.ones(window.shape, dtype=np.uint8)
    if len(p) >= 2:
        _, rows, cols = crossed_cells(window, p[:-1], p[1:])
    else:
        rows, cols = window.world_to_cell(p)
    inside = window.in_bounds(rows, cols)
    if not inside.any():
        # the path stays outside the window: distance to the nearest waypoint
        centres = _centres(window)
        if len(p) == 0:
            return np.full(window.shape, np.inf)
        d = np.min(np.hypot(centres[:, None, 0] - p[None, :, 0], centres[:, None, 1] - p[None, :, 1]), axis=1)
        return d.reshape(window.shape)
    mask[rows[inside], cols[inside]] = 0
    dist = cv2.distanceTransform(mask, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist.astype(float) * window.resolution


def clearance_field(static_grid: OccupancyGrid, r0: int, c0: int, shape: tuple[int, int], pad: int) -> np.ndarray:
    """Distance [m] from the cells [r0, r0+shape[0]) x [c0, c0+shape[1]) of ``static_grid`` to
    its nearest occupied cell (the map edge counts as occupied), looking ``pad`` cells beyond:
    a distance over ``pad`` cells is reported as ``pad`` cells (nothing nearer was seen).

    Centre-to-centre distance minus half a cell (to the obstacle cell's near side, roughly).
    """
    padded = np.pad(static_grid.occupied, pad + 1, constant_values=True)
    big = padded[r0 + 1 : r0 + shape[0] + 2 * pad + 1, c0 + 1 : c0 + shape[1] + 2 * pad + 1]
    dist = cv2.distanceTransform((~big).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # the cap: with no occupied cell in sight OpenCV gives about 9.2e17 cells, and beyond pad
    # cells an obstacle outside the looked-at square may be nearer than the one seen
    out = np.minimum(dist[pad : pad + shape[0], pad : pad + shape[1]].astype(float), float(pad))
    return np.maximum(out - 0.5, 0.0) * static_grid.resolution


def _centres(window: OccupancyGrid) -> np.ndarray:
    rr, cc = np.mgrid[0 : window.shape[0], 0 : window.shape[1]]
    return window.cell_to_world(rr.ravel(), cc.ravel())


def find_stock_pose(
    grid: OccupancyGrid,
    static_grid: OccupancyGrid,
    mo_xy: Any,
    approach_xy: Any,
    path_points: Any,
    mo_radius: float,
    robot_radius: float,
    search_radius: float = 3.0,
    path_clearance: float | None = None,
    min_width: float | None = None,
    wall_clearance: float | None = None,
    snap_radius: float = 0.5,
    batch: int = 256,
    accept: Callable[[StockPose], bool] | None = None,
    max_rejected: int = 16,
    rejected_spacing: float = 0.25,
) -> StockPose | None:
    """Search a stock pose for the MO at ``mo_xy``; None when removal is infeasible.

    Args:
        grid: planning grid of the carrying robot (inflated static map + other MOs)
        static_grid: static map, not inflated (passage widths)
        mo_xy: MO centre (x, y) [m]
        approach_xy: where the robot stands to load it (x, y) [m]
        path_points: (N, 2) [m] the path the robot takes after the removal
        mo_radius, robot_radius: [m]
        search_radius: how far from the MO to look [m]
        path_clearance: minimum drop-point distance to the path [m]
        min_width: minimum narrowest chord through the drop point [m]
        wall_clearance: minimum distance from the drop point to the static map [m]
        snap_radius: how far an occupied approach point may be moved to a free cell [m]
        batch: candidates whose widths are computed at a time (best first)
        accept: a last test of a candidate that passed the others (the caller's: e.g. that the
            robot has a way on from where it stands to unload); the best accepted one wins
        max_rejected: how many candidates ``accept`` may turn down before the search gives up
        rejected_spacing: candidates this close [m] to one turned down are not asked (their
            neighbours fail alike, and each ``accept`` may be a path search)
    """
    mo = np.asarray(mo_xy, dtype=float).reshape(2)
    if path_clearance is None:
        path_clearance = mo_radius + robot_radius + 0.15
    if min_width is None:
        min_width = 2 * mo_radius + 4 * robot_radius
    if wall_clearance is None:
        wall_clearance = mo_radius + 2 * robot_radius
    if static_grid.shape != grid.shape or static_grid.origin != grid.origin:
        raise ValueError("grid and static_grid must have the same geometry")
    win, r_off, c_off = grid.window(mo, search_radius + 0.5)
    pad = int(math.ceil(wall_clearance / grid.resolution)) + 2
    clear = clearance_field(static_grid, r_off, c_off, win.shape, pad)
    start = snap_to_free(win, approach_xy, snap_radius)
    if start is None:
        return None
    (sr,), (sc,) = win.world_to_cell(start)
    costs = np.where(win.occupied, np.inf, 1.0)
    mcp = MCP_Geometric(costs, fully_connected=True)
    cum, _ = mcp.find_costs([(int(sr), int(sc))])
    carry = cum * win.resolution  # [m], inf where unreachable
    centres = _centres(win).reshape(win.shape + (2,))
    near = np.hypot(centres[..., 0] - mo[0], centres[..., 1] - mo[1]) <= search_radius
    to_path = path_distance_field(win, path_points)
    ok = near & np.isfinite(carry) & ~win.occupied & (to_path >= path_clearance) & (clear >= wall_clearance)
    rows, cols = np.nonzero(ok)
    # best first: the shortest carry that ends farthest off the path
    order = np.argsort(carry[rows, cols] + to_path[rows, cols], kind="stable")
    rows, cols = rows[order], cols[order]
    search = CarrySearch(start, win, mcp, cum, r_off, c_off)
    turned_down: list[tuple[float, float]] = []
    for j, width in _wide_enough(static_grid, centres[rows, cols], min_width, batch):
        x, y = (float(v) for v in centres[rows[j], cols[j]])
        if any(math.hypot(x - a, y - b) < rejected_spacing for a, b in turned_down):
            continue
        rk, ck = rows[j], cols[j]
        stock = StockPose(x, y, math.atan2(y - start[1], x - start[0]), float(carry[rk, ck]),
                          float(to_path[rk, ck]), width, float(clear[rk, ck]), search)
        if accept is None or accept(stock):
            return stock
        turned_down.append((x, y))
        if len(turned_down) >= max_rejected:
            return None
    return None


def _wide_enough(static_grid: OccupancyGrid, points: np.ndarray, min_width: float, batch: int):
    """Index and width [m] of each of ``points`` (N, 2), in order, whose narrowest chord is at
    least ``min_width``, checked ``batch`` at a time (a generator: the search stops at the first
    one it takes)."""
    for i in range(0, len(points), batch):
        width = narrowest_chord(static_grid, points[i : i + batch], max_range=min_width)
        for g in np.flatnonzero(width >= min_width - 1e-9):
            yield i + int(g), float(width[int(g)])
