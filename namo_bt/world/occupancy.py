"""The static occupancy map generated from a world file, and its map_server files.

The files are read and written by :mod:`namo_bt.planning.grid` (cv2), imported when needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from namo_bt.world.model import World, load_world


@dataclass
class OccupancyMap:
    """Static occupancy grid. ``grid[iy, ix]`` is True when occupied; row 0 is the SOUTH edge
    (y = origin[1]), column 0 the west edge: cell (ix, iy) covers
    ``[ox + ix*res, ox + (ix+1)*res) x [oy + iy*res, oy + (iy+1)*res)``.

    On disk (``write``) the image is flipped so that its first row is the north edge, as
    ROS map_server expects."""

    grid: np.ndarray
    resolution: float
    origin: tuple[float, float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    def world_to_cell(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        ix = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(int)
        iy = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(int)
        return ix, iy

    def cell_to_world(self, ix: Any, iy: Any) -> tuple[np.ndarray, np.ndarray]:
        """Centre of cell (ix, iy)."""
        return (self.origin[0] + (np.asarray(ix) + 0.5) * self.resolution,
                self.origin[1] + (np.asarray(iy) + 0.5) * self.resolution)

    def occupied(self, x: Any, y: Any) -> np.ndarray:
        """Occupancy at map points; outside the map counts as occupied."""
        ix, iy = self.world_to_cell(x, y)
        h, w = self.grid.shape
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        out = np.ones(np.shape(ix), bool)
        out[inside] = self.grid[iy[inside], ix[inside]]
        return out

    def ray_march(self, x: float, y: float, angle: float, range_max: float,
                  step: float | None = None) -> float:
        """Distance along a ray to the first occupied cell (``inf`` if none within range_max)."""
        step = step or self.resolution / 4
        d = np.arange(0.0, range_max + step, step)
        hit = self.occupied(x + d * math.cos(angle), y + d * math.sin(angle))
        idx = np.flatnonzero(hit)
        return float(d[idx[0]]) if len(idx) else math.inf

    def write(self, stem: str | Path, image_format: Literal["pgm", "png"] = "pgm") -> tuple[Path, Path]:
        """Write ``<stem>.pgm`` (or .png) and ``<stem>.yaml`` in ROS map_server form
        (:func:`namo_bt.planning.grid.save_map`, cv2); returns (image path, YAML path)."""
        from namo_bt.planning.grid import grid_from_map, save_map

        stem = Path(stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        img_path = stem.with_suffix(f".{image_format}")
        yaml_path = save_map(grid_from_map(self), stem.with_suffix(".yaml"), image_name=img_path.name)
        return img_path, yaml_path


def read_map(yaml_path: str | Path) -> OccupancyMap:
    """Read a map_server YAML + image (:func:`namo_bt.planning.grid.load_map`, cv2; unknown
    cells count as occupied) as an :class:`OccupancyMap`.

    Raises:
        ConfigError(file, field, value): a bad YAML or an unreadable image.
    """
    from namo_bt.planning.grid import load_map

    g = load_map(yaml_path)
    return OccupancyMap(g.occupied.copy(), float(g.resolution), (float(g.origin[0]), float(g.origin[1]), 0.0))


def rasterise(world: World | str, resolution: float | None = None) -> OccupancyMap:
    """The static occupancy map of a world: a cell is occupied when its centre lies in a box
    footprint. Covers ``world.bounds`` at ``resolution`` (default ``world.resolution``)."""
    w = load_world(world) if isinstance(world, (str, Path)) else world
    res = float(resolution or w.resolution)
    b = w.bounds
    nx = int(math.ceil((b.x_max - b.x_min) / res - 1e-9))
    ny = int(math.ceil((b.y_max - b.y_min) / res - 1e-9))
    xs = b.x_min + (np.arange(nx) + 0.5) * res
    ys = b.y_min + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    occ = np.zeros(len(pts), bool)
    for box in w.boxes:
        occ |= box.contains(pts)
    return OccupancyMap(occ.reshape(ny, nx), res, (b.x_min, b.y_min, 0.0))


def write_world_map(world: World | str, stem: str | Path, image_format: Literal["pgm", "png"] = "pgm") -> tuple[Path, Path]:
    """Rasterise ``world`` and write ``<stem>.pgm`` + ``<stem>.yaml``."""
    return rasterise(world).write(stem, image_format)
