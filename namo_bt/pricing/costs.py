"""The options at a blockage and their NAMOUnc cost intervals (paper section 4.5, design section 4).

Options:

- ``bypass``: the detour to the goal that avoids every known MO,
  ``[C_by] = [C_nav^by] + [C_blocked^by]``;
- ``remove:<id>``, for each known MO whose removal opens a shorter way to the goal (this is how
  the robot returns to an MO it bypassed earlier),
  ``[C_re] = [C_MO] + [C_nav^re] + [C_blocked^re]``.

``[C_nav]`` is the GLR bypass-time interval ``[T - 2σ, T + 2σ]`` of the path's features;
``[C_MO]`` is the expected removal cost over at most M load attempts with the Beta success
interval (its failure term uses ``[C_by]``, or the mission time limit when no detour exists);
T_MO = approach + load + back-out + carry to the stock region + unload, each leg of the MO's
:class:`namo_bt.pricing.removal_plan.RemovalPlan` (the plan the removal leaves then follow), and the
return from the unload stand to the goal is the option's ``[C_nav^re]``;
``[C_blocked] = p(b|T, r) · [C_MO]`` with ``p(b|T, r)`` over the path's waypoints that lie in
unexplored cells. Options with no path or no stock region cost ``[inf, inf]``.

Two switches give the paper's ablations: ``action_uncertainty=False`` prices a removal as
T_MO alone (the load assumed to succeed: point SR, no interval, no retry cost) and
``blockage_uncertainty=False`` drops the blockage terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from namo_bt.estimators import blockage, removal
from namo_bt.estimators.bypass import trajectory_features
from namo_bt.estimators.interval import INFEASIBLE, Interval, duration_interval
from namo_bt.knowledge import Knowledge, MoTrack
from namo_bt.planning.paths import GridPlanner, Path
from namo_bt.planning.routes import RoutesTo, routes_to
from namo_bt.planning.widths import passage_widths
from namo_bt.pricing.drive_model import DriveModel, load_drive_model
from namo_bt.pricing.removal_plan import RemovalPlan, plan_removal

BYPASS = "bypass"
REMOVE = "remove:"


def removal_option(marker_id: int) -> str:
    """Option name of removing the MO with ``marker_id``."""
    return f"{REMOVE}{marker_id}"


def option_target(option: str) -> int | None:
    """The marker id a removal option names, None for ``bypass``."""
    return int(option[len(REMOVE):]) if option.startswith(REMOVE) else None


@dataclass
class OptionEstimate:
    """One option's cost interval and how it was made up (all [s])."""

    name: str
    cost: Interval
    nav: Interval
    p_block: float = 0.0
    blocked: Interval = field(default_factory=lambda: Interval(0.0, 0.0))
    c_mo: Interval | None = None
    t_mo: Interval | None = None
    success: Interval | None = None
    path: Path | None = None
    removal: RemovalPlan | None = None
    fallback: Interval | None = None
    hazards: np.ndarray | None = None
    expected: float | None = None
    recourse: dict | None = None

    def to_dict(self) -> dict:
        d = {"cost": self.cost.to_list(), "nav": self.nav.to_list(), "p_block": self.p_block,
             "blocked": self.blocked.to_list()}
        for key in ("c_mo", "t_mo", "success", "fallback"):
            value = getattr(self, key)
            if value is not None:
                d[key] = value.to_list()
        if self.removal is not None:
            d["plan"] = self.removal.to_dict()
        if self.expected is not None:
            d["expected"] = self.expected
            d["recourse"] = self.recourse
        return d


@dataclass(frozen=True)
class CostSettings:
    """What the estimate needs besides the world model.

    Args:
        model: bypass-time model (``predict(X) -> (mean, std)``)
        max_attempts: M
        confidence: T_conf
        time_limit: the cost of giving up when no detour exists [s]
        action_uncertainty: price removal with the Beta interval and M attempts
        blockage_uncertainty: add the blockage terms
        criterion: ``laplace`` (the paper's intervals and their midpoints) or ``expected``
            (the expected time with recourse and its predictive interval,
            :mod:`namo_bt.pricing.recourse_costs`)
        stop_before: how far before an obstacle on its path the robot stops to decide [m]
            (DetectMOs' horizon), for the ``expected`` criterion
        drive: the loaded slowdown and back-out spread measured on the robot
            (default: the shipped ``namo_bt/models/drive_model.json``)
    """

    model: Any
    max_attempts: int
    confidence: float
    time_limit: float
    action_uncertainty: bool = True
    blockage_uncertainty: bool = True
    criterion: str = "laplace"
    stop_before: float = 2.0
    drive: DriveModel = field(default_factory=load_drive_model)


def path_poses(path: Path, heading: float) -> np.ndarray:
    """The path's poses with the robot's current heading first, so an initial turn counts."""
    poses = np.asarray(path.poses, dtype=float).copy()
    first = np.array([[poses[0, 0], poses[0, 1], heading]])
    if len(poses) > 1:
        # unwrap the current heading next to the path's first heading
        first[0, 2] = poses[0, 2] + math.remainder(heading - poses[0, 2], 2 * math.pi)
    return np.vstack([first, poses])


def leg_headings(plan: RemovalPlan, heading: float) -> list[tuple[Path | None, float]]:
    """The plan's driven legs (approach, carry, after) with the heading [rad] the robot sets
    off with on each, so that each leg's initial turn is priced: now, facing the MO at the
    back-out point, facing the drop point at the unload stand."""
    mo = np.asarray(plan.mo, dtype=float) - np.asarray(plan.approach, dtype=float)
    at_stand = plan.stock.theta if plan.stock is not None else heading
    return [(plan.to_mo, heading), (plan.carry, math.atan2(mo[1], mo[0])), (plan.after, at_stand)]


def path_blockage(k: Knowledge, path: Path | None) -> float:
    """p(b|T, r) over the path's waypoints in unexplored cells."""
    return blockage_of(path_hazards(k, path))


def path_hazards(k: Knowledge, path: Path | None) -> tuple[np.ndarray, np.ndarray]:
    """``(hazards, unexplored)``: the per-waypoint hazards of unseen MOs along the path (the
    factors of eq. 9), 0 at waypoints in explored cells, and which waypoints are unexplored;
    ``(n,)`` each for the path's ``n`` waypoints."""
    if path is None or len(path.waypoints) == 0:
        return np.zeros(0), np.zeros(0, dtype=bool)
    pts = np.asarray(path.waypoints, dtype=float)
    unexplored = ~k.explored.is_explored(pts)
    hazards = np.zeros(len(pts))
    if unexplored.any():
        widths = passage_widths(k.static, path.poses, max_range=5.0)[unexplored]
        size = k.estimators.mo_size
        hazards[unexplored] = blockage.waypoint_blockage(widths, k.robot_radius, size.mu, size.sigma,
                                                         k.estimators.blockage.k, k.free_area)
    return hazards, unexplored


def blockage_of(hazards: tuple[np.ndarray, np.ndarray]) -> float:
    """p(b|T, r) of :func:`path_hazards`' result: eq. 9's product over the unexplored waypoints."""
    h, unexplored = hazards
    return blockage.hazards_blockage(h[unexplored])


def path_risk(k: Knowledge, path: Path | None, s: CostSettings) -> tuple[float, np.ndarray | None]:
    """``(p(b|T, r), per-waypoint hazards)`` of a path; ``(0, None)`` without blockage uncertainty."""
    if not s.blockage_uncertainty:
        return 0.0, None
    found = path_hazards(k, path)
    return blockage_of(found), found[0]


def _blocked(p_block: float, c_mo: Interval) -> Interval:
    if p_block <= 0.0:
        return Interval(0.0, 0.0)
    return blockage.blockage_cost(p_block, c_mo)


def removal_time(plan: RemovalPlan) -> Interval:
    """T_MO [s] of a priced plan: approach + one load + back-out + carry + unload (the return
    to the path is the option's own navigation term); ``[inf, inf]`` when infeasible."""
    if plan.stock is None:
        return INFEASIBLE
    p = plan.predicted
    t_mo = p["approach"] + p["carry"] + (p["load"] + p["unload"] + p["backout"])
    return t_mo if t_mo.is_finite else INFEASIBLE


def removal_cost(t_mo: Interval, track: MoTrack, c_bypass: Interval, s: CostSettings) -> tuple[Interval, Interval]:
    """``([C_MO], success interval)`` for one MO."""
    if not math.isfinite(t_mo.hi):
        return INFEASIBLE, track.belief.interval(s.confidence)
    if not s.action_uncertainty:
        p = track.belief.mean
        return t_mo, Interval(p, p)
    c_mo = removal.removal_cost_interval(t_mo, track.belief.alpha, track.belief.beta,
                                         s.max_attempts, c_bypass, s.confidence,
                                         give_up_cost=s.time_limit)
    return c_mo, track.belief.interval(s.confidence)


class _LegPrices:
    """Navigation legs priced by the bypass-time model in one batched ``predict``.

    Each leg's interval is ``[T - 2σ, T + 2σ]`` of its features (paper eq. 4), clipped at 0 s."""

    def __init__(self, model: Any):
        self.model = model
        self.rows: list = []
        self.mean: np.ndarray | None = None
        self.std: np.ndarray | None = None

    def add(self, poses: np.ndarray | None) -> int | None:
        if poses is None:
            return None
        self.rows.append(trajectory_features(poses))
        return len(self.rows) - 1

    def run(self) -> None:
        if self.rows:
            self.mean, self.std = self.model.predict(np.asarray(self.rows, dtype=float))

    def __getitem__(self, i: int | None) -> Interval:
        if i is None:
            return INFEASIBLE
        assert self.mean is not None and self.std is not None, "run() before reading a price"
        return duration_interval(self.mean[i], self.std[i])


def paper_options(k: Knowledge, pose: tuple[float, float, float], goal: tuple[float, float],
                  blocking_id: int | None, s: CostSettings) -> dict[str, OptionEstimate]:
    """Every option at this blockage with its cost interval (see the module docstring); with
    ``s.criterion == "expected"`` also each removal's fallback leg, which
    :func:`namo_bt.pricing.recourse_costs.price_with_recourse` reads.

    Two passes: the geometry of every option (paths, stock regions), then one batched GLR
    prediction for all their legs and the interval arithmetic."""
    here = np.array(pose[:2], dtype=float)
    # every option's routes are first read off the static map's (cached per goal), searched
    # on the option's own grid only when the static route is blocked there; each option's
    # routes trace the static route from here again, so this decision keeps the traces
    static = k.static_routes_to(goal)
    static = static.remembering() if static is not None else None
    routes = routes_to(GridPlanner(k.planning_grid(), spacing=k.estimators.blockage.waypoint_spacing),
                       goal, base=static)
    by_path = routes.path_from(here) if routes is not None else None
    plans = _removal_plans(k, here, goal, by_path, static)
    prices = _LegPrices(s.model)
    by_leg = prices.add(None if by_path is None else path_poses(by_path, float(pose[2])))
    legs = {mid: [prices.add(None if leg is None else path_poses(leg, heading))
                  for leg, heading in leg_headings(plan, float(pose[2]))] for mid, plan in plans.items()}
    # the recourse of M failed loads: the detour from the loading stand (expected criterion)
    fallback_legs = {mid: prices.add(_fallback_poses(routes, plan)) for mid, plan in plans.items()
                     if s.criterion == "expected"}
    prices.run()

    by_nav = prices[by_leg]
    removals = {mid: _removal_estimate(k, plan, [prices[i] for i in legs[mid]], by_nav, s)
                for mid, plan in sorted(plans.items())}
    c_ref = blockage_reference(removals, blocking_id, s.time_limit)
    by_p, by_hazards = path_risk(k, by_path, s)
    by_blocked = _blocked(by_p, c_ref)
    options = {BYPASS: OptionEstimate(BYPASS, by_nav + by_blocked, by_nav, by_p, by_blocked,
                                      path=by_path, hazards=by_hazards)}
    for _, est in sorted(removals.items()):
        est.blocked = _blocked(est.p_block, c_ref)
        assert est.c_mo is not None  # every removal option has its C_MO
        est.cost = est.c_mo + est.nav + est.blocked
        if est.removal is not None and est.removal.marker_id in fallback_legs:
            est.fallback = prices[fallback_legs[est.removal.marker_id]]
        options[est.name] = est
    return options


def _fallback_poses(routes: RoutesTo | None, plan: RemovalPlan) -> np.ndarray | None:
    """The poses of the detour from the plan's loading stand, facing the MO (None: no detour)."""
    if routes is None or plan.to_mo is None:
        return None
    path = routes.path_from(plan.approach)
    if path is None:
        return None
    mo = np.asarray(plan.mo, dtype=float) - np.asarray(plan.approach, dtype=float)
    return path_poses(path, math.atan2(mo[1], mo[0]))


def _removal_plans(k: Knowledge, here: np.ndarray, goal: tuple[float, float], by_path: Path | None,
                   static: RoutesTo | None) -> dict[int, RemovalPlan]:
    """The removal plan of every known MO whose removal opens a shorter way than the detour."""
    candidates = k.obstacles()
    if by_path is not None and static is not None and candidates:
        # an MO whose region no way shorter than the detour crosses cannot open a shorter way
        candidates = [t for t in candidates
                      if k.removal_lower_bound(t, here, static) < by_path.grid_length]
    plans = {}
    for track in candidates:
        plan = _removal_geometry(k, track, here, goal, by_path, static)
        if plan is not None:
            plans[track.marker_id] = plan
    return plans


def _removal_estimate(k: Knowledge, plan: RemovalPlan, leg_prices: list[Interval], by_nav: Interval,
                      s: CostSettings) -> OptionEstimate:
    """One removal option priced on its plan, without its blockage term yet."""
    to_mo, carry, after = leg_prices
    base = k.robot.base
    # the loaded legs as measured on this robot (namo-bench collect --drives loaded), never the
    # simulator's slip or drive noise: the back-out's spread is of loaded back-outs already
    plan = plan.priced({"approach": to_mo, "load": Interval.point(base.load_duration),
                        "backout": s.drive.backout(plan.reverse_time),
                        "carry": carry * s.drive.loaded_slowdown,
                        "unload": Interval.point(base.unload_duration), "after": after})
    t_mo = removal_time(plan)
    c_mo, success = removal_cost(t_mo, k.tracks[plan.marker_id], by_nav, s)
    p_block, hazards = path_risk(k, plan.after, s)
    return OptionEstimate(removal_option(plan.marker_id), INFEASIBLE, after, p_block,
                          Interval(0.0, 0.0), c_mo, t_mo, success, path=plan.after, removal=plan,
                          hazards=hazards)


def blockage_reference(removals: dict[int, OptionEstimate], blocking_id: int | None,
                       time_limit: float) -> Interval:
    """The C_MO an unseen MO on a way is priced at (paper eq. 7): that of the blocking MO, else
    the cheapest finite one, else the mission time limit (giving up) [s]."""
    ref = removals.get(blocking_id) if blocking_id is not None else None
    if ref is not None and ref.c_mo is not None and ref.c_mo.is_finite:
        return ref.c_mo
    finite = [e.c_mo for e in removals.values() if e.c_mo is not None and e.c_mo.is_finite]
    return min(finite, key=lambda iv: iv.mid) if finite else Interval(time_limit, time_limit)


def _removal_geometry(k: Knowledge, track: MoTrack, here: np.ndarray, goal: tuple[float, float],
                      by_path: Path | None, static: RoutesTo | None) -> RemovalPlan | None:
    """How one MO would be removed, or None when removing it opens no shorter way
    (``static``: the static map's routes to the goal, read first)."""
    spacing = k.estimators.blockage.waypoint_spacing
    planner = GridPlanner(k.planning_grid(exclude=[track.marker_id]), spacing=spacing)
    routes = routes_to(planner, goal, base=static)
    if routes is None:
        return None
    # cheap test first: the geodesic distance from here without this MO
    if by_path is not None and routes.distance(here) >= by_path.grid_length - 0.5 * spacing:
        return None
    return plan_removal(k, track, here, routes, planner, routes.cells_from(here))
