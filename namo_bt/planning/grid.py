"""Occupancy grid for NAMOUnc planning: map_server I/O, exact disc inflation, MO belief regions.

The grid is the static map the executive gets as prior knowledge (design section 3), turned
into the planning map of design section 4: the static map inflated by the robot radius, plus
each known movable obstacle (MO) drawn as its belief region, the 95% ellipse of its position
estimate dilated by MO radius + robot radius (a Minkowski sum; paper section 4.1, 4.2).

Conventions (units [m]):

* ``occupied[row, col]`` is a bool array. **Row 0 is the bottom row** (lowest y): row index
  grows with y, column index grows with x, so ``occupied`` is indexed like the world.
  map_server images have row 0 at the *top*; :func:`load_map` and :func:`save_map` flip
  explicitly (``np.flipud``).
* ``origin`` is the world (x, y) [m] of the lower-left corner of cell (0, 0), as in the
  map_server YAML ``origin`` (its yaw must be 0 here).
* Cell (row, col) covers x in [ox + col*res, ox + (col+1)*res), y likewise with row; its
  centre is at ``ox + (col + 0.5) * res``.
* Unknown map cells are treated as occupied for planning.

Map files: :func:`load_map` / :func:`save_map` are the one implementation of map_server I/O
(``namo_bt.world`` rasterises a world into an :class:`OccupancyGrid` and writes the run
directory's ``map.pgm`` + ``map.yaml`` through them).

Only numpy and OpenCV; every operation is vectorised (no Python loop over cells).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import cv2
import numpy as np
import yaml

from namo_bt.config import ConfigError, read_yaml

OCCUPIED_VALUE, FREE_VALUE, UNKNOWN_VALUE = 0, 254, 205  # map_server trinary pixels (negate: 0)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid.

    Attributes:
        occupied: bool (rows, cols); row 0 is the lowest y (see module docstring)
        resolution: cell edge [m]
        origin: (x, y) [m] of the lower-left corner of cell (0, 0)
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        occ = np.ascontiguousarray(np.asarray(self.occupied, dtype=bool))
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupied must be a non-empty 2-D array, got shape {occ.shape}")
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "resolution", float(self.resolution))

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.occupied.shape  # 2-D, checked in __post_init__
        return rows, cols

    @property
    def width(self) -> float:
        """Extent along x [m]."""
        return self.shape[1] * self.resolution

    @property
    def height(self) -> float:
        """Extent along y [m]."""
        return self.shape[0] * self.resolution

    def world_to_cell(self, xy: Any) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 2) [m] -> (rows, cols) int arrays (may be out of bounds)."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        return self.cells_of(p[:, 0], p[:, 1])

    def cells_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates ``x``, ``y`` [m] (float arrays of one shape, any shape) -> (rows,
        cols) int arrays of that shape (may be out of bounds); for a fan of rays, without
        stacking them into points first."""
        cols = np.floor((x - self.origin[0]) / self.resolution).astype(np.int64)
        rows = np.floor((y - self.origin[1]) / self.resolution).astype(np.int64)
        return rows, cols

    def cell_to_world(self, rows: Any, cols: Any) -> np.ndarray:
        """Cell indices -> world (N, 2) [m] of the cell centres."""
        r = np.asarray(rows, dtype=float).reshape(-1)
        c = np.asarray(cols, dtype=float).reshape(-1)
        x = self.origin[0] + (c + 0.5) * self.resolution
        y = self.origin[1] + (r + 0.5) * self.resolution
        return np.stack([x, y], axis=1)

    def flat_index(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Row-major cell numbers of (rows, cols) in bounds: one 1-D index into ``occupied``
        (``ravel``, ``take``, ``np.put``) is far cheaper than two index arrays into the grid."""
        return rows * self.shape[1] + cols

    def in_bounds(self, rows: Any, cols: Any) -> np.ndarray:
        r = np.asarray(rows)
        c = np.asarray(cols)
        return (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])

    def is_occupied(self, xy: Any) -> np.ndarray:
        """Occupancy at world points (N, 2); points outside the map count as occupied."""
        rows, cols = self.world_to_cell(xy)
        inside = self.in_bounds(rows, cols)
        out = np.ones(rows.shape, dtype=bool)
        out[inside] = self.occupied[rows[inside], cols[inside]]
        return out

    def is_free(self, xy: Any) -> np.ndarray:
        return ~self.is_occupied(xy)

    @property
    def free_area(self) -> float:
        """Area of the free cells [m^2] (the paper's A in p(pt_i) = W_i K / A)."""
        return float((~self.occupied).sum()) * self.resolution**2

    def window(self, center: Any, half_size: float) -> tuple["OccupancyGrid", int, int]:
        """The sub-grid of cells within ``half_size`` [m] (square) of ``center`` (x, y).

        Returns (sub-grid, row offset, col offset): sub-grid cell (r, c) is cell
        (r + row offset, c + col offset) of this grid; the sub-grid keeps world coordinates.
        """
        (r,), (c,) = self.world_to_cell(center)
        k = int(math.ceil(half_size / self.resolution))
        r0, r1 = int(np.clip(r - k, 0, self.shape[0] - 1)), int(np.clip(r + k + 1, 1, self.shape[0]))
        c0, c1 = int(np.clip(c - k, 0, self.shape[1] - 1)), int(np.clip(c + k + 1, 1, self.shape[1]))
        origin = (self.origin[0] + c0 * self.resolution, self.origin[1] + r0 * self.resolution)
        return OccupancyGrid(self.occupied[r0:r1, c0:c1], self.resolution, origin), r0, c0

    # ------------------------------------------------------------------ derived grids
    def with_occupied(self, occupied: np.ndarray) -> "OccupancyGrid":
        """A grid with the same geometry and another occupancy array."""
        return OccupancyGrid(occupied, self.resolution, self.origin)

    def inflate(self, radius: float) -> "OccupancyGrid":
        """Grid inflated by ``radius`` [m]; see :func:`inflate`."""
        return inflate(self, radius)

    def with_regions(self, regions: Iterable[Any], margin: float | Sequence[float]) -> "OccupancyGrid":
        """Grid with belief regions drawn; see :func:`draw_regions`."""
        return draw_regions(self, regions, margin)


# ---------------------------------------------------------------------- inflation


def disc_kernel(radius_cells: float) -> np.ndarray:
    """uint8 disc kernel: cells whose centre is within ``radius_cells`` of the centre cell's.

    The kernel is (2k+1) square with k = ceil(radius_cells).
    """
    k = int(math.ceil(max(radius_cells, 0.0) - 1e-12))
    i, j = np.mgrid[-k : k + 1, -k : k + 1]
    return ((i * i + j * j) <= radius_cells * radius_cells + 1e-9).astype(np.uint8)


def inflate(grid: OccupancyGrid, radius: float) -> OccupancyGrid:
    """Inflate obstacles by an exact disc of ``radius`` [m].

    A cell becomes occupied iff its centre is within ``radius`` of the centre of an occupied
    cell (cell-centre distance, exact): ``cv2.dilate`` with :func:`disc_kernel`. Cells outside
    the map are not obstacles here (maps are expected to have walls).
    """
    if radius < 0 or not math.isfinite(radius):
        raise ValueError(f"radius must be finite and >= 0, got {radius}")
    kernel = disc_kernel(radius / grid.resolution)
    if kernel.shape == (1, 1):
        return grid.with_occupied(grid.occupied.copy())
    src = grid.occupied.astype(np.uint8)
    out = cv2.dilate(src, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return grid.with_occupied(out.astype(bool))


# ---------------------------------------------------------------------- belief regions


def region_bbox(region: Any, margin: float) -> tuple[float, float, float, float] | None:
    """World bounding box (xmin, ymin, xmax, ymax) [m] of an ellipse dilated by ``margin``.

    Uses ``.center``, ``.semi_axes`` (a, b) and ``.angle`` [rad]; returns None when the object
    lacks them (then the whole grid is evaluated).
    """
    try:
        cx, cy = (float(v) for v in np.asarray(region.center, dtype=float).reshape(2))
        a, b = (float(v) for v in np.asarray(region.semi_axes, dtype=float).reshape(2))
        th = float(region.angle)
    except (AttributeError, TypeError, ValueError):
        return None
    c, s = math.cos(th), math.sin(th)
    ex = math.sqrt((a * c) ** 2 + (b * s) ** 2) + margin
    ey = math.sqrt((a * s) ** 2 + (b * c) ** 2) + margin
    return cx - ex, cy - ey, cx + ex, cy + ey


def region_mask(grid: OccupancyGrid, region: Any, margin: float) -> tuple[slice, slice, np.ndarray]:
    """Cells of ``grid`` whose centre lies in ``region`` dilated by ``margin`` [m].

    ``region`` is anything with ``.contains(points (N, 2), margin) -> bool (N,)`` (the design's
    ``Ellipse``, an exact Minkowski dilation). Only the cells of the region's bounding box are
    evaluated. Returns (row slice, col slice, bool mask of that window).
    """
    bbox = region_bbox(region, margin)
    rows_n, cols_n = grid.shape
    if bbox is None:
        r0, r1, c0, c1 = 0, rows_n, 0, cols_n
    else:
        res = grid.resolution
        xmin, ymin, xmax, ymax = bbox
        c0 = max(int(math.floor((xmin - grid.origin[0]) / res)) - 1, 0)
        c1 = min(int(math.floor((xmax - grid.origin[0]) / res)) + 2, cols_n)
        r0 = max(int(math.floor((ymin - grid.origin[1]) / res)) - 1, 0)
        r1 = min(int(math.floor((ymax - grid.origin[1]) / res)) + 2, rows_n)
    if r1 <= r0 or c1 <= c0:
        return slice(0, 0), slice(0, 0), np.zeros((0, 0), dtype=bool)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    pts = grid.cell_to_world(rr.ravel(), cc.ravel())
    inside = np.asarray(region.contains(pts, margin), dtype=bool).reshape(rr.shape)
    return slice(r0, r1), slice(c0, c1), inside


Box = tuple[slice, slice]  # (row slice, column slice) of a grid window


def with_added(parent: OccupancyGrid, occupied: np.ndarray, boxes: Iterable[Box]) -> OccupancyGrid:
    """A grid of ``parent``'s geometry whose occupied cells are ``parent``'s plus some inside
    ``boxes`` only, and which says so (``grown_from``: the parent and the boxes), so that a field
    derived from the parent's can be updated in the boxes instead of computed again over the
    map (:func:`namo_bt.planning.clearance.clearance_field`)."""
    grid = parent.with_occupied(occupied)
    object.__setattr__(grid, "grown_from", (parent, tuple(boxes)))
    return grid


def occupied_box(mask: np.ndarray) -> Box | None:
    """The smallest window holding every True cell of ``mask``, or None when there is none."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def draw_regions(
    grid: OccupancyGrid, regions: Iterable[Any], margin: float | Sequence[float] | np.ndarray
) -> OccupancyGrid:
    """A copy of ``grid`` with each region (dilated by its margin [m]) marked occupied.

    For the planning map of design section 4 pass the robot-inflated static grid, the MOs'
    95% belief ellipses and ``margin = mo_radius + robot_radius`` (scalar, or one per region).
    """
    regions = list(regions)
    margins = np.broadcast_to(np.asarray(margin, dtype=float), (len(regions),))
    occ = grid.occupied.copy()
    boxes = []
    for region, m in zip(regions, margins, strict=True):
        rs, cs, inside = region_mask(grid, region, float(m))
        occ[rs, cs] |= inside
        boxes.append((rs, cs))
    return with_added(grid, occ, boxes)


def planning_grid(
    static: OccupancyGrid,
    robot_radius: float,
    regions: Iterable[Any] = (),
    mo_radius: float | Sequence[float] = 0.0,
    inflated: OccupancyGrid | None = None,
) -> OccupancyGrid:
    """The planning map of design section 4: ``static`` inflated by ``robot_radius`` [m] plus each
    known MO's belief region dilated by ``mo_radius + robot_radius`` [m] (per region or scalar).

    Pass ``inflated`` (``static.inflate(robot_radius)``, computed once) to skip the inflation.
    """
    base = inflated if inflated is not None else inflate(static, robot_radius)
    regions = list(regions)
    if not regions:
        return base
    margins = np.broadcast_to(np.asarray(mo_radius, dtype=float), (len(regions),)) + robot_radius
    return draw_regions(base, regions, margins)


# ---------------------------------------------------------------------- map_server I/O

_MAP_KEYS = {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"}


def _field(data: dict, path: Path, key: str, kind: type, default: Any = None) -> Any:
    if key not in data:
        if default is None:
            raise ConfigError(path, key, None, "missing required key")
        return default
    value = data[key]
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(path, key, value, "expected a finite number")
        return float(value)
    if kind is str:
        if not isinstance(value, str) or not value:
            raise ConfigError(path, key, value, "expected a non-empty string")
        return value
    raise TypeError(kind)


def load_map(yaml_path: str | Path) -> OccupancyGrid:
    """Load a ROS map_server map (YAML + PGM/PNG image) as an :class:`OccupancyGrid`.

    Follows map_server's ``trinary`` interpretation: with p = (255 - v) / 255 (or v / 255 when
    ``negate: 1``), p > occupied_thresh is occupied, p < free_thresh is free, the rest unknown;
    unknown is treated as occupied. Colour images are averaged over their channels (alpha
    ignored). The image's top row becomes the grid's last row (the explicit flip).

    Raises:
        ConfigError(file, field, value): unreadable YAML or image, missing or bad field,
        thresholds out of [0, 1] or not free < occupied, non-zero origin yaw.
    """
    path = Path(yaml_path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(path, "", data, "expected a map_server mapping")
    for key in data:
        if key not in _MAP_KEYS:
            raise ConfigError(path, str(key), data[key], f"unknown key; known: {sorted(_MAP_KEYS)}")
    image = _field(data, path, "image", str)
    res = _field(data, path, "resolution", float)
    if res <= 0:
        raise ConfigError(path, "resolution", res, "must be > 0 m")
    origin = data.get("origin")
    if origin is None:
        raise ConfigError(path, "origin", None, "missing required key")
    if (
        not isinstance(origin, list)
        or len(origin) not in (2, 3)
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in origin)
    ):
        raise ConfigError(path, "origin", origin, "expected [x, y, yaw] numbers")
    if len(origin) == 3 and abs(origin[2]) > 1e-9:
        raise ConfigError(path, "origin", origin, "rotated maps (yaw != 0) are not supported")
    negate = data.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise ConfigError(path, "negate", negate, "must be 0 or 1")
    occ_t = _field(data, path, "occupied_thresh", float, 0.65)
    free_t = _field(data, path, "free_thresh", float, 0.196)
    for key, v in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        if not 0.0 <= v <= 1.0:
            raise ConfigError(path, key, v, "must be in [0, 1]")
    if free_t >= occ_t:
        raise ConfigError(path, "free_thresh", free_t, "must be < occupied_thresh")
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise ConfigError(path, "mode", mode, "must be trinary, scale or raw")

    img_path = Path(image)
    if not img_path.is_absolute():
        img_path = path.parent / img_path
    img = cv2.imread(str(img_path), cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise ConfigError(path, "image", image, f"cannot read image {img_path}")
    if img.dtype != np.uint8:
        raise ConfigError(path, "image", image, f"expected an 8-bit image, got {img.dtype}")
    if img.ndim == 3:
        img = img[:, :, :3].mean(axis=2)  # map_server averages the colour channels
    v = img.astype(float)
    if mode == "raw":
        # raw: the value is the occupancy in percent (0..100), anything else unknown
        occupied = ~((v >= 0) & (v <= 100) & (v < free_t * 100))
    else:
        p = v / 255.0 if negate else (255.0 - v) / 255.0
        free = p < free_t
        occupied = ~free  # occupied and unknown both block planning
    return OccupancyGrid(np.flipud(occupied), res, (float(origin[0]), float(origin[1])))


def save_map(
    grid: OccupancyGrid,
    yaml_path: str | Path,
    image_name: str | None = None,
    unknown: np.ndarray | None = None,
) -> Path:
    """Write ``grid`` as a ROS map_server map: the trinary image (0 occupied, 254 free, 205
    unknown) with ``cv2.imwrite`` (PGM, or PNG when ``image_name`` ends in ``.png``) beside
    the YAML (``image, mode: trinary, resolution, origin, negate: 0, occupied_thresh: 0.65,
    free_thresh: 0.196``).

    The grid's last row becomes the image's top row. Returns the YAML path.

    Raises:
        OSError: the image cannot be written.
    """
    path = Path(yaml_path)
    image_name = image_name or path.with_suffix(".pgm").name
    img = np.where(grid.occupied, OCCUPIED_VALUE, FREE_VALUE).astype(np.uint8)
    if unknown is not None:
        img[np.asarray(unknown, dtype=bool)] = UNKNOWN_VALUE
    img = np.flipud(img)
    if not cv2.imwrite(str(path.parent / image_name), img):
        raise OSError(f"cannot write {path.parent / image_name}")
    meta = {
        "image": image_name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    path.write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")
    return path

