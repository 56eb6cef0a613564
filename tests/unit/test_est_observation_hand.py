"""Observation uncertainty (paper section 4.1): ``observe``, ``fuse``, ``belief_ellipse`` and
``Ellipse.contains`` on hand-computed numbers."""

import math

import numpy as np
import pytest

from namo_bt.estimators import observation
from namo_bt.estimators.observation import Ellipse

CHI2_95 = -2.0 * math.log(0.05)  # 5.991464547..., chi2.ppf(0.95, 2)


def test_observe_at_45_degrees_has_cross_terms():
    # robot at (1, 1) heading 0, MO at range sqrt(2), bearing π/4: X_MO = (2, 2);
    # c = s = 1/sqrt(2), d s = d c = 1: J_r = [[1, 0, -1], [0, 1, 1]], J_y = [[c, -1], [s, 1]]
    a, b = 0.04, 0.01  # var(d), var(φ)
    mean, cov = observation.observe([1.0, 1.0, 0.0], np.zeros((3, 3)), [math.sqrt(2.0), math.pi / 4], np.diag([a, b]))
    assert mean == pytest.approx([2.0, 2.0])
    # J_y diag(a, b) J_yᵀ = [[a/2 + b, a/2 - b], [a/2 - b, a/2 + b]] = [[0.03, 0.01], [0.01, 0.03]]
    np.testing.assert_allclose(cov, [[0.03, 0.01], [0.01, 0.03]], atol=1e-15)
    # the robot's heading variance moves the MO across the line of sight: J_r diag(0, 0, v) J_rᵀ
    v = 0.0025
    _, cov_h = observation.observe([1.0, 1.0, 0.0], np.diag([0.0, 0.0, v]), [math.sqrt(2.0), math.pi / 4], np.zeros((2, 2)))
    np.testing.assert_allclose(cov_h, [[v, -v], [-v, v]], atol=1e-15)
    # position variance passes through unchanged, and the two parts add
    _, cov_p = observation.observe([1.0, 1.0, 0.0], np.diag([0.01, 0.02, 0.0]), [math.sqrt(2.0), math.pi / 4], np.zeros((2, 2)))
    np.testing.assert_allclose(cov_p, [[0.01, 0.0], [0.0, 0.02]], atol=1e-15)
    _, both = observation.observe([1.0, 1.0, 0.0], np.diag([0.01, 0.02, v]), [math.sqrt(2.0), math.pi / 4], np.diag([a, b]))
    np.testing.assert_allclose(both, cov + cov_h + cov_p, atol=1e-15)


def test_observe_uses_heading_plus_bearing():
    # heading π/2 and bearing -π/2: the MO is straight along +x at 3 m
    mean, cov = observation.observe([0.0, 0.0, math.pi / 2], np.zeros((3, 3)), [3.0, -math.pi / 2], np.diag([0.01, 0.0]))
    assert mean == pytest.approx([3.0, 0.0], abs=1e-12)
    np.testing.assert_allclose(cov, [[0.01, 0.0], [0.0, 0.0]], atol=1e-15)
    # the bearing variance grows with range: J_y[:, 1] = d (-s, c)
    _, cov_b = observation.observe([0.0, 0.0, 0.0], np.zeros((3, 3)), [4.0, 0.0], np.diag([0.0, 0.0001]))
    np.testing.assert_allclose(cov_b, [[0.0, 0.0], [0.0, 16 * 0.0001]], atol=1e-15)
    # an x-θ correlation of the robot pose: Σ_r = [[sx², 0, k], [0, 0, 0], [k, 0, sθ²]] at heading 0,
    # d = 2: J_r = [[1, 0, 0], [0, 1, 2]] -> [[sx², 2k], [2k, 4 sθ²]]
    k = 0.001
    cov_r = np.array([[0.01, 0.0, k], [0.0, 0.0, 0.0], [k, 0.0, 0.0004]])
    _, cov_x = observation.observe([0.0, 0.0, 0.0], cov_r, [2.0, 0.0], np.zeros((2, 2)))
    np.testing.assert_allclose(cov_x, [[0.01, 2 * k], [2 * k, 4 * 0.0004]], atol=1e-15)


def test_observe_checks_its_inputs():
    with pytest.raises(ValueError, match="range"):
        observation.observe([0.0, 0.0, 0.0], np.zeros((3, 3)), [-1.0, 0.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="robot_pose"):
        observation.observe([0.0, 0.0], np.zeros((3, 3)), [1.0, 0.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="robot_cov"):
        observation.observe([0.0, 0.0, 0.0], -np.eye(3), [1.0, 0.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="measurement_cov"):
        observation.observe([0.0, 0.0, 0.0], np.zeros((3, 3)), [1.0, 0.0], [[0.0, 1.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match="measurement"):
        observation.observe([0.0, 0.0, 0.0], np.zeros((3, 3)), [1.0, np.nan], np.zeros((2, 2)))


def test_fuse_hand_kalman_update():
    # P = diag(1, 4), R = I, x = 0, z = (2, 2): K = diag(1/2, 4/5), x' = (1, 1.6),
    # P' = diag(1/(1 + 1), 1/(1/4 + 1)) = diag(0.5, 0.8)
    mean, cov = observation.fuse([0.0, 0.0], np.diag([1.0, 4.0]), [2.0, 2.0], np.eye(2))
    assert mean == pytest.approx([1.0, 1.6])
    np.testing.assert_allclose(cov, np.diag([0.5, 0.8]), atol=1e-12)
    # the order matters only through the weights: swapping prior and observation gives the same
    m2, c2 = observation.fuse([2.0, 2.0], np.eye(2), [0.0, 0.0], np.diag([1.0, 4.0]))
    assert m2 == pytest.approx([1.0, 1.6])
    np.testing.assert_allclose(c2, cov, atol=1e-12)
    # a correlated prior: P = [[2, 1], [1, 2]], R = I, z - x = (3, 0):
    # S = [[3, 1], [1, 3]], S⁻¹ = [[3, -1], [-1, 3]] / 8, K = P S⁻¹ = [[5, 1], [1, 5]] / 8,
    # x' = K (3, 0) = (15/8, 3/8); P' = (I - K) P = [[3, -1], [-1, 3]] / 8 · [[2, 1], [1, 2]]
    mean, cov = observation.fuse([0.0, 0.0], [[2.0, 1.0], [1.0, 2.0]], [3.0, 0.0], np.eye(2))
    assert mean == pytest.approx([15 / 8, 3 / 8])
    np.testing.assert_allclose(cov, np.array([[5.0, 1.0], [1.0, 5.0]]) / 8, atol=1e-12)


def test_fused_tracks_shrink_with_each_observation():
    mean, cov = np.zeros(2), np.diag([0.04, 0.09])
    for n in range(2, 6):
        mean, cov = observation.fuse(mean, cov, [0.0, 0.0], np.diag([0.04, 0.09]))
        np.testing.assert_allclose(cov, np.diag([0.04, 0.09]) / n, rtol=1e-12)


def test_belief_ellipse_scale_and_axes():
    e = observation.belief_ellipse([1.0, -1.0], np.diag([0.04, 0.01]))
    assert e.semi_axes[0] == pytest.approx(0.2 * math.sqrt(CHI2_95))
    assert e.semi_axes[1] == pytest.approx(0.1 * math.sqrt(CHI2_95))
    assert e.angle == pytest.approx(0.0, abs=1e-12)
    assert e.center.tolist() == [1.0, -1.0]
    # 50%: chi2.ppf(0.5, 2) = 2 ln 2
    h = observation.belief_ellipse([0.0, 0.0], np.diag([0.04, 0.01]), 0.5)
    assert h.semi_axes[0] == pytest.approx(0.2 * math.sqrt(2.0 * math.log(2.0)))
    # major axis first even when the larger variance is along y
    y = observation.belief_ellipse([0.0, 0.0], np.diag([0.01, 0.04]))
    assert y.semi_axes == pytest.approx((0.2 * math.sqrt(CHI2_95), 0.1 * math.sqrt(CHI2_95)))
    assert y.angle == pytest.approx(math.pi / 2)
    # the major axis at -45° (x and y anti-correlated); the angle stays in (-π/2, π/2]
    d = observation.belief_ellipse([0.0, 0.0], [[0.05, -0.03], [-0.03, 0.05]])
    assert d.semi_axes[0] == pytest.approx(math.sqrt(0.08 * CHI2_95))
    assert d.semi_axes[1] == pytest.approx(math.sqrt(0.02 * CHI2_95))
    assert d.angle == pytest.approx(-math.pi / 4)
    # at +45°
    p = observation.belief_ellipse([0.0, 0.0], [[0.05, 0.03], [0.03, 0.05]])
    assert p.angle == pytest.approx(math.pi / 4)
    # a circle and a point
    c = observation.belief_ellipse([0.0, 0.0], 0.01 * np.eye(2))
    assert c.semi_axes == pytest.approx((0.1 * math.sqrt(CHI2_95),) * 2)
    z = observation.belief_ellipse([0.0, 0.0], np.zeros((2, 2)))
    assert z.semi_axes == (0.0, 0.0)


def test_belief_ellipse_checks_its_inputs():
    with pytest.raises(ValueError, match="confidence"):
        observation.belief_ellipse([0.0, 0.0], np.eye(2), 1.0)
    with pytest.raises(ValueError, match="cov"):
        observation.belief_ellipse([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]])  # not PSD
    with pytest.raises(ValueError, match="mean"):
        observation.belief_ellipse([0.0], np.eye(2))


def test_contains_with_margin_hand_points():
    e = Ellipse(np.array([0.0, 0.0]), (2.0, 1.0), 0.0)
    pts = np.array([[2.5, 0.0], [0.0, 1.3], [-2.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    assert e.contains(pts).tolist() == [False, False, True, True, True]
    assert e.contains(pts, margin=0.5).tolist() == [True, True, True, True, True]
    assert e.contains(pts, margin=0.49).tolist() == [False, True, True, True, True]
    assert e.contains(pts, margin=0.29).tolist() == [False, False, True, True, True]
    assert e.contains([2.5, 0.0], margin=0.5).tolist() == [True]  # one point as (2,)
    # rotated by π/2: the major axis along y
    r = Ellipse(np.array([1.0, 1.0]), (2.0, 1.0), math.pi / 2)
    assert r.contains([[1.0, 3.5], [3.5, 1.0], [2.0, 1.0], [1.0, -1.0]], margin=0.5).tolist() == [True, False, True, True]
    assert r.distance([[3.5, 1.0], [1.0, 3.5], [1.0, 1.0]]) == pytest.approx([1.5, 0.5, 0.0])
    # the dilated region is a Minkowski sum: along the diagonal of a circle of radius 1
    c = Ellipse(np.array([0.0, 0.0]), (1.0, 1.0), 0.0)
    q = (1.0 + 0.3) / math.sqrt(2.0)
    assert c.contains([[q * 0.999, q * 0.999]], margin=0.3).tolist() == [True]
    assert c.contains([[q * 1.001, q * 1.001]], margin=0.3).tolist() == [False]
    with pytest.raises(ValueError, match="margin"):
        e.contains(pts, margin=-0.1)
    with pytest.raises(ValueError, match="points"):
        e.contains(np.zeros((2, 3)))


def test_distance_to_a_segment_and_a_point():
    seg = Ellipse(np.array([0.0, 0.0]), (1.0, 0.0), 0.0)
    assert seg.distance([[0.5, 0.2], [2.0, 0.0], [0.0, 0.0]]) == pytest.approx([0.2, 1.0, 0.0], abs=1e-9)
    dot = Ellipse(np.array([1.0, 1.0]), (0.0, 0.0), 0.0)
    assert dot.distance([[4.0, 5.0]]) == pytest.approx([5.0])
    assert dot.contains([[1.3, 1.4]], margin=0.5).tolist() == [True]
    assert dot.contains([[1.4, 1.4]], margin=0.5).tolist() == [False]
    with pytest.raises(ValueError, match="semi_axes"):
        Ellipse(np.array([0.0, 0.0]), (1.0, 2.0), 0.0)


def test_boundary_points_lie_on_the_dilated_ellipse():
    e = Ellipse(np.array([1.0, 2.0]), (2.0, 1.0), 0.3)
    pts = e.boundary(16, margin=0.25)
    assert pts.shape == (16, 2)
    assert e.distance(pts) == pytest.approx(np.full(16, 0.25), abs=1e-9)
    plain = e.boundary(8)
    assert e.distance(plain) == pytest.approx(np.zeros(8), abs=1e-9)
    # the first point is the end of the major axis
    assert plain[0] == pytest.approx([1.0 + 2.0 * math.cos(0.3), 2.0 + 2.0 * math.sin(0.3)])
    with pytest.raises(ValueError, match="n"):
        e.boundary(2)
