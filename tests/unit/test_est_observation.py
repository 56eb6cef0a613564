"""Observation uncertainty (paper section 4.1 and eq. 1, Kalman fusion, the belief ellipse)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from scipy.stats import chi2

from namo_bt.estimators import observation
from namo_bt.estimators.observation import Ellipse


def test_observe_hand_values():
    # robot at (1, 2) facing +y, MO straight ahead at 2 m: θ+φ = π/2, so
    # J_r = [[1, 0, -2], [0, 1, 0]], J_y = [[0, -2], [1, 0]]
    sx, sy, st_, sd, sp = 0.1, 0.2, 0.05, 0.03, 0.02
    mean, cov = observation.observe(
        [1.0, 2.0, math.pi / 2], np.diag([sx**2, sy**2, st_**2]), [2.0, 0.0], np.diag([sd**2, sp**2])
    )
    assert mean == pytest.approx([1.0, 4.0])
    expected = np.diag([sx**2 + 4 * st_**2 + 4 * sp**2, sy**2 + sd**2])
    assert cov == pytest.approx(expected, abs=1e-15)


def test_observe_jacobians_match_finite_differences_and_sampling():
    pose = np.array([0.5, -1.0, 0.3])
    meas = np.array([3.0, -0.4])
    cov_r = np.array([[0.01, 0.002, 0.0], [0.002, 0.02, 0.001], [0.0, 0.001, 0.004]])
    cov_y = np.diag([0.02**2, 0.01**2])
    mean, cov = observation.observe(pose, cov_r, meas, cov_y)

    def g(x):
        return np.array([x[0] + x[3] * math.cos(x[2] + x[4]), x[1] + x[3] * math.sin(x[2] + x[4])])

    x0 = np.concatenate([pose, meas])
    eps = 1e-7
    jac = np.column_stack([(g(x0 + eps * e) - g(x0 - eps * e)) / (2 * eps) for e in np.eye(5)])
    full = np.zeros((5, 5))
    full[:3, :3], full[3:, 3:] = cov_r, cov_y
    assert cov == pytest.approx(jac @ full @ jac.T, abs=1e-9)
    # small noise: the linearisation matches the sampled covariance
    rng = np.random.default_rng(0)
    small = full * 1e-2
    samples = np.array([g(x) for x in rng.multivariate_normal(x0, small, 20000)])
    sampled = np.cov(samples.T)
    _, lin = observation.observe(pose, small[:3, :3], meas, small[3:, 3:])
    assert sampled == pytest.approx(lin, rel=0.05, abs=1e-7)
    assert mean == pytest.approx(g(x0))


def test_fuse_equal_observations():
    cov = np.diag([0.04, 0.01])
    mean, fused = observation.fuse([0.0, 0.0], cov, [1.0, 2.0], cov)
    assert mean == pytest.approx([0.5, 1.0])
    assert fused == pytest.approx(cov / 2)
    # a certain prior is not moved; a certain observation wins
    m, c = observation.fuse([1.0, 1.0], np.zeros((2, 2)), [3.0, 3.0], cov)
    assert m == pytest.approx([1.0, 1.0]) and c == pytest.approx(np.zeros((2, 2)), abs=1e-15)
    m, c = observation.fuse([1.0, 1.0], cov, [3.0, 3.0], np.zeros((2, 2)))
    assert m == pytest.approx([3.0, 3.0])
    m, c = observation.fuse([1.0, 1.0], np.zeros((2, 2)), [3.0, 3.0], np.zeros((2, 2)))
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(c))


def spd(draw_vals):
    a, b, c = draw_vals
    L = np.array([[a, 0.0], [b, c]])
    return L @ L.T + 1e-6 * np.eye(2)


mats = st.tuples(st.floats(0.01, 2), st.floats(-2, 2), st.floats(0.01, 2)).map(spd)
vecs = st.tuples(st.floats(-10, 10), st.floats(-10, 10)).map(np.array)


@settings(max_examples=50, deadline=None)
@given(vecs, mats, vecs, mats)
def test_fuse_is_information_form_product(x, p, z, r):
    m, c = observation.fuse(x, p, z, r)
    info = np.linalg.inv(p) + np.linalg.inv(r)
    assert np.linalg.inv(c) == pytest.approx(info, rel=1e-6, abs=1e-6)
    expected = np.linalg.solve(info, np.linalg.solve(p, x) + np.linalg.solve(r, z))
    assert m == pytest.approx(expected, rel=1e-6, abs=1e-6)
    assert np.all(np.linalg.eigvalsh(c) >= 0) and np.allclose(c, c.T)


def test_belief_ellipse_hand_values():
    e = observation.belief_ellipse([1.0, 2.0], np.diag([4.0, 1.0]), 0.95)
    s = chi2.ppf(0.95, 2)
    assert s == pytest.approx(-2 * math.log(0.05))
    assert e.semi_axes == pytest.approx((2 * math.sqrt(s), math.sqrt(s)))
    assert e.angle == pytest.approx(0.0, abs=1e-12)
    assert e.center == pytest.approx([1.0, 2.0])
    # major axis along y
    e = observation.belief_ellipse([0.0, 0.0], np.diag([1.0, 9.0]))
    assert abs(e.angle) == pytest.approx(math.pi / 2)
    assert e.semi_axes[0] == pytest.approx(3 * math.sqrt(s))
    # rotated by 30°
    rot = np.array([[math.cos(0.5236), -math.sin(0.5236)], [math.sin(0.5236), math.cos(0.5236)]])
    e = observation.belief_ellipse([0.0, 0.0], rot @ np.diag([4.0, 1.0]) @ rot.T)
    assert e.angle == pytest.approx(0.5236)


@pytest.mark.parametrize("conf", [0.5, 0.95, 0.99])
def test_ellipse_covers_its_confidence(conf):
    rng = np.random.default_rng(11)
    cov = np.array([[0.09, 0.05], [0.05, 0.04]])
    e = observation.belief_ellipse([2.0, -1.0], cov, conf)
    n = 20000
    pts = rng.multivariate_normal([2.0, -1.0], cov, n)
    frac = e.contains(pts).mean()
    band = 4.5 * math.sqrt(conf * (1 - conf) / n)
    assert abs(frac - conf) <= band


def brute_dilated(points, center, a, b, angle, n=20000):
    """Dense sampling of the dilated region: is each point inside the ellipse, and its distance
    to the nearest of n boundary samples."""
    u = np.linspace(0, 2 * math.pi, n, endpoint=False)
    c, s = math.cos(angle), math.sin(angle)
    bx, by = a * np.cos(u), b * np.sin(u)
    boundary = np.column_stack([c * bx - s * by, s * bx + c * by]) + center
    d = points - center
    lx, ly = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    # inside test written without dividing by (possibly zero) semi-axes
    inside = (lx * b) ** 2 + (ly * a) ** 2 <= (a * b) ** 2 if b > 0 else (np.abs(ly) == 0) & (np.abs(lx) <= a)
    dist = cKDTree(boundary).query(points)[0]
    return inside, dist


@settings(max_examples=60, deadline=None)
@given(
    st.one_of(st.just(0.0), st.floats(1e-3, 3.0)),
    st.one_of(st.just(0.0), st.floats(1e-3, 1.0)),
    st.floats(-math.pi, math.pi),
    st.floats(0.0, 1.5),
    st.integers(0, 2**31),
)
def test_contains_matches_brute_force_dilation(a, ratio, angle, margin, seed):
    b = a * ratio
    center = np.array([0.3, -0.7])
    e = Ellipse(center, (a, b), angle)
    rng = np.random.default_rng(seed)
    ext = a + margin + 0.5
    pts = center + rng.uniform(-ext, ext, (400, 2))
    inside, dist = brute_dilated(pts, center, a, b, angle)
    expected = inside | (dist <= margin)
    # the boundary sampling is 2πa/20000 apart: ignore points that close to the region's edge
    tol = 2 * math.pi * max(a, 1e-9) / 20000 + 1e-9
    clear = inside | (np.abs(dist - margin) > tol)
    got = e.contains(pts, margin)
    assert np.array_equal(got[clear], expected[clear])
    assert np.all(e.distance(pts)[inside] == 0.0)


@settings(max_examples=80, deadline=None)
@given(
    st.one_of(st.just(0.0), st.floats(1e-6, 3.0)),
    st.one_of(st.just(0.0), st.just(1.0), st.floats(1e-6, 1.0)),
    st.floats(-math.pi / 2, math.pi / 2),
    st.one_of(st.just(0.0), st.floats(0.0, 1.5)),
    st.integers(0, 2**31),
)
def test_contains_is_the_distance_threshold_exactly(a, ratio, angle, margin, seed):
    # contains decides far points by a bound, without the bisection: the answer must be the
    # bisection's own, bit for bit, also for points at the limit (the world model's path check
    # and the planning grid's regions are made from it, and lockstep missions repeat exactly)
    e = Ellipse(np.array([0.3, -0.7]), (a, a * ratio), angle)
    rng = np.random.default_rng(seed)
    ext = a + margin + 0.5
    pts = e.center + rng.uniform(-ext, ext, (300, 2))
    rim = e.boundary(64, margin) + rng.normal(0.0, 1e-6, (64, 2))  # within 1 µm of the limit
    pts = np.vstack([pts, rim, e.boundary(64, margin)])
    tol = 1e-12 * max(1.0, margin, a)
    assert np.array_equal(e.contains(pts, margin), e.distance(pts) <= margin + tol)
    # a subset of the points gets the same distances, bit for bit (the bisection is per row)
    d = e.distance(pts)
    assert np.array_equal(e.distance(pts[::3]).view(np.int64), d[::3].view(np.int64))


def test_enlarged_semi_axes_miss_points_of_the_dilation():
    e = Ellipse(np.zeros(2), (2.0, 0.5), 0.0)
    margin = 1.0
    # boundary points pushed 0.999 margin along the outward normal are in the Minkowski sum
    u = np.linspace(0, 2 * math.pi, 720, endpoint=False)
    px, py = 2.0 * np.cos(u), 0.5 * np.sin(u)
    nx, ny = 0.5 * np.cos(u), 2.0 * np.sin(u)
    norm = np.hypot(nx, ny)
    pts = np.column_stack([px + 0.999 * margin * nx / norm, py + 0.999 * margin * ny / norm])
    assert e.contains(pts, margin).all()
    enlarged = (pts[:, 0] / 3.0) ** 2 + (pts[:, 1] / 1.5) ** 2 <= 1
    assert not enlarged.all()  # the naive region misses some of them


def test_degenerate_ellipses():
    point = observation.belief_ellipse([1.0, 1.0], np.zeros((2, 2)))
    assert point.semi_axes == (0.0, 0.0)
    pts = np.array([[1.0, 1.0], [1.5, 1.0], [1.0, 1.71], [2.0, 2.0]])
    assert point.contains(pts, 0.7).tolist() == [True, True, False, False]
    assert point.contains(pts).tolist() == [True, False, False, False]
    segment = observation.belief_ellipse([0.0, 0.0], np.diag([1.0, 0.0]))
    a = segment.semi_axes[0]
    assert segment.semi_axes[1] == 0.0
    pts = np.array([[0.5 * a, 0.0], [0.5 * a, 0.3], [a + 0.3, 0.0], [a + 0.3, 0.1]])
    assert segment.distance(pts) == pytest.approx([0.0, 0.3, 0.3, math.hypot(0.3, 0.1)])
    assert segment.contains(pts, 0.3).tolist() == [True, True, True, False]
    assert point.contains(np.zeros((0, 2))).shape == (0,)
    assert point.contains([1.0, 1.0]).tolist() == [True]  # a single point (2,)


def test_boundary_lies_at_margin():
    e = Ellipse(np.array([1.0, 2.0]), (1.5, 0.4), 0.7)
    pts = e.boundary(256, margin=0.3)
    assert e.distance(pts) == pytest.approx(np.full(256, 0.3), abs=1e-9)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: observation.observe([0, 0], np.eye(3), [1, 0], np.eye(2)), "robot_pose"),
        (lambda: observation.observe([0, 0, float("nan")], np.eye(3), [1, 0], np.eye(2)), "robot_pose"),
        (lambda: observation.observe([0, 0, 0], np.triu(np.ones((3, 3))), [1, 0], np.eye(2)), "robot_cov"),
        (lambda: observation.observe([0, 0, 0], -np.eye(3), [1, 0], np.eye(2)), "robot_cov"),
        (lambda: observation.observe([0, 0, 0], np.eye(3), [-1, 0], np.eye(2)), "measurement"),
        (lambda: observation.observe([0, 0, 0], np.eye(3), [1, 0], [[1, 2], [2, 1]]), "measurement_cov"),
        (lambda: observation.fuse([0, 0], np.eye(2), [0, 0], np.full((2, 2), np.nan)), "obs_cov"),
        (lambda: observation.belief_ellipse([0, 0], np.eye(2), 1.0), "confidence"),
        (lambda: observation.belief_ellipse([0, 0], np.eye(2), 0.0), "confidence"),
        (lambda: observation.belief_ellipse([0, 0], np.eye(3)), "cov"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).contains([[0, 0]], -0.1), "margin"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).contains([0, 0, 0]), "points"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).contains([[0, np.inf]]), "points"),
        (lambda: Ellipse(np.zeros(2), (0.5, 1.0), 0.0), "semi_axes"),
    ],
)
def test_out_of_domain(call, name):
    with pytest.raises(ValueError, match=name):
        call()
