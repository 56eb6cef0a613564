"""Small fixture worlds for unit tests of the world model, the option costs and the leaves.

No robot process: a :class:`Knowledge` on a hand-made occupancy grid, a bypass-time model whose
numbers can be computed by hand, and a link that records the commands it is given.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt.behaviours.context import MissionContext
from namo_bt.pricing.costs import CostSettings
from namo_bt.config import load_estimator_config, load_robot_config
from namo_bt.estimators.bypass import trajectory_features
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.knowledge import Knowledge, MoTrack
from namo_bt.transport.link import GoalHandle, Sensing
from namo_bt.planning.grid import OccupancyGrid

RES = 0.05  # [m]
SPEED = 0.5  # [m/s] of the linear model
STD = 0.4  # [s] of the linear model


class LinearModel:
    """T = F_l / 0.5 m/s, σ = 0.4 s: intervals one can compute by hand."""

    def predict(self, X):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return X[:, 0] / SPEED, np.full(len(X), STD)


def hand_interval(poses) -> tuple[float, float]:
    """The linear model's [T - 2σ, T + 2σ] of a leg's poses (N, 3), clipped at 0 s."""
    t = trajectory_features(np.asarray(poses, dtype=float))[0] / SPEED
    return max(t - 2 * STD, 0.0), t + 2 * STD


def corridor_grid(length: float = 10.0, width: float = 6.0, wall: tuple | None = None) -> OccupancyGrid:
    """A walled room ``length`` x ``width`` [m]; ``wall = (x0, x1, y0, y1)`` adds a block [m]."""
    rows, cols = int(round(width / RES)), int(round(length / RES))
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    if wall is not None:
        x0, x1, y0, y1 = wall
        occ[int(y0 / RES):int(y1 / RES), int(x0 / RES):int(x1 / RES)] = True
    return OccupancyGrid(occ, RES, (0.0, 0.0))


def knowledge(grid: OccupancyGrid, mos: dict[int, tuple[float, float]] | None = None,
              belief: tuple[float, float] = (7.0, 3.0), sigma: float = 0.02) -> Knowledge:
    """A world model on ``grid`` that knows the MOs ``{marker id: (x, y)}``."""
    k = Knowledge(grid, load_robot_config(), load_estimator_config(), belief)
    for mid, xy in (mos or {}).items():
        k.tracks[mid] = MoTrack(mid, np.array(xy, dtype=float), np.eye(2) * sigma ** 2,
                                SuccessBelief(*belief))
    k._forget_known()
    return k


def settings(k: Knowledge, action: bool = True, blockage: bool = True, drive=None) -> CostSettings:
    """Cost settings with the linear model (and ``drive``, default the shipped drive model)."""
    e = k.estimators
    extra = {} if drive is None else {"drive": drive}
    return CostSettings(LinearModel(), e.max_attempts, e.confidence, e.mission.time_limit,
                        action_uncertainty=action, blockage_uncertainty=blockage, **extra)


@dataclass
class RecordingLink:
    """A robot link (:class:`namo_bt.transport.link.Link`) that records the commands a leaf
    sends and refuses every goal (the leaf is what is tested)."""

    commands: list = field(default_factory=list)
    stops: int = 0
    goals: list = field(default_factory=list)
    cancels: list = field(default_factory=list)

    def cmd_vel(self, v: float, w: float) -> None:
        self.commands.append((v, w))

    def stop(self) -> None:
        self.stops += 1

    def load(self, marker_id: int) -> GoalHandle:
        self.goals.append(("load", marker_id))
        return GoalHandle("load", None, False, "a recording link takes no goal")

    def unload(self, x: float, y: float, theta: float | None = None) -> GoalHandle:
        self.goals.append(("unload", (x, y, theta)))
        return GoalHandle("unload", None, False, "a recording link takes no goal")

    def cancel(self, handle: GoalHandle) -> None:
        self.cancels.append(handle)

    def goal_status(self, handle: GoalHandle) -> dict | None:
        return None

    def clock(self) -> float:
        return 0.0

    def snapshot(self) -> Sensing:
        return Sensing(0.0, None, None, (), True)


def context(k: Knowledge, pose: tuple[float, float, float], goal: tuple[float, float],
            clock: float = 0.0) -> tuple[MissionContext, list]:
    """A mission context around ``k`` with the robot at ``pose``; returns it and its events."""
    events: list = []
    ctx = MissionContext(RecordingLink(), k, np.array(goal, dtype=float), 0.3, k.robot, k.estimators,
                         settings(k), lambda kind, **f: events.append((kind, f)),
                         np.random.default_rng(0))
    place(ctx, pose, clock)
    return ctx, events


def place(ctx: MissionContext, pose: tuple[float, float, float], clock: float) -> None:
    """Put the robot at ``pose`` at robot time ``clock`` (the tick's sensing snapshot, with a
    fresh scan that sees nothing: a moving leaf drives only on fresh sensing)."""
    cov = np.diag([1e-4, 1e-4, 1e-4]).tolist()
    scan = P.Scan(clock, 0, -math.pi, 2 * math.pi / 360, 0.1, 10.0, np.full(360, math.inf))
    ctx.sensing = Sensing(clock, P.Pose(clock, 0, *pose, cov), scan, (), True)
