"""One LaMB decision (planning/lamb.py) on a hand-made corridor, with the caller's pieces as
plain functions: which searches run in which order for each outcome (goal, view, remove,
none), what they cost, the MO marked impassable, and the A* search's own contract (the cap
on expansions, moves that must avoid cells, the cost it returns) and goal tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fixtures_world import corridor_grid
from namo_bt.planning import lamb as L
from namo_bt.planning.lamb_lattice import Lattice

RADIUS = 0.3
MO = 7
START, GOAL = (0.6, 0.7, 0.0), (3.4, 0.7)


class Corridor:
    """A 4 x 1.4 m walled corridor; MO 7 (when ``blocked``) closes it at x 1.8 .. 2.2. With
    ``hidden_at`` x [m], a disc there hides what is behind it from the camera but not from the
    collision grid (as an MO the lattice of a search leaves out of its collision grid does),
    on the lattices that keep MO 7."""

    def __init__(self, blocked: bool = False, view_range: float = 6.0, fov: float = 1.2,
                 hidden_at: float | None = None):
        self.static = corridor_grid(4.0, 1.4)
        free = self.static.inflate(RADIUS + 0.05)
        occ = free.occupied.copy()
        if blocked:
            occ[:, int(1.8 / 0.05):int(2.2 / 0.05)] = True
        self.with_mo, self.free = free.with_occupied(occ), free
        self.view_range, self.fov = view_range, fov
        self.hiders = [] if hidden_at is None else [(hidden_at, 0.7)]
        self.lattices: dict[frozenset, Lattice] = {}
        self.asked: list[frozenset] = []

    def lattice_for(self, without: frozenset) -> Lattice:
        self.asked.append(without)
        if without not in self.lattices:
            grid = self.free if MO in without else self.with_mo
            hiders = [] if MO in without else self.hiders
            self.lattices[without] = Lattice(grid, self.static, hiders, 0.5, RADIUS, self.fov, self.view_range)
        return self.lattices[without]


def _all_seen(lat: Lattice) -> int:
    return (1 << lat.n_cells) - 1


def _start_seen(lat: Lattice) -> int:
    return lat.disc(START[0], START[1], 0.8) | lat.no_need


def _h(lat: Lattice):
    return L._euclid(lat, GOAL)


def _decide(c: Corridor, seen_of=_all_seen, known=(), impassable=(), first_mo_on=None, stand_of=None, **kw):
    return L.lamb(c.lattice_for, START, GOAL, seen_of, _h, list(known), set(impassable),
                  first_mo_on or (lambda xy: MO if ((xy[:, 0] > 1.7) & (xy[:, 0] < 2.3)).any() else None),
                  stand_of or (lambda mo: None), **kw)


def test_a_seen_way_to_the_goal_is_taken_after_one_search():
    c = Corridor()
    r = _decide(c, impassable=(3,))
    assert r.kind == L.GOAL and r.steps == ["constrained:found"]
    assert r.stats.searches == 1 and r.stats.expansions > 0 and r.stats.capped == 0
    x, y, _ = r.lattice.pose(r.states[-1])
    assert math.hypot(x - GOAL[0], y - GOAL[1]) <= 0.1
    assert r.lattice is c.lattices[frozenset()] and r.mo == -1 and r.impassable == [3]
    assert r.wall >= 0.0 and r.cpu >= 0.0
    far = _decide(c, goal_tolerance=0.5)  # a wider tolerance ends the path sooner
    fx, fy, _ = far.lattice.pose(far.states[-1])
    assert 0.1 < math.hypot(fx - GOAL[0], fy - GOAL[1]) <= 0.5


def test_a_start_with_no_free_lattice_point_near_it_decides_nothing():
    c = Corridor()
    r = L.lamb(c.lattice_for, (0.02, 0.02, 0.0), GOAL, _all_seen, _h, [], set(), lambda xy: None, lambda mo: None)
    assert r.kind == L.NONE and r.steps == ["start:occupied"] and r.stats.searches == 0
    assert r.states is None and r.lattice is c.lattices[frozenset()]


def test_an_unseen_way_sends_the_robot_to_look_first():
    c = Corridor(hidden_at=2.0)
    r = _decide(c, seen_of=_start_seen)
    assert r.steps == ["constrained:none", "relaxed:found", "tourist:found"] and r.kind == L.VIEW
    lat = r.lattice
    needed = L.swept_cells(lat, L.astar(lat, lat.nearest_free(*START), _start_seen(lat), L.near_goal(lat, GOAL, 0.1),
                                        _h(lat), relaxed=True).states) & ~_start_seen(lat)
    assert lat.cone(r.states[-1]) & needed != 0  # it looks at cells the way needs
    assert r.stats.searches == 3


def test_a_blocking_mo_with_a_stand_is_removed_from_there():
    c = Corridor(blocked=True)
    stands = []

    def stand_of(mo):
        stands.append(mo)
        return (1.3, 0.7)

    r = _decide(c, known=(MO,), stand_of=stand_of)
    assert r.steps == ["constrained:none", "relaxed:none", "through_mos:found", "to_stand:found"]
    assert r.kind == L.REMOVE and r.mo == MO and stands == [MO] and r.impassable == []
    x, y, _ = r.lattice.pose(r.states[-1])
    assert 0.3 < math.hypot(x - 1.3, y - 0.7) <= 0.6  # between stand_min and stand_tolerance of it
    assert r.lattice is c.lattices[frozenset()]  # the path is on the lattice with the MO
    assert frozenset({MO}) in c.asked  # the search through the MOs left it out
    near = _decide(c, known=(MO,), stand_of=stand_of, stand_tolerance=0.35, stand_min=0.1)
    nx, ny, _ = near.lattice.pose(near.states[-1])
    assert 0.1 < math.hypot(nx - 1.3, ny - 0.7) <= 0.35


def test_a_blocking_mo_that_cannot_be_removed_is_marked_impassable_once():
    c = Corridor(blocked=True)
    r = _decide(c, known=(MO,))
    assert r.kind == L.NONE and r.impassable == [MO]
    assert r.steps == ["constrained:none", "relaxed:none", "through_mos:found", f"impassable:{MO}"]
    # already marked: no search through it
    again = _decide(c, known=(MO,), impassable=(MO,))
    assert again.steps == ["constrained:none", "relaxed:none"] and again.impassable == [MO]
    # an MO the through-search does not meet ends the decision too
    missed = _decide(c, known=(MO,), first_mo_on=lambda xy: None)
    assert missed.steps[-1] == "through_mos:found" and missed.kind == L.NONE and missed.impassable == []


def test_a_stand_reached_only_through_unseen_space_sends_the_robot_to_look():
    c = Corridor(blocked=True, hidden_at=1.2)
    r = _decide(c, seen_of=_start_seen, known=(MO,), stand_of=lambda mo: (1.9, 0.7))  # reached from x 1.3 .. 1.6
    assert r.steps[:2] == ["constrained:none", "relaxed:none"]
    # the cells that way needs are not seen from any pose it may reach: any unseen cell will do
    assert r.steps[2:] == ["through_mos:found", "to_stand:none", "to_stand_relaxed:found", "tourist:none",
                           "tourist_any:found"]
    assert r.kind == L.VIEW and r.impassable == []


def test_capped_searches_are_counted():
    c = Corridor()
    r = _decide(c, max_expansions=5)
    assert r.kind == L.NONE
    assert r.steps[:2] == ["constrained:none", "relaxed:none"]
    assert r.stats.capped == 2 and r.stats.expansions == 10 and r.stats.searches == 2


def test_astar_gives_up_at_max_expansions_with_their_count_negated():
    c = Corridor()
    lat = c.lattice_for(frozenset())
    s0 = lat.nearest_free(*START)
    capped = L.astar(lat, s0, _all_seen(lat), L.near_goal(lat, GOAL, 0.1), _h(lat), max_expansions=3)
    assert capped.states is None and capped.expansions == -3
    found = L.astar(lat, s0, _all_seen(lat), L.near_goal(lat, GOAL, 0.1), _h(lat))
    assert found.expansions > 3 and found.states[0] == s0
    # the cost is the sum of the moves' steps and turns
    steps = [dict((b, c_) for b, c_, _ in lat.successors(a))[b] for a, b in zip(found.states, found.states[1:], strict=False)]
    assert found.cost == pytest.approx(sum(steps))
    assert found.vision & _all_seen(lat) == _all_seen(lat)
    # an unreachable goal: every state expanded, no path
    none = L.astar(lat, s0, _all_seen(lat), lambda s: False, lambda s: 0.0)
    assert none.states is None and none.expansions > 0


def test_astar_never_moves_through_cells_it_must_avoid():
    c = Corridor()
    lat = c.lattice_for(frozenset())
    s0 = lat.nearest_free(*START)
    wall = lat.disc(2.0, 0.7, 0.8)  # across the corridor
    r = L.astar(lat, s0, _all_seen(lat), L.near_goal(lat, GOAL, 0.1), _h(lat), avoid=wall)
    assert r.states is None
    side = lat.disc(2.0, 0.3, 0.1)
    r = L.astar(lat, s0, _all_seen(lat), L.near_goal(lat, GOAL, 0.1), _h(lat), avoid=side)
    assert r.states is not None
    assert all((lat.footprint(a) | lat.footprint(b)) & side == 0 for a, b in zip(r.states, r.states[1:], strict=False))


def test_a_heuristic_of_inf_prunes_the_state():
    c = Corridor()
    lat = c.lattice_for(frozenset())
    s0 = lat.nearest_free(*START)
    h = _h(lat)
    r = L.astar(lat, s0, _all_seen(lat), L.near_goal(lat, GOAL, 0.1), lambda s: math.inf if lat.pose(s)[0] > 2.0 else h(s))
    assert r.states is None


def test_goal_tests_and_heuristics_by_their_distances():
    c = Corridor()
    lat = c.lattice_for(frozenset())
    s = lat.state(10, 30, 3)
    x, y, _ = lat.pose(s)
    assert L.near_goal(lat, (x + 0.09, y), 0.1)(s) and not L.near_goal(lat, (x + 0.11, y), 0.1)(s)
    assert L.near_goal(lat, (x, y + 0.25), 0.25)(s)  # within, inclusive
    assert L.near_stand(lat, (x, y + 0.25), 0.2, 0.25)(s)  # up to the farthest, inclusive
    assert not L.near_stand(lat, (x, y + 0.25), 0.25, 0.4)(s)  # not as near as the nearest
    assert not L.near_stand(lat, (x + 0.1, y), 0.2, 0.4)(s)
    assert not L.near_stand(lat, (x + 0.5, y), 0.2, 0.4)(s)
    assert L._euclid(lat, (x + 3.0, y + 4.0))(s) == pytest.approx(5.0)
    # the distance heuristic: the scaled field at the lattice point's fine cell
    to_goal = np.arange(lat.grid.occupied.size, dtype=float).reshape(lat.grid.shape)
    h = L.distance_heuristic(lat, to_goal)
    assert h(s) == pytest.approx(0.92 * to_goal[10 * lat.L, 30 * lat.L])
    assert L.distance_heuristic(lat, to_goal, scale=1.0)(s) == to_goal[10 * lat.L, 30 * lat.L]
    last = lat.state(lat.ni - 1, lat.nj - 1, 0)  # clipped to the grid's last cell
    rows, cols = lat.grid.shape
    assert h(last) == pytest.approx(0.92 * to_goal[min((lat.ni - 1) * lat.L, rows - 1), min((lat.nj - 1) * lat.L, cols - 1)])


def test_the_tourist_has_nothing_to_look_for_without_wanted_cells():
    c = Corridor()
    lat = c.lattice_for(frozenset())
    r = L.tourist(lat, lat.nearest_free(*START), _all_seen(lat), 0, 1000)
    assert r.states is None and r.expansions == 0


def test_the_search_record_counts_and_names_each_search():
    stats, steps = L.SearchStats(), []
    L._search(stats, L.SearchResult([1, 2], 7), steps, "a")
    L._search(stats, L.SearchResult(None, -5), steps, "b")
    L._search(stats, L.SearchResult([], 2), steps, "c")
    assert (stats.searches, stats.expansions, stats.capped) == (3, 14, 1)
    assert steps == ["a:found", "b:none", "c:none"]
