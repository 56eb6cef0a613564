"""The loaded turn in place, measured on the lidar (``namo_bt.planning.turn_sweep``): the swept
clearance of the carried MO, which way round, and the nudge ahead that frees a turn beside a
wall (fast unit tests, in ``make mutants``' selection; the room mission whose loaded turn touched
the north wall is ``tests/integration/test_turn_sweep_mission.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.planning.turn_sweep import (SWEEP_STEP, LoadedFootprint, best_turn_clearance, choose_turn,
                                         footprint_distance, nudge_for_turn, scan_points, turn_clearance)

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


def test_scan_points_turn_counter_clockwise_from_angle_min_and_keep_only_returns_nearer_than_within():
    r = np.array([1.0, 2.0, 0.8])
    p = scan_points(r, -math.pi / 2, math.pi / 3, 2.0)  # -90 deg, -30 deg, +30 deg
    # the return at exactly ``within`` is left out
    np.testing.assert_allclose(p, [[0.0, -1.0], [0.8 * math.cos(math.pi / 6), 0.4]], atol=1e-12)


def test_when_neither_way_keeps_enough_and_they_keep_the_same_the_turn_goes_the_short_way():
    # half a turn with something straight ahead: both ways round swing the MO's rear corners
    # through it, mirror images of each other (the footprint is symmetric about x)
    ahead = np.array([[FP.robot_radius + 0.01, 0.0]])
    turn, short, other = choose_turn(math.pi, ahead, FP, 0.05)
    assert short == other < 0.0
    assert turn == math.pi


def test_a_short_way_that_keeps_exactly_what_is_needed_is_taken_without_measuring_the_long_way():
    pts = np.array([[-0.2, 0.35]])  # the long way keeps more (test above)
    needed = turn_clearance(pts, FP, -2.0)
    turn, short, other = choose_turn(-2.0, pts, FP, needed)
    assert (turn, short) == (-2.0, needed) and math.isnan(other)


def test_the_best_turn_clearance_is_the_better_of_the_two_ways_round():
    pts = np.array([[-0.2, 0.35]])
    for alpha in (-2.0, -3.0, 2.5):
        ways = (turn_clearance(pts, FP, alpha), turn_clearance(pts, FP, alpha - math.copysign(2 * math.pi, alpha)))
        assert best_turn_clearance(alpha, pts, FP) == max(ways)
    assert turn_clearance(pts, FP, -2.0 + 2 * math.pi) > turn_clearance(pts, FP, -2.0)


def test_a_long_turn_is_sampled_every_degree():
    # a point on the circle the MO's rear corner sweeps, a third of the way round a 300 deg turn:
    # sampled each SWEEP_STEP, the corner passes within half a step's arc of it
    corner = math.hypot(abs(FP.carry_offset) + FP.mo_half, FP.mo_half)
    start = math.atan2(FP.mo_half, FP.carry_offset - FP.mo_half)  # the rear left corner
    a = start + math.radians(100.0) + SWEEP_STEP / 2
    pts = np.array([[corner * math.cos(a), corner * math.sin(a)]])
    assert -1e-3 <= turn_clearance(pts, FP, math.radians(300.0)) <= corner * SWEEP_STEP / 2 + 1e-4


STEPS = np.arange(0.05, 0.61, 0.05)


def test_a_turn_that_keeps_what_is_needed_needs_no_nudge():
    far = _wall(0.7)
    now = best_turn_clearance(-1.0, far, FP)
    assert nudge_for_turn(-1.0, far, FP, 0.05, STEPS, 0.02) == (0.0, now, now)
    assert nudge_for_turn(-1.0, far, FP, now, STEPS, 0.02) == (0.0, now, now), "exactly enough is enough"


def test_one_return_is_enough_to_nudge_for():
    # the one return nearest the MO's swing, of the wall that opens ahead
    wall = _wall(0.34, slope=0.25)
    worst = wall[[int(np.argmin([best_turn_clearance(-1.0, w[None], FP) for w in wall]))]]
    d, now, after = nudge_for_turn(-1.0, worst, FP, 0.05, STEPS, 0.02)
    assert now < 0.05 <= after and d > 0.0


def test_something_far_ahead_does_not_stop_a_short_nudge():
    wall = _wall(0.34, slope=0.25)
    d0 = nudge_for_turn(-1.0, wall, FP, 0.05, STEPS, 0.02)[0]
    ahead = np.column_stack([np.full(9, 1.5), np.linspace(-0.2, 0.2, 9)])  # 1.2 m beyond the base
    assert nudge_for_turn(-1.0, np.vstack([wall, ahead]), FP, 0.05, STEPS, 0.02)[0] == d0 > 0.0


def test_a_nudge_that_cannot_free_the_turn_goes_as_far_as_it_gains_a_centimetre():
    # a wall that opens ahead, and one on the right 2.5 cm off the base all along: no way round
    # keeps 5 cm anywhere, but driving ahead takes the left wall off the MO's swing
    left = _wall(0.34, slope=0.25)
    right = _wall(-(FP.robot_radius + 0.025))
    d, now, after = nudge_for_turn(-1.0, np.vstack([left, right]), FP, 0.05, STEPS, 0.02)
    assert now < 0.0 and after < 0.05 and after >= now + 0.01 and d > 0.0
    assert after == pytest.approx(best_turn_clearance(-1.0, np.vstack([left, right]) - [d, 0.0], FP))
    # a gain of less than a centimetre is not worth a move: 5 mm ahead gains a little
    pts = np.vstack([left, right])
    assert now < best_turn_clearance(-1.0, pts - [0.005, 0.0], FP) < now + 0.01
    assert nudge_for_turn(-1.0, pts, FP, 0.05, np.array([0.005]), 0.02) == (0.0, now, now)

