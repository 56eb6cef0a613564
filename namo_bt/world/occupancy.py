"""The static occupancy map of a world, and its map_server files.

The map is a :class:`namo_bt.planning.grid.OccupancyGrid`, the one grid type (row 0 the south
edge, ``world_to_cell`` gives (rows, cols)); :mod:`namo_bt.planning.grid` (cv2) is imported
when a map is made or written, not with this module, which the robot process imports.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from namo_bt.world.model import World, load_world

if TYPE_CHECKING:
    from namo_bt.planning.grid import OccupancyGrid


def rasterise(world: World | str, resolution: float | None = None) -> OccupancyGrid:
    """The static occupancy map of a world: a cell is occupied when its centre lies in a box
    footprint. Covers ``world.bounds`` at ``resolution`` (default ``world.resolution``); the
    grid's origin is the bounds' south-west corner."""
    from namo_bt.planning.grid import OccupancyGrid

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
    return OccupancyGrid(occ.reshape(ny, nx), res, (b.x_min, b.y_min))


def write_world_map(world: World | str, stem: str | Path, image_format: Literal["pgm", "png"] = "pgm") -> tuple[Path, Path]:
    """Rasterise ``world`` and write ``<stem>.pgm`` (or .png) and ``<stem>.yaml`` in ROS
    map_server form (:func:`namo_bt.planning.grid.save_map`, cv2: the image's first row is the
    north edge); returns (image path, YAML path). :func:`namo_bt.planning.grid.load_map` reads
    them back."""
    from namo_bt.planning.grid import save_map

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    img_path = stem.with_suffix(f".{image_format}")
    yaml_path = save_map(rasterise(world), stem.with_suffix(".yaml"), image_name=img_path.name)
    return img_path, yaml_path
