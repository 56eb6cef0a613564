"""Blockage uncertainty: the chance that unseen MOs block a path through unexplored space.

Paper section 4.4. An MO of diameter ``l`` [m] sits at a uniform offset across a passage of width
``W`` [m]; a robot of radius ``r`` [m] is blocked when neither side leaves a gap of ``2r``::

    p(b | l, W, r) = 0                  l < W - 4r
                     4r / (W - l) - 1   W - 4r < l < W - 2r                              (eq. 7)
                     1                  W - 2r < l < W
                     0                  W < l

i.e. ``clip(4r/(W - l) - 1, 0, 1)`` for ``l < W`` and 0 otherwise. With ``l ~ N(μ, σ)``::

    p(b | W, r) = ∫ p(b | l, W, r) N(l; μ, σ) dl                                         (eq. 8)

which is ``Φ((W - μ)/σ) - Φ((W - 2r - μ)/σ)`` for the constant part plus a smooth integral over
``[W - 4r, W - 2r]``, done by Gauss-Legendre quadrature (the paper samples; sampling is kept
here only as a test reference, ``rng=...``). A diameter cannot be negative: the Gaussian's mass
below 0, ``Φ(-μ/σ)`` (1e-19 for the default MO sizes), counts as a zero-size MO.

A trajectory of waypoints with passage widths ``W_i`` is blocked with probability::

    p(b | T, r) = 1 - Π_i (1 - p(b | W_i, r) · p(pt_i)),   p(pt_i) = W_i K / A            (eq. 9)

``p(pt_i)`` depends on the waypoint spacing: resample paths at a fixed spacing (configs:
``blockage.waypoint_spacing``) or fold it into ``K``. The cost is ``[C_blocked] = p(b|T, r)
[C_MO]`` (eq. 10).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from namo_bt.estimators.interval import Interval, check_probability, check_real

__all__ = ["blockage_given_size", "corridor_blockage", "waypoint_blockage", "trajectory_blockage",
           "hazards_blockage", "blockage_cost"]

_GL_NODES = 32  # Gauss-Legendre nodes over at most ±8σ of the Gaussian: |error| < 1e-11 vs adaptive quad
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_NODES)
_TAIL = 8.0  # the Gaussian beyond ±8σ carries < 1.3e-15 of the mass
MC_SAMPLES = 100_000  # draws of the Monte Carlo reference (standard error <= 0.0016)


def _array(name: str, value: object, *, allow_inf: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must not contain NaN")
    if not allow_inf and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be >= 0 m")
    return arr


def _given_size(l_mo: np.ndarray, width: np.ndarray, r: float) -> np.ndarray:
    """Eq. 7 without checks (any real ``l``; ``W - l > 0`` where it matters)."""
    gap = width - l_mo
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        p = np.clip(4.0 * r / np.where(gap > 0.0, gap, 1.0) - 1.0, 0.0, 1.0)
    return np.where(gap > 0.0, p, 0.0)


def blockage_given_size(l_mo, width, robot_radius: float):
    """``p(b | l_MO, W, r)`` (paper eq. 7, the closed form of the offset marginal of eq. 6),
    vectorised over broadcastable ``l_mo`` and ``width``.

    Args:
        l_mo: MO diameter(s) [m] >= 0.
        width: passage width(s) [m] >= 0.
        robot_radius: ``r`` [m] >= 0.

    Returns:
        ``clip(4r/(W - l) - 1, 0, 1)`` where ``l < W``, else 0 (an MO wider than the passage
        is not in it). A float for scalar inputs, else an array.
    """
    l_arr = _array("l_mo", l_mo)
    w_arr = _array("width", width)
    r = check_real("robot_radius", robot_radius, lo=0.0)
    p = _given_size(l_arr, w_arr, r)
    return float(p) if p.ndim == 0 else p


def _corridor(width: np.ndarray, r: float, mu: float, sigma: float) -> np.ndarray:
    """Eq. 8 by closed form + Gauss-Legendre, for finite widths (no checks).

    The diameter is ``max(l, 0)`` with ``l ~ N(μ, σ)``: the mass ``Φ(-μ/σ)`` below 0 counts as a
    zero-size MO (negligible for real MO sizes, but keeps eq. 7 in its physical domain)."""
    if sigma == 0.0:
        return _given_size(np.asarray(mu), width, r)
    below_zero = ndtr(-mu / sigma)
    clamp = below_zero * _given_size(np.zeros_like(width), width, r)
    # constant part: l in (max(W - 2r, 0), W) where p = 1
    const = ndtr((width - mu) / sigma) - ndtr((np.maximum(width - 2.0 * r, 0.0) - mu) / sigma)
    # smooth part: ∫ (4r/(W-l) - 1) N(l; μ, σ) dl over [W-4r, W-2r] ∩ [0, ∞) ∩ [μ-8σ, μ+8σ]
    a = np.maximum(np.maximum(width - 4.0 * r, 0.0), mu - _TAIL * sigma)
    b = np.minimum(width - 2.0 * r, mu + _TAIL * sigma)
    live = b > a
    a = np.where(live, a, 0.0)
    b = np.where(live, b, 0.0)
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[..., None] + half[..., None] * _GL_X  # (..., n)
    gap = width[..., None] - nodes
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        f = np.clip(4.0 * r / np.where(gap > 0.0, gap, 1.0) - 1.0, 0.0, 1.0)
    z = (nodes - mu) / sigma
    pdf = np.exp(-0.5 * z * z) / (sigma * np.sqrt(2.0 * np.pi))
    smooth = half * np.sum(_GL_W * f * pdf, axis=-1)
    return np.clip(clamp + const + np.where(live, smooth, 0.0), 0.0, 1.0)


def _monte_carlo(width: np.ndarray, r: float, mu: float, sigma: float, rng, n_samples: int) -> np.ndarray:
    l_samples = np.maximum(rng.normal(mu, sigma, size=n_samples), 0.0)
    flat = width.reshape(-1)
    out = np.array([float(np.mean(_given_size(l_samples, w, r))) for w in flat])
    return out.reshape(width.shape)


def _size_params(mu: object, sigma: object) -> tuple[float, float]:
    return check_real("mu", mu, lo=0.0), check_real("sigma", sigma, lo=0.0)


def corridor_blockage(width, robot_radius: float, mu: float, sigma: float, rng=None, n_samples: int = MC_SAMPLES):
    """``p(b | W, r)`` (paper eq. 8): eq. 7 averaged over the MO diameter ``l ~ N(μ, σ)``.

    Args:
        width: passage width(s) ``W`` [m] >= 0, scalar or array (vectorised); ``inf`` gives 0.
        robot_radius: ``r`` [m] >= 0.
        mu, sigma: mean and standard deviation [m] of the MO diameter (``sigma = 0``: fixed size).
        rng: ``None`` for the closed form + 32-node Gauss-Legendre quadrature (the production
            path); a ``numpy.random.Generator`` for the Monte Carlo estimate of the paper with
            ``n_samples`` draws (a test reference: slow and noisy).

    Returns:
        Probability in [0, 1], a float for a scalar width, else an array of the width's shape.
    """
    w = _array("width", width, allow_inf=True)
    r = check_real("robot_radius", robot_radius, lo=0.0)
    mu, sigma = _size_params(mu, sigma)
    finite = np.isfinite(w)
    w_f = np.where(finite, w, 0.0)
    if rng is None:
        p = _corridor(w_f, r, mu, sigma)
    else:
        if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
            raise ValueError(f"n_samples must be an int >= 1, got {n_samples!r}")
        p = _monte_carlo(w_f, r, mu, sigma, rng, n_samples)
    p = np.where(finite, p, 0.0)
    return float(p) if p.ndim == 0 else p


def waypoint_blockage(widths, robot_radius: float, mu: float, sigma: float, k: float,
                      free_area: float, rng=None) -> np.ndarray:
    """The per-waypoint hazards ``p(b | W_i, r) · p(pt_i)`` with ``p(pt_i) = W_i K / A`` (the
    factors of paper eq. 9), ``(n,)`` in [0, 1]: the chance that an unseen MO blocks the path at
    waypoint ``i``. Arguments as in :func:`trajectory_blockage`."""
    w = _array("widths", widths, allow_inf=True).reshape(-1)
    r = check_real("robot_radius", robot_radius, lo=0.0)
    mu, sigma = _size_params(mu, sigma)
    k = check_real("k", k, lo=0.0)
    area = check_real("free_area", free_area, lo=0.0, lo_open=True)
    if w.size == 0:
        return np.zeros(0)
    finite = np.isfinite(w)
    w_f = np.where(finite, w, 0.0)
    p_b = _corridor(w_f, r, mu, sigma) if rng is None else _monte_carlo(w_f, r, mu, sigma, rng, MC_SAMPLES)
    p_pt = np.clip(w_f * (k / area), 0.0, 1.0)
    return np.where(finite, p_b * p_pt, 0.0)


def trajectory_blockage(widths, robot_radius: float, mu: float, sigma: float, k: float, free_area: float, rng=None) -> float:
    """``p(b | T, r) = 1 - Π_i (1 - p(b | W_i, r) · p(pt_i))`` with ``p(pt_i) = W_i K / A``
    (paper eq. 9), over the waypoints of a path that lie in unexplored space.

    Args:
        widths: passage widths ``W_i`` [m] (n,) >= 0 at the waypoints (fixed spacing); ``inf``
            (open space, no wall in range) contributes 0. An empty array gives 0.
        robot_radius: ``r`` [m] >= 0.
        mu, sigma: MO diameter distribution [m].
        k: ``K`` >= 0, the obstacle appearance parameter (dimensionless per waypoint).
        free_area: ``A`` [m²] > 0, the free area of the map.
        rng: as in :func:`corridor_blockage` (Monte Carlo reference with ``MC_SAMPLES`` draws,
            one sample set shared by all waypoints).

    ``p(pt_i)`` is clipped to [0, 1]; the product is evaluated as ``-expm1(Σ log1p(-p_i))``.
    """
    return hazards_blockage(waypoint_blockage(widths, robot_radius, mu, sigma, k, free_area, rng))


def hazards_blockage(hazards) -> float:
    """``1 - Π_i (1 - h_i)`` of per-waypoint hazards (eq. 9's product, as ``-expm1(Σ log1p(-h_i))``);
    0 for none."""
    p_i = np.asarray(hazards, dtype=float).reshape(-1)
    if p_i.size == 0:
        return 0.0
    with np.errstate(divide="ignore"):
        total = -np.expm1(np.sum(np.log1p(-p_i)))
    return float(min(max(total, 0.0), 1.0))


def blockage_cost(p_block: float, c_mo: Interval | float) -> Interval:
    """``[C_blocked] = p(b | T, r) × [C_MO]`` [s] (paper eq. 10).

    Args:
        p_block: ``p(b | T, r)`` in [0, 1] (from :func:`trajectory_blockage`).
        c_mo: the removal cost interval ``[C_MO]`` [s] (or a number), ends >= 0; ``0 × inf = 0``.
    """
    p = check_probability("p_block", p_block)
    if not isinstance(c_mo, Interval):
        c_mo = Interval.point(check_real("c_mo", c_mo, lo=0.0, allow_inf=True))
    if c_mo.lo < 0.0:
        raise ValueError(f"c_mo must be >= 0 s, got {c_mo!r}")
    return c_mo * p
