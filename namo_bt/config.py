"""Typed, validated configuration: ``configs/robot.yaml`` and ``configs/estimators.yaml``.

Every section is a frozen dataclass whose fields carry their unit and allowed range. Loading
checks the whole file: an unknown key, a missing key, a wrong type or an out-of-range value
raises :class:`ConfigError`, which names the file, the dotted field and the offending value.
Commands turn it into exit code 2.

Only the standard library and PyYAML are used so that the robot process (``sim/``) can load
the same ``robot.yaml`` as the executive; two readers of one file never disagree. Files are
read by :mod:`namo_bt.inputs` (bounded: size, YAML aliases, nesting, regular files only).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping, TypeVar

from namo_bt.inputs import ConfigError, load_yaml
from namo_bt.resources import config_path

T = TypeVar("T")

#: the error an old robot.yaml's truth field gets: where it went
TRUTH_HINT = ("the simulator's truth, not the robot's spec: it moved to configs/robot-truth.yaml, "
              "which only namo-sim reads (--truth-config)")


def spec(
    default: Any = dataclasses.MISSING,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    unit: str = "",
    doc: str = "",
) -> Any:
    """A dataclass field with a range ``[lo, hi]`` (``lo_open`` makes the low end strict)."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "unit": unit, "doc": doc}
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: type(default)(default), metadata=meta)
    return field(default=default, metadata=meta)


def _check_number(file: str, path: str, value: Any, expect: type, meta: Mapping[str, Any]) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(file, path, value, f"expected {expect.__name__}")
    if expect is int and not isinstance(value, int):
        raise ConfigError(file, path, value, "expected int")
    if not math.isfinite(value):
        raise ConfigError(file, path, value, "must be finite")
    lo, hi = meta.get("lo"), meta.get("hi")
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        op = ">" if meta.get("lo_open") else ">="
        raise ConfigError(file, path, value, f"must be {op} {lo}{unit}")
    if hi is not None and value > hi:
        raise ConfigError(file, path, value, f"must be <= {hi}{unit}")
    return expect(value)


def _convert(file: str, path: str, value: Any, tp: Any, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, file, path)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(file, path, value, inner[0], meta)
    if origin is typing.Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise ConfigError(file, path, value, f"must be one of {list(choices)}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, list):
            raise ConfigError(file, path, value, "expected a list")
        (item_tp, *rest) = typing.get_args(tp)
        items = [_convert(file, f"{path}[{i}]", v, item_tp, meta) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if tp is float or tp is int:
        return _check_number(file, path, value, tp, meta)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, path, value, "expected true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(file, path, value, "expected a string")
        return value
    raise TypeError(f"unsupported config type {tp!r} at {path}")  # a bug in a schema, not input


def from_mapping(cls: type[T], data: Any, file: str | Path = "<memory>", prefix: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, checking keys, types and ranges recursively."""
    file = str(file)
    if not isinstance(data, Mapping):
        raise ConfigError(file, prefix, data, f"expected a mapping for {cls.__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]  # T is a dataclass by contract
    moved = getattr(cls, "MOVED", {})
    for key in data:
        if key not in fields:
            where = f"{prefix}.{key}" if prefix else str(key)
            if key in moved:
                raise ConfigError(file, where, data[key], f"unknown key: {moved[key]}")
            raise ConfigError(file, where, data[key], f"unknown key; known: {sorted(fields)}")
    kwargs = {}
    for name, f in fields.items():
        where = f"{prefix}.{name}" if prefix else name
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(file, where, None, "missing required key")
            continue
        kwargs[name] = _convert(file, where, data[name], hints[name], f.metadata)
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        check(file, prefix)
    return obj


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file within the bounds of :mod:`namo_bt.inputs` (size, aliases, nesting,
    regular files only); unreadable, malformed or oversized files raise :class:`ConfigError`."""
    return load_yaml(path)


def load(cls: type[T], path: str | Path) -> T:
    """Read ``path`` and validate it as ``cls``."""
    return from_mapping(cls, read_yaml(path), path)


# --------------------------------------------------------------------------- robot.yaml


@dataclass(frozen=True)
class BaseConfig:
    """Differential-drive base and lift: the datasheet's figures (the drive's true imperfection
    is the simulator's, :mod:`sim.truth`)."""

    radius: float = spec(0.30, lo=0.05, hi=2.0, lo_open=True, unit="m", doc="footprint radius")
    max_linear_speed: float = spec(0.5, lo=0.0, hi=5.0, lo_open=True, unit="m/s")
    max_angular_speed: float = spec(1.2, lo=0.0, hi=10.0, lo_open=True, unit="rad/s")
    max_linear_accel: float = spec(0.8, lo=0.0, hi=20.0, lo_open=True, unit="m/s^2")
    max_angular_accel: float = spec(2.5, lo=0.0, hi=50.0, lo_open=True, unit="rad/s^2")
    max_push_force: float = spec(200.0, lo=0.0, hi=1e5, lo_open=True, unit="N")
    lift_travel: float = spec(0.25, lo=0.0, hi=2.0, lo_open=True, unit="m")
    load_reach: float = spec(0.9, lo=0.1, hi=5.0, unit="m", doc="max centre-to-centre distance for load")
    load_bearing_tolerance: float = spec(0.5, lo=0.0, hi=3.2, unit="rad")
    load_duration: float = spec(4.0, lo=0.0, hi=120.0, unit="s", doc="time one load attempt takes")
    unload_duration: float = spec(3.0, lo=0.0, hi=120.0, unit="s")
    inflation_margin: float = spec(0.10, lo=0.0, hi=1.0, unit="m",
                                   doc="clearance the planner keeps beyond the footprint")
    carry_offset: float = spec(-0.08, lo=-2.0, hi=2.0, unit="m",
                               doc="a carried MO's centre along base_link x (on top of the base)")
    reverse_speed: float = spec(0.2, lo=0.0, hi=5.0, lo_open=True, unit="m/s",
                                doc="speed of backing out with a loaded MO")
    stuck_time: float = spec(15.0, lo=0.1, hi=600.0, unit="s",
                             doc="robot time without 5 cm (or 0.05 rad turning in place) of progress before a drive gives up")

    MOVED: ClassVar[dict[str, str]] = {
        "speed_scale_sigma": TRUTH_HINT, "yaw_rate_bias_sigma": TRUTH_HINT, "slip_per_kg": TRUTH_HINT}


@dataclass(frozen=True)
class LocalisationConfig:
    """The localiser's output: its rate. How large its error is, and how it drifts, is the
    simulator's truth (:mod:`sim.truth`); the executive reads the covariance each pose carries."""

    rate: float = spec(20.0, lo=1.0, hi=200.0, unit="Hz")

    MOVED: ClassVar[dict[str, str]] = {k: TRUTH_HINT for k in (
        "sigma_xy", "sigma_theta", "correlation_time", "jitter_xy", "jitter_theta")}


@dataclass(frozen=True)
class LidarConfig:
    """Planar 360-ray lidar."""

    rate: float = spec(10.0, lo=0.1, hi=100.0, unit="Hz")
    rays: int = spec(360, lo=8, hi=4096)
    range_min: float = spec(0.1, lo=0.0, hi=10.0, unit="m")
    range_max: float = spec(10.0, lo=0.5, hi=100.0, unit="m")
    height: float = spec(0.2, lo=0.0, hi=3.0, unit="m", doc="scan plane above the floor")

    MOVED: ClassVar[dict[str, str]] = {"sigma": TRUTH_HINT}

    def validate(self, file: str, prefix: str) -> None:
        if self.range_min >= self.range_max:
            raise ConfigError(file, f"{prefix}.range_min", self.range_min, "must be < range_max")


@dataclass(frozen=True)
class CameraConfig:
    """Forward camera used for ArUco marker detection: geometry and rates (its noise is the
    simulator's truth, :mod:`sim.truth`; each detection carries the covariance it states)."""

    rate: float = spec(5.0, lo=0.1, hi=60.0, unit="Hz")
    width: int = spec(320, lo=32, hi=4096, unit="px")
    height: int = spec(240, lo=32, hi=4096, unit="px")
    horizontal_fov: float = spec(1.2, lo=0.1, hi=3.0, unit="rad")
    range_max: float = spec(6.0, lo=0.5, hi=50.0, unit="m", doc="detections beyond are dropped")
    mount_height: float = spec(0.4, lo=0.0, hi=3.0, unit="m")
    mount_x: float = spec(0.31, lo=-1.0, hi=1.0, unit="m", doc="optical centre ahead of the base centre (base_link x)")
    pitch: float = spec(0.25, lo=-1.5, hi=1.5, unit="rad", doc="optical axis tilted down by this")
    image_rate: float = spec(1.0, lo=0.1, hi=30.0, unit="Hz",
                             doc="full frames on sensors/image, only with namo-sim --images")

    MOVED: ClassVar[dict[str, str]] = {k: TRUTH_HINT for k in (
        "sigma_range_base", "sigma_range_per_m", "sigma_bearing")}


@dataclass(frozen=True)
class SensingLimitsConfig:
    """How old (robot clock) the pose and scan a moving leaf acts on may be: past
    ``max_pose_age`` or ``max_scan_age`` the robot stops and waits; past ``lost_after`` the
    mission fails ("sensing lost")."""

    max_pose_age: float = spec(0.25, lo=0.0, hi=60.0, lo_open=True, unit="s",
                               doc="older state/pose: stop and wait (0.5 m/s x 0.25 s = 12.5 cm blind)")
    max_scan_age: float = spec(0.5, lo=0.0, hi=60.0, lo_open=True, unit="s",
                               doc="older sensors/scan: stop and wait")
    lost_after: float = spec(5.0, lo=0.0, hi=600.0, lo_open=True, unit="s",
                             doc="pose or scan this old: the mission fails (sensing lost)")

    def validate(self, file: str, prefix: str) -> None:
        for name in ("max_pose_age", "max_scan_age"):
            if getattr(self, name) >= self.lost_after:
                raise ConfigError(file, f"{prefix}.{name}", getattr(self, name), "must be < lost_after")


@dataclass(frozen=True)
class LinkConfig:
    """The link between the executive and the robot process: how long an outage (the robot's
    liveliness token gone, or the executive's session cut from its router or peer) may last
    before the mission fails, "link lost", and before the robot process lets the lease lapse.
    On the robot clock, or on the wall clock where the robot clock cannot run (a lockstep robot
    advances only when stepped, and nobody steps it through an outage). 0: no grace, an outage
    ends the mission at once ("robot lost")."""

    grace: float = spec(3.0, lo=0.0, hi=600.0, unit="s",
                        doc="an outage shorter than this pauses the mission; longer ends it (link lost)")


@dataclass(frozen=True)
class RobotConfig:
    """``configs/robot.yaml``: the robot's spec, what the executive may know of it (geometry,
    limits, nominal speeds, action durations, sensor rates and geometry, sensing limits, the
    link). The simulated robot's noise, drift and slip are :mod:`sim.truth`'s, which only the
    robot process reads; what the executive needs of them it measures
    (:mod:`namo_bt.pricing.drive_model`)."""

    base: BaseConfig = field(default_factory=BaseConfig)
    localisation: LocalisationConfig = field(default_factory=LocalisationConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    sensing: SensingLimitsConfig = field(default_factory=SensingLimitsConfig)
    link: LinkConfig = field(default_factory=LinkConfig)


# ---------------------------------------------------------------------- estimators.yaml


@dataclass(frozen=True)
class BlockageConfig:
    """Blockage uncertainty: p(pt_i) = W_i K / A at a fixed waypoint spacing."""

    k: float = spec(1.0, lo=0.0, hi=1e4, unit="", doc="obstacle appearance parameter K")
    waypoint_spacing: float = spec(0.25, lo=0.01, hi=5.0, unit="m")


@dataclass(frozen=True)
class MoSizeConfig:
    """Distribution of the MO diameter l_MO ~ N(mu, sigma)."""

    mu: float = spec(0.45, lo=0.0, hi=5.0, lo_open=True, unit="m")
    sigma: float = spec(0.05, lo=0.0, hi=5.0, unit="m")


@dataclass(frozen=True)
class PriorConfig:
    """Prior Beta counts of the load success rate (alpha successes, beta failures)."""

    alpha: float = spec(7.0, lo=0.0, hi=1e6, lo_open=True)
    beta: float = spec(3.0, lo=0.0, hi=1e6, lo_open=True)


@dataclass(frozen=True)
class ObservationConfig:
    """How sightings of an MO are fused (paper section 4.1)."""

    shared_pose_error: bool = spec(True, doc="the robot's own pose error is common to successive "
                                              "sightings (a drifting localiser): fusion narrows only the "
                                              "camera's part and keeps the latest pose part")


@dataclass(frozen=True)
class MissionConfig:
    """Mission-level limits."""

    time_limit: float = spec(300.0, lo=1.0, hi=1e5, unit="s", doc="robot-clock time limit")
    max_decisions: int = spec(20, lo=1, hi=1000)


@dataclass(frozen=True)
class LegModelConfig:
    """How one kind of GLR-priced leg really runs on this robot, measured on its drives
    (``namo-bench legs``): the actual duration is ``scale`` times the GLR's mean, with the GLR's
    σ (scaled) and ``extra_sd`` more spread."""

    scale: float = spec(1.0, lo=0.1, hi=10.0, lo_open=False, doc="actual / predicted mean duration")
    extra_sd: float = spec(0.0, lo=0.0, hi=60.0, unit="s", doc="spread beyond the GLR's σ")


@dataclass(frozen=True)
class ExpectedConfig:
    """Strategy ``namounc_expected`` only: what its pricing measured of the robot (dev seeds
    >= 1000, ``namo-bench legs``; see docs/results.md)."""

    approach: LegModelConfig = field(default_factory=LegModelConfig)
    carry: LegModelConfig = field(default_factory=LegModelConfig)
    after: LegModelConfig = field(default_factory=LegModelConfig)
    bypass: LegModelConfig = field(default_factory=LegModelConfig)


@dataclass(frozen=True)
class LambConfig:
    """Strategy ``lamb`` only (Muguira-Iturralde et al. 2023; the authors' code
    ``aidan-curtis/movo_manipulation``, ``planners/lamb.py``, ``environments/environment.py``)."""

    xy_resolution: float = spec(0.1, lo=0.05, hi=0.5, unit="m",
                                doc="lattice step (the code: GRID_RESOLUTION 0.2; 0.1 here: a 0.9 m corridor "
                                    "leaves this robot a band of 0.2 m, which a 0.2 m lattice can miss)")
    headings: int = spec(16, lo=16, hi=16, doc="lattice headings: pi/8 as in the code")
    vision_resolution: float = spec(0.2, lo=0.05, hi=1.0, unit="m",
                                    doc="visibility cell (the code's voxel, GRID_RESOLUTION 0.2)")
    turn_cost: float = spec(0.01, lo=0.0, hi=10.0, unit="m/rad",
                            doc="cost of turning in place (the code's distance(): R = 0.01 per rad)")
    start_vision_radius: float = spec(1.0, lo=0.0, hi=10.0, unit="m",
                                      doc="seen around the start (the code's get_circular_vision radius 1)")
    collision_slack: float = spec(0.05, lo=0.0, hi=0.2, unit="m",
                                  doc="lattice points may lie this much inside the planning grid's margin "
                                      "(ours; the executed path is pushed back off the edges)")
    max_expansions: int = spec(150000, lo=100, hi=10_000_000,
                               doc="a search gives up after this many expansions (ours; the code has no bound)")


@dataclass(frozen=True)
class EstimatorConfig:
    """``configs/estimators.yaml``: the NAMOUnc parameters."""

    confidence: float = spec(0.95, lo=0.0, hi=1.0, lo_open=True, doc="T_conf")
    max_attempts: int = spec(5, lo=1, hi=100, doc="M, load attempts before bypassing")
    blockage: BlockageConfig = field(default_factory=BlockageConfig)
    mo_size: MoSizeConfig = field(default_factory=MoSizeConfig)
    prior: PriorConfig = field(default_factory=PriorConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    expected: ExpectedConfig = field(default_factory=ExpectedConfig)
    lamb: LambConfig = field(default_factory=LambConfig)

    MOVED: ClassVar[dict[str, str]] = {"mo_mass": (
        "the loaded slowdown is measured (namo-bench collect --drives loaded, "
        "namo_bt/models/drive_model.json, which names the MO mass it carried)")}

    def validate(self, file: str, prefix: str) -> None:
        if self.confidence >= 1.0:
            raise ConfigError(file, f"{prefix}confidence".lstrip("."), self.confidence, "must be < 1")


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    """Load ``configs/robot.yaml`` (or ``path``)."""
    return load(RobotConfig, path or config_path("robot.yaml"))


def load_estimator_config(path: str | Path | None = None) -> EstimatorConfig:
    """Load ``configs/estimators.yaml`` (or ``path``)."""
    return load(EstimatorConfig, path or config_path("estimators.yaml"))
