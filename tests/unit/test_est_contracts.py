"""The estimators' documented contracts that the mutation run (docs/mutation.md) found untested:
every out-of-domain argument raises ``ValueError`` whose message starts with the argument's
name, the exact bounds of each check, the persistence format, and edge cases of the pure
functions (degenerate ellipses, scalar inputs, the Monte Carlo reference path)."""

import json
import math
import warnings

import numpy as np
import pytest

from namo_bt.estimators import blockage, bypass, decision, observation, removal
from namo_bt.estimators.interval import Interval
from namo_bt.estimators.observation import Ellipse

INF = math.inf
Z2, Z3 = np.zeros((2, 2)), np.zeros((3, 3))


@pytest.mark.parametrize(
    "call, name",
    [
        # blockage
        (lambda: blockage.trajectory_blockage([-1.0], 0.3, 0.45, 0.05, 1.0, 10.0), "widths"),
        (lambda: blockage.trajectory_blockage([1.0], -0.3, 0.45, 0.05, 1.0, 10.0), "robot_radius"),
        (lambda: blockage.trajectory_blockage([1.0], 0.3, 0.45, 0.05, -1.0, 10.0), "k"),
        (lambda: blockage.trajectory_blockage([1.0], 0.3, 0.45, 0.05, 1.0, 0.0), "free_area"),
        (lambda: blockage.trajectory_blockage([1.0], 0.3, -0.45, 0.05, 1.0, 1.0), "mu"),
        (lambda: blockage.blockage_cost(1.5, Interval(1.0, 2.0)), "p_block"),
        (lambda: blockage.blockage_cost(0.5, -1.0), "c_mo"),
        (lambda: blockage.blockage_cost(0.5, float("nan")), "c_mo"),
        # bypass
        (lambda: bypass.trajectory_features(np.zeros((0, 3))), "poses"),
        (lambda: bypass.trajectory_features([[0.0, 0.0, np.inf]]), "poses"),
        (lambda: bypass.poses_from_points([[0.0, np.nan]]), "points"),
        (lambda: bypass.poses_from_points(np.zeros((3, 3))), "points"),
        (lambda: bypass.AverageSpeedModel(speed=1.0).interval([1.0, 0.0, 0.0], n_sigma=-1.0), "n_sigma"),
        (lambda: bypass.AverageSpeedModel(speed=1.0).intervals([[1.0, 0.0, 0.0]], n_sigma=-1.0), "n_sigma"),
        (lambda: bypass.AverageSpeedModel(speed=1.0).interval(np.ones((2, 3))), r"interval\(\) takes a single"),
        (lambda: bypass.sample_segments(np.zeros((5, 3)), np.arange(4.0), 3, np.random.default_rng(0)), "stamps"),
        # decision and interval
        (lambda: decision.is_feasible(3.0), "interval"),
        (lambda: decision.laplace_utility("ab c"), "interval"),
        (lambda: Interval(1.0, 2.0) + float("nan"), "other"),
        (lambda: Interval(1.0, 2.0) * -1.0, "k"),
        # observation
        (lambda: observation.observe([0.0, 0.0], Z3, [1.0, 0.0], Z2), "robot_pose"),
        (lambda: observation.observe([0.0, 0.0, 0.0], -np.eye(3), [1.0, 0.0], Z2), "robot_cov"),
        (lambda: observation.observe([0.0, 0.0, 0.0], Z3, [1.0], Z2), "measurement"),
        (lambda: observation.observe([0.0, 0.0, 0.0], Z3, [-1.0, 0.0], Z2), "measurement range"),
        (lambda: observation.observe([0.0, 0.0, 0.0], Z3, [1.0, 0.0], -np.eye(2)), "measurement_cov"),
        (lambda: observation.fuse([0.0], Z2, [0.0, 0.0], Z2), "mean"),
        (lambda: observation.fuse([0.0, 0.0], -np.eye(2), [0.0, 0.0], Z2), "cov"),
        (lambda: observation.fuse([0.0, 0.0], Z2, [0.0, np.inf], Z2), "obs_mean"),
        (lambda: observation.fuse([0.0, 0.0], Z2, [0.0, 0.0], np.ones((3, 3))), "obs_cov"),
        (lambda: observation.belief_ellipse([0.0, np.nan], Z2), "mean"),
        (lambda: observation.belief_ellipse([0.0, 0.0], [[0.0, 1.0], [1.0, 0.0]]), "cov"),
        (lambda: observation.belief_ellipse([0.0, 0.0], Z2, 0.0), "confidence"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).boundary(8, margin=-0.1), "margin"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).boundary(2), "n must be >= 3"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).contains([[0.0, 0.0]], margin=-0.1), "margin"),
        # removal
        (lambda: removal.expected_attempts(1.5, 2), "p_success"),
        (lambda: removal.expected_attempts(0.5, 0), "max_attempts"),
        (lambda: removal.expected_removal_cost(-1.0, 0.5, 2, 1.0), "t_mo"),
        (lambda: removal.expected_removal_cost(1.0, -0.5, 2, 1.0), "p_success"),
        (lambda: removal.expected_removal_cost(1.0, 0.5, 0, 1.0), "max_attempts"),
        (lambda: removal.expected_removal_cost(1.0, 0.5, 2, -1.0), "c_bypass"),
        (lambda: removal.expected_removal_cost(1.0, 0.5, 2, INF, give_up_cost=-1.0), "give_up_cost"),
        (lambda: removal.success_interval(1.0, 1.0, 1.5), "confidence"),
        (lambda: removal.removal_cost_interval(-1.0, 1.0, 1.0, 1, 1.0), "t_mo"),
        (lambda: removal.removal_cost_interval(Interval(-1.0, 1.0), 1.0, 1.0, 1, 1.0), "t_mo"),
        (lambda: removal.removal_cost_interval(1.0, 1.0, 1.0, 0, 1.0), "max_attempts"),
        (lambda: removal.removal_cost_interval(1.0, 1.0, 1.0, 1, -1.0), "c_bypass"),
        (lambda: removal.removal_cost_interval(1.0, 1.0, 1.0, 1, 1.0, 0.0), "confidence"),
        (lambda: removal.removal_cost_interval(1.0, 1.0, 1.0, 1, INF, give_up_cost=-1.0), "give_up_cost"),
        (lambda: removal.SuccessBelief(1.0, 1.0).update("yes"), "success"),
    ],
)
def test_errors_start_with_the_argument_name(call, name):
    with pytest.raises(ValueError, match=rf"^{name}"):
        call()


# ------------------------------------------------------------------------- exact bounds


def test_bounds_are_inclusive_where_documented():
    # a zero give-up cost, zero attempts time and zero radius are legal
    assert removal.expected_removal_cost(10.0, 0.6, 1, INF, give_up_cost=0.0) == 10.0
    assert removal.expected_removal_cost(10.0, 0.6, 1, INF, give_up_cost=0.5) == pytest.approx(10.2)
    iv = removal.removal_cost_interval(10.0, 1.0, 1.0, 1, INF, 0.9, give_up_cost=0.5)
    assert iv.lo == pytest.approx(10.025) and iv.hi == pytest.approx(10.475)
    assert removal.removal_cost_interval(0.0, 1.0, 1.0, 1, 0.0) == Interval(0.0, 0.0)
    assert blockage.trajectory_blockage([0.5], 0.0, 0.45, 0.05, 1.0, 1.0) == 0.0
    # a cost below 1 s and an infinite one are legal costs
    assert blockage.blockage_cost(0.5, 0.5) == Interval(0.25, 0.25)
    assert blockage.blockage_cost(0.5, INF) == Interval(INF, INF)
    assert blockage.blockage_cost(0.5, 0) == Interval(0.0, 0.0)
    # a range of 0 m (the MO at the camera) and below 1 m are legal measurements
    m, _ = observation.observe([1.0, 2.0, 0.3], Z3, [0.0, 0.0], Z2)
    assert m.tolist() == [1.0, 2.0]
    m, _ = observation.observe([1.0, 2.0, 0.0], Z3, [0.5, 0.0], Z2)
    assert m == pytest.approx([1.5, 2.0])
    # the ±nσ interval takes any n >= 0
    m = bypass.AverageSpeedModel(speed=1.0)
    assert m.interval([3.0, 0.0, 0.0], n_sigma=0.5) == Interval(3.0, 3.0)
    assert m.interval([3.0, 0.0, 0.0], n_sigma=0.0) == Interval(3.0, 3.0)
    # scaling by an infinite count
    assert Interval(1.0, 2.0) * INF == Interval(INF, INF)
    # a boundary of 3 points
    assert Ellipse(np.zeros(2), (1.0, 0.5), 0.0).boundary(3).shape == (3, 2)


def test_covariance_tolerances_are_relative_to_the_largest_entry():
    # asymmetry tolerance 1e-9 x max(1, max |entry|): exactly at the tolerance is accepted
    observation.belief_ellipse([0.0, 0.0], [[1.0, 1e-9], [0.0, 1.0]])
    with pytest.raises(ValueError, match="^cov must be symmetric"):
        observation.belief_ellipse([0.0, 0.0], [[1.0, 1.5e-9], [0.0, 1.0]])
    # scaled by the largest entry: 1e-8 on entries of 100 is within 1e-7
    observation.belief_ellipse([0.0, 0.0], [[100.0, 1e-8], [0.0, 100.0]])
    # the smallest eigenvalue may be -tol, not less
    e = observation.belief_ellipse([0.0, 0.0], np.diag([1.0, -1e-9]))
    assert e.semi_axes[1] == 0.0  # clipped before the square root
    with pytest.raises(ValueError, match="^cov must be positive semi-definite"):
        observation.belief_ellipse([0.0, 0.0], np.diag([1.0, -2e-9]))
    e = observation.belief_ellipse([0.0, 0.0], np.diag([-1e-12, 0.0]))
    assert e.semi_axes == (0.0, 0.0)


def test_interval_multiplication_by_a_non_number_is_a_type_error():
    with pytest.raises(TypeError):
        Interval(1.0, 2.0) * "2"  # type: ignore[operator]
    with pytest.raises(TypeError):
        "2" * Interval(1.0, 2.0)  # type: ignore[operator]


def test_success_belief_interval_passes_its_confidence():
    b = removal.SuccessBelief(1.0, 1.0)
    assert b.interval(0.9).lo == pytest.approx(0.05) and b.interval(0.9).hi == pytest.approx(0.95)
    assert b.interval(0.5).lo == pytest.approx(0.25)


# ------------------------------------------------------------------- ellipse edge cases


def test_belief_ellipse_angle_is_in_the_half_open_range_for_any_orientation():
    for theta in np.linspace(-math.pi / 2 + 0.05, math.pi / 2 - 0.05, 37):
        rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        e = observation.belief_ellipse([0.0, 0.0], rot @ np.diag([0.09, 0.01]) @ rot.T)
        assert -math.pi / 2 < e.angle <= math.pi / 2
        assert e.angle == pytest.approx(theta, abs=1e-9), theta


def test_boundary_of_degenerate_ellipses_is_the_offset_curve():
    # a point dilated by 0.5: a circle of radius 0.5 (the normal falls back to (cos u, sin u)),
    # without a division by zero on the way
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dot = Ellipse(np.array([1.0, -1.0]), (0.0, 0.0), 0.0).boundary(12, margin=0.5)
    assert np.hypot(dot[:, 0] - 1.0, dot[:, 1] + 1.0) == pytest.approx(np.full(12, 0.5))
    assert dot[0] == pytest.approx([1.5, -1.0])
    assert dot[3] == pytest.approx([1.0, -0.5])  # u = π/2
    # a segment: its end cap at u = 0 is offset along the axis, every point lies at the margin
    e = Ellipse(np.zeros(2), (1.0, 0.0), 0.0)
    seg = e.boundary(4, margin=0.2)
    assert seg[0] == pytest.approx([1.2, 0.0]) and seg[1] == pytest.approx([0.0, 0.2])
    assert e.distance(seg) == pytest.approx(np.full(4, 0.2))


def test_boundary_samples_the_whole_curve_evenly():
    e = Ellipse(np.zeros(2), (2.0, 1.0), 0.0)
    pts = e.boundary()
    assert pts.shape == (64, 2)
    # u in [0, 2π) without repeating the first point: the 17th point is at u = π/2
    assert pts[16] == pytest.approx([0.0, 1.0], abs=1e-12)
    assert pts[32] == pytest.approx([-2.0, 0.0], abs=1e-12)
    assert not np.allclose(pts[0], pts[-1])
    four = e.boundary(4)
    assert four == pytest.approx(np.array([[2.0, 0.0], [0.0, 1.0], [-2.0, 0.0], [0.0, -1.0]]), abs=1e-12)


# ------------------------------------------------------------------ bypass edge cases


def test_poses_from_points_keeps_the_last_heading_and_a_lone_point():
    poses = bypass.poses_from_points([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert poses[:, 2] == pytest.approx([0.0, math.pi / 2, math.pi, math.pi])
    assert bypass.poses_from_points([[1.0, 2.0]]).tolist() == [[1.0, 2.0, 0.0]]


def test_sample_segments_draws_every_sub_segment():
    # stamps i²: every (first, last) pair of 5 poses has its own duration
    t = np.arange(5.0) ** 2
    poses = np.column_stack([t, np.zeros(5), np.zeros(5)])
    _, y = bypass.sample_segments(poses, t, 400, np.random.default_rng(0))
    pairs = {float(t[j] - t[i]) for i in range(5) for j in range(i + 1, 5)}
    assert set(y.tolist()) == pairs
    _, y3 = bypass.sample_segments(poses, t, 400, np.random.default_rng(0), min_points=3)
    assert set(y3.tolist()) == {float(t[j] - t[i]) for i in range(5) for j in range(i + 2, 5)}
    # min_points may be the whole drive; repeated stamps (a stop) are fine
    X, y5 = bypass.sample_segments(poses, t, 3, np.random.default_rng(0), min_points=5)
    assert y5.tolist() == [16.0] * 3 and X[:, 0].tolist() == [16.0] * 3
    still = np.array([0.0, 1.0, 1.0, 2.0, 3.0])
    _, ys = bypass.sample_segments(poses, still, 5, np.random.default_rng(0))
    assert np.all(ys >= 0.0)


def test_gp_file_format_and_round_trip(tmp_path):
    rng = np.random.default_rng(8)
    X = np.column_stack([rng.uniform(1.0, 8.0, 30), rng.uniform(0.0, 0.5, 30), rng.uniform(0.0, 0.05, 30)])
    y = 2.0 * X[:, 0] + rng.normal(0.0, 0.2, 30)
    gp = bypass.BypassTimeModel(max_optimize_points=20, n_restarts_optimizer=0, random_state=3).fit(X, y)
    data = gp.to_dict()
    assert data["features"] == ["F_l", "F_s", "F_v"]
    assert isinstance(data["kernel"]["expr"], str) and "RBF" in data["kernel"]["expr"]
    ls = data["kernel"]["params"]["length_scale"]
    assert len(ls) == 3 and all(isinstance(v, float) and v > 0 for v in ls)
    assert (data["max_optimize_points"], data["random_state"]) == (20, 3)
    back = bypass.BypassTimeModel.from_dict(json.loads(json.dumps(data)))
    assert (back.max_optimize_points, back.random_state) == (20, 3)
    assert back.to_dict() == data  # load-save keeps the file
    # older files without the optional fields get the defaults
    for key in ("max_optimize_points", "random_state"):
        del data[key]
    old = bypass.BypassTimeModel.from_dict(data)
    assert (old.max_optimize_points, old.random_state) == (None, 0)
    with pytest.raises(ValueError, match="version 99"):
        bypass.load_model(dict(data, version=99))


# ---------------------------------------------------------------- blockage edge cases


def test_monte_carlo_reference_is_used_and_keeps_the_shape():
    w = np.array([[2.0, 1.8], [1.6, np.inf]])
    cf = blockage.corridor_blockage(w, 0.3, 1.2, 0.05)
    mc = blockage.corridor_blockage(w, 0.3, 1.2, 0.05, rng=np.random.default_rng(5), n_samples=20_000)
    assert mc.shape == (2, 2) and cf.shape == (2, 2)
    np.testing.assert_allclose(mc, cf, atol=0.02)
    assert mc[1, 1] == 0.0
    # the trajectory's sampling reference really samples (it differs from the closed form by noise)
    t_cf = blockage.trajectory_blockage([2.0, 1.8], 0.3, 1.2, 0.05, 1.0, 10.0)
    t_mc = blockage.trajectory_blockage([2.0, 1.8], 0.3, 1.2, 0.05, 1.0, 10.0, rng=np.random.default_rng(1))
    assert t_mc != t_cf and abs(t_mc - t_cf) < 0.01


def test_trajectory_blockage_takes_a_scalar_width_and_a_certain_block_quietly():
    assert blockage.trajectory_blockage(2.0, 0.3, 1.2, 0.0, 1.0, 10.0) == pytest.approx(0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert blockage.trajectory_blockage([1.7, 2.0], 0.3, 1.2, 0.0, 10.0, 1.0) == 1.0


# --------------------------------------------------------------------- bypass models


@pytest.mark.parametrize(
    "call, exc, message",
    [
        (lambda: bypass.BypassTimeModel().predict([[1.0, 0.0, 0.0]]), RuntimeError, "BypassTimeModel is not fitted"),
        (lambda: bypass.BypassTimeModel().to_dict(), RuntimeError, "BypassTimeModel is not fitted"),
        (lambda: bypass.AverageSpeedModel().predict([[1.0, 0.0, 0.0]]), RuntimeError, "AverageSpeedModel is not fitted"),
        (lambda: bypass.TrapezoidModel().predict([[1.0, 0.0, 0.0]]), RuntimeError, "TrapezoidModel is not fitted"),
        (lambda: bypass.TrapezoidModel(v_max=1.0).predict([[1.0, 0.0, 0.0]]), RuntimeError, "TrapezoidModel is not fitted"),
        (lambda: bypass.TrapezoidModel(accel=1.0).predict([[1.0, 0.0, 0.0]]), RuntimeError, "TrapezoidModel is not fitted"),
        (lambda: bypass.BypassTimeModel().fit([[1.0, 0.0, 0.0]], [1.0]), ValueError, "X must hold at least 2"),
        (lambda: bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0]], [-1.0]), ValueError, "y must be finite durations"),
        (lambda: bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0]], [np.nan]), ValueError, "y must be finite durations"),
        (lambda: bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0]], [0.0]), ValueError, r"y and X\[:, 0\] must have positive"),
        (lambda: bypass.AverageSpeedModel().fit([[0.0, 0.0, 0.0]], [1.0]), ValueError, r"y and X\[:, 0\] must have positive"),
        (lambda: bypass.TrapezoidModel(v_max=0.0, accel=1.0), ValueError, "v_max"),
        (lambda: bypass.TrapezoidModel(v_max=-1.0, accel=1.0), ValueError, "v_max"),
        (lambda: bypass.TrapezoidModel(v_max=1.0, accel=0.0), ValueError, "accel"),
        (lambda: bypass.TrapezoidModel(v_max=1.0, accel=-1.0), ValueError, "accel"),
        (lambda: bypass.TrapezoidModel(v_max=1.0, accel=1.0, a=1.0), ValueError, "give accel or its alias"),
        (lambda: bypass.TrapezoidModel(v_max=1.0, accel=1.0, phases=2.0), ValueError, "phases"),
        (lambda: bypass.TrapezoidModel(v_max=1.0, accel=1.0, phases=True), ValueError, "phases"),
    ],
)
def test_model_errors(call, exc, message):
    with pytest.raises(exc, match=rf"^{message}"):
        call()


def test_model_defaults_and_small_legal_inputs():
    m = bypass.BypassTimeModel()
    assert (m.max_optimize_points, m.n_restarts_optimizer, m.random_state) == (500, 1, 0)
    # the smallest training set is 2 samples; half a second and half a metre are legal sums
    X2 = np.array([[1.0, 0.0, 0.0], [3.0, 0.1, 0.0]])
    two = bypass.BypassTimeModel(n_restarts_optimizer=0).fit(X2, [2.0, 6.0])
    assert np.all(np.isfinite(two.predict(X2)[0]))
    assert bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0]], [0.5]).speed == 2.0
    assert bypass.AverageSpeedModel().fit([[0.5, 0.0, 0.0]], [2.0]).speed == 0.25
    lo, hi = bypass.AverageSpeedModel(speed=1.0).intervals([[3.0, 0.0, 0.0]], n_sigma=0.5)
    assert lo.tolist() == [3.0] and hi.tolist() == [3.0]


def test_gp_standardises_each_feature_and_keeps_constant_ones():
    rng = np.random.default_rng(4)
    X = np.column_stack([rng.uniform(1.0, 9.0, 25), rng.uniform(0.0, 0.4, 25), np.zeros(25)])
    y = 2.0 * X[:, 0] + rng.normal(0.0, 0.2, 25)
    gp = bypass.BypassTimeModel(n_restarts_optimizer=0).fit(X, y)
    np.testing.assert_allclose(gp.x_mean_, X.mean(axis=0))
    np.testing.assert_allclose(gp.x_scale_, [X[:, 0].std(), X[:, 1].std(), 1.0])  # F_v constant: 1
    assert np.all(np.isfinite(gp.predict(X)[0]))
    # the hyperparameter search space of the kernel
    bounds = np.exp(gp.gp_.kernel_.bounds)
    np.testing.assert_allclose(bounds, [[1e-3, 1e3], [1e-2, 1e3], [1e-2, 1e3], [1e-2, 1e3], [1e-6, 10.0]], rtol=1e-9)


def test_gp_hyperparameters_come_from_the_seeded_subset():
    from sklearn.gaussian_process import GaussianProcessRegressor

    rng = np.random.default_rng(6)
    X = np.column_stack([rng.uniform(1.0, 9.0, 40), rng.uniform(0.0, 0.4, 40), rng.uniform(0.0, 0.04, 40)])
    y = 2.0 * X[:, 0] + 3.0 * X[:, 1] + rng.normal(0.0, 0.3, 40)
    gp = bypass.BypassTimeModel(max_optimize_points=12, n_restarts_optimizer=1, random_state=7).fit(X, y)
    # the documented procedure: standardise, draw 12 of the 40 without replacement (seed 7),
    # maximise the marginal likelihood there with one restart (seed 7), then fit all 40
    Xs = (X - X.mean(axis=0)) / X.std(axis=0)
    sub = np.sort(np.random.default_rng(7).choice(40, 12, replace=False))
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    # the kernel as the model documents it, written out here (not taken from the module)
    kernel = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(3), (1e-2, 1e3)) + WhiteKernel(1e-2, (1e-6, 1e1))
    ref = GaussianProcessRegressor(kernel=kernel, normalize_y=True,
                                   n_restarts_optimizer=1, random_state=7).fit(Xs[sub], y[sub])
    np.testing.assert_allclose(gp.gp_.kernel_.theta, ref.kernel_.theta, rtol=1e-7, atol=1e-9)
    assert len(gp.gp_.X_train_) == 40
    # on all 40 points the optimum is another one
    full = bypass.BypassTimeModel(max_optimize_points=None, n_restarts_optimizer=1, random_state=7).fit(X, y)
    assert not np.allclose(full.gp_.kernel_.theta, gp.gp_.kernel_.theta)


def test_trapezoid_fit_stays_within_its_physical_bounds():
    lengths = np.linspace(100.0, 1000.0, 20)
    X = np.column_stack([lengths, np.zeros(20), np.zeros(20)])
    # a 20 m/s robot: v_max is capped at 10 m/s (and the start point is clipped into the box)
    fast = bypass.TrapezoidModel(accel=1.0).fit(X, bypass.TrapezoidModel(v_max=20.0, accel=1.0).predict(X)[0])
    assert fast.v_max == pytest.approx(10.0, rel=1e-4)
    # a 0.1 mm/s robot: capped at 1 mm/s from below
    slow_X = np.column_stack([np.linspace(0.01, 0.1, 20), np.zeros(20), np.zeros(20)])
    slow_y = bypass.TrapezoidModel(v_max=1e-4, accel=1.0).predict(slow_X)[0]
    slow = bypass.TrapezoidModel(accel=1.0).fit(slow_X, slow_y)
    assert slow.v_max == pytest.approx(1e-3, rel=1e-4)
    # a 200 m/s² robot: the acceleration is capped at 100 m/s²
    quick = bypass.TrapezoidModel(v_max=1.0).fit(X, bypass.TrapezoidModel(v_max=1.0, accel=500.0).predict(X)[0])
    assert quick.accel == pytest.approx(100.0, rel=1e-4)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: blockage.blockage_given_size(-0.1, 2.0, 0.3), "l_mo"),
        (lambda: blockage.blockage_given_size(0.1, np.inf, 0.3), "width"),
        (lambda: blockage.blockage_given_size(0.1, 2.0, -0.3), "robot_radius"),
        (lambda: bypass.AverageSpeedModel(speed=1.0).predict([[np.inf, 0.0, 0.0]]), "X must be finite"),
        (lambda: bypass.AverageSpeedModel(speed=1.0).predict([[1.0, -0.1, 0.0]]), "X must be non-negative"),
        (lambda: bypass.AverageSpeedModel(speed=-1.0), "speed"),
        (lambda: Ellipse(np.array([0.0, np.nan]), (1.0, 0.5), 0.0), "center"),
        (lambda: Ellipse(np.zeros(2), (-1.0, 0.0), 0.0), r"semi_axes\[0\]"),
        (lambda: Ellipse(np.zeros(2), (1.0, -0.5), 0.0), r"semi_axes\[1\]"),
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), 0.0).contains([[0.0, np.inf]]), "points must be finite"),
        (lambda: removal.success_interval(0.0, 1.0), "alpha"),
        (lambda: removal.success_interval(1.0, 0.0), "beta"),
    ],
)
def test_more_errors_start_with_the_argument_name(call, name):
    with pytest.raises(ValueError, match=rf"^{name}"):
        call()


def test_one_second_attempts_are_paid():
    # T = 1 s is no special case: 1 (1 + q) with q = 0.5
    assert removal.expected_removal_cost(1.0, 0.5, 2, 0.0) == 1.5


def test_ellipse_centre_is_read_only():
    e = Ellipse(np.array([1.0, 2.0]), (1.0, 0.5), 0.0)
    with pytest.raises(ValueError):
        e.center[0] = 5.0


def test_contains_tolerance_is_relative_to_the_largest_length():
    # 1e-12 x max(1, margin, a): a 1e6 m semi-axis or margin allows 1e-6 m, a unit one 1e-12 m
    long = Ellipse(np.zeros(2), (1e6, 1.0), 0.0)
    assert long.contains([[1e6 + 5e-7, 0.0]]).tolist() == [True]
    assert long.contains([[1e6 + 2e-6, 0.0]]).tolist() == [False]
    dot = Ellipse(np.zeros(2), (0.0, 0.0), 0.0)
    assert dot.contains([[1e6 + 5e-7, 0.0]], margin=1e6).tolist() == [True]
    unit = Ellipse(np.zeros(2), (0.5, 0.5), 0.0)
    assert unit.contains([[0.5 + 0.5e-12, 0.0]]).tolist() == [True]
    assert unit.contains([[0.5 + 1.5e-12, 0.0]]).tolist() == [False]
    assert unit.contains([[0.8 + 0.7e-12, 0.0]], margin=0.3).tolist() == [True]


def test_degenerate_ellipse_distances_raise_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dot = Ellipse(np.array([1.0, 1.0]), (0.0, 0.0), 0.0)
        assert dot.distance([[4.0, 5.0], [1.0, 1.0]]) == pytest.approx([5.0, 0.0])
        assert dot.contains([[1.0, 1.0]]).tolist() == [True]
        seg = Ellipse(np.zeros(2), (1.0, 0.0), 0.3)
        assert seg.distance([[0.0, 0.0], [0.5 * math.cos(0.3), 0.5 * math.sin(0.3)]]) == pytest.approx([0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: blockage.corridor_blockage(np.nan, 0.3, 0.45, 0.05), "width"),
        (lambda: blockage.corridor_blockage(2.0, -0.3, 0.45, 0.05), "robot_radius"),
        (lambda: blockage.corridor_blockage(2.0, 0.3, 0.45, 0.05, rng=np.random.default_rng(0), n_samples=2.5), "n_samples"),
        (lambda: blockage.corridor_blockage(2.0, 0.3, 0.45, 0.05, rng=np.random.default_rng(0), n_samples=True), "n_samples"),
        (lambda: decision.decide({}), "options must not be empty"),
        (lambda: decision.rank([("a", Interval(0.0, 1.0))]), "options must be a mapping name -> Interval, got list"),
    ],
)
def test_corridor_and_decision_errors(call, message):
    with pytest.raises(ValueError, match=rf"^{message}"):
        call()


def test_corridor_monte_carlo_takes_a_single_sample():
    # one draw of l ~ N(1.2, 0.05) on W = 2: p(b | l) for that l, strictly between 0 and 1
    p = blockage.corridor_blockage(2.0, 0.3, 1.2, 0.05, rng=np.random.default_rng(0), n_samples=1)
    assert 0.0 < p < 1.0


def test_gp_search_is_seeded_with_the_models_restarts(monkeypatch):
    # the hyperparameter search runs with the model's restarts and seed (on the test data above a
    # restart finds the same optimum, so only the arguments show it)
    import sklearn.gaussian_process as skgp

    seen = []

    class Spy(skgp.GaussianProcessRegressor):
        def fit(self, X, y):
            seen.append((self.n_restarts_optimizer, self.random_state, self.optimizer is None))
            return super().fit(X, y)

    monkeypatch.setattr(skgp, "GaussianProcessRegressor", Spy)
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(1.0, 9.0, 15), rng.uniform(0.0, 0.4, 15), rng.uniform(0.0, 0.04, 15)])
    bypass.BypassTimeModel(n_restarts_optimizer=2, random_state=11).fit(X, 2.0 * X[:, 0])
    assert seen[0] == (2, 11, False)  # the search
    assert seen[-1][2]  # then the fixed-kernel fit on all samples


def test_ellipse_normalises_what_it_is_given():
    e = Ellipse([1, 2], [2, 1], np.float32(0.5))
    assert isinstance(e.center, np.ndarray) and e.center.dtype == float and e.center.tolist() == [1.0, 2.0]
    assert not e.center.flags.writeable
    assert e.semi_axes == (2.0, 1.0) and isinstance(e.semi_axes, tuple)
    assert all(type(v) is float for v in e.semi_axes)
    assert type(e.angle) is float and e.angle == pytest.approx(0.5)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: Ellipse(np.zeros(2), (1.0, 0.5), float("nan")), "angle"),
        (lambda: blockage.corridor_blockage(2.0, 0.3, 0.45, -0.05), "sigma"),
        (lambda: Interval(float("nan"), 1.0), "lo"),
        (lambda: Interval(0.0, float("nan")), "hi"),
        (lambda: Interval(2.0, 1.0), "hi must be >= lo"),
    ],
)
def test_last_errors_start_with_the_argument_name(call, name):
    with pytest.raises(ValueError, match=rf"^{name}"):
        call()
