"""LaMB's A* against a plain Dijkstra over the lattice's own successors (everything seen): the
same least cost with or without the heuristic, the path's moves summing to it, each state
expanded once, the cap counting expansions exactly; and the goal test by distance in x and y."""

from __future__ import annotations

import heapq
import math

import pytest

from namo_bt.planning import lamb as L
from test_plan_lamb_search import GOAL, START, Corridor, _all_seen


def _dijkstra(lat, start, is_goal):
    best, heap = {start: 0.0}, [(0.0, start)]
    while heap:
        d, s = heapq.heappop(heap)
        if d > best[s]:
            continue
        if is_goal(s):
            return d
        for s2, step, _ in lat.successors(s):
            if d + step < best.get(s2, math.inf):
                best[s2] = d + step
                heapq.heappush(heap, (d + step, s2))
    return math.inf


@pytest.mark.parametrize("goal, theta", [(GOAL, 0.0), ((3.4, 1.0), math.pi), ((0.9, 0.45), 2.0)])
def test_astar_finds_the_least_cost_path_like_dijkstra(goal, theta):
    lat = Corridor().lattice_for(frozenset())
    s0 = lat.nearest_free(START[0], START[1], theta)
    at = L.near_goal(lat, goal, 0.1)
    want = _dijkstra(lat, s0, at)
    for h in (lambda s: 0.0, L._euclid(lat, goal)):
        found = L.astar(lat, s0, _all_seen(lat), at, h)
        assert found.cost == pytest.approx(want)
        steps = [dict((b, c) for b, c, _ in lat.successors(a))[b] for a, b in zip(found.states, found.states[1:], strict=False)]
        assert sum(steps) == pytest.approx(want) and at(found.states[-1]) and found.states[0] == s0


def test_each_state_is_expanded_once_and_the_cap_counts_expansions():
    lat = Corridor().lattice_for(frozenset())
    s0 = lat.nearest_free(*START)
    asked = []

    def never(s):
        asked.append(s)
        return False

    r = L.astar(lat, s0, _all_seen(lat), never, lambda s: 0.0)
    assert r.states is None and len(asked) == len(set(asked)) == r.expansions
    asked.clear()
    capped = L.astar(lat, s0, _all_seen(lat), never, lambda s: 0.0, max_expansions=4)
    assert len(asked) == 4 and capped.expansions == -4


def test_the_goal_test_measures_both_coordinates():
    lat = Corridor().lattice_for(frozenset())
    s = lat.state(10, 30, 3)
    x, y, _ = lat.pose(s)
    assert not L.near_goal(lat, (x, y + 0.3), 0.25)(s) and not L.near_goal(lat, (x + 0.3, y), 0.25)(s)
    assert not L.near_goal(lat, (x + 0.2, y + 0.2), 0.25)(s) and L.near_goal(lat, (x + 0.15, y + 0.15), 0.25)(s)
