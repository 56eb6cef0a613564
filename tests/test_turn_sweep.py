"""The loaded turn in place, measured on the lidar (``namo_bt.planning.turn_sweep``): the swept
clearance of the carried MO, which way round, and the nudge ahead that frees a turn beside a
wall; and the room mission whose loaded turn touched the north wall (random choice, seed 40)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.planning.turn_sweep import (LoadedFootprint, choose_turn, footprint_distance,
                                         nudge_for_turn, scan_points, turn_clearance)

FP = LoadedFootprint(robot_radius=0.30, carry_offset=-0.08, mo_half=0.225)
coord = st.floats(-1.5, 1.5, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def _dense_outline(fp: LoadedFootprint, phi: float, n: int = 4000) -> np.ndarray:
    """Points on the footprint's edge turned by ``phi``: the base circle and the square's sides."""
    t = np.linspace(0.0, 2.0 * math.pi, n)
    circle = fp.robot_radius * np.column_stack([np.cos(t), np.sin(t)])
    u = np.linspace(-fp.mo_half, fp.mo_half, n // 4)
    h = np.full_like(u, fp.mo_half)
    square = np.concatenate([np.column_stack([u, h]), np.column_stack([u, -h]),
                             np.column_stack([h, u]), np.column_stack([-h, u])]) + [fp.carry_offset, 0.0]
    c, s = math.cos(phi), math.sin(phi)
    pts = np.concatenate([circle, square])
    return pts @ np.array([[c, s], [-s, c]])


def _inside(fp: LoadedFootprint, p: np.ndarray, phi: float) -> bool:
    c, s = math.cos(-phi), math.sin(-phi)
    q = np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
    in_square = abs(q[0] - fp.carry_offset) <= fp.mo_half and abs(q[1]) <= fp.mo_half
    return bool(in_square or math.hypot(*p) <= fp.robot_radius)


@settings(max_examples=150, deadline=None)
@given(coord, coord, angle)
def test_the_distance_to_the_turned_footprint_is_the_distance_to_its_outline(x, y, phi):
    p = np.array([[x, y]])
    d = float(footprint_distance(p, FP, phi)[0, 0])
    edge = float(np.hypot(*(_dense_outline(FP, phi) - p[0]).T).min())
    if _inside(FP, p[0], phi):
        assert d <= 1e-9
    else:
        # outside both shapes, the nearest point of either outline is the nearest of the union
        assert d == pytest.approx(edge, abs=1e-3)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(coord, coord), min_size=1, max_size=20), st.floats(0.05, 3.0), st.floats(0.0, 1.0))
def test_a_longer_turn_never_keeps_more_clearance(pts, turn, share):
    p = np.array(pts)
    shorter = turn * share
    assert turn_clearance(p, FP, turn) <= turn_clearance(p, FP, shorter) + 4e-3
    assert turn_clearance(p, FP, -turn) <= turn_clearance(p, FP, -shorter) + 4e-3


def test_the_reach_is_the_rear_corner_of_the_carried_mo():
    assert FP.reach == pytest.approx(math.hypot(0.305, 0.225))


def _wall(y0: float, slope: float = 0.0) -> np.ndarray:
    x = np.linspace(-1.2, 1.2, 121)
    return np.column_stack([x, y0 + slope * x])


def test_a_turn_with_room_goes_the_short_way_and_one_into_a_wall_is_measured_negative():
    far = _wall(0.7)
    turn, short, _ = choose_turn(-1.0, far, FP, 0.05)
    assert turn == -1.0 and short == pytest.approx(0.7 - FP.reach, abs=0.01)
    near = _wall(0.34)  # the base clears it by 4 cm, the MO's rear corner swings 3.9 cm past it
    assert footprint_distance(near, FP).min() == pytest.approx(0.04, abs=1e-6)
    assert turn_clearance(near, FP, -1.0) < -0.02  # inside the turned square: its depth, negative


def test_a_turn_that_swings_the_mo_into_something_goes_the_other_way_round():
    # something on the left, a little behind: turning clockwise swings the MO's rear left
    # corner past it at 2 cm, counter-clockwise keeps it 10 cm away
    pts = np.array([[-0.2, 0.35]])
    for alpha in (-2.0, -3.0):
        turn, short, other = choose_turn(alpha, pts, FP, 0.05)
        assert short < 0.05 < other
        assert turn == pytest.approx(alpha + 2 * math.pi)
        assert turn_clearance(pts, FP, turn) == pytest.approx(other)


def test_the_nudge_ahead_frees_a_turn_beside_a_wall_that_opens_ahead():
    wall = _wall(0.34, slope=0.25)  # the heading leaves the wall at 0.25 rad
    d, now, after = nudge_for_turn(-1.0, wall, FP, 0.05, np.arange(0.05, 0.61, 0.05), 0.02)
    assert now < 0.0 < 0.05 <= after
    assert 0.2 <= d <= 0.6
    # the move itself must keep its clearance: the wall is 4 cm off the base, so with 10 cm asked
    # the robot does not move at all
    assert nudge_for_turn(-1.0, wall, FP, 0.05, np.arange(0.05, 0.61, 0.05), 0.10)[0] == 0.0
    # parallel to the wall nothing ahead helps: no nudge
    assert nudge_for_turn(-1.0, _wall(0.34), FP, 0.05, np.arange(0.05, 0.61, 0.05), 0.02)[0] == 0.0


def test_the_nudge_stops_short_of_what_is_ahead():
    wall = _wall(0.34, slope=0.25)
    ahead = np.column_stack([np.full(9, 0.55), np.linspace(-0.2, 0.2, 9)])  # 0.25 m beyond the base
    d, _, _ = nudge_for_turn(-1.0, np.vstack([wall, ahead]), FP, 0.05, np.arange(0.05, 0.61, 0.05), 0.02)
    assert d <= 0.25 - 0.02 + 1e-9


def test_scan_points_are_the_near_finite_returns_in_base_link():
    r = np.array([1.0, np.inf, 0.5, 3.0])
    p = scan_points(r, -math.pi, math.pi / 2, 2.0)
    np.testing.assert_allclose(p, [[-1.0, 0.0], [0.5, 0.0]], atol=1e-12)


def test_the_room_mission_whose_loaded_turn_touched_the_wall_nudges_ahead_and_touches_nothing(tmp_path):
    """Room, random choice, seed 40: the robot stood 11 cm nearer the north wall than its pose
    estimate said, backed out along the wall, and its first loaded turn swung the MO's rear
    corner into the wall (either way round, the lidar shows). It now drives ahead first."""
    from namo_bt.mission import MissionOptions, run_mission

    out = tmp_path / "run"
    report = run_mission(MissionOptions(scenario="room", strategy="random_choice", seed=40, out=out,
                                        quiet=True)).report
    assert report["success"], report["reason"]
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    nudges = [e for e in events if e["event"] == "nudge"]
    assert nudges and nudges[0]["clearance"] < 0.0 <= nudges[0]["clearance_after"], nudges
    assert report["collisions"] == 0, report["contacts"]
