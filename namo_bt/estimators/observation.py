"""Observation uncertainty: an MO's position and covariance, fusion, and its belief region.

Paper section 4.1. From the robot pose ``X_r = (x_r, y_r, θ_r)`` [m, m, rad] with covariance
``Σ_r`` and a measurement ``Y = (d, φ)`` [m, rad] with covariance ``Σ_Y``::

    X_MO = (x_r + d cos(θ_r + φ),  y_r + d sin(θ_r + φ))                 (section 4.1, inline)
    Σ_MO = J_r Σ_r J_rᵀ + J_y Σ_Y J_yᵀ,  J_r = ∂X_MO/∂X_r,  J_y = ∂X_MO/∂Y       (eq. 1)

Repeated observations are fused by a Kalman update, and the belief region at confidence
``T_conf`` is the ellipse ``(x - μ)ᵀ Σ⁻¹ (x - μ) <= χ²₂(T_conf)``. For planning the region is
dilated by the MO radius plus the robot radius: :meth:`Ellipse.contains` tests the exact
Minkowski sum of the ellipse and a disc (enlarging the semi-axes instead is not conservative).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from namo_bt.estimators.interval import check_confidence, check_real

__all__ = ["observe", "fuse", "belief_ellipse", "Ellipse", "check_covariance"]

# bisection steps of the point-to-ellipse distance: the bracket [0, a·|y|] shrinks by 2^-64,
# below the resolution of a float64 for every scale
_BISECTION_STEPS = 64
# [m per m of scale] how far a lower bound of a point's distance must clear a region's limit for
# Ellipse.contains to decide the point without the bisection (its rounding is ~1e-15 relative)
_DECIDED_SLACK = 1e-9


@functools.lru_cache(maxsize=64)
def _chi2_scale(confidence: float) -> float:
    """``χ²₂(confidence)``: scipy's quantile, computed once per confidence (it costs ~0.3 ms,
    and the world model asks for every MO's ellipse at every tick)."""
    return float(chi2.ppf(confidence, 2))


def _vector(name: str, value: object, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_covariance(name: str, value: object, n: int) -> np.ndarray:
    """Return ``value`` as an ``(n, n)`` symmetric positive semi-definite array, else raise.

    Symmetry and the smallest eigenvalue are checked to a tolerance of ``1e-9`` relative to the
    largest entry; the returned matrix is exactly symmetrised. ``ValueError`` names ``name``.
    """
    cov = np.asarray(value, dtype=float)
    if cov.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got {cov.shape}")
    if not np.all(np.isfinite(cov)):
        raise ValueError(f"{name} must be finite")
    tol = 1e-9 * max(1.0, float(np.max(np.abs(cov))))
    if np.max(np.abs(cov - cov.T)) > tol:
        raise ValueError(f"{name} must be symmetric, got {cov.tolist()}")
    cov = 0.5 * (cov + cov.T)
    if float(np.linalg.eigvalsh(cov)[0]) < -tol:
        raise ValueError(f"{name} must be positive semi-definite, got {cov.tolist()}")
    return cov


def observe(robot_pose, robot_cov, measurement, measurement_cov) -> tuple[np.ndarray, np.ndarray]:
    """MO position and covariance from one range-bearing measurement (paper section 4.1:
    ``X_MO`` and eq. 1).

    Args:
        robot_pose: ``(x_r, y_r, θ_r)`` [m, m, rad], the localisation estimate.
        robot_cov: ``Σ_r`` (3, 3) [m², m², rad² and cross terms], symmetric PSD.
        measurement: ``(d, φ)``: range [m] (``>= 0``) and bearing [rad] in the robot frame.
        measurement_cov: ``Σ_Y`` (2, 2) [m², rad²], symmetric PSD.

    Returns:
        ``(mean, cov)``: ``X_MO`` (2,) [m] and ``Σ_MO = J_r Σ_r J_rᵀ + J_y Σ_Y J_yᵀ`` (2, 2) [m²],
        with ``J_r = [[1, 0, -d sin(θ_r+φ)], [0, 1, d cos(θ_r+φ)]]`` and
        ``J_y = [[cos(θ_r+φ), -d sin(θ_r+φ)], [sin(θ_r+φ), d cos(θ_r+φ)]]``.
    """
    x_r, y_r, theta = _vector("robot_pose", robot_pose, 3)
    sigma_r = check_covariance("robot_cov", robot_cov, 3)
    d, phi = _vector("measurement", measurement, 2)
    if d < 0.0:
        raise ValueError(f"measurement range must be >= 0 m, got {d!r}")
    sigma_y = check_covariance("measurement_cov", measurement_cov, 2)
    c, s = math.cos(theta + phi), math.sin(theta + phi)
    mean = np.array([x_r + d * c, y_r + d * s])
    j_r = np.array([[1.0, 0.0, -d * s], [0.0, 1.0, d * c]])
    j_y = np.array([[c, -d * s], [s, d * c]])
    cov = j_r @ sigma_r @ j_r.T + j_y @ sigma_y @ j_y.T
    return mean, 0.5 * (cov + cov.T)


def fuse(mean, cov, obs_mean, obs_cov) -> tuple[np.ndarray, np.ndarray]:
    """Kalman update of an MO position belief with a new observation (paper section 4.1).

    The state is the static MO position (identity motion model) observed directly (H = I)::

        K = P (P + R)⁻¹,   x' = x + K (z - x),   P' = (I - K) P (I - K)ᵀ + K R Kᵀ   (Joseph form)

    Args:
        mean, cov: prior ``x`` (2,) [m] and ``P`` (2, 2) [m²].
        obs_mean, obs_cov: observation ``z`` (2,) [m] and ``R`` (2, 2) [m²] (from :func:`observe`).

    Returns:
        ``(mean, cov)`` of the posterior, equal to the information-form product of the two
        Gaussians. ``P + R`` singular (both certain) uses the pseudo-inverse.
    """
    x = _vector("mean", mean, 2)
    p = check_covariance("cov", cov, 2)
    z = _vector("obs_mean", obs_mean, 2)
    r = check_covariance("obs_cov", obs_cov, 2)
    s = p + r
    try:
        gain = np.linalg.solve(s.T, p.T).T  # P S⁻¹ (S symmetric)
    except np.linalg.LinAlgError:
        gain = p @ np.linalg.pinv(s, hermitian=True)
    x_new = x + gain @ (z - x)
    i_k = np.eye(2) - gain
    p_new = i_k @ p @ i_k.T + gain @ r @ gain.T
    return x_new, 0.5 * (p_new + p_new.T)


@dataclass(frozen=True, eq=False)
class Ellipse:
    """A belief ellipse: ``center`` (2,) [m], ``semi_axes`` ``(a, b)`` [m] with ``a >= b >= 0``
    (major first), ``angle`` [rad] of the major axis from the x axis, in ``(-π/2, π/2]``.

    Zero semi-axes are allowed: ``b = 0`` is a segment, ``a = b = 0`` a point. Immutable
    (``center`` is a read-only array); compared by identity.
    """

    center: np.ndarray
    semi_axes: tuple[float, float]
    angle: float

    def __post_init__(self) -> None:
        center = _vector("center", self.center, 2)
        center.setflags(write=False)
        a = check_real("semi_axes[0]", self.semi_axes[0], lo=0.0)
        b = check_real("semi_axes[1]", self.semi_axes[1], lo=0.0)
        if b > a:
            raise ValueError(f"semi_axes must be (major, minor), got {(a, b)}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "semi_axes", (a, b))
        object.__setattr__(self, "angle", check_real("angle", self.angle))

    def _local(self, points) -> np.ndarray:
        pts = np.asarray(points, dtype=float)
        if pts.shape == (2,):
            pts = pts[None, :]  # one point
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite")
        c, s = math.cos(self.angle), math.sin(self.angle)
        d = pts - self.center
        # rotate into the ellipse frame, then fold into the first quadrant (symmetry)
        return np.abs(np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]]))

    def distance(self, points) -> np.ndarray:
        """Euclidean distance [m] from each point (N, 2) to the filled ellipse (0 inside); a
        single point (2,) is taken as (1, 2).

        Exact up to float rounding: the closest boundary point of an outside point ``y`` (in the
        ellipse frame, first quadrant) is ``x_i = a_i² y_i / (t + a_i²)`` where ``t > 0`` solves
        ``Σ (a_i y_i / (t + a_i²))² = 1`` (Eberly, "Distance from a point to an ellipse");
        the root is bracketed in ``[0, a |y|]`` and found by a fixed number of vectorised
        bisection steps. Degenerate axes are the limit ``t → 0+`` and need no special case.
        """
        return self._distance_local(self._local(points))

    def _distance_local(self, y: np.ndarray) -> np.ndarray:
        """:meth:`distance` of points ``y`` (N, 2) already in the folded ellipse frame; each
        row's value depends on that row alone (every operation is elementwise), so a subset of
        rows gives the same bits as the whole."""
        a, b = self.semi_axes
        if a == 0.0:  # a point (the t → 0+ limit below, without the bisection's 64 passes)
            return np.hypot(y[:, 0], y[:, 1])
        # the two axes as columns of their own, without broadcasting or a reduction: each step
        # is a handful of elementwise operations (the same ones, in the same order, as the
        # formulas above), and a step's numpy calls, not its arithmetic, are the cost
        y0, y1 = y[:, 0].copy(), y[:, 1].copy()
        a2, b2 = a * a, b * b
        ay0, ay1 = a * y0, b * y1  # a_i y_i
        # t >= 0, so a denominator t + a_i² can be 0 only where a_i² is (b = 0, a segment)
        guard0, guard1 = not a2 > 0.0, not b2 > 0.0
        lo = np.zeros(len(y0))
        hi = a * np.hypot(y0, y1)
        # one errstate for the whole bisection: entering it costs more than a step's arithmetic
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            q0 = y0 / a
            q1 = y1 / b if b > 0.0 else np.where(y1 > 0.0, np.inf, 0.0)
            inside = q0 * q0 + q1 * q1 <= 1.0
            for _ in range(_BISECTION_STEPS):
                t = 0.5 * (lo + hi)
                r0 = ay0 / (t + a2)
                if guard0:
                    r0 = np.where(t + a2 > 0.0, r0, 0.0)
                r1 = ay1 / (t + b2)
                if guard1:
                    r1 = np.where(t + b2 > 0.0, r1, 0.0)
                positive = r0 * r0 + r1 * r1 - 1.0 > 0.0
                lo = np.where(positive, t, lo)
                hi = np.where(positive, hi, t)
            t = 0.5 * (lo + hi)
            d0, d1 = t + a2, t + b2
            c0 = np.where(d0 > 0.0, a2 * y0 / d0, 0.0)
            c1 = np.where(d1 > 0.0, b2 * y1 / d1, 0.0)
        return np.where(inside, 0.0, np.hypot(y0 - c0, y1 - c1))

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        """Whether each point (N, 2) [m] lies in the ellipse dilated by ``margin`` [m].

        The region is the exact Minkowski sum of the filled ellipse and a disc of radius
        ``margin`` (for planning: MO radius + robot radius, paper section 4.1), i.e. the points
        whose :meth:`distance` to the ellipse is ``<= margin`` (with a 1e-12 relative tolerance).
        Returns a boolean array (N,).
        """
        margin = check_real("margin", margin, lo=0.0)
        tol = 1e-12 * max(1.0, margin, self.semi_axes[0])
        limit = margin + tol
        y = self._local(points)
        a, b = self.semi_axes
        # Points that are decided without the bisection (the same answer, far cheaper: a path
        # check meets most points far from every region). The filled ellipse lies in the box
        # |x| <= a, |y| <= b and in the disc |.| <= a, so the larger of the distances to those
        # is a lower bound of the distance; a point whose bound exceeds the limit by far more
        # than the bisection's rounding (1e-9 m against ~1e-15 relative) is outside.
        box = np.hypot(np.maximum(y[:, 0] - a, 0.0), np.maximum(y[:, 1] - b, 0.0))
        disc = np.hypot(y[:, 0], y[:, 1]) - a
        undecided = np.maximum(box, disc) <= limit + _DECIDED_SLACK * (1.0 + a + limit)
        out = np.zeros(len(y), dtype=bool)
        if undecided.any():
            out[undecided] = self._distance_local(y[undecided]) <= limit
        return out

    def boundary(self, n: int = 64, margin: float = 0.0) -> np.ndarray:
        """``n`` points (n, 2) [m] on the boundary of the ellipse dilated by ``margin`` [m]
        (the offset curve: each boundary point moved by ``margin`` along its outward normal)."""
        margin = check_real("margin", margin, lo=0.0)
        if n < 3:
            raise ValueError(f"n must be >= 3, got {n}")
        a, b = self.semi_axes
        u = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        px, py = a * np.cos(u), b * np.sin(u)
        nx, ny = b * np.cos(u), a * np.sin(u)  # outward normal (unnormalised)
        norm = np.hypot(nx, ny)
        safe = np.where(norm > 0.0, norm, 1.0)
        nx = np.where(norm > 0.0, nx / safe, np.cos(u))
        ny = np.where(norm > 0.0, ny / safe, np.sin(u))
        px, py = px + margin * nx, py + margin * ny
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.column_stack([c * px - s * py, s * px + c * py]) + self.center


def belief_ellipse(mean, cov, confidence: float = 0.95) -> Ellipse:
    """The belief region ``{x : (x - μ)ᵀ Σ⁻¹ (x - μ) <= χ²₂(T_conf)}`` (paper section 4.1).

    Args:
        mean: ``μ`` (2,) [m].
        cov: ``Σ`` (2, 2) [m²], symmetric PSD (a singular ``Σ`` gives a degenerate ellipse).
        confidence: ``T_conf`` in (0, 1); the scale is ``scipy.stats.chi2.ppf(T_conf, 2)``
            (= ``-2 ln(1 - T_conf)``, 5.991 for 95%).

    Returns:
        :class:`Ellipse` with semi-axes ``sqrt(χ² λ_i)`` [m] from the eigenvalues ``λ_1 >= λ_2``
        of ``Σ`` and the angle [rad] of the major eigenvector.
    """
    mu = _vector("mean", mean, 2)
    sigma = check_covariance("cov", cov, 2)
    conf = check_confidence("confidence", confidence)
    scale = _chi2_scale(conf)
    evals, evecs = np.linalg.eigh(sigma)  # ascending
    evals = np.clip(evals, 0.0, None)
    major = evecs[:, 1]
    angle = math.atan2(major[1], major[0])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    a = math.sqrt(scale * evals[1])
    b = min(a, math.sqrt(scale * evals[0]))
    return Ellipse(mu, (a, b), angle)
