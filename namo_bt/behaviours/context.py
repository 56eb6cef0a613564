"""What every mission leaf shares: the robot link, the world model, the goal, the settings.

The mission creates one :class:`MissionContext` and injects it into every leaf through the
parser's node registry (``functools.partial(Leaf, context=ctx)``), so tree files stay pure data.
Before each tick the mission calls :meth:`MissionContext.refresh`: one consistent sensing
snapshot for the whole tick, and the marker messages kept (with the pose they were taken at)
until the detection leaf fuses them.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from namo_bt.behaviours.costs import CostSettings
from namo_bt.config import EstimatorConfig, RobotConfig
from namo_bt.control import FollowerParams
from namo_bt.knowledge import Knowledge
from namo_bt.link import RobotLink, Sensing

CONTROL_DT = 0.1  # [s] the tick period on the robot clock (10 Hz)


@dataclass
class MissionStats:
    """Counters for the report."""

    distance: float = 0.0
    load_attempts: int = 0
    deliberation_time: float = 0.0
    decisions: list = field(default_factory=list)
    last_xy: tuple | None = None


@dataclass
class MissionContext:
    """Shared state of one mission.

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
    """

    link: RobotLink
    knowledge: Knowledge
    goal: np.ndarray
    goal_tolerance: float
    robot: RobotConfig
    estimators: EstimatorConfig
    costs: CostSettings
    emit: Callable[..., None]
    rng: np.random.Generator
    dt: float = CONTROL_DT
    sensing: Sensing | None = None
    pending: collections.deque = field(default_factory=lambda: collections.deque(maxlen=512))
    stats: MissionStats = field(default_factory=MissionStats)
    estimates: dict = field(default_factory=dict)
    stock: Any = None

    def __post_init__(self) -> None:
        self.follower = FollowerParams.from_robot(self.robot.base)

    def refresh(self) -> Sensing:
        """Take this tick's sensing snapshot; keep its marker messages for the detector."""
        self.sensing = self.link.snapshot()
        pose = self.sensing.pose
        for markers in self.sensing.markers:
            if pose is not None:
                self.pending.append((pose, markers))
        if pose is not None:
            xy = (pose.x, pose.y)
            if self.stats.last_xy is not None:
                self.stats.distance += math.dist(xy, self.stats.last_xy)
            self.stats.last_xy = xy
        return self.sensing

    @property
    def clock(self) -> float:
        """Robot clock [s]."""
        return self.sensing.clock if self.sensing is not None else self.link.clock()

    @property
    def pose(self):
        """Latest pose estimate (``protocol.Pose``) or None."""
        return self.sensing.pose if self.sensing is not None else None

    def pose_tuple(self) -> tuple[float, float, float]:
        p = self.pose
        return (p.x, p.y, p.theta)

    def at_goal(self) -> bool:
        p = self.pose
        return p is not None and math.hypot(p.x - self.goal[0], p.y - self.goal[1]) <= self.goal_tolerance

    def deliberate(self) -> "_Stopwatch":
        """Context manager adding the wall-clock time inside it to the deliberation time."""
        return _Stopwatch(self.stats)


class _Stopwatch:
    def __init__(self, stats: MissionStats):
        self.stats = stats

    def __enter__(self) -> "_Stopwatch":
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.elapsed = time.perf_counter() - self.t0
        self.stats.deliberation_time += self.elapsed
