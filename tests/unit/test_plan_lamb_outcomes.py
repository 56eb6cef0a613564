"""The outcomes of one LaMB decision the other files do not reach: a way that needs looking at
cells no reachable pose can see is no decision (on the first lattice); a goal walled off even
without the MOs ends the search through them; the view towards a stand is a path on the first
lattice; the through-search's polyline is (N, 2) points; capped searches through the MOs end
the decision."""

from __future__ import annotations

import numpy as np

from namo_bt.planning import lamb as L
from test_plan_lamb_search import MO, START, Corridor, _decide, _start_seen


def test_a_way_no_reachable_pose_can_look_at_is_no_decision():
    c = Corridor(view_range=0.3)  # it cannot see past its own footprint
    r = _decide(c, seen_of=_start_seen)
    assert r.steps == ["constrained:none", "relaxed:found", "tourist:none", "tourist_any:none"]
    assert r.kind == L.NONE and r.states is None and r.lattice is c.lattices[frozenset()]


def test_a_goal_walled_off_without_the_mos_ends_the_search_through_them():
    c = Corridor(blocked=True)
    wall = c.free.occupied.copy()
    wall[:, 60:64] = True  # a static wall at x 3.0 .. 3.2 the MO's removal would not open
    c.free = c.free.with_occupied(wall)
    r = _decide(c, known=(MO,), stand_of=lambda mo: (1.3, 0.7))
    assert r.steps == ["constrained:none", "relaxed:none", "through_mos:none"]
    assert r.kind == L.NONE and r.impassable == []


def test_the_view_towards_a_stand_is_a_path_on_the_first_lattice():
    c = Corridor(blocked=True, hidden_at=1.2)
    r = _decide(c, seen_of=_start_seen, known=(MO,), stand_of=lambda mo: (1.9, 0.7))
    assert r.kind == L.VIEW and r.lattice is c.lattices[frozenset()]
    assert r.states is not None and r.states[0] == r.lattice.nearest_free(*START)


def test_the_through_search_hands_on_its_path_as_points():
    c = Corridor(blocked=True)
    shapes = []

    def first_mo_on(xy):
        shapes.append(np.asarray(xy).shape)
        return MO

    r = _decide(c, known=(MO,), first_mo_on=first_mo_on)
    assert shapes and all(len(s) == 2 and s[1] == 2 for s in shapes)
    assert r.kind == L.NONE and r.impassable == [MO]


def test_a_capped_search_through_the_mos_ends_the_decision():
    c = Corridor(blocked=True)
    r = _decide(c, known=(MO,), stand_of=lambda mo: (1.3, 0.7), max_expansions=5)
    assert r.steps == ["constrained:none", "relaxed:none", "through_mos:none"]
    assert r.stats.capped == 3 and r.kind == L.NONE
