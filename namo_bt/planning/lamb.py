"""LaMB: visibility-aware navigation among movable obstacles, the planning of one decision.

Muguira-Iturralde, Curtis, Du, Kaelbling, Lozano-Pérez, *Visibility-Aware Navigation Among
Movable Obstacles*, ICRA 2023 (the authors' code: ``aidan-curtis/movo_manipulation``,
``planners/lamb.py``). Written here for this robot from the algorithm, no code copied.

On the lattice of :mod:`namo_bt.planning.lamb_lattice`, in this order:

1. **constrained A\\***: a move (its swept footprint cells) is allowed only through cells
   already seen, or cells the camera's cone sees from the poses earlier on the same path
   (each node keeps the union of the cones along the first path that reached it);
2. **relaxed A\\***: the same, but a move through unseen cells is allowed at the cost
   (unseen cells + 1) x step; the unseen cells that path needs are the ones to look at;
3. **tourist**: a constrained search for the nearest pose whose cone covers some of those
   cells (never driving into them); failing that, a pose that sees any unseen cell;
4. **through the movable obstacles**: with no relaxed path, a relaxed search that ignores the
   MOs (all but those marked impassable); the first MO on it is to be removed if the
   caller's back-chaining (``removable``: a stand, a placement, the transfer) finds a way
   and a path to the stand exists; else it is marked impassable and the search runs again,
   at most once per known MO.

The result is the path to execute now (to the goal, to a viewing pose, or to the removal's
stand), with the cost of finding it (expansions, lattice size, wall and CPU time).

Units: metres [m], seconds [s].
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from namo_bt.planning.lamb_lattice import HEADINGS, Lattice, from_bits

GOAL, VIEW, REMOVE, NONE = "goal", "view", "remove", "none"


@dataclass
class SearchStats:
    """What the searches of one decision cost."""

    searches: int = 0
    expansions: int = 0
    capped: int = 0  # searches stopped at max_expansions


@dataclass
class SearchResult:
    """One A* search: the states from start to the goal state (None: no path)."""

    states: list[int] | None
    expansions: int
    vision: int = 0  # what the path's cones see, with the seen cells
    cost: float = math.inf


def astar(lat: Lattice, start: int, seen: int, is_goal: Callable[[int], bool],
          h: Callable[[int], float], relaxed: bool = False, avoid: int = 0,
          max_expansions: int = 200_000) -> SearchResult:
    """A* on ``lat`` from ``start`` under the visibility constraint.

    Args:
        lat: the lattice
        start: start state
        seen: cells seen already (bit set)
        is_goal: goal test of a state
        h: heuristic [m] of a state (inf: prune)
        relaxed: a move into unseen cells costs (unseen cells + 1) x step instead of being refused
        avoid: cells no move may touch (bit set)
        max_expansions: the search gives up after this many expansions
    """
    g = {start: 0.0}
    parent: dict[int, int] = {}
    vision: dict[int, int] = {}
    closed: set[int] = set()
    heap = [(h(start), 0.0, start)]
    n = 0
    while heap:
        _, gs, s = heapq.heappop(heap)
        if s in closed:
            continue
        closed.add(s)
        n += 1
        p = parent.get(s)
        base = vision[p] if p is not None else seen
        cone = lat.cone(s)
        v = base if cone & ~base == 0 else base | cone
        vision[s] = v
        if is_goal(s):
            path = [s]
            while path[-1] in parent:
                path.append(parent[path[-1]])
            return SearchResult(path[::-1], n, v, gs)
        if n >= max_expansions:
            return SearchResult(None, -n, v)
        here = lat.footprint(s)
        for s2, step, moves in lat.successors(s):
            if s2 in closed:
                continue
            cost = step
            if moves:
                swept = here | lat.footprint(s2)
                if swept & avoid:
                    continue
                missing = swept & ~v
                if missing:
                    if not relaxed:
                        continue
                    cost = step * (missing.bit_count() + 1)
            g2 = gs + cost
            if g2 < g.get(s2, math.inf):
                hs = h(s2)
                if math.isfinite(hs):
                    g[s2] = g2
                    parent[s2] = s
                    heapq.heappush(heap, (g2 + hs, g2, s2))
    return SearchResult(None, n)


def swept_cells(lat: Lattice, states: list[int]) -> int:
    """The cells the footprint sweeps along ``states``."""
    bits = 0
    for s in states:
        bits |= lat.footprint(s)
    return bits


def distance_heuristic(lat: Lattice, to_goal: np.ndarray, scale: float = 0.92) -> Callable[[int], float]:
    """h(s) = ``scale`` x the geodesic distance [m] from the lattice point to the goal on a
    grid of fewer obstacles (``to_goal``: per fine cell, inf unreachable). The 8-connected
    octile distance overestimates a 16-direction lattice move by up to 8%, so ``scale`` 0.92
    keeps h admissible."""
    rows, cols = to_goal.shape
    ii, jj = np.mgrid[0:lat.ni, 0:lat.nj]
    d = to_goal[np.minimum(ii * lat.L, rows - 1), np.minimum(jj * lat.L, cols - 1)] * scale

    def h(s: int) -> float:
        return float(d.flat[s // 16])

    return h


def near_goal(lat: Lattice, goal_xy, tolerance: float) -> Callable[[int], bool]:
    """Goal test: the lattice point within ``tolerance`` [m] of ``goal_xy``, any heading."""
    gx, gy = float(goal_xy[0]), float(goal_xy[1])

    def test(s: int) -> bool:
        i, j, _ = lat.ijk(s)
        x, y = lat.xy(i, j)
        return math.hypot(x - gx, y - gy) <= tolerance

    return test


def near_stand(lat: Lattice, xy, nearest: float, farthest: float) -> Callable[[int], bool]:
    """Goal test: the lattice point between ``nearest`` and ``farthest`` [m] of ``xy``."""
    gx, gy = float(xy[0]), float(xy[1])

    def test(s: int) -> bool:
        i, j, _ = lat.ijk(s)
        x, y = lat.xy(i, j)
        return nearest < math.hypot(x - gx, y - gy) <= farthest

    return test


def tourist(lat: Lattice, start: int, seen: int, wanted: int, max_expansions: int) -> SearchResult:
    """The nearest pose (constrained path) whose cone sees some of the ``wanted`` cells,
    never driving into them. h(s) = max(0, distance to the nearest wanted cell − range)."""
    from scipy import ndimage

    want = _bool(wanted, lat)
    if not want.any():
        return SearchResult(None, 0)
    dist = ndimage.distance_transform_edt(~want) * lat.vres
    o = lat.static.origin

    def h(s: int) -> float:
        x, y, _ = lat.pose(s)
        a = min(max(int((y - o[1]) // lat.vres), 0), lat.na - 1)
        b = min(max(int((x - o[0]) // lat.vres), 0), lat.nb - 1)
        return max(0.0, float(dist[a, b]) - lat.range)

    return astar(lat, start, seen, lambda s: lat.cone(s) & wanted != 0, h, avoid=wanted,
                 max_expansions=max_expansions)


def _bool(bits: int, lat: Lattice) -> np.ndarray:
    return from_bits(bits, lat.n_cells).reshape(lat.na, lat.nb)


@dataclass
class LambResult:
    """What LaMB decided: ``kind`` goal (a path to the goal), view (to a viewing pose),
    remove (to the stand of MO ``mo``) or none; ``states`` on ``lattice``; the cost."""

    kind: str
    lattice: Lattice | None = None
    states: list[int] | None = None
    mo: int = -1
    impassable: list[int] = field(default_factory=list)
    stats: SearchStats = field(default_factory=SearchStats)
    wall: float = 0.0  # [s]
    cpu: float = 0.0  # [s]
    steps: list[str] = field(default_factory=list)  # which searches ran, with their outcome


def _search(stats: SearchStats, result: SearchResult, steps: list[str], what: str) -> SearchResult:
    stats.searches += 1
    stats.expansions += abs(result.expansions)
    if result.expansions < 0:
        stats.capped += 1
    steps.append(f"{what}:{'found' if result.states else 'none'}")
    return result


def _view_or_none(lat: Lattice, start: int, seen: int, needed: int, max_exp: int,
                  stats: SearchStats, steps: list[str]) -> SearchResult:
    """Tourist for ``needed`` cells, then for any unseen cell (the authors' fallback)."""
    view = _search(stats, tourist(lat, start, seen, needed & ~seen, max_exp), steps, "tourist")
    if view.states is None:
        unseen = ((1 << lat.n_cells) - 1) & ~seen
        view = _search(stats, tourist(lat, start, seen, unseen, max_exp), steps, "tourist_any")
    return view


def lamb(lattice_for: Callable[[frozenset[int]], Lattice], pose, goal_xy, seen_of: Callable[[Lattice], int],
         h_of: Callable[[Lattice], Callable[[int], float]], known: list[int], impassable: set[int],
         first_mo_on: Callable[[np.ndarray], int | None],
         stand_of: Callable[[int], tuple[float, float] | None],
         goal_tolerance: float = 0.1, max_expansions: int = 200_000,
         stand_tolerance: float = 0.6, stand_min: float = 0.3) -> LambResult:
    """One LaMB decision from ``pose`` (x, y, θ) to ``goal_xy``.

    Args:
        lattice_for: the lattice with the MOs of the given ids left out of its collision grid
        pose: the robot's pose (x [m], y [m], θ [rad])
        goal_xy: the goal [m]
        seen_of: the seen cells on a lattice (bit set)
        h_of: the goal heuristic of a lattice
        known: ids of the known MOs on the floor
        impassable: ids already marked impassable (not removable)
        first_mo_on: the first known MO whose region meets a polyline (N, 2), or None
        stand_of: the removal's back-chaining for an MO: the stand to load it from, None when
            it cannot be removed (no stand, placement or transfer)
        goal_tolerance: a lattice point this near the goal [m] ends the path
        stand_tolerance, stand_min: a lattice point this near a removal's stand, but not nearer
            than ``stand_min`` [m], ends the path to it (the removal's approach drives the rest)
        max_expansions: per search
    """
    wall0, cpu0 = time.perf_counter(), time.process_time()
    stats, steps = SearchStats(), list[str]()

    def done(kind: str, lat: Lattice | None = None, states=None, mo: int = -1,
             marked: set[int] | None = None) -> LambResult:
        return LambResult(kind, lat, states, mo, sorted(marked or impassable), stats,
                          time.perf_counter() - wall0, time.process_time() - cpu0, steps)

    lat = lattice_for(frozenset())
    start = lat.nearest_free(*pose)
    if start is None:
        steps.append("start:occupied")
        return done(NONE, lat)
    seen = seen_of(lat)
    at_goal, h = near_goal(lat, goal_xy, goal_tolerance), h_of(lat)
    found = _search(stats, astar(lat, start, seen, at_goal, h, max_expansions=max_expansions), steps, "constrained")
    if found.states is not None:
        return done(GOAL, lat, found.states)
    relaxed = _search(stats, astar(lat, start, seen, at_goal, h, relaxed=True, max_expansions=max_expansions),
                      steps, "relaxed")
    if relaxed.states is not None:
        view = _view_or_none(lat, start, seen, swept_cells(lat, relaxed.states), max_expansions, stats, steps)
        return done(VIEW, lat, view.states) if view.states is not None else done(NONE, lat)
    # through the MOs: the first one in the way is removed, or marked impassable
    marked = set(impassable) & set(known)
    while len(marked) < len(known):
        through_lat = lattice_for(frozenset(set(known) - marked))
        s0 = through_lat.nearest_free(*pose)
        if s0 is None:
            break
        through = _search(stats, astar(through_lat, s0, seen_of(through_lat), near_goal(through_lat, goal_xy, goal_tolerance),
                                       h_of(through_lat), relaxed=True, max_expansions=max_expansions),
                          steps, "through_mos")
        if through.states is None:
            break
        xy = np.array([through_lat.pose(s)[:2] for s in through.states])
        mo = first_mo_on(xy)
        if mo is None or mo in marked:
            break
        stand = stand_of(mo)
        if stand is not None:
            to_stand = near_stand(lat, stand, stand_min, stand_tolerance)
            h0 = _euclid(lat, stand)
            p = _search(stats, astar(lat, start, seen, to_stand, h0, max_expansions=max_expansions), steps, "to_stand")
            if p.states is not None:
                return done(REMOVE, lat, p.states, mo, marked)
            pr = _search(stats, astar(lat, start, seen, to_stand, h0, relaxed=True, max_expansions=max_expansions),
                         steps, "to_stand_relaxed")
            if pr.states is not None:
                view = _view_or_none(lat, start, seen, swept_cells(lat, pr.states), max_expansions, stats, steps)
                if view.states is not None:
                    return done(VIEW, lat, view.states, marked=marked)
        steps.append(f"impassable:{mo}")
        marked.add(mo)
    return done(NONE, lat, marked=marked)


def _euclid(lat: Lattice, xy) -> Callable[[int], float]:
    gx, gy = float(xy[0]), float(xy[1])

    def h(s: int) -> float:
        i, j, _ = lat.ijk(s)
        x, y = lat.xy(i, j)
        return math.hypot(x - gx, y - gy)

    return h


# ---------------------------------------------------------------------- execution


@dataclass(frozen=True)
class Segment:
    """One part of executing a lattice path: drive along ``vertices`` (N, 2) [m] (N = 1: no
    drive), then turn in place to ``face`` [rad] (None: no turn)."""

    vertices: np.ndarray
    face: float | None
    index: tuple[int, int]  # the states it covers (first, last), indices into the path


def segments(lat: Lattice, states: list[int]) -> list[Segment]:
    """The lattice path as drives and turns in place: a turn in place between two forward
    moves that turns one way only is a corner of the drive (the follower takes it); one that
    turns back and forth (a look around), starts the path or ends it, is executed as turns in
    place to each heading where it reverses, then to its last (a turn at the start is where the
    plan looks before its first move: the follower would otherwise set off curving, and the
    executor would find the first step unseen)."""
    out: list[Segment] = []
    pts: list[tuple[float, float]] = [lat.pose(states[0])[:2]]
    first = 0
    n = len(states)
    idx = 0
    while idx < n - 1:
        # a run of turns in place from idx
        j = idx
        while j < n - 1 and states[j + 1] // 16 == states[j] // 16:
            j += 1
        if j > idx:
            ks = [lat.ijk(states[t])[2] for t in range(idx, j + 1)]
            diffs = [((b - a + 8) % 16) - 8 for a, b in zip(ks, ks[1:], strict=False)]
            monotone = all(d > 0 for d in diffs) or all(d < 0 for d in diffs)
            if not monotone or j == n - 1 or idx == 0:
                faces = [ks[t] for t in range(1, len(ks) - 1) if diffs[t - 1] * diffs[t] < 0] + [ks[-1]]
                for fk in faces:
                    out.append(Segment(np.array(pts), float(HEADINGS[fk]), (first, j)))
                    pts = [pts[-1]]
                    first = j
            idx = j
            continue
        pts.append(lat.pose(states[idx + 1])[:2])
        idx += 1
    if len(pts) > 1 or not out:
        out.append(Segment(np.array(pts), None, (first, n - 1)))
    return out
