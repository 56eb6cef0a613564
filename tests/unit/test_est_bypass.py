"""Bypass cost model uncertainty (paper eqs. 2-3): features, GLR, the two baselines."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.estimators import bypass
from namo_bt.estimators.interval import Interval


def test_features_straight_line():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    assert bypass.trajectory_features(poses) == (2.0, 0.0, 0.0)


def test_features_l_turn_hand_values():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2], [1.0, 1.0, math.pi / 2]])
    f_l, f_s, f_v = bypass.trajectory_features(poses)
    # |Δα| = [π/2, 0]: F_s = (π/2 + 0) / (N - 1) with N = 3, F_v = var([π/2, 0]) = (π/4)²
    assert f_l == pytest.approx(2.0)
    assert f_s == pytest.approx(math.pi / 4)
    assert f_v == pytest.approx((math.pi / 4) ** 2)


def test_features_wrap_heading_differences():
    # 3.0 rad to -3.0 rad is a 0.283 rad turn through ±π, not 6 rad
    poses = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, -3.0]])
    _, f_s, f_v = bypass.trajectory_features(poses)
    assert f_s == pytest.approx(2 * math.pi - 6.0)
    assert f_v == 0.0


def test_features_edge_cases_and_errors():
    assert bypass.trajectory_features([[1.0, 2.0, 0.3]]) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="poses"):
        bypass.trajectory_features(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="poses"):
        bypass.trajectory_features(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="poses"):
        bypass.trajectory_features([[0, 0, float("nan")], [1, 0, 0]])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-20, 20)), min_size=2, max_size=40))
def test_features_ranges(rows):
    f_l, f_s, f_v = bypass.trajectory_features(np.array(rows))
    assert f_l >= 0.0
    assert 0.0 <= f_s <= math.pi + 1e-12
    assert 0.0 <= f_v <= (math.pi / 2) ** 2 + 1e-12  # variance of values in [0, π]


def test_poses_from_points():
    poses = bypass.poses_from_points([[0, 0], [1, 0], [1, 1]])
    assert poses[:, 2] == pytest.approx([0.0, math.pi / 2, math.pi / 2])


def test_sample_segments():
    t = np.arange(50) * 0.1
    poses = np.column_stack([t, np.zeros(50), np.zeros(50)])
    X, y = bypass.sample_segments(poses, t, 30, np.random.default_rng(0))
    assert X.shape == (30, 3) and y.shape == (30,)
    assert X[:, 0] == pytest.approx(y)  # 1 m/s straight drive


def synthetic(n, rng, noise=0.5):
    f_l = rng.uniform(0.5, 20.0, n)
    f_s = rng.uniform(0.0, 0.6, n)
    f_v = rng.uniform(0.0, 0.1, n) * f_s
    y = f_l / 0.5 + 8.0 * f_s * np.sqrt(f_l) + 1.0 + rng.normal(0.0, noise, n)
    return np.column_stack([f_l, f_s, f_v]), y


@pytest.fixture(scope="module")
def gp():
    rng = np.random.default_rng(5)
    X, y = synthetic(300, rng)
    return bypass.BypassTimeModel(max_optimize_points=300, n_restarts_optimizer=0).fit(X, y)


def test_gp_predict_matches_sklearn(gp):
    Xq, _ = synthetic(50, np.random.default_rng(9))
    mean, std = gp.predict(Xq)
    ref_mean, ref_std = gp.gp_.predict((Xq - gp.x_mean_) / gp.x_scale_, return_std=True)
    assert mean == pytest.approx(ref_mean, rel=1e-10, abs=1e-9)
    assert std == pytest.approx(ref_std, rel=1e-8, abs=1e-9)
    assert mean.shape == (50,) and std.shape == (50,)
    assert np.all(std > 0)


def test_gp_intervals_cover_about_95_percent(gp):
    Xq, yq = synthetic(2000, np.random.default_rng(10))
    lo, hi = gp.intervals(Xq)
    cover = np.mean((yq >= lo) & (yq <= hi))
    # ±2σ is 95.45% for a Gaussian; allow the fitted noise level's estimation error
    assert 0.92 <= cover <= 0.98
    one = gp.interval(Xq[0])
    assert isinstance(one, Interval)
    assert one.lo == pytest.approx(lo[0]) and one.hi == pytest.approx(hi[0])
    with pytest.raises(ValueError):
        gp.interval(Xq[:2])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 100), st.floats(0, math.pi), st.floats(0, 2.5)), min_size=1, max_size=20))
def test_every_model_interval_is_ordered(rows):
    rng = np.random.default_rng(1)
    X, y = synthetic(40, rng)
    models = [_SMALL_GP(X, y), bypass.AverageSpeedModel().fit(X, y), bypass.TrapezoidModel().fit(X, y)]
    Xq = np.array(rows)
    for model in models:
        lo, hi = model.intervals(Xq)
        assert np.all(0.0 <= lo) and np.all(lo <= hi)


_GP_CACHE = {}


def _SMALL_GP(X, y):
    if "gp" not in _GP_CACHE:
        _GP_CACHE["gp"] = bypass.BypassTimeModel(n_restarts_optimizer=0).fit(X, y)
    return _GP_CACHE["gp"]


def test_gp_save_load_identical_without_refit(gp, tmp_path):
    path = tmp_path / "gp.json"
    gp.save(path)
    data = json.loads(path.read_text())  # plain JSON, no pickle
    assert data["kind"] == "gp" and len(data["kernel"]["theta"]) == 5
    assert set(data["kernel"]["params"]) == {"constant_value", "length_scale", "noise_level"}
    loaded = bypass.BypassTimeModel.load(path)
    assert loaded.gp_.optimizer is None  # hyperparameters restored, not re-optimised
    assert np.array_equal(loaded.gp_.kernel_.theta, gp.gp_.kernel_.theta)
    Xq, _ = synthetic(100, np.random.default_rng(12))
    m1, s1 = gp.predict(Xq)
    m2, s2 = loaded.predict(Xq)
    assert np.array_equal(m1, m2) and np.array_equal(s1, s2)
    assert isinstance(bypass.load_model(path), bypass.BypassTimeModel)
    into = bypass.BypassTimeModel()
    assert into.load(path) is into  # loading into an instance works too
    assert np.array_equal(into.predict(Xq)[0], m1)


def test_gp_errors():
    with pytest.raises(RuntimeError):
        bypass.BypassTimeModel().predict([[1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="X"):
        bypass.BypassTimeModel().fit(np.zeros((5, 2)), np.zeros(5))
    with pytest.raises(ValueError, match="y"):
        bypass.BypassTimeModel().fit(np.ones((5, 3)), np.full(5, np.nan))
    with pytest.raises(ValueError, match="format"):
        bypass.load_model({"format": "pickle"})


def test_average_speed_model(tmp_path):
    X = np.array([[1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    m = bypass.AverageSpeedModel().fit(X, np.array([2.0, 4.0, 6.0]))
    assert m.speed == pytest.approx(0.5)
    mean, std = m.predict([[4.0, 0.1, 0.0]])
    assert mean == pytest.approx([8.0]) and std == pytest.approx([0.0])
    assert m.interval([4.0, 0.1, 0.0]) == Interval(8.0, 8.0)
    m.save(tmp_path / "a.json")
    assert bypass.AverageSpeedModel.load(tmp_path / "a.json").speed == m.speed


def test_trapezoid_model_hand_values_and_fit(tmp_path):
    m = bypass.TrapezoidModel(v_max=1.0, accel=0.5)
    # 10 m >= v²/a = 2 m: 10/1 + 1/0.5 = 12 s; 1 m is a triangle: 2 sqrt(1/0.5)
    mean, std = m.predict([[10.0, 0, 0], [1.0, 0, 0]])
    assert mean == pytest.approx([12.0, 2 * math.sqrt(2.0)])
    assert std == pytest.approx([0.0, 0.0])
    assert bypass.TrapezoidModel(v_max=1.0, a=0.5).accel == 0.5
    two = bypass.TrapezoidModel(v_max=1.0, accel=0.5, phases=2)
    assert two.predict([[10.0, 0, 0]])[0] == pytest.approx([2 * (5.0 + 2.0)])
    # fit recovers v_max and a from noise-free data
    lengths = np.linspace(0.2, 15.0, 60)
    X = np.column_stack([lengths, np.zeros(60), np.zeros(60)])
    truth = bypass.TrapezoidModel(v_max=0.8, accel=0.4)
    fitted = bypass.TrapezoidModel().fit(X, truth.predict(X)[0])
    assert fitted.v_max == pytest.approx(0.8, rel=1e-4)
    assert fitted.accel == pytest.approx(0.4, rel=1e-4)
    fitted.save(tmp_path / "t.json")
    again = bypass.TrapezoidModel.load(tmp_path / "t.json")
    assert (again.v_max, again.accel, again.phases) == (fitted.v_max, fitted.accel, 1)
    with pytest.raises(ValueError, match="gp"):
        bypass.BypassTimeModel.load(tmp_path / "t.json")
    with pytest.raises(RuntimeError):
        bypass.TrapezoidModel().predict(X)
