"""Removal time T_MO of an MO (NAMOUnc paper section 4.3, design section 4).

T_MO = navigation to the MO + load + carry to the stock region + unload + return to the path.

Each navigation part is a planned path priced by a bypass-time model (anything with
``predict(X) -> (mean, std)`` on ``bypass.trajectory_features`` rows, e.g.
``bypass.BypassTimeModel``) as the paper's bypass interval ``[T - 2σ, T + 2σ]`` [s], its low end
clipped at 0 s; the load and unload durations [s] come from ``configs/robot.yaml`` (base
section). The parts' intervals add endpoint-wise. A part without a path makes T_MO
``[inf, inf]`` (removal infeasible).

Units: seconds [s], metres [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from namo_bt.estimators.bypass import trajectory_features
from namo_bt.estimators.interval import Interval
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner, Path
from namo_bt.planning.stock import StockPose

INFEASIBLE = Interval(math.inf, math.inf)
N_SIGMA = 2.0  # the paper's ±2σ (95.45%)


def leg_interval(
    poses: Any,
    model: Any,
    features: Callable[[Any], Sequence[float]] = trajectory_features,
    n_sigma: float = N_SIGMA,
) -> Interval:
    """Travel-time interval [s] of one navigation leg (poses (N, 3)), ``[T - kσ, T + kσ]``.

    ``poses is None`` (no path) gives ``[inf, inf]``; a single pose (no motion) gives [0, 0].
    """
    if poses is None:
        return INFEASIBLE
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return Interval(0.0, 0.0)
    x = np.asarray(features(p), dtype=float).reshape(1, -1)
    mean, std = model.predict(x)
    m = float(np.asarray(mean).reshape(-1)[0])
    s = float(np.asarray(std).reshape(-1)[0])
    return Interval(max(m - n_sigma * s, 0.0), max(m + n_sigma * s, 0.0))


def _base_durations(load_duration: float | None, unload_duration: float | None) -> tuple[float, float]:
    if load_duration is None or unload_duration is None:
        from namo_bt.config import load_robot_config

        base = load_robot_config().base
        load_duration = base.load_duration if load_duration is None else load_duration
        unload_duration = base.unload_duration if unload_duration is None else unload_duration
    return float(load_duration), float(unload_duration)


def removal_time(
    legs: Sequence[Any],
    model: Any,
    load_duration: float | None = None,
    unload_duration: float | None = None,
    features: Callable[[Any], Sequence[float]] = trajectory_features,
    n_sigma: float = N_SIGMA,
) -> Interval:
    """T_MO [s] as the sum of the parts' intervals.

    Args:
        legs: the navigation legs' poses (N, 3), in order (to the MO, carry, return); ``None``
            for a leg without a path
        model: bypass-time model, ``predict(X) -> (mean, std)``; one call for all moving legs
        load_duration, unload_duration: one load attempt and the unload [s]; None: from
            ``configs/robot.yaml`` base section
    """
    load_duration, unload_duration = _base_durations(load_duration, unload_duration)
    total = Interval(load_duration, load_duration) + unload_duration
    rows = []
    for leg in legs:
        if leg is None:
            return INFEASIBLE
        p = np.asarray(leg, dtype=float).reshape(-1, 3)
        if len(p) >= 2:  # a single pose is no motion: 0 s
            rows.append(np.asarray(features(p), dtype=float).reshape(-1))
    if not rows:
        return total
    mean, std = model.predict(np.vstack(rows))
    mean = np.asarray(mean, dtype=float).reshape(-1)
    std = np.asarray(std, dtype=float).reshape(-1)
    lo = np.maximum(mean - n_sigma * std, 0.0)
    hi = np.maximum(mean + n_sigma * std, 0.0)
    return total + Interval(float(lo.sum()), float(hi.sum()))


def approach_point(mo_xy: Any, from_xy: Any, standoff: float) -> np.ndarray:
    """Point at ``standoff`` [m] from the MO centre towards ``from_xy`` (where to stand to load)."""
    mo = np.asarray(mo_xy, dtype=float).reshape(2)
    d = np.asarray(from_xy, dtype=float).reshape(2) - mo
    n = float(np.hypot(*d))
    u = d / n if n > 1e-9 else np.array([1.0, 0.0])
    return mo + standoff * u


def drop_standpoint(stock: StockPose, standoff: float) -> np.ndarray:
    """Where the robot stands to unload: ``standoff`` [m] behind the drop point along the carry."""
    return stock.xy - standoff * np.array([math.cos(stock.theta), math.sin(stock.theta)])


@dataclass(frozen=True)
class RemovalPlan:
    """T_MO and the legs it was priced on (``None`` where a leg has no path)."""

    interval: Interval
    to_mo: Path | None
    carry: Path | None
    back: Path | None

    @property
    def feasible(self) -> bool:
        return math.isfinite(self.interval.hi)


def plan_removal(
    grid: OccupancyGrid | GridPlanner,
    robot_xy: Any,
    approach_xy: Any,
    stock: StockPose | None,
    rejoin_xy: Any,
    model: Any,
    load_duration: float | None = None,
    unload_duration: float | None = None,
    standoff: float = 0.65,
    carry_grid: OccupancyGrid | GridPlanner | None = None,
    features: Callable[[Any], Sequence[float]] = trajectory_features,
) -> RemovalPlan:
    """Plan the three legs of a removal and price them.

    Args:
        grid: planning grid (or planner) without the MO being removed
        robot_xy: where the robot is now [m]
        approach_xy: where it stands to load the MO (e.g. :func:`approach_point`) [m]
        stock: the stock pose (:func:`namo_bt.planning.stock.find_stock_pose`), None: infeasible
        rejoin_xy: the point of the path where the robot resumes after the removal [m]
        model: bypass-time model
        load_duration, unload_duration: [s]; None: robot.yaml base.load_duration / unload_duration
        standoff: robot-centre to MO-centre distance while holding it [m]
        carry_grid: grid for the carry leg (e.g. inflated by the carried footprint); default grid
    """
    planner = grid if isinstance(grid, GridPlanner) else GridPlanner(grid)
    if carry_grid is None:
        carrier = planner
    else:
        carrier = carry_grid if isinstance(carry_grid, GridPlanner) else GridPlanner(carry_grid)
    if stock is None:
        return RemovalPlan(INFEASIBLE, None, None, None)
    stand = drop_standpoint(stock, standoff)
    to_mo = planner.plan(robot_xy, approach_xy)
    carry = carrier.plan(approach_xy, stand) if to_mo is not None else None
    back = planner.plan(stand, rejoin_xy) if carry is not None else None
    legs = [leg.poses if leg is not None else None for leg in (to_mo, carry, back)]
    interval = removal_time(legs, model, load_duration, unload_duration, features)
    return RemovalPlan(interval, to_mo, carry, back)
