"""Bypass cost model uncertainty: trajectory features and navigation-time regressors.

Paper section 4.2. A trajectory of ``N`` waypoints ``pt_i = (p_i, α_i)`` is described by
``X = {F_l, F_s, F_v}`` (eq. 2): its length, its smoothness and the variance of its heading
changes. A Gaussian-process regressor ("GLR", Williams & Rasmussen) predicts the navigation time
and its standard deviation, ``T_by, σ_by = GLR(X)`` (eq. 3), and the 95% time interval is
``[C_nav^by] = [T_by - 2σ_by, T_by + 2σ_by]`` (±2σ covers 95.45% of a Gaussian).

The paper's two baselines share the interface: :class:`AverageSpeedModel` (the speed of the
training set) and :class:`TrapezoidModel` (a trapezoidal velocity profile with acceleration and
deceleration phases). Models save to and load from plain JSON (arrays and hyperparameters),
never a pickle.
"""

from __future__ import annotations

import abc

import functools
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import least_squares

from namo_bt.geometry import wrap_angle
from namo_bt.estimators.interval import N_SIGMA, Interval, check_real, duration_interval

if TYPE_CHECKING:  # sklearn is imported when a model is fitted or loaded, not with the module
    from sklearn.gaussian_process import GaussianProcessRegressor

__all__ = [
    "FEATURES",
    "trajectory_features",
    "poses_from_points",
    "sample_segments",
    "BypassTimeModel",
    "AverageSpeedModel",
    "TrapezoidModel",
    "load_model",
]

FEATURES = ("F_l", "F_s", "F_v")
_FORMAT = "namo-bt/bypass-time-model"
_VERSION = 1


def _poses(poses) -> np.ndarray:
    arr = np.asarray(poses, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) of (x [m], y [m], α [rad]), got {arr.shape}")
    if len(arr) == 0:
        raise ValueError("poses must hold at least one waypoint")
    if not np.all(np.isfinite(arr)):
        raise ValueError("poses must be finite")
    return arr


def trajectory_features(poses) -> tuple[float, float, float]:
    """The features ``X = {F_l, F_s, F_v}`` of a trajectory (paper eq. 2).

    Args:
        poses: (N, 3) waypoints ``(x [m], y [m], α [rad])`` in path order.

    Returns:
        - ``F_l`` [m]: path length ``Σ_{i=1}^{N-1} |p_i - p_{i-1}|``;
        - ``F_s`` [rad]: smoothness ``Σ_{i=1}^{N-1} |Δα_i| / (N - 1)``, the mean absolute heading
          change per step, with ``Δα_i = α_i - α_{i-1}`` wrapped to ``(-π, π]``;
        - ``F_v`` [rad²]: ``var(|Δα_i|)`` (population variance, ``ddof = 0``).

        The paper indexes its N waypoints ``i = 0..N`` but divides by ``N - 1``; we read it as N
        waypoints, so ``N - 1`` differences. One waypoint gives ``(0, 0, 0)``.
    """
    arr = _poses(poses)
    if len(arr) == 1:
        return 0.0, 0.0, 0.0
    step = np.diff(arr[:, :2], axis=0)
    f_l = float(np.sum(np.hypot(step[:, 0], step[:, 1])))
    dalpha = np.abs(wrap_angle(np.diff(arr[:, 2])))
    return f_l, float(np.mean(dalpha)), float(np.var(dalpha))


def poses_from_points(points) -> np.ndarray:
    """Waypoints (N, 2) [m] of a planned path to poses (N, 3) with ``α_i`` [rad] the heading of
    the segment leaving ``p_i`` (the last waypoint keeps the last heading; one point gets 0)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise ValueError(f"points must have shape (N, 2) with N >= 1, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    if len(pts) == 1:
        return np.array([[pts[0, 0], pts[0, 1], 0.0]])
    step = np.diff(pts, axis=0)
    heading = np.arctan2(step[:, 1], step[:, 0])
    return np.column_stack([pts, np.append(heading, heading[-1])])


def sample_segments(poses, stamps, n_segments: int, rng: np.random.Generator, min_points: int = 2):
    """Training data from one recorded drive, as in paper section 4.2: random sub-segments
    ``[i, j)`` of the recorded poses (N, 3) and their stamps (N,) [s].

    Returns ``(X, y)``: features (n_segments, 3) from :func:`trajectory_features` and durations
    ``stamps[j-1] - stamps[i]`` [s] (n_segments,).
    """
    arr = _poses(poses)
    t = np.asarray(stamps, dtype=float)
    if t.shape != (len(arr),) or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("stamps must be finite, non-decreasing, one per pose")
    if min_points < 2 or len(arr) < min_points:
        raise ValueError(f"min_points must be in [2, len(poses)], got {min_points}")
    X = np.empty((n_segments, 3))
    y = np.empty(n_segments)
    for k in range(n_segments):
        i = int(rng.integers(0, len(arr) - min_points + 1))
        j = int(rng.integers(i + min_points, len(arr) + 1))
        X[k] = trajectory_features(arr[i:j])
        y[k] = t[j - 1] - t[i]
    return X, y


def _features(X) -> np.ndarray:
    arr = np.asarray(X, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"X must have shape (n, 3) of (F_l, F_s, F_v), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("X must be finite")
    if np.any(arr < 0.0):
        raise ValueError("X must be non-negative (lengths and absolute heading changes)")
    return arr


def _targets(y, n: int) -> np.ndarray:
    arr = np.asarray(y, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"y must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError("y must be finite durations >= 0 s")
    return arr


def _interval_from(mean: np.ndarray, std: np.ndarray, n_sigma: float) -> Interval:
    if mean.shape != (1,):
        raise ValueError("interval() takes a single query; use intervals() for a batch")
    return duration_interval(mean[0], std[0], n_sigma)


class _class_or_instance:
    """Method decorator: the function receives ``(cls, instance_or_None, *args)``."""

    def __init__(self, fn):
        self.fn = fn
        self.__doc__ = fn.__doc__

    def __get__(self, obj, cls=None):
        return functools.partial(self.fn, cls if cls is not None else type(obj), obj)


class _Model(abc.ABC):
    """Shared interface: ``fit(X, y)``, ``predict(X) -> (mean, std)``, ``interval``, save/load."""

    kind = ""

    @abc.abstractmethod
    def fit(self, X, y) -> _Model:
        """Fit on features ``X`` (n, 3) and durations ``y`` (n,) [s]; returns the model."""

    @abc.abstractmethod
    def predict(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Mean and standard deviation [s] of the duration of each feature row."""

    def intervals(self, X, n_sigma: float = N_SIGMA) -> tuple[np.ndarray, np.ndarray]:
        """Batched ``[T - n_sigma σ, T + n_sigma σ]`` [s] as arrays ``(lo, hi)``, ``lo`` clipped at 0
        (a duration is never negative), as :func:`interval.duration_interval` does for one."""
        n_sigma = check_real("n_sigma", n_sigma, lo=0.0)
        mean, std = self.predict(X)
        return np.maximum(mean - n_sigma * std, 0.0), np.maximum(mean + n_sigma * std, 0.0)

    def interval(self, X, n_sigma: float = N_SIGMA) -> Interval:
        """``[C_nav^by] = [T_by - 2σ_by, T_by + 2σ_by]`` [s] for one query ``X`` (3,) or (1, 3)
        (paper section 4.2), with the low end clipped at 0 s."""
        n_sigma = check_real("n_sigma", n_sigma, lo=0.0)
        mean, std = self.predict(X)
        return _interval_from(mean, std, n_sigma)

    @abc.abstractmethod
    def to_dict(self) -> dict:
        """The fitted model as plain data (arrays as lists), for :meth:`save`."""

    def save(self, path: str | Path) -> None:
        """Write the model as plain JSON (no pickle)."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1), encoding="utf-8")

    @_class_or_instance
    def load(cls: type[_Model], self: _Model | None, path: str | Path) -> _Model:
        """Read a model written by :meth:`save`: ``Model.load(path)`` returns a new model,
        ``model.load(path)`` loads into ``model`` and returns it."""
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        model = load_model(data)
        if not isinstance(model, cls):
            raise ValueError(f"{path}: holds a {model.kind} model, not {cls.kind}")
        if self is None:
            return model
        self.__dict__.update(model.__dict__)
        return self


class BypassTimeModel(_Model):
    """The GLR bypass-time model: scikit-learn Gaussian-process regression (paper eq. 3).

    Kernel ``C · RBF(ℓ_1, ℓ_2, ℓ_3) + White(σ_n²)`` on standardised features (zero mean, unit
    variance per feature) with ``normalize_y=True``; the hyperparameters maximise the log marginal
    likelihood (L-BFGS-B, sklearn's optimiser). ``predict`` returns the mean time [s] and the
    standard deviation [s] of a new *observed* duration (the white-noise term included), so that
    ``±2σ`` covers about 95% of measured times.

    Fitting cost is cubic in the training size: the hyperparameters are optimised on a seeded
    random subset of at most ``max_optimize_points`` samples, then the GP is fitted on all samples
    with those hyperparameters fixed (``optimizer=None``). ``predict`` reuses sklearn's fitted
    ``alpha_`` and Cholesky factor ``L_`` directly (one kernel evaluation, one triangular solve).

    Args:
        max_optimize_points: subset size for the hyperparameter search (``None``: all).
        n_restarts_optimizer: sklearn's optimiser restarts.
        random_state: seed of the subset and of the restarts.
    """

    kind = "gp"

    def __init__(self, max_optimize_points: int | None = 500, n_restarts_optimizer: int = 1, random_state: int = 0):
        self.max_optimize_points = max_optimize_points
        self.n_restarts_optimizer = n_restarts_optimizer
        self.random_state = random_state
        self.gp_: GaussianProcessRegressor | None = None

    # -- construction ------------------------------------------------------------------------
    @staticmethod
    def _kernel():
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        return ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(3), (1e-2, 1e3)) + WhiteKernel(1e-2, (1e-6, 1e1))

    def _fit_fixed(self, Xs: np.ndarray, y: np.ndarray, theta: np.ndarray, jitter: float) -> None:
        from sklearn.gaussian_process import GaussianProcessRegressor

        kernel = self._kernel().clone_with_theta(np.asarray(theta, dtype=float))
        gp = GaussianProcessRegressor(kernel=kernel, alpha=jitter, optimizer=None, normalize_y=True)
        self.gp_ = gp.fit(Xs, y)
        self._prepare()

    def _prepare(self) -> None:
        gp = self._fitted()
        self._k_cross = gp.kernel_.k1  # C · RBF: the noise-free part for cross covariances
        self._noise = float(gp.kernel_.k2.noise_level)
        self._prior_var = float(gp.kernel_.k1.k1.constant_value)

    def fit(self, X, y) -> "BypassTimeModel":
        """Fit on features ``X`` (n, 3) and durations ``y`` (n,) [s]; returns ``self``."""
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor

        X = _features(X)
        y = _targets(y, len(X))
        if len(X) < 2:
            raise ValueError("X must hold at least 2 samples")
        self.x_mean_ = X.mean(axis=0)
        scale = X.std(axis=0)
        self.x_scale_ = np.where(scale > 0.0, scale, 1.0)
        Xs = (X - self.x_mean_) / self.x_scale_
        rng = np.random.default_rng(self.random_state)
        m = self.max_optimize_points
        sub = np.arange(len(X)) if m is None or m >= len(X) else np.sort(rng.choice(len(X), m, replace=False))
        search = GaussianProcessRegressor(
            kernel=self._kernel(),
            normalize_y=True,
            n_restarts_optimizer=self.n_restarts_optimizer,
            random_state=self.random_state,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)  # a length scale at its bound is fine
            search.fit(Xs[sub], y[sub])
        self._fit_fixed(Xs, y, search.kernel_.theta, search.alpha)
        self.y_train_ = y
        return self

    def _fitted(self) -> GaussianProcessRegressor:
        """The fitted regressor; ``RuntimeError`` before :meth:`fit` or :meth:`load`."""
        if self.gp_ is None:
            raise RuntimeError("BypassTimeModel is not fitted: call fit() or load()")
        return self.gp_

    # -- prediction --------------------------------------------------------------------------
    def predict(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Mean ``T_by`` [s] and standard deviation ``σ_by`` [s] for ``X`` (n, 3) or (3,) (eq. 3).

        Same numbers as ``GaussianProcessRegressor.predict(X, return_std=True)``:
        ``μ = k*ᵀ α``, ``σ² = k(x, x) + σ_n² - |L⁻¹ k*|²``, both un-normalised.
        """
        gp = self._fitted()
        Xs = (_features(X) - self.x_mean_) / self.x_scale_
        k_trans = self._k_cross(Xs, gp.X_train_)  # (n, n_train)
        mean = k_trans @ gp.alpha_
        v = solve_triangular(gp.L_, k_trans.T, lower=True, check_finite=False)
        var = self._prior_var + self._noise - np.einsum("ij,ij->j", v, v)
        std = np.sqrt(np.clip(var, 0.0, None))
        y_std = np.atleast_1d(gp._y_train_std)[0]
        y_mean = np.atleast_1d(gp._y_train_mean)[0]
        return mean * y_std + y_mean, std * y_std

    # -- persistence -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain data: the standardised training features (``X_train_scaled``, what the GP was
        fitted on; raw features are ``X_train_scaled * x_scale + x_mean``), the durations
        ``y_train`` [s], the scaler and the kernel hyperparameters (``theta`` is sklearn's
        log-transformed vector, ``params`` the same in readable units)."""
        gp = self._fitted()
        k = gp.kernel_
        Xs = gp.X_train_
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "kind": self.kind,
            "features": list(FEATURES),
            "kernel": {
                "expr": str(k),
                "theta": k.theta.tolist(),
                "params": {
                    "constant_value": float(k.k1.k1.constant_value),
                    "length_scale": np.atleast_1d(k.k1.k2.length_scale).astype(float).tolist(),
                    "noise_level": float(k.k2.noise_level),
                },
            },
            "alpha": float(gp.alpha),
            "x_mean": self.x_mean_.tolist(),
            "x_scale": self.x_scale_.tolist(),
            "X_train_scaled": Xs.tolist(),
            "y_train": self.y_train_.tolist(),
            "max_optimize_points": self.max_optimize_points,
            "random_state": self.random_state,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "BypassTimeModel":
        """Rebuild from :meth:`to_dict` without optimising: the stored scaled training set and
        ``theta`` refit the GP with a fixed kernel, giving identical ``alpha_`` and ``L_``."""
        model = cls(max_optimize_points=data.get("max_optimize_points"), random_state=data.get("random_state", 0))
        model.x_mean_ = np.asarray(data["x_mean"], dtype=float)
        model.x_scale_ = np.asarray(data["x_scale"], dtype=float)
        Xs = np.asarray(data["X_train_scaled"], dtype=float)
        y = np.asarray(data["y_train"], dtype=float)
        model._fit_fixed(Xs, y, np.asarray(data["kernel"]["theta"], dtype=float), float(data["alpha"]))
        model.y_train_ = y
        return model


class AverageSpeedModel(_Model):
    """Baseline of the paper (from Zhang et al. 2023): ``T = F_l / v̄`` [s], ``v̄`` [m/s] the
    average speed of the training set, ``Σ F_l / Σ T``. No uncertainty: ``std`` is 0 and the
    interval is a point."""

    kind = "average_speed"

    def __init__(self, speed: float | None = None):
        self.speed = None if speed is None else check_real("speed", speed, lo=0.0, lo_open=True)

    def fit(self, X, y) -> "AverageSpeedModel":
        X = _features(X)
        y = _targets(y, len(X))
        total_t = float(np.sum(y))
        if total_t <= 0.0 or float(np.sum(X[:, 0])) <= 0.0:
            raise ValueError("y and X[:, 0] must have positive sums to define an average speed")
        self.speed = float(np.sum(X[:, 0])) / total_t
        return self

    def predict(self, X) -> tuple[np.ndarray, np.ndarray]:
        if self.speed is None:
            raise RuntimeError("AverageSpeedModel is not fitted")
        length = _features(X)[:, 0]
        return length / self.speed, np.zeros_like(length)

    def to_dict(self) -> dict:
        return {"format": _FORMAT, "version": _VERSION, "kind": self.kind, "speed": self.speed}

    @classmethod
    def from_dict(cls, data: dict) -> "AverageSpeedModel":
        return cls(speed=data["speed"])


def _trapezoid_time(length: np.ndarray, v_max: float, accel: float, phases: int) -> np.ndarray:
    """Time [s] to drive ``length`` [m] in ``phases`` equal legs, each from rest to rest with a
    trapezoidal speed profile (accelerate at ``accel`` [m/s²] to ``v_max`` [m/s], cruise, brake);
    a leg shorter than ``v_max²/accel`` is a triangle: ``2 sqrt(leg / accel)``."""
    leg = length / phases
    full = leg >= v_max * v_max / accel
    t_leg = np.where(full, leg / v_max + v_max / accel, 2.0 * np.sqrt(np.maximum(leg, 0.0) / accel))
    return phases * t_leg


class TrapezoidModel(_Model):
    """Baseline of the paper: a trapezoidal speed profile with a fixed number of acceleration and
    deceleration phases over the path length ``F_l`` [m].

    ``T = n (L_leg / v_max + v_max / a)`` for legs ``L_leg = F_l / n >= v_max² / a``, else
    ``n · 2 sqrt(L_leg / a)``. ``v_max`` [m/s] and ``a`` [m/s²] are given, or fitted by least
    squares on the training set when ``fit`` is called with them unset. ``std`` is 0.

    Args:
        v_max, accel: the profile's limits [m/s], [m/s²] (``None``: fitted); ``a`` is an alias of
            ``accel``.
        phases: number of accelerate-cruise-brake legs ``n`` (1 in the paper's description).
    """

    kind = "trapezoid"

    def __init__(self, v_max: float | None = None, accel: float | None = None, phases: int = 1, *, a: float | None = None):
        if a is not None:
            if accel is not None:
                raise ValueError("give accel or its alias a, not both")
            accel = a
        self.v_max = None if v_max is None else check_real("v_max", v_max, lo=0.0, lo_open=True)
        self.accel = None if accel is None else check_real("accel", accel, lo=0.0, lo_open=True)
        if isinstance(phases, bool) or not isinstance(phases, int) or phases < 1:
            raise ValueError(f"phases must be an int >= 1, got {phases!r}")
        self.phases = phases
        self._fit_v = v_max is None
        self._fit_a = accel is None

    def fit(self, X, y) -> "TrapezoidModel":
        X = _features(X)
        y = _targets(y, len(X))
        if not (self._fit_v or self._fit_a):
            return self
        length = X[:, 0]
        speed0 = float(np.sum(length) / max(float(np.sum(y)), 1e-9))
        # a limit not fitted was given (_fit_v is "v_max was None"), so it is a float here
        v0 = max(speed0, 1e-3) if self._fit_v or self.v_max is None else self.v_max
        a0 = 0.5 if self._fit_a or self.accel is None else self.accel

        def unpack(p: np.ndarray) -> tuple[float, float]:
            i = 0
            v, a = v0, a0
            if self._fit_v:
                v, i = math.exp(p[i]), i + 1
            if self._fit_a:
                a = math.exp(p[i])
            return v, a

        # search in log space within physical bounds: 1 mm/s .. 10 m/s, 1 mm/s² .. 100 m/s²
        x0 = [math.log(v0)] * self._fit_v + [math.log(a0)] * self._fit_a
        lo = [math.log(1e-3)] * len(x0)
        hi = [math.log(10.0)] * self._fit_v + [math.log(100.0)] * self._fit_a
        start = np.clip(x0, lo, hi)
        res = least_squares(
            lambda p: _trapezoid_time(length, *unpack(p), self.phases) - y, start, bounds=(lo, hi), method="trf"
        )
        self.v_max, self.accel = unpack(res.x)
        return self

    def predict(self, X) -> tuple[np.ndarray, np.ndarray]:
        if self.v_max is None or self.accel is None:
            raise RuntimeError("TrapezoidModel is not fitted: give v_max and accel or call fit()")
        length = _features(X)[:, 0]
        return _trapezoid_time(length, self.v_max, self.accel, self.phases), np.zeros_like(length)

    def to_dict(self) -> dict:
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "kind": self.kind,
            "v_max": self.v_max,
            "accel": self.accel,
            "phases": self.phases,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "TrapezoidModel":
        return cls(v_max=data["v_max"], accel=data["accel"], phases=int(data["phases"]))


_KINDS = {m.kind: m for m in (BypassTimeModel, AverageSpeedModel, TrapezoidModel)}


def load_model(source: str | Path | dict):
    """Any of the three models from a JSON file path or its parsed dict (dispatch on ``kind``)."""
    data = source if isinstance(source, dict) else json.loads(Path(source).read_text(encoding="utf-8"))
    if not isinstance(data, dict) or data.get("format") != _FORMAT:
        raise ValueError(f"not a bypass-time model file (format must be {_FORMAT!r})")
    if data.get("version") != _VERSION:
        raise ValueError(f"unsupported bypass-time model version {data.get('version')!r}")
    kind = data.get("kind")
    if kind not in _KINDS:
        raise ValueError(f"unknown bypass-time model kind {kind!r}; known: {sorted(_KINDS)}")
    return _KINDS[kind].from_dict(data)
