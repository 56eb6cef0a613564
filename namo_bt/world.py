"""World and scenario files, the per-seed mission draw, and the static occupancy map.

``configs/worlds/<name>.yaml`` describes the static world (walls, shelves, furniture as boxes,
the named MO regions and start/goal areas); ``configs/scenarios/<name>.yaml`` puts MOs in it
with their hidden success rates and gives the executive's prior and time limit. The robot
process builds PyBullet from the same :class:`World` that :func:`rasterise` turns into the
prior map, so the two cannot disagree.

Frames: REP-103 ``map`` frame, x east, y north, z up, metres, yaw CCW from x.

numpy, PyYAML and the standard library only (the robot process imports this module); the map
files are read and written by :mod:`namo_bt.planning.grid` (cv2), imported when needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from namo_bt.config import ConfigError, from_mapping, read_yaml, spec
from namo_bt.resources import config_path

# ------------------------------------------------------------------------- world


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


# ---------------------------------------------------------------------- scenario


@dataclass(frozen=True)
class MoSpec:
    """One movable obstacle: a cube with an ArUco marker (DICT_4X4_50) on every face."""

    region: str
    marker_id: int = spec(lo=0, hi=49)
    size: float = spec(0.45, lo=0.1, hi=1.5, unit="m", doc="cube edge")
    success_rate: float = spec(0.7, lo=0.0, hi=1.0, doc="TRUE load success rate (hidden)")
    jitter_xy: float = spec(0.05, lo=0.0, hi=2.0, unit="m", doc="uniform +- on x and y")
    jitter_yaw: float = spec(0.15, lo=0.0, hi=3.2, unit="rad", doc="uniform +- on yaw")
    mass: float = spec(40.0, lo=0.1, hi=1000.0, unit="kg")


@dataclass(frozen=True)
class StartSpec:
    area: str
    theta_min: float = spec(-math.pi, lo=-7.0, hi=7.0, unit="rad")
    theta_max: float = spec(math.pi, lo=-7.0, hi=7.0, unit="rad")
    clearance: float = spec(0.45, lo=0.0, hi=5.0, unit="m", doc="to boxes and MO footprints")

    def validate(self, file: str, prefix: str) -> None:
        if self.theta_min > self.theta_max:
            raise ConfigError(file, f"{prefix}.theta_min", self.theta_min, "must be <= theta_max")


@dataclass(frozen=True)
class GoalSpec:
    area: str
    clearance: float = spec(0.35, lo=0.0, hi=5.0, unit="m")
    tolerance: float = spec(0.3, lo=0.01, hi=5.0, unit="m", doc="goal reached within this distance")


@dataclass(frozen=True)
class BetaPrior:
    alpha: float = spec(7.0, lo=0.0, hi=1e6, lo_open=True)
    beta: float = spec(3.0, lo=0.0, hi=1e6, lo_open=True)


@dataclass(frozen=True)
class Scenario:
    """``configs/scenarios/<name>.yaml`` (after ``extends`` / ``all_mos`` are applied)."""

    name: str
    world: str
    start: StartSpec
    goal: GoalSpec
    mos: list[MoSpec]
    description: str = ""
    prior: BetaPrior = field(default_factory=BetaPrior)
    time_limit: float = spec(300.0, lo=1.0, hi=1e5, unit="s")
    source: str = ""

    def validate(self, file: str, prefix: str) -> None:
        seen: set[int] = set()
        for i, m in enumerate(self.mos):
            if m.marker_id in seen:
                raise ConfigError(file, f"mos[{i}].marker_id", m.marker_id, "duplicate marker id")
            seen.add(m.marker_id)


@dataclass(frozen=True)
class MoTruth:
    """Ground truth of one MO for one seed (evaluation and the robot process only)."""

    marker_id: int
    region: str
    x: float
    y: float
    yaw: float
    size: float
    success_rate: float
    mass: float


@dataclass(frozen=True)
class Mission:
    """What a (scenario, seed) pair means: start pose, goal, and the true MO placement."""

    scenario: str
    seed: int
    world: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    goal_tolerance: float
    time_limit: float
    prior: tuple[float, float]
    mos: tuple[MoTruth, ...]

    def to_dict(self) -> dict:
        return {
            "scenario": self.scenario, "seed": self.seed, "world": self.world,
            "start": {"x": self.start[0], "y": self.start[1], "theta": self.start[2]},
            "goal": {"x": self.goal[0], "y": self.goal[1], "tolerance": self.goal_tolerance},
            "time_limit": self.time_limit,
            "prior": {"alpha": self.prior[0], "beta": self.prior[1]},
        }


# ------------------------------------------------------------------------ loading


def _resolve(kind: str, name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or "/" in str(name_or_path):
        return p
    return config_path(kind, f"{name_or_path}.yaml")


def world_path(name: str) -> Path:
    return config_path("worlds", f"{name}.yaml")


def scenario_path(name: str) -> Path:
    return config_path("scenarios", f"{name}.yaml")


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in config_path("scenarios").glob("*.yaml"))


def list_worlds() -> list[str]:
    return sorted(p.stem for p in config_path("worlds").glob("*.yaml"))


def load_world(name_or_path: str | Path) -> World:
    """A world by name (``room``) or file path; raises ConfigError naming file, field, value."""
    path = _resolve("worlds", name_or_path)
    if not path.exists():
        raise ConfigError(path, "", str(name_or_path), f"no such world; known: {list_worlds()}")
    w = from_mapping(World, read_yaml(path), path)
    return replace(w, source=str(path))


def _merge(base: Any, over: Any) -> Any:
    if isinstance(base, dict) and isinstance(over, dict):
        out = dict(base)
        for k, v in over.items():
            out[k] = _merge(base[k], v) if k in base else v
        return out
    return over


def _raw_scenario(path: Path, depth: int = 0) -> dict:
    if not path.exists():
        raise ConfigError(path, "", str(path), f"no such scenario; known: {list_scenarios()}")
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(path, "", data, "expected a mapping for Scenario")
    data = dict(data)
    parent = data.pop("extends", None)
    if parent is not None:
        if not isinstance(parent, str):
            raise ConfigError(path, "extends", parent, "expected a scenario name or path")
        if depth > 8:
            raise ConfigError(path, "extends", parent, "extends chain too deep (cycle?)")
        if not parent.strip():
            raise ConfigError(path, "extends", parent, "expected a scenario name or path")
        ppath = _resolve("scenarios", parent)
        if not ppath.is_absolute() and not ppath.exists():
            ppath = path.parent / ppath
        if not ppath.is_file():
            raise ConfigError(path, "extends", parent, f"no such scenario; known: {list_scenarios()}")
        base = _raw_scenario(ppath, depth + 1)
        data = _merge(base, data)
    return data


def load_scenario(name_or_path: str | Path, check_world: bool = True) -> Scenario:
    """A scenario by name (``warehouse-ABC``) or path.

    Supports ``extends: <parent>`` (keys deep-merged over the parent's; lists replaced) and
    ``all_mos: {field: value}`` (applied to every MO, e.g. ``success_rate``). With
    ``check_world`` the world is loaded and every region / area name is checked.
    """
    path = _resolve("scenarios", name_or_path)
    data = _raw_scenario(path)
    all_mos = data.pop("all_mos", None)
    if all_mos is not None:
        if not isinstance(all_mos, dict):
            raise ConfigError(path, "all_mos", all_mos, "expected a mapping of MO fields")
        mos = data.get("mos")
        if isinstance(mos, list):
            data["mos"] = [_merge(m, all_mos) if isinstance(m, dict) else m for m in mos]
    sc = replace(from_mapping(Scenario, data, path), source=str(path))
    wp = Path(sc.world)
    if (wp.suffix in (".yaml", ".yml") or "/" in sc.world) and not wp.is_absolute() and not wp.exists():
        if (path.parent / wp).exists():  # a world file next to the scenario file
            sc = replace(sc, world=str(path.parent / wp))
    if check_world:
        try:
            world = load_world(sc.world)
        except ConfigError as exc:
            if exc.field == "":
                raise ConfigError(path, "world", sc.world, exc.problem) from None
            raise
        _check_names(sc, world, path)
    return sc


def _check_names(sc: Scenario, world: World, path: Path) -> None:
    regions = {r.name for r in world.regions}
    areas = {a.name for a in world.areas}
    for i, m in enumerate(sc.mos):
        if m.region not in regions:
            raise ConfigError(path, f"mos[{i}].region", m.region,
                              f"no such region in world {world.name}; known: {sorted(regions)}")
    if sc.start.area not in areas:
        raise ConfigError(path, "start.area", sc.start.area, f"no such area; known: {sorted(areas)}")
    if sc.goal.area not in areas:
        raise ConfigError(path, "goal.area", sc.goal.area, f"no such area; known: {sorted(areas)}")


# --------------------------------------------------------------------- mission draw

_MAX_DRAWS = 2000


def _draw_point(rng: np.random.Generator, area: Area, ok, what: str, sc: Scenario) -> tuple[float, float]:
    for _ in range(_MAX_DRAWS):
        x = float(rng.uniform(area.x_min, area.x_max))
        y = float(rng.uniform(area.y_min, area.y_max))
        if ok(x, y):
            return x, y
    raise ConfigError(sc.source or sc.name, f"{what}.area", area.name,
                      f"no free point found in {_MAX_DRAWS} draws (clearance too large?)")


def draw_mission(scenario: Scenario | str, seed: int, world: World | None = None) -> Mission:
    """Deterministic mission for ``(scenario, seed)``: the same on the executive and the robot.

    Independent RNG streams (numpy ``default_rng([seed, stream])``): stream 1 MO jitter,
    stream 2 start, stream 3 goal. The start keeps ``start.clearance`` from boxes and MO
    footprints, the goal ``goal.clearance``. ``mos`` is ground truth: an executive must not
    use it except in the oracle baseline.
    """
    sc = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    w = world or load_world(sc.world)
    seed = int(seed)
    if seed < 0:
        raise ValueError("seed must be >= 0")
    rng_mo = np.random.default_rng([seed, 1])
    mos = []
    for m in sc.mos:
        r = w.region(m.region)
        dx, dy = rng_mo.uniform(-m.jitter_xy, m.jitter_xy, 2) if m.jitter_xy > 0 else (0.0, 0.0)
        dyaw = rng_mo.uniform(-m.jitter_yaw, m.jitter_yaw) if m.jitter_yaw > 0 else 0.0
        mos.append(MoTruth(m.marker_id, m.region, float(r.x + dx), float(r.y + dy),
                           float(r.yaw + dyaw), m.size, m.success_rate, m.mass))
    mo_boxes = [Box(f"mo{m.marker_id}", m.x, m.y, m.size, m.size, m.size, m.yaw) for m in mos]

    def free(x: float, y: float, clearance: float) -> bool:
        p = np.array([[x, y]])
        if w.clearance(p)[0] < clearance:
            return False
        return all(b.distance(p)[0] >= clearance for b in mo_boxes)

    rng_s = np.random.default_rng([seed, 2])
    sx, sy = _draw_point(rng_s, w.area(sc.start.area), lambda x, y: free(x, y, sc.start.clearance),
                         "start", sc)
    th = float(rng_s.uniform(sc.start.theta_min, sc.start.theta_max))
    th = math.atan2(math.sin(th), math.cos(th))
    rng_g = np.random.default_rng([seed, 3])
    gx, gy = _draw_point(rng_g, w.area(sc.goal.area), lambda x, y: free(x, y, sc.goal.clearance),
                         "goal", sc)
    return Mission(sc.name, seed, w.name, (sx, sy, th), (gx, gy), sc.goal.tolerance,
                   sc.time_limit, (sc.prior.alpha, sc.prior.beta), tuple(mos))


# -------------------------------------------------------------------- occupancy map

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


def main(argv: list[str] | None = None) -> int:
    """``python -m namo_bt.world WORLD OUT_STEM [--png]``: write the world's map_server files;
    ``python -m namo_bt.world --mission SCENARIO SEED``: print the mission as JSON."""
    import argparse
    import json
    import sys

    ap = argparse.ArgumentParser(prog="python -m namo_bt.world")
    ap.add_argument("args", nargs="+", help="WORLD OUT_STEM, or with --mission: SCENARIO SEED")
    ap.add_argument("--png", action="store_true", help="write a PNG image instead of PGM")
    ap.add_argument("--mission", action="store_true")
    a = ap.parse_args(argv)
    if len(a.args) != 2:
        ap.error("expected two arguments")
    try:
        if a.mission:
            print(json.dumps(draw_mission(a.args[0], int(a.args[1])).to_dict(), indent=2))
        else:
            img, meta = write_world_map(a.args[0], a.args[1], "png" if a.png else "pgm")
            print(f"{img}\n{meta}")
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
