"""The resources every mission leaf uses: the robot link, the world model, the settings, the
robot clock, the event sink.

The mission creates one :class:`MissionContext` and injects it into every leaf through the
parser's node registry (``functools.partial(Leaf, context=ctx)``), so tree files stay pure data.
It holds no data one leaf writes for another: that goes through the ports the tree file
declares. Before each tick the mission calls :meth:`MissionContext.refresh`: one consistent
sensing snapshot for the whole tick. Marker messages wait in the context's subscriber backlog,
with the pose they were taken at, until the detection leaf takes them (the camera keeps
publishing while other leaves run).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from namo_bt.pricing.costs import CostSettings
from namo_bt.config import EstimatorConfig, RobotConfig
from namo_bt.control import FollowerParams
from namo_bt.knowledge import Knowledge
from namo_bt.transport.link import Link, Sensing

CONTROL_DT = 0.1  # [s] the tick period on the robot clock (10 Hz)


@dataclass
class Stopwatch:
    """Wall-clock time spent deliberating (planning, estimating, deciding) [s]."""

    total: float = 0.0

    def lap(self) -> "Lap":
        """A context manager timing one stretch of deliberation into :attr:`total`."""
        return Lap(self)


class Lap:
    """One timed stretch of a :class:`Stopwatch`; ``elapsed`` [s] once it is over."""

    def __init__(self, watch: Stopwatch):
        self.watch = watch
        self.elapsed = 0.0

    def __enter__(self) -> "Lap":
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.elapsed = time.perf_counter() - self.t0
        self.watch.total += self.elapsed


@dataclass
class MissionContext:
    """The resources of one mission.

    Args:
        link: the robot link
        knowledge: the executive's world model
        goal: goal position (2,) in the map frame [m]
        goal_tolerance: goal reached within this distance [m]
        robot: robot configuration
        estimators: NAMOUnc parameters
        costs: cost-estimate settings (model, M, T_conf, ablation switches)
        emit: records an event: ``emit(kind, **fields)``
        rng: the executive's seeded random stream (random choice baseline)
        dt: tick period [s]
        truth: the scenario's true MOs, given to the informed reference only (``RevealTruth``)
        paused: robot time the tree stood paused through link outages so far [s] (realtime:
            the robot clock ran on meanwhile; lockstep: 0, the robot clock stops with the
            link); set by the tick loop, skipped by the drive leaves' stuck timers
    """

    link: Link
    knowledge: Knowledge
    goal: np.ndarray
    goal_tolerance: float
    robot: RobotConfig
    estimators: EstimatorConfig
    costs: CostSettings
    emit: Callable[..., None]
    rng: np.random.Generator
    dt: float = CONTROL_DT
    truth: Sequence[Any] | None = None
    paused: float = 0.0
    sensing: Sensing | None = None
    _deliberation: Stopwatch = field(default_factory=Stopwatch)

    def __post_init__(self) -> None:
        self.follower = FollowerParams.from_robot(self.robot.base)

    def refresh(self) -> Sensing:
        """Take this tick's sensing snapshot (the tick loop's perception fuses it into the world
        model before the tree ticks)."""
        self.sensing = self.link.snapshot()
        return self.sensing

    @property
    def clock(self) -> float:
        """Robot clock [s]."""
        return self.sensing.clock if self.sensing is not None else self.link.clock()

    @property
    def pose(self):
        """Latest pose estimate (``protocol.Pose``) or None."""
        return self.sensing.pose if self.sensing is not None else None

    def sensing_ages(self) -> tuple[float, float]:
        """How old this tick's pose and scan are on the robot clock [s] (inf: none yet)."""
        s = self.sensing
        if s is None:
            return math.inf, math.inf
        pose = s.clock - s.pose.stamp if s.pose is not None else math.inf
        scan = s.clock - s.scan.stamp if s.scan is not None else math.inf
        return pose, scan

    def pose_tuple(self) -> tuple[float, float, float]:
        """Latest pose estimate as ``(x [m], y [m], theta [rad])``."""
        p = self.pose
        return (p.x, p.y, p.theta)

    def deliberate(self) -> Lap:
        """Context manager adding the wall-clock time inside it to the deliberation time."""
        return self._deliberation.lap()

    @property
    def deliberation_time(self) -> float:
        """Wall-clock time spent deliberating so far [s]."""
        return self._deliberation.total
