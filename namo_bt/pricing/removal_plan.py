"""The removal plan of one MO: the geometry T_MO is priced on and the leaves execute (paper 4.3).

A removal is: drive to the loading stand in front of the MO (``approach``), load it, reverse
straight back with it until the loaded footprint is free (``backout``), carry it to a stock
region (``carry``, ending at the unload ``stand``), put it down (``stock``), and go on to the goal
(``after``). :func:`plan_removal` makes that plan once, at the estimate; EstimateOptions prices
each leg (:attr:`RemovalPlan.predicted`) and hands the plan through a port to ApproachMO and
the carry's leaves (BackOut, TakeStock, NudgeForTurn, CarryToStand), which follow it and
replan only a leg the world has changed under.

Units: metres [m], seconds [s], radians [rad]; the map frame (REP-103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from namo_bt.estimators.interval import Interval
from namo_bt.planning.clearance import DEFAULT_BAND, clearance_at
from namo_bt.planning.paths import GridPlanner, Path, snap_to_free
from namo_bt.planning.routes import RoutesTo
from namo_bt.planning.stock import StockPose, find_stock_pose

if TYPE_CHECKING:
    from namo_bt.knowledge import Knowledge, MoTrack

LOAD_GAP = 0.2  # [m] between the robot's front and the MO's face when loading (within reach)
BACKOUT_MIN, BACKOUT_MAX = 0.0, 1.5  # [m] reversed with the MO out of a tight spot
BACKOUT_STEP = 0.05  # [m] resolution of the back-out search
APPROACH_DISC_SLACK = 0.1  # [m] the approach keeps this much inside the stand-off from the MO centre
STOCK_BATCH = 32  # stock candidates whose passage widths are checked at a time (best first)
STOCK_UNLOAD_SLACK = 0.35  # [m] room for the robot's unload position error beside the opened way
DROP_SLACK = 0.2  # [m] the dropped MO is kept out of by this much more when checking the way on
#: (the robot stops within its goal tolerance of the stand, and the MO lands as far off its stock pose)
CARRY_MARGIN = 0.05  # [m] added to the loaded footprint's radius
CARRY_SNAP = 0.5  # [m] a carry leg may start this far from a free cell of the loaded grid (beside a wall)
STAND_STEP = math.radians(15.0)  # [rad] a loading stand is turned about its MO in these steps
STAND_TURN_MAX = math.radians(90.0)  # [rad] at most this far from the side the route comes from


@dataclass(frozen=True)
class RemovalPlan:
    """How one MO is removed: the plan EstimateOptions prices and the removal leaves follow.

    Args:
        marker_id: the MO
        start: where the robot stood when the plan was made [m]
        mo: the MO's estimated centre the plan was made for [m]
        approach: where the robot stands to load, facing the MO [m]
        backout: where it reverses to with the MO before turning [m]
        stock: where the MO is put down (None: no stock region, removal infeasible)
        stand: where the robot stands to unload [m]
        to_mo: the path to the approach stand (None: no path)
        carry: the path from the back-out point to the unload stand (None: no path)
        after: the path from the unload stand to the goal once the MO is gone
        through: the route (N, 2) from the approach stand to the goal that the stock region keeps
            clear of
        reverse_time: the back-out's duration [s]
        predicted: each leg's predicted duration interval [s] by name (``approach``, ``load``,
            ``backout``, ``carry``, ``unload``, ``after``, the order they are executed in),
            filled in by the estimate
    """

    marker_id: int
    start: np.ndarray
    mo: np.ndarray
    approach: np.ndarray
    backout: np.ndarray
    stock: StockPose | None
    stand: np.ndarray | None
    to_mo: Path | None
    carry: Path | None
    after: Path | None
    through: np.ndarray | None = None
    reverse_time: float = 0.0
    predicted: dict[str, Interval] = field(default_factory=dict, compare=False)

    @property
    def feasible(self) -> bool:
        """A stock region, and a path for every leg."""
        return self.stock is not None and None not in (self.to_mo, self.carry, self.after)

    def priced(self, predicted: dict[str, Interval]) -> "RemovalPlan":
        """The same plan with its legs' predicted intervals."""
        return replace(self, predicted=dict(predicted))

    def with_stock(self, stock: StockPose, stand: np.ndarray, carry: Path, backout: np.ndarray) -> "RemovalPlan":
        """The plan with the stock region and carry leg replanned (the rest unchanged)."""
        return replace(self, stock=stock, stand=stand, carry=carry, backout=backout)

    def to_dict(self) -> dict:
        """The plan's poses and predicted legs as plain data (events and report)."""
        def xy(a: Any) -> list | None:
            return None if a is None else [round(float(v), 3) for v in np.asarray(a).reshape(-1)[:2]]
        return {"mo": self.marker_id, "approach": xy(self.approach), "backout": xy(self.backout),
                "stock": None if self.stock is None else xy(self.stock.xy), "stand": xy(self.stand),
                "predicted": {n: iv.to_list() for n, iv in self.predicted.items()}}


def standoff(k: Knowledge) -> float:
    """Robot-centre to MO-centre distance when loading or carrying [m]."""
    return k.robot_radius + 0.5 * k.estimators.mo_size.mu + LOAD_GAP


def unload_standoff(k: Knowledge) -> float:
    """Robot-centre to drop-point distance when unloading [m]: mid-way in the robot's accepted
    band [radius + size/2, load_reach + size/2]."""
    return 0.5 * k.estimators.mo_size.mu + 0.5 * (k.robot_radius + k.robot.base.load_reach)


def stock_clearance(k: Knowledge) -> float:
    """How far a dropped MO must stay from the route it was removed from [m]: beyond the
    planner's dilated region around it (MO radius + clearance), plus room for the robot's
    unload position error, so the removal does not close the way it opened."""
    return k.mo_radius + k.clearance + STOCK_UNLOAD_SLACK


def carried_radius(k: Knowledge) -> float:
    """Footprint radius of the robot carrying an MO on its lift [m]."""
    return max(k.robot_radius, abs(k.robot.base.carry_offset) + k.mo_radius) + CARRY_MARGIN


def carry_grid(k: Knowledge, marker_id: int, lidar: bool = True):
    """The planning grid for the loaded footprint, without the carried MO (and, without
    ``lidar``, without the lidar's obstacle layer)."""
    return k.planning_grid(exclude=[marker_id], extra_radius=carried_radius(k) - k.robot_radius, lidar=lidar)


def approach_grid(k: Knowledge, track: MoTrack):
    """The grid the approach drives on: without the MO's belief region, but with a disc just
    inside the stand-off around its centre, so a path ends in front of the MO, not through it."""
    from namo_bt.estimators.observation import Ellipse

    grid = k.planning_grid(exclude=[track.marker_id])
    return grid.with_regions([Ellipse(track.mean, (0.0, 0.0), 0.0)], standoff(k) - APPROACH_DISC_SLACK)


def approach_point(mo_xy: Any, from_xy: Any, off: float) -> np.ndarray:
    """Point at ``off`` [m] from the MO centre towards ``from_xy`` (where to stand to load)."""
    mo = np.asarray(mo_xy, dtype=float).reshape(2)
    d = np.asarray(from_xy, dtype=float).reshape(2) - mo
    n = float(np.hypot(*d))
    u = d / n if n > 1e-9 else np.array([1.0, 0.0])
    return mo + off * u


def approach_along(route: np.ndarray | None, mo_xy: Any, here: np.ndarray, off: float) -> np.ndarray:
    """Where to stand to load an MO: on the side the route that its removal opens comes from.

    The last point (N, 2) of ``route`` before it first comes within ``off`` of the MO gives the
    direction; without such a route, the robot's side. The point is ``off`` [m] from the MO.
    """
    mo = np.asarray(mo_xy, dtype=float)
    side = here
    if route is not None and len(route) > 1:
        d = np.hypot(*(np.asarray(route) - mo).T)
        near = np.flatnonzero(d <= off)
        if len(near) and near[0] > 0:
            side = route[near[0] - 1]
    return approach_point(mo, side, off)


def clear_stand(grid, mo_xy: Any, stand: np.ndarray, band: float = DEFAULT_BAND) -> np.ndarray:
    """The loading stand turned about the MO, in steps of ``STAND_STEP`` [rad] either way up to
    ``STAND_TURN_MAX``, until it keeps ``band`` [m] of clearance on ``grid`` (the planning
    grid without this MO): an MO beside a shelf corner is loaded from the open side, not from a
    stand the robot can only reach by brushing the shelf. The nearest turn that clears wins;
    with none, the stand of most clearance."""
    mo = np.asarray(mo_xy, dtype=float).reshape(2)
    d = np.asarray(stand, dtype=float).reshape(2) - mo
    off, a0 = float(np.hypot(*d)), math.atan2(d[1], d[0])
    turns = [0.0] + [sgn * k * STAND_STEP for k in range(1, int(STAND_TURN_MAX / STAND_STEP) + 1)
                     for sgn in (1.0, -1.0)]
    cands = mo + off * np.column_stack([np.cos(a0 + np.array(turns)), np.sin(a0 + np.array(turns))])
    clear = np.where(grid.is_free(cands), clearance_at(grid, cands), -1.0)
    ok = np.flatnonzero(clear >= band - 1e-9)
    return cands[ok[0]] if len(ok) else cands[int(np.argmax(clear))]


def drop_standpoint(stock: StockPose, off: float) -> np.ndarray:
    """Where the robot stands to unload: ``off`` [m] behind the drop point along the carry."""
    return stock.xy - off * np.array([math.cos(stock.theta), math.sin(stock.theta)])


def backout_point(mo_xy: Any, approach: np.ndarray, grid, robot_grid=None) -> np.ndarray:
    """Where the loaded robot may turn: straight back from the MO until its loaded footprint is
    free on ``grid`` (at least ``BACKOUT_MIN``, at most ``BACKOUT_MAX`` metres) [m].

    The line back ends where the robot itself no longer fits on ``robot_grid`` (the unloaded
    robot's grid, when given): a back-out parallel to a wall never frees the loaded footprint,
    and reversing on would take the robot and the MO it carries into the next wall. Without a
    free point, the point nearest to free space on ``grid`` wins (the carry leg starts there)."""
    away = approach - np.asarray(mo_xy, dtype=float)
    away = away / max(float(np.hypot(*away)), 1e-9)
    steps = np.arange(BACKOUT_MIN, BACKOUT_MAX + 1e-9, BACKOUT_STEP)
    candidates = approach + steps[:, None] * away
    if robot_grid is not None:
        fits = robot_grid.is_free(candidates)
        if fits[0]:
            candidates = candidates[: int(np.argmin(fits)) if not fits.all() else len(candidates)]
    free = np.flatnonzero(grid.is_free(candidates))
    if len(free):
        return candidates[free[0]]
    gap = [float(np.hypot(*(q - c))) if (q := snap_to_free(grid, c, CARRY_SNAP)) is not None else math.inf
           for c in candidates]
    return candidates[int(np.argmin(gap))] if math.isfinite(min(gap)) else candidates[-1]


def backout_time(k: Knowledge, distance: float) -> float:
    """Time to reverse ``distance`` metres from rest to rest at the reverse speed [s]."""
    return reverse_time(k.robot.base, distance)


def reverse_time(b: Any, distance: float) -> float:
    """The spec's rest-to-rest time [s] to reverse ``distance`` [m] at ``b.reverse_speed``
    within ``b.max_linear_accel`` (``b``: a :class:`namo_bt.config.BaseConfig`)."""
    v, a = min(b.max_linear_speed, b.reverse_speed), b.max_linear_accel
    if distance <= v * v / a:
        return 2.0 * math.sqrt(distance / a)
    return distance / v + v / a


def carry_leg(carrier: GridPlanner, stock: StockPose, backout: np.ndarray, stand: np.ndarray) -> Path | None:
    """The carry path from the back-out point to the unload stand, traced back in the stock
    search (rooted at the back-out point) when the stand lies in its window; planned otherwise."""
    g = snap_to_free(carrier.grid, stand, carrier.snap_radius)
    search = stock.search
    found = search.cells_to(g) if search is not None and g is not None else None
    if search is None or g is None or found is None:
        return carrier.plan(backout, stand)
    cells, cost = found
    return carrier.build(cells, cost, search.start, g, backout, stand)


def way_on_after_unload(k: Knowledge, marker_id: int, stock: StockPose, stand: np.ndarray,
                        goal: np.ndarray, routes: RoutesTo | None = None) -> bool:
    """Whether the robot, standing at ``stand`` once the MO is down at ``stock``, still has a
    way to ``goal`` around it: a stock region in a corner behind the robot, or across the one
    passage on, would leave it boxed in (the MO is drawn dilated like a known MO, plus
    ``DROP_SLACK`` for where the drop really lands). ``routes`` (to the goal on a grid with no
    fewer free cells) answers without a search when its route from the stand misses the MO."""
    from namo_bt.estimators.observation import Ellipse

    grid = k.planning_grid(exclude=[marker_id]).with_regions(
        [Ellipse(stock.xy, (0.0, 0.0), 0.0)], k.mo_radius + k.clearance + DROP_SLACK)
    planner = GridPlanner(grid, spacing=k.estimators.blockage.waypoint_spacing)
    if routes is not None and route_stays_free(routes, planner, stand, goal):
        return True
    return planner.reaches(stand, goal)


def route_stays_free(routes: RoutesTo, planner: GridPlanner, start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether the route of ``routes`` to ``goal`` from where ``planner`` would start (``start``
    snapped to its grid) crosses only free cells of ``planner``'s grid, whose free cells the
    routes' grid all has: then that grid has the way too (``planner.reaches``). False when that
    cannot be told without a search (no free start, ``goal`` not free, the routes lead
    elsewhere, or the routes' grid is not the emptier one)."""
    grid, base = planner.grid, routes.planner.grid
    if base.shape != grid.shape or base.origin != grid.origin or (base.occupied & ~grid.occupied).any():
        return False
    s = snap_to_free(grid, start, planner.snap_radius)
    g = np.asarray(goal, dtype=float).reshape(1, 2)
    if s is None or not grid.is_free(g)[0]:
        return False
    if tuple(v[0] for v in grid.world_to_cell(routes.goal)) != tuple(v[0] for v in grid.world_to_cell(g)):
        return False
    found = routes.route(s)
    return found is not None and not grid.occupied[found[1][:, 0], found[1][:, 1]].any()


def stock_and_carry(k: Knowledge, track: MoTrack, backout: np.ndarray, through: np.ndarray,
                    grid, routes: RoutesTo | None = None) -> tuple[StockPose, np.ndarray, Path | None] | None:
    """A stock region for the MO seen from ``backout`` and the carry leg to its unload stand.

    ``through`` (N, 2) is the way the robot takes after the removal, ending at the goal, which
    the stock region keeps clear of; the robot must have a way on to the goal from the unload
    stand with the MO down (:func:`way_on_after_unload`, which ``routes`` to that goal, when
    given, can answer without a search). ``grid`` is :func:`carry_grid`. None when there is no
    stock region."""
    off = unload_standoff(k)
    goal = np.asarray(through, dtype=float).reshape(-1, 2)[-1]

    def leaves_a_way_on(stock: StockPose) -> bool:
        return way_on_after_unload(k, track.marker_id, stock, drop_standpoint(stock, off), goal, routes)

    stock = find_stock_pose(grid, k.static, track.mean, backout, through, k.mo_radius,
                            k.robot_radius, path_clearance=stock_clearance(k), batch=STOCK_BATCH,
                            accept=leaves_a_way_on)
    if stock is None:
        return None
    stand = drop_standpoint(stock, off)
    spacing = k.estimators.blockage.waypoint_spacing
    carry = carry_leg(GridPlanner(grid, spacing=spacing, snap_radius=CARRY_SNAP), stock, backout, stand)
    return stock, stand, carry


def plan_removal(k: Knowledge, track: MoTrack, here: np.ndarray, routes: RoutesTo,
                 planner: GridPlanner, opened: np.ndarray | None = None) -> RemovalPlan:
    """Approach, load, back out, carry to a stock region, unload, go on: the plan of T_MO.

    ``planner`` plans on the grid without this MO and ``routes`` leads to the goal on it;
    ``opened`` is the route (N, 2) from here that the removal opens (the approach is on its
    side). The carry leg is planned for the loaded footprint (:func:`carried_radius`) from the
    back-out point, so a stock region is only found where the loaded robot can go. ``stock`` is
    None when there is none (removal infeasible).
    """
    here = np.asarray(here, dtype=float).reshape(2)
    approach = clear_stand(planner.grid, track.mean, approach_along(opened, track.mean, here, standoff(k)))
    grid = carry_grid(k, track.marker_id)
    backout = backout_point(track.mean, approach, grid, planner.grid)
    reverse = backout_time(k, float(np.hypot(*(backout - approach))))
    to_mo = (routes.path_along(here, opened, approach) if opened is not None
             else planner.plan(here, approach))
    through = routes.cells_from(approach)
    plan = RemovalPlan(track.marker_id, here.copy(), np.asarray(track.mean, dtype=float).copy(),
                       approach, backout, None, None, to_mo, None, None, through, reverse)
    if to_mo is None or through is None:
        return plan
    found = stock_and_carry(k, track, backout, through, grid, routes)
    if found is None:
        return plan
    stock, stand, carry = found
    after = routes.path_from(stand)
    if carry is None or after is None:
        return plan  # no way there or on from there: infeasible like no stock region
    return replace(plan, stock=stock, stand=stand, carry=carry, after=after)


def leg_is_clear(grid, path: Path | None, end_slack: float = 0.3, step: float = 0.05) -> bool:
    """True when ``path`` still runs through free cells of ``grid`` (nothing new on it).

    The path is sampled every ``step`` [m]; the first and last ``end_slack`` [m] are not
    checked, because a leg may start or end snapped from an occupied cell (the robot beside a
    wall, the stand beside the MO)."""
    if path is None:
        return False
    v = np.asarray(path.vertices, dtype=float).reshape(-1, 2)
    seg = np.hypot(*np.diff(v, axis=0).T)
    total = float(seg.sum())
    if total <= 2 * end_slack:
        return True
    s = np.arange(end_slack, total - end_slack + 1e-9, step)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    pts = np.column_stack([np.interp(s, cum, v[:, 0]), np.interp(s, cum, v[:, 1])])
    return bool(grid.is_free(pts).all())


def stock_occupied(k: Knowledge, plan: RemovalPlan) -> bool:
    """Whether another known MO now lies where the plan puts its MO down."""
    if plan.stock is None:
        return True
    xy = plan.stock.xy
    return any(float(np.hypot(*(np.asarray(t.mean) - xy))) < 2.0 * k.mo_radius
               for t in k.obstacles(exclude=[plan.marker_id]))
