"""Bypass-time model (paper eqs. 2-3): features of hand paths, the ``[T - 2σ, T + 2σ]`` interval
on fixed predictions, and the two baselines on hand numbers."""

import math

import numpy as np
import pytest

from namo_bt.estimators import bypass
from namo_bt.estimators.interval import Interval


def test_straight_line_features():
    # four waypoints 1 m apart heading +x: F_l = 3, no turn
    poses = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]]
    assert bypass.trajectory_features(poses) == (3.0, 0.0, 0.0)
    # a diagonal 3-4-5 segment and its heading kept
    f_l, f_s, f_v = bypass.trajectory_features([[0.0, 0.0, 0.9273], [3.0, 4.0, 0.9273]])
    assert f_l == pytest.approx(5.0) and f_s == 0.0 and f_v == 0.0


def test_u_turn_features():
    # heading changes |Δα| = [π/2, 0, π/2]: F_s = π/3, F_v = mean(x²) - mean(x)² = π²/6 - π²/9
    poses = [[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2], [1.0, 1.0, math.pi / 2], [0.0, 1.0, math.pi]]
    f_l, f_s, f_v = bypass.trajectory_features(poses)
    assert f_l == pytest.approx(3.0)
    assert f_s == pytest.approx(math.pi / 3)
    assert f_v == pytest.approx(math.pi**2 / 18)


def test_left_and_right_turns_count_alike():
    # |Δα|: a right turn costs as much as a left one: [π/2, π/2] -> F_s = π/2, F_v = 0
    poses = [[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2], [1.0, 1.0, 0.0]]
    f_l, f_s, f_v = bypass.trajectory_features(poses)
    assert f_l == pytest.approx(2.0)
    assert f_s == pytest.approx(math.pi / 2)
    assert f_v == pytest.approx(0.0, abs=1e-15)
    # unequal steps: 0.5 m and 2 m, |Δα| = [0.3, 0.1]: F_s = 0.2, F_v = 0.01
    f_l, f_s, f_v = bypass.trajectory_features([[0.0, 0.0, 0.0], [0.5, 0.0, 0.3], [0.5, 2.0, 0.4]])
    assert f_l == pytest.approx(2.5)
    assert f_s == pytest.approx(0.2)
    assert f_v == pytest.approx(0.01)


def test_poses_from_points_headings():
    poses = bypass.poses_from_points([[0.0, 0.0], [0.0, 2.0], [-1.0, 2.0]])
    assert poses.shape == (3, 3)
    assert poses[:, :2] == pytest.approx(np.array([[0.0, 0.0], [0.0, 2.0], [-1.0, 2.0]]))
    assert poses[:, 2] == pytest.approx([math.pi / 2, math.pi, math.pi])
    assert bypass.poses_from_points([[1.0, 1.0]]).tolist() == [[1.0, 1.0, 0.0]]
    with pytest.raises(ValueError, match="points"):
        bypass.poses_from_points(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="points"):
        bypass.poses_from_points([[0.0, np.inf], [1.0, 0.0]])


def test_sample_segments_durations_and_bounds():
    # 1 m/s along x, 0.5 s per pose: every segment's duration is half its length
    t = np.arange(20) * 0.5
    poses = np.column_stack([t * 2.0, np.zeros(20), np.zeros(20)])
    X, y = bypass.sample_segments(poses, t, 50, np.random.default_rng(4), min_points=3)
    assert X[:, 0] == pytest.approx(2.0 * y)
    assert np.all(y >= 1.0 - 1e-12)  # at least 3 points: 2 steps of 0.5 s
    assert np.all(X[:, 0] <= 2.0 * t[-1] + 1e-9)
    with pytest.raises(ValueError, match="stamps"):
        bypass.sample_segments(poses, t[::-1], 5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="min_points"):
        bypass.sample_segments(poses, t, 5, np.random.default_rng(0), min_points=1)
    with pytest.raises(ValueError, match="min_points"):
        bypass.sample_segments(poses, t, 5, np.random.default_rng(0), min_points=21)


class _Fixed(bypass.BypassTimeModel):
    """The GP's interval logic on a fixed prediction: T [s] and σ [s] per query row."""

    def __init__(self, mean, std):
        super().__init__()
        self._m, self._s = float(mean), float(std)

    def predict(self, X):
        n = len(np.atleast_2d(X))
        return np.full(n, self._m), np.full(n, self._s)


def test_interval_is_two_sigma():
    # T = 10 s, σ = 3 s: [4, 16]
    assert _Fixed(10.0, 3.0).interval([5.0, 0.1, 0.0]) == Interval(4.0, 16.0)
    assert _Fixed(10.0, 3.0).interval([[5.0, 0.1, 0.0]]) == Interval(4.0, 16.0)
    # the low end is clipped at 0 s: T = 10, σ = 6 -> [0, 22]
    assert _Fixed(10.0, 6.0).interval([5.0, 0.1, 0.0]) == Interval(0.0, 22.0)
    assert _Fixed(10.0, 0.0).interval([5.0, 0.1, 0.0]) == Interval(10.0, 10.0)
    assert _Fixed(10.0, 3.0).interval([5.0, 0.1, 0.0], n_sigma=1.0) == Interval(7.0, 13.0)
    lo, hi = _Fixed(10.0, 3.0).intervals(np.ones((4, 3)))
    assert lo.tolist() == [4.0] * 4 and hi.tolist() == [16.0] * 4
    lo, hi = _Fixed(10.0, 6.0).intervals(np.ones((2, 3)))
    assert lo.tolist() == [0.0, 0.0] and hi.tolist() == [22.0, 22.0]
    with pytest.raises(ValueError, match="n_sigma"):
        _Fixed(10.0, 3.0).interval([5.0, 0.1, 0.0], n_sigma=-1.0)
    with pytest.raises(ValueError, match="single"):
        _Fixed(10.0, 3.0).interval(np.ones((2, 3)))


def test_fitted_gp_interval_is_its_mean_two_sigma():
    rng = np.random.default_rng(2)
    f_l = rng.uniform(1.0, 10.0, 60)
    X = np.column_stack([f_l, rng.uniform(0.0, 0.5, 60), rng.uniform(0.0, 0.05, 60)])
    y = 2.0 * f_l + 1.0 + rng.normal(0.0, 0.3, 60)
    gp = bypass.BypassTimeModel(n_restarts_optimizer=0).fit(X, y)
    q = np.array([5.0, 0.2, 0.02])
    mean, std = gp.predict(q)
    assert mean.shape == (1,) and std[0] > 0.05  # the white noise is in σ
    assert mean[0] == pytest.approx(11.0, abs=1.0)
    iv = gp.interval(q)
    assert iv.lo == pytest.approx(mean[0] - 2.0 * std[0], rel=1e-12)
    assert iv.hi == pytest.approx(mean[0] + 2.0 * std[0], rel=1e-12)
    # the noise level learnt is the data's (σ_n = 0.3 s): σ within a factor 2
    assert 0.15 < std[0] < 0.6


def test_average_speed_hand_values():
    # Σ F_l = 6 m over Σ T = 12 s: 0.5 m/s; 3 m takes 6 s, a point interval
    m = bypass.AverageSpeedModel().fit([[2.0, 0.0, 0.0], [4.0, 0.3, 0.0]], [4.0, 8.0])
    assert m.speed == pytest.approx(0.5)
    assert m.interval([3.0, 0.5, 0.1]) == Interval(6.0, 6.0)
    mean, std = m.predict([[3.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert mean.tolist() == [6.0, 2.0] and std.tolist() == [0.0, 0.0]
    # a weighted average (Σ F_l / Σ T), not the mean of the speeds (1 and 0.25 m/s -> 0.625)
    w = bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [1.0, 4.0])
    assert w.speed == pytest.approx(0.4)
    assert bypass.AverageSpeedModel(speed=2.0).predict([[4.0, 0.0, 0.0]])[0].tolist() == [2.0]
    with pytest.raises(RuntimeError):
        bypass.AverageSpeedModel().predict([[1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="positive"):
        bypass.AverageSpeedModel().fit([[0.0, 0.0, 0.0]], [0.0])
    with pytest.raises(ValueError, match="speed"):
        bypass.AverageSpeedModel(speed=0.0)


def test_trapezoid_hand_values():
    # v_max = 0.5 m/s, a = 0.25 m/s²: v²/a = 1 m
    m = bypass.TrapezoidModel(v_max=0.5, accel=0.25)
    mean, std = m.predict([[3.0, 0.0, 0.0], [0.25, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    # 3 m: 3/0.5 + 0.5/0.25 = 8 s; 0.25 m: triangle 2 sqrt(0.25/0.25) = 2 s; 1 m: both give 4 s
    assert mean == pytest.approx([8.0, 2.0, 4.0, 0.0])
    assert std.tolist() == [0.0] * 4
    assert m.interval([3.0, 0.0, 0.0]) == Interval(8.0, 8.0)
    # two legs of 2 m: 2 (2/0.5 + 2) = 12 s;  two legs of 0.25 m: 2 * 2 sqrt(1) = 4 s
    two = bypass.TrapezoidModel(v_max=0.5, accel=0.25, phases=2)
    assert two.predict([[4.0, 0.0, 0.0], [0.5, 0.0, 0.0]])[0] == pytest.approx([12.0, 4.0])
    # only one of the two fitted: the given one is kept
    lengths = np.linspace(0.5, 12.0, 30)
    X = np.column_stack([lengths, np.zeros(30), np.zeros(30)])
    y = bypass.TrapezoidModel(v_max=0.7, accel=0.25).predict(X)[0]
    only_v = bypass.TrapezoidModel(accel=0.25).fit(X, y)
    assert only_v.accel == 0.25 and only_v.v_max == pytest.approx(0.7, rel=1e-5)
    only_a = bypass.TrapezoidModel(v_max=0.7).fit(X, y)
    assert only_a.v_max == 0.7 and only_a.accel == pytest.approx(0.25, rel=1e-5)
    given = bypass.TrapezoidModel(v_max=0.3, accel=0.1).fit(X, y)
    assert (given.v_max, given.accel) == (0.3, 0.1)  # nothing to fit
    with pytest.raises(ValueError, match="phases"):
        bypass.TrapezoidModel(v_max=1.0, accel=1.0, phases=0)
    with pytest.raises(ValueError, match="alias"):
        bypass.TrapezoidModel(v_max=1.0, accel=1.0, a=1.0)


def test_models_round_trip_through_dicts(tmp_path):
    m = bypass.TrapezoidModel(v_max=0.5, accel=0.25, phases=3)
    back = bypass.load_model(m.to_dict())
    assert isinstance(back, bypass.TrapezoidModel) and (back.v_max, back.accel, back.phases) == (0.5, 0.25, 3)
    a = bypass.load_model(bypass.AverageSpeedModel(speed=0.7).to_dict())
    assert isinstance(a, bypass.AverageSpeedModel) and a.speed == 0.7
    path = tmp_path / "a.json"
    bypass.AverageSpeedModel(speed=0.7).save(path)
    assert bypass.load_model(path).speed == 0.7
    assert bypass.AverageSpeedModel.load(path).speed == 0.7
    with pytest.raises(ValueError, match="average_speed"):
        bypass.TrapezoidModel.load(path)
    bad = dict(m.to_dict())
    bad["version"] = 99
    with pytest.raises(ValueError, match="version"):
        bypass.load_model(bad)
    bad = dict(m.to_dict(), kind="oracle")
    with pytest.raises(ValueError, match="kind"):
        bypass.load_model(bad)


def test_feature_rows_are_checked():
    m = bypass.AverageSpeedModel(speed=1.0)
    with pytest.raises(ValueError, match="X"):
        m.predict([[1.0, 2.0]])
    with pytest.raises(ValueError, match="X"):
        m.predict([[-1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="X"):
        m.predict([[np.inf, 0.0, 0.0]])
    with pytest.raises(ValueError, match="y"):
        bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0]], [-1.0])
    with pytest.raises(ValueError, match="y"):
        bypass.AverageSpeedModel().fit([[1.0, 0.0, 0.0]], [1.0, 2.0])
    with pytest.raises(ValueError, match="at least 2"):
        bypass.BypassTimeModel().fit([[1.0, 0.0, 0.0]], [1.0])
