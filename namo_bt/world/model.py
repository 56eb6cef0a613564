"""The world file: static boxes (walls, shelves, furniture), named MO regions and start/goal
areas (``configs/worlds/<name>.yaml``).

Frames: REP-103 ``map`` frame, x east, y north, z up, metres, yaw CCW from x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from namo_bt.config import ConfigError, from_mapping, read_yaml, spec
from namo_bt.resources import config_path


@dataclass(frozen=True)
class Box:
    """A static box: centre (x, y) [m], size sx, sy, sz [m], yaw [rad]; it stands on the floor."""

    name: str
    x: float = spec(lo=-1e4, hi=1e4, unit="m")
    y: float = spec(lo=-1e4, hi=1e4, unit="m")
    sx: float = spec(lo=0.0, hi=1e4, lo_open=True, unit="m")
    sy: float = spec(lo=0.0, hi=1e4, lo_open=True, unit="m")
    sz: float = spec(1.0, lo=0.0, hi=100.0, lo_open=True, unit="m")
    yaw: float = spec(0.0, lo=-7.0, hi=7.0, unit="rad")
    kind: Literal["wall", "shelf", "furniture"] = "wall"

    def corners(self) -> np.ndarray:
        """The footprint's four corners (4, 2)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.sx / 2, self.sy / 2
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + [self.x, self.y]

    def contains(self, pts: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which points (N, 2) lie inside the footprint grown by ``margin`` (a rectangle)."""
        pts = np.asarray(pts, float).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = pts[:, 0] - self.x, pts[:, 1] - self.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(lx) <= self.sx / 2 + margin) & (np.abs(ly) <= self.sy / 2 + margin)

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Euclidean distance from points (N, 2) to the footprint (0 inside)."""
        pts = np.asarray(pts, float).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = pts[:, 0] - self.x, pts[:, 1] - self.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        ex = np.maximum(np.abs(lx) - self.sx / 2, 0.0)
        ey = np.maximum(np.abs(ly) - self.sy / 2, 0.0)
        return np.hypot(ex, ey)


@dataclass(frozen=True)
class Region:
    """A named MO region: the nominal MO centre (x, y) and yaw."""

    name: str
    x: float = spec(lo=-1e4, hi=1e4, unit="m")
    y: float = spec(lo=-1e4, hi=1e4, unit="m")
    yaw: float = spec(0.0, lo=-7.0, hi=7.0, unit="rad")


@dataclass(frozen=True)
class Area:
    """A named axis-aligned rectangle where a start or goal point may be drawn."""

    name: str
    x_min: float = spec(lo=-1e4, hi=1e4, unit="m")
    x_max: float = spec(lo=-1e4, hi=1e4, unit="m")
    y_min: float = spec(lo=-1e4, hi=1e4, unit="m")
    y_max: float = spec(lo=-1e4, hi=1e4, unit="m")

    def validate(self, file: str, prefix: str) -> None:
        if self.x_min > self.x_max:
            raise ConfigError(file, f"{prefix}.x_min", self.x_min, "must be <= x_max")
        if self.y_min > self.y_max:
            raise ConfigError(file, f"{prefix}.y_min", self.y_min, "must be <= y_max")


@dataclass(frozen=True)
class Bounds:
    """Map extent [m] in the map frame."""

    x_min: float = spec(lo=-1e4, hi=1e4, unit="m")
    x_max: float = spec(lo=-1e4, hi=1e4, unit="m")
    y_min: float = spec(lo=-1e4, hi=1e4, unit="m")
    y_max: float = spec(lo=-1e4, hi=1e4, unit="m")

    def validate(self, file: str, prefix: str) -> None:
        if self.x_min >= self.x_max:
            raise ConfigError(file, f"{prefix}.x_min", self.x_min, "must be < x_max")
        if self.y_min >= self.y_max:
            raise ConfigError(file, f"{prefix}.y_min", self.y_min, "must be < y_max")


@dataclass(frozen=True)
class World:
    """``configs/worlds/<name>.yaml``."""

    name: str
    bounds: Bounds
    boxes: list[Box]
    description: str = ""
    resolution: float = spec(0.05, lo=0.005, hi=1.0, unit="m/cell", doc="static map resolution")
    regions: list[Region] = spec([])
    areas: list[Area] = spec([])
    source: str = ""  # the file it came from (set by load_world)

    def validate(self, file: str, prefix: str) -> None:
        groups: tuple[tuple[str, list[Any]], ...] = (("boxes", self.boxes), ("regions", self.regions),
                                                     ("areas", self.areas))
        for kind, items in groups:
            seen: set[str] = set()
            for i, it in enumerate(items):
                if it.name in seen:
                    raise ConfigError(file, f"{kind}[{i}].name", it.name, "duplicate name")
                seen.add(it.name)
        if not self.boxes:
            raise ConfigError(file, "boxes", [], "a world needs at least one box")

    def region(self, name: str) -> Region:
        for r in self.regions:
            if r.name == name:
                return r
        raise KeyError(name)

    def area(self, name: str) -> Area:
        for a in self.areas:
            if a.name == name:
                return a
        raise KeyError(name)

    def clearance(self, pts: np.ndarray) -> np.ndarray:
        """Distance from points (N, 2) to the nearest static box (0 inside one)."""
        pts = np.asarray(pts, float).reshape(-1, 2)
        d = np.full(len(pts), np.inf)
        for b in self.boxes:
            d = np.minimum(d, b.distance(pts))
        return d


def _resolve(kind: str, name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or "/" in str(name_or_path):
        return p
    return config_path(kind, f"{name_or_path}.yaml")


def world_path(name: str) -> Path:
    return config_path("worlds", f"{name}.yaml")


def list_worlds() -> list[str]:
    return sorted(p.stem for p in config_path("worlds").glob("*.yaml"))


def load_world(name_or_path: str | Path) -> World:
    """A world by name (``room``) or file path; raises ConfigError naming file, field, value."""
    path = _resolve("worlds", name_or_path)
    if not path.exists():
        raise ConfigError(path, "", str(name_or_path), f"no such world; known: {list_worlds()}")
    w = from_mapping(World, read_yaml(path), path)
    return replace(w, source=str(path))
