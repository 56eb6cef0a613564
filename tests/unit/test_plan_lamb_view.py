"""LaMB's viewing searches and bookkeeping: the tourist stops at its expansion cap and takes the
nearest viewing pose (as a search without a heuristic does), the fallback looks at cells not
seen yet, a search that found nothing without expanding is not counted as capped, a
decision's wall and CPU times are its own, and the distance heuristic on a lattice whose last
points sit on the grid's last cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fixtures_world import corridor_grid
from namo_bt.planning import lamb as L
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import Lattice
from test_plan_lamb_search import MO, Corridor, _decide, _start_seen


def _l_corridor():
    """An L: west-east along the south, north up the east end (tests/unit/test_plan_lamb.py)."""
    grid = corridor_grid(6.0, 6.0, wall=(0.0, 4.6, 1.4, 6.0))
    lat = Lattice(grid.inflate(0.35), grid, [], 0.32, 0.3, 1.2, 6.0)
    seen = lat.disc(0.6, 0.7, 0.6) | lat.no_need | lat.disc(3.0, 0.7, 1.0)
    return lat, seen, lat.disc(5.3, 5.0, 0.3) & ~seen


def test_the_tourist_takes_the_nearest_viewing_pose_and_stops_at_its_cap():
    lat, seen, wanted = _l_corridor()
    s0 = lat.nearest_free(0.6, 0.7, 0.0)
    view = L.tourist(lat, s0, seen, wanted, 200_000)
    assert view.states is not None and len(view.states) > 1
    plain = L.astar(lat, s0, seen, lambda s: lat.cone(s) & wanted != 0, lambda s: 0.0, avoid=wanted)
    assert view.cost == pytest.approx(plain.cost)  # its heuristic never overestimates
    assert view.expansions <= plain.expansions
    capped = L.tourist(lat, s0, seen, wanted, 3)
    assert capped.states is None and capped.expansions == -3


def test_the_fallback_view_looks_at_cells_not_seen_yet():
    c = Corridor(blocked=True, hidden_at=1.2)
    r = _decide(c, seen_of=_start_seen, known=(MO,), stand_of=lambda mo: (1.9, 0.7))
    assert r.steps[-1] == "tourist_any:found" and r.kind == L.VIEW
    lat = r.lattice
    assert lat.cone(r.states[-1]) & ~_start_seen(lat) & ~lat.no_need != 0


def test_a_search_that_expanded_nothing_is_not_capped_and_times_are_the_decisions_own():
    stats, steps = L.SearchStats(), []
    L._search(stats, L.SearchResult(None, 0), steps, "tourist")
    assert stats.capped == 0 and stats.searches == 1 and steps == ["tourist:none"]
    r = _decide(Corridor())
    assert 0.0 <= r.wall < 60.0 and 0.0 <= r.cpu < 60.0


def test_the_distance_heuristic_reads_the_last_fine_cell_of_an_odd_grid():
    grid = OccupancyGrid(np.zeros((41, 39), bool), 0.05)  # 21 x 20 lattice points, the last on cells 40, 38
    lat = Lattice(grid, grid, [], 0.3, 0.15, 1.2, 1.0)
    to_goal = np.arange(41 * 39, dtype=float).reshape(41, 39)
    h = L.distance_heuristic(lat, to_goal, scale=1.0)
    assert h(lat.state(20, 19, 5)) == to_goal[40, 38]
    assert h(lat.state(20, 0, 0)) == to_goal[40, 0] and h(lat.state(0, 19, 0)) == to_goal[0, 38]
    assert h(lat.state(3, 4, 9)) == to_goal[6, 8]
    assert math.isinf(L.distance_heuristic(lat, np.full((41, 39), np.inf))(lat.state(1, 1, 0)))
