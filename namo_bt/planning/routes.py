"""Routes to one goal: one search rooted at the goal answers the path from any start.

:class:`RoutesTo` is one Dijkstra (``MCP_Geometric``) rooted at the goal, after which the path
from any start is a traceback; :class:`SharedRoutes` reads the routes of a grid with fewer
obstacles (the static map) as long as they stay free on this one, and searches only when they do
not (a shortest route on a grid with fewer obstacles that stays free is a shortest route on the
fuller grid). Both come from :func:`routes_to`.

Units: metres [m]; lengths in cells where said.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from skimage.graph import MCP_Geometric

from namo_bt.planning.collision import polyline_free
from namo_bt.planning.paths import GridPlanner, Path, path_length, snap_to_free

class RoutesTo:
    """Shortest paths from anywhere to one goal (from :func:`routes_to`)."""

    def __init__(self, planner: GridPlanner, mcp: MCP_Geometric, cum: np.ndarray, goal: np.ndarray,
                 goal_in: np.ndarray, remember: bool = True):
        self.planner, self._mcp, self._cum = planner, mcp, cum
        self.goal, self._goal_in = goal, goal_in
        self._traces: dict[tuple[int, int], tuple[np.ndarray, float]] | None = {} if remember else None

    @property
    def cum(self) -> np.ndarray:
        """Cumulative cost [cells] to the goal of every cell (inf where it cannot be reached)."""
        return self._cum

    def remembering(self) -> "RoutesTo":
        """The same routes (the search is shared, not repeated), keeping each traced route in a
        memory of their own: for routes kept without one (a whole mission's), while one
        decision asks for the route from the same cell several times."""
        return RoutesTo(self.planner, self._mcp, self._cum, self.goal, self._goal_in, remember=True)

    def _trace(self, s: np.ndarray) -> tuple[np.ndarray, float] | None:
        """Cells (K, 2) [row, col] from the free point ``s`` to the goal and their length
        [cells], or None when the goal is unreachable from it (kept per start cell: an option
        asks for the route from one point several times)."""
        (sr,), (sc,) = self.planner.grid.world_to_cell(s)
        key = (int(sr), int(sc))
        if self._traces is not None and key in self._traces:
            return self._traces[key]
        cost = float(self.cum[key])
        if not math.isfinite(cost):
            return None
        found = np.asarray(self._mcp.traceback(key), dtype=np.int64)[::-1], cost
        if self._traces is not None:
            self._traces[key] = found
        return found

    def route(self, start: Any) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """(start snapped to a free cell, cells (K, 2) from it to the goal, length [cells], the
        goal as snapped), or None."""
        p = self.planner
        s = snap_to_free(p.grid, np.asarray(start, dtype=float).reshape(2), p.snap_radius)
        if s is None:
            return None
        found = self._trace(s)
        return None if found is None else (s, found[0], found[1], self.goal)

    def distance(self, xy: Any) -> float:
        """Octile geodesic distance [m] from ``xy`` (snapped) to the goal; inf if none."""
        p = snap_to_free(self.planner.grid, xy, self.planner.snap_radius)
        if p is None:
            return math.inf
        (r,), (c,) = self.planner.grid.world_to_cell(p)
        return float(self.cum[int(r), int(c)]) * self.planner.grid.resolution

    def cells_from(self, start: Any) -> np.ndarray | None:
        """The raw grid path from ``start`` to the goal as cell centres (K, 2) [m], not
        smoothed (cheap: for tests against the route, not for following), or None."""
        found = self.route(start)
        if found is None:
            return None
        cells = found[1]
        return self.planner.grid.cell_to_world(cells[:, 0], cells[:, 1])

    def path_along(self, start: Any, route: np.ndarray, upto: Any) -> Path | None:
        """The smoothed path from ``start`` along ``route`` (its cell centres from
        :meth:`cells_from`) to the route point nearest ``upto``, ending exactly at ``upto``
        when the last step there is free.

        The first part of a shortest route to the goal is itself a shortest path to any point
        on it, so the way to a point beside the route costs no further search."""
        grid = self.planner.grid
        route = np.asarray(route, dtype=float).reshape(-1, 2)
        s = np.asarray(start, dtype=float).reshape(2)
        end = np.asarray(upto, dtype=float).reshape(2)
        i = int(np.argmin(np.hypot(*(route - end).T)))
        prefix = route[: i + 1]
        g = end if polyline_free(grid, np.vstack([prefix[-1:], end[None]])) else prefix[-1]
        rows, cols = grid.world_to_cell(prefix)
        cells = np.stack([rows, cols], axis=1)
        length = path_length(prefix) / grid.resolution
        return self.planner.build(cells, length, s, g, s, end)

    def path_from(self, start: Any) -> Path | None:
        """The smoothed shortest path from ``start`` to the goal, or None."""
        s_in = np.asarray(start, dtype=float).reshape(2)
        found = self.route(s_in)
        if found is None:
            return None
        s, cells, cost, goal = found
        return self.planner.build(cells, cost, s, goal, s_in, self._goal_in)


class SharedRoutes(RoutesTo):
    """Routes to a goal on one planner's grid, answered from routes searched on a grid with
    fewer obstacles (``base``: every cell free here is free there) while that can be exact.

    A shortest route on the emptier grid that crosses no cell occupied here is a shortest
    route here too, since every route here is also a route there. Only when a query's route
    is blocked here is this grid searched (once, then used for every later query). At a
    blockage most options' routes are the static map's own: removing an MO gives back the
    static route, so pricing that option costs a traceback instead of a search.

    Args:
        planner: the planner of this grid (smoothing, snapping, the fallback search)
        base: routes to the same goal on the emptier grid of the same geometry
    """

    def __init__(self, planner: GridPlanner, base: RoutesTo):
        if planner.grid.shape != base.planner.grid.shape or planner.grid.origin != base.planner.grid.origin:
            raise ValueError("base routes must be on a grid of the same geometry")
        self.planner, self.base = planner, base
        self.goal, self._goal_in = base.goal, base._goal_in
        self._own: RoutesTo | None = None
        self._searched = False
        self._traces: dict = {}
        # the goal itself occupied here: base's routes all end in a blocked cell
        self._goal_blocked = bool(planner.grid.occupied[planner.grid.world_to_cell(base.goal)].any())

    @property
    def searched(self) -> bool:
        """Whether this grid had to be searched (a route on ``base`` was blocked here)."""
        return self._searched

    @property
    def cum(self) -> np.ndarray:
        """Cumulative cost [cells] to the goal of every cell (searches this grid)."""
        own = self._search()
        return own.cum if own is not None else np.full(self.planner.grid.shape, np.inf)

    def _search(self) -> RoutesTo | None:
        if not self._searched:
            self._searched = True
            self._own = routes_to(self.planner, self._goal_in)
        return self._own

    def route(self, start: Any):
        """See :meth:`RoutesTo.route`: from ``base`` while its route is free here."""
        p = self.planner
        s = snap_to_free(p.grid, np.asarray(start, dtype=float).reshape(2), p.snap_radius)
        if s is None:
            return None
        if not self._searched and not self._goal_blocked:
            key = tuple(int(v[0]) for v in p.grid.world_to_cell(s))
            if key not in self._traces:
                self._traces[key] = self.base._trace(s)
            found = self._traces[key]
            if found is None:
                return None  # unreachable on the emptier grid, so unreachable here
            cells, cost = found
            if not p.grid.occupied[cells[:, 0], cells[:, 1]].any():
                return s, cells, cost, self.goal
        own = self._search()
        return None if own is None else own.route(s)

    def distance(self, xy: Any) -> float:
        """See :meth:`RoutesTo.distance`."""
        found = self.route(xy)
        return math.inf if found is None else found[2] * self.planner.grid.resolution


def routes_to(planner: GridPlanner, goal: Any, base: RoutesTo | None = None,
              remember: bool = True) -> RoutesTo | None:
    """One Dijkstra rooted at ``goal``; then the path from any start is a traceback.

    Several queries to one goal on one grid (the detour, the path after a removal, from
    the unload stand) cost one search instead of one each. None when the goal is occupied
    with no free cell within the snap radius.

    With ``base``, routes to the same goal searched on a grid whose free cells include all
    of ``planner``'s grid (the static map, without MOs), no search is made until a query's route
    on ``base`` crosses a cell ``planner``'s grid has occupied (:class:`SharedRoutes`).
    ``remember`` keeps each traced route for the next query from the same cell (off for
    routes kept for a whole mission, whose starts rarely repeat).
    """
    if base is not None:
        return SharedRoutes(planner, base)
    g_in = np.asarray(goal, dtype=float).reshape(2)
    g = snap_to_free(planner.grid, g_in, planner.snap_radius)
    if g is None:
        return None
    (gr,), (gc,) = planner.grid.world_to_cell(g)
    mcp = MCP_Geometric(planner.costs, fully_connected=True)
    cum, _ = mcp.find_costs([(int(gr), int(gc))])
    return RoutesTo(planner, mcp, cum, g, g_in, remember)
