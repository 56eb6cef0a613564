"""Scenario files (``configs/scenarios/<name>.yaml``: MOs in a world with their hidden success
rates, the executive's prior, the time limit) and the per-seed mission draw.

Frames: REP-103 ``map`` frame, x east, y north, z up, metres, yaw CCW from x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from namo_bt.config import ConfigError, PriorConfig, from_mapping, read_yaml, spec
from namo_bt.geometry import wrap_angle
from namo_bt.resources import config_path
from namo_bt.world.model import Area, Box, World, _resolve, load_world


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


#: a scenario's prior Beta counts: the same schema as ``estimators.yaml``'s ``prior``
BetaPrior = PriorConfig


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


def scenario_path(name: str) -> Path:
    return config_path("scenarios", f"{name}.yaml")


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in config_path("scenarios").glob("*.yaml"))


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
        if not ppath.exists():  # not a regular file: the bounded reader says what it is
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
    use it except in the informed reference.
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
    th = wrap_angle(th)
    rng_g = np.random.default_rng([seed, 3])
    gx, gy = _draw_point(rng_g, w.area(sc.goal.area), lambda x, y: free(x, y, sc.goal.clearance),
                         "goal", sc)
    return Mission(sc.name, seed, w.name, (sx, sy, th), (gx, gy), sc.goal.tolerance,
                   sc.time_limit, (sc.prior.alpha, sc.prior.beta), tuple(mos))
