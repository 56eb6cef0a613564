"""Explored map: cells that have been inside the camera's view (NAMOUnc paper section 4.4).

Blockage uncertainty only concerns waypoints in *unexplored* cells, where an unseen MO may
stand. A cell is explored once it has been within the camera's horizontal field of view and
range (``configs/robot.yaml`` camera section) with a clear line of sight on the static map:
walls and shelves occlude what is behind them (the first occupied cell on a ray is itself
seen). Known MOs may be passed as extra occluders.

Update from a pose: ``n_rays`` rays fan across the field of view (by default dense enough that
neighbouring rays are half a cell apart at maximum range), each marched at half a cell; the
samples before the first occupied one (and that one) mark their cells explored. All rays at
once, no loop over cells.

Units: metres [m], radians [rad].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from namo_bt.planning.grid import OccupancyGrid


class ExploredMap:
    """Cells of ``grid`` seen by a forward camera.

    Args:
        grid: the static occupancy grid (not inflated); its occupied cells occlude
        horizontal_fov: full horizontal field of view [rad]
        range_max: maximum viewing range [m]
        n_rays: rays per update (None: half a cell apart at ``range_max``)
    """

    def __init__(self, grid: OccupancyGrid, horizontal_fov: float, range_max: float, n_rays: int | None = None):
        if not 0 < horizontal_fov <= 2 * math.pi:
            raise ValueError(f"horizontal_fov must be in (0, 2 pi], got {horizontal_fov}")
        if not range_max > 0:
            raise ValueError(f"range_max must be > 0, got {range_max}")
        self.grid = grid
        self.horizontal_fov = float(horizontal_fov)
        self.range_max = float(range_max)
        if n_rays is None:
            n_rays = int(math.ceil(horizontal_fov * range_max / (0.5 * grid.resolution))) + 1
        self.n_rays = max(int(n_rays), 2)
        self.explored = np.zeros(grid.shape, dtype=bool)
        step = 0.5 * grid.resolution
        self._s = np.arange(0.0, self.range_max + 1e-12, step)

    @classmethod
    def from_config(cls, grid: OccupancyGrid, robot_config: Any = None) -> "ExploredMap":
        """Field of view and range from ``robot_config.camera`` (default: configs/robot.yaml)."""
        if robot_config is None:
            from namo_bt.config import load_robot_config

            robot_config = load_robot_config()
        cam = robot_config.camera
        return cls(grid, cam.horizontal_fov, cam.range_max)

    def visible_cells(self, pose: Any, occluders: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the cells seen from ``pose`` (x, y, theta) [m, m, rad].

        ``occluders``: optional extra bool array of the grid's shape (e.g. known MOs).
        """
        rows, cols, _flat, seen = self._samples(pose, occluders)
        return rows[seen], cols[seen]

    def _samples(self, pose: Any, occluders: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """The view's samples (rays x steps): their rows, cols, flat cell indices (0 outside
        the grid) and whether each is seen."""
        x, y, th = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
        grid = self.grid
        half = 0.5 * self.horizontal_fov
        ang = th + np.linspace(-half, half, self.n_rays)
        s = self._s
        px = x + np.cos(ang)[:, None] * s[None, :]
        py = y + np.sin(ang)[:, None] * s[None, :]
        rows, cols = grid.cells_of(px, py)
        inside = grid.in_bounds(rows, cols)
        flat = grid.flat_index(rows, cols)
        flat[~inside] = 0  # outside cells read cell 0, then count as blocked
        block = grid.occupied.ravel().take(flat)
        if occluders is not None:
            block |= np.asarray(occluders, dtype=bool).ravel().take(flat)
        block |= ~inside
        # a sample is seen when no earlier sample on its ray was blocked (the blocker is seen)
        before = np.zeros_like(block)
        before[:, 1:] = np.logical_or.accumulate(block, axis=1)[:, :-1]
        seen = ~before & inside
        return rows, cols, flat, seen

    def update(self, pose: Any, occluders: np.ndarray | None = None) -> None:
        """Mark the cells in view from ``pose`` explored."""
        _rows, _cols, flat, seen = self._samples(pose, occluders)
        np.put(self.explored, flat[seen], True)

    def is_explored(self, points: Any) -> np.ndarray:
        """bool (N,): world points (N, 2) [m] in explored cells (outside the map: False)."""
        rows, cols = self.grid.world_to_cell(points)
        inside = self.grid.in_bounds(rows, cols)
        out = np.zeros(rows.shape, dtype=bool)
        out[inside] = self.explored[rows[inside], cols[inside]]
        return out

    def explored_fraction(self) -> float:
        """Fraction of the grid's free cells that are explored."""
        free = ~self.grid.occupied
        n = int(free.sum())
        return float((self.explored & free).sum() / n) if n else 0.0

    def reset(self) -> None:
        self.explored[:] = False
