"""A lattice path as drives and turns in place (planning/lamb.py ``segments``): straight runs
and one-way corners are one drive, a look around (back and forth), a turn at the start and a
turn at the end are turns in place to each heading where the turn reverses, then to its last."""

from __future__ import annotations

import numpy as np

from namo_bt.planning import lamb as L
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.lamb_lattice import HEADINGS, Lattice

_GRID = OccupancyGrid(np.zeros((40, 40), bool), 0.05, (0.0, 0.0))
LAT = Lattice(_GRID, _GRID, [], 0.3, 0.15, 1.2, 1.0)


def _s(i, j, k):
    return LAT.state(i, j, k)


def _xy(i, j):
    return list(LAT.xy(i, j))


def test_a_straight_run_is_one_drive():
    states = [_s(5, j, 0) for j in range(5, 9)]
    (seg,) = L.segments(LAT, states)
    assert seg.face is None and seg.index == (0, 3)
    assert seg.vertices.tolist() == [_xy(5, j) for j in range(5, 9)]


def test_a_one_way_corner_between_moves_is_a_corner_of_the_drive():
    states = [_s(5, 5, 0), _s(5, 6, 0), _s(5, 6, 1), _s(5, 6, 2), _s(6, 7, 2), _s(7, 8, 2)]
    (seg,) = L.segments(LAT, states)
    assert seg.face is None and seg.index == (0, 5)
    assert seg.vertices.tolist() == [_xy(5, 5), _xy(5, 6), _xy(6, 7), _xy(7, 8)]


def test_a_turn_at_the_end_is_a_turn_in_place_after_the_drive():
    states = [_s(5, 5, 0), _s(5, 6, 0), _s(5, 6, 1), _s(5, 6, 2)]
    segs = L.segments(LAT, states)
    assert len(segs) == 1  # no empty drive after it
    assert segs[0].face == float(HEADINGS[2]) and segs[0].index == (0, 3)
    assert segs[0].vertices.tolist() == [_xy(5, 5), _xy(5, 6)]


def test_a_look_around_turns_to_where_it_reverses_then_to_its_last_heading():
    states = [_s(5, 5, 0), _s(5, 6, 0), _s(5, 6, 15), _s(5, 6, 14), _s(5, 6, 15), _s(5, 6, 0), _s(5, 6, 1),  # (2, 1) on
              _s(6, 8, 1)]
    segs = L.segments(LAT, states)
    assert [s.face for s in segs] == [float(HEADINGS[14]), float(HEADINGS[1]), None]
    assert segs[0].vertices.tolist() == [_xy(5, 5), _xy(5, 6)] and segs[0].index == (0, 6)
    assert segs[1].vertices.tolist() == [_xy(5, 6)] and segs[1].index == (6, 6)
    assert segs[2].vertices.tolist() == [_xy(5, 6), _xy(6, 8)] and segs[2].index == (6, 7)


def test_a_path_of_turns_only_or_of_one_state():
    turns = [_s(5, 5, 0), _s(5, 5, 1), _s(5, 5, 2)]
    (seg,) = L.segments(LAT, turns)
    assert seg.face == float(HEADINGS[2]) and seg.vertices.tolist() == [_xy(5, 5)] and seg.index == (0, 2)
    (one,) = L.segments(LAT, [_s(5, 5, 3)])
    assert one.face is None and one.vertices.tolist() == [_xy(5, 5)] and one.index == (0, 0)


def test_a_glance_one_step_aside_and_back_turns_there_and_back():
    # between two moves: left one heading step and straight back (a reversal at the first
    # and last turn of the run)
    states = [_s(5, 5, 0), _s(5, 6, 0), _s(5, 6, 1), _s(5, 6, 0), _s(5, 7, 0)]
    segs = L.segments(LAT, states)
    assert [s.face for s in segs] == [float(HEADINGS[1]), float(HEADINGS[0]), None]
    assert segs[0].vertices.tolist() == [_xy(5, 5), _xy(5, 6)] and segs[0].index == (0, 3)
    assert segs[2].vertices.tolist() == [_xy(5, 6), _xy(5, 7)] and segs[2].index == (3, 4)
