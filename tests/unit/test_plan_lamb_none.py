"""A LaMB decision that ends with no way after the search through the MOs still names the first
lattice (the one the executive's seen cells and the MOs' regions are on)."""

from __future__ import annotations

from namo_bt.planning import lamb as L
from test_plan_lamb_search import MO, Corridor, _decide


def test_no_way_after_the_search_through_the_mos_is_on_the_first_lattice():
    c = Corridor(blocked=True)
    marked = _decide(c, known=(MO,))  # the MO cannot be removed: marked, then no way
    assert marked.kind == L.NONE and marked.lattice is c.lattices[frozenset()]
    wall = c.free.occupied.copy()
    wall[:, 60:64] = True
    c.free = c.free.with_occupied(wall)
    c.lattices.pop(frozenset({MO}), None)
    walled = _decide(c, known=(MO,), stand_of=lambda mo: (1.3, 0.7))  # no way even without it
    assert walled.steps[-1] == "through_mos:none"
    assert walled.kind == L.NONE and walled.lattice is c.lattices[frozenset()]
