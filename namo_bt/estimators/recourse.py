"""Expected time with recourse: what carrying out an option costs, as a distribution [s].

Beside the paper's intervals (``namounc``, eqs. 4-13, Laplace), strategy ``namounc_expected``
prices each option as the robot time of executing it, with what the robot does when a step
goes wrong (its *recourse*), from the same four uncertainties:

- **action**: the load's success rate has the Beta posterior ``Beta(α, β)``; a failed load is
  retried at the stand (one more load, not a whole removal) and the belief learns between
  attempts, so the attempt at which the first success comes is Beta-geometric::

      P(first success at attempt i) = α / (α + β + i - 1) · Π_{j < i-1} (β + j) / (α + β + j)
      P(M failures)                 = Π_{j < M} (β + j) / (α + β + j)

- **blockage**: the paper's per-waypoint hazards ``h_i = p(b | W_i, r) · W_i K / A`` (eqs. 8-9)
  along the path give where a first unseen MO is met, ``h_i Π_{j<i} (1 - h_j)``;
- **bypass-time model** and **observation**: each driven leg is Gaussian ``N(T, σ²)`` from the
  GLR, on the paths planned around the belief regions.

An option's time is then a Gaussian mixture, one component per outcome (attempt count, where a
first unseen MO is met, which recourse follows). Its mean is the expected time the decision
compares; its 5-95% quantiles are the predictive interval reported beside it.

Units: seconds [s] throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from namo_bt.estimators.interval import Interval, check_real

__all__ = ["TimeDistribution", "load_outcomes", "first_blockage", "PRUNE_WEIGHT", "MAX_COMPONENTS"]

PRUNE_WEIGHT = 1e-9  # components lighter than this are dropped (their mass re-spread)
MAX_COMPONENTS = 4096  # a sum of mixtures keeps at most this many components (the heaviest)
_GRID, _ROUNDS = 64, 6  # quantile search: the bracket shrinks by 64^6 ≈ 7e10


@dataclass(frozen=True)
class TimeDistribution:
    """A duration [s] as a mixture of Gaussians: ``Σ w_k N(μ_k, σ_k²)``, weights summing to 1.

    Args:
        weights: (n,) >= 0, summing to 1
        means: (n,) [s]
        stds: (n,) >= 0 [s]
    """

    weights: np.ndarray
    means: np.ndarray
    stds: np.ndarray

    @staticmethod
    def gaussian(mean: float, std: float = 0.0) -> "TimeDistribution":
        """One Gaussian ``N(mean, std²)`` [s] (``std = 0``: a fixed time)."""
        m = check_real("mean", mean, allow_inf=True)
        s = check_real("std", std, lo=0.0)
        return TimeDistribution(np.ones(1), np.array([m]), np.array([s]))

    @staticmethod
    def of_interval(iv: Interval) -> "TimeDistribution":
        """The Gaussian a ±2σ interval ``[T - 2σ, T + 2σ]`` stands for: mean its midpoint, σ a
        quarter of its width (a point interval: a fixed time)."""
        if not iv.is_finite:
            return TimeDistribution.gaussian(math.inf)
        return TimeDistribution.gaussian(iv.mid, 0.25 * (iv.hi - iv.lo))

    @staticmethod
    def mixture(parts: list[tuple[float, "TimeDistribution"]]) -> "TimeDistribution":
        """``Σ p_j D_j``: outcome ``j`` with probability ``p_j`` takes time ``D_j``; the
        probabilities are renormalised to 1 (parts of weight 0 are left out)."""
        live = [(float(p), d) for p, d in parts if p > 0.0]
        if not live:
            raise ValueError("a mixture needs at least one part of positive probability")
        total = sum(p for p, _ in live)
        w = np.concatenate([p / total * d.weights for p, d in live])
        return TimeDistribution(w, np.concatenate([d.means for _, d in live]),
                                np.concatenate([d.stds for _, d in live]))._pruned()

    def then(self, other: "TimeDistribution") -> "TimeDistribution":
        """The time of doing this, then (independently) ``other``: the sum of the two."""
        w = np.outer(self.weights, other.weights).reshape(-1)
        m = np.add.outer(self.means, other.means).reshape(-1)
        s = np.sqrt(np.add.outer(self.stds ** 2, other.stds ** 2)).reshape(-1)
        return TimeDistribution(w, m, s)._pruned()

    def scaled(self, factor: float) -> "TimeDistribution":
        """``factor`` times this duration (a fraction of a leg), ``factor >= 0``."""
        f = check_real("factor", factor, lo=0.0)
        return TimeDistribution(self.weights, self.means * f, self.stds * f)

    def _pruned(self) -> "TimeDistribution":
        keep = self.weights > PRUNE_WEIGHT
        if not keep.any():
            keep = self.weights == self.weights.max()
        w, m, s = self.weights[keep], self.means[keep], self.stds[keep]
        if w.size > MAX_COMPONENTS:
            top = np.argsort(-w, kind="stable")[:MAX_COMPONENTS]
            w, m, s = w[top], m[top], s[top]
        return TimeDistribution(w / w.sum(), m, s)

    def collapsed(self) -> "TimeDistribution":
        """One Gaussian with this mixture's mean and variance (inside a branch of another
        mixture, where the detail of a nested mixture would multiply the components)."""
        if not self.is_finite:
            return TimeDistribution.gaussian(math.inf)
        mean = self.mean
        var = float(np.dot(self.weights, self.stds ** 2 + (self.means - mean) ** 2))
        return TimeDistribution.gaussian(mean, math.sqrt(max(var, 0.0)))

    @property
    def is_finite(self) -> bool:
        """Every component has a finite mean (the option has a way)."""
        return bool(np.all(np.isfinite(self.means)))

    @property
    def mean(self) -> float:
        """The expected duration ``Σ w_k μ_k`` [s] (``inf`` when a component is)."""
        if not self.is_finite:
            return math.inf
        return float(np.dot(self.weights, self.means))

    def cdf(self, t):
        """``P(duration <= t)``, for a number or an array of times."""
        t_arr = np.asarray(t, dtype=float)[..., None]
        spread = self.stds > 0.0
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            z = (t_arr - self.means) / np.where(spread, self.stds, 1.0)
        if not spread.all():
            # a fixed time is a step: only its own columns are overwritten (the quantile search
            # asks for hundreds of times against thousands of components)
            fixed = ~spread
            z[..., fixed] = np.where(t_arr >= self.means[fixed], np.inf, -np.inf)
        p = ndtr(z) @ self.weights
        return float(p) if np.ndim(p) == 0 else p

    def quantiles(self, qs) -> np.ndarray:
        """The ``qs`` quantiles [s] (each in (0, 1)), by a bracketing search on :meth:`cdf`
        evaluated at ``_GRID`` points a round: the bracket shrinks by ``_GRID`` each round."""
        q = np.array([check_real("q", v, lo=0.0, hi=1.0, lo_open=True, hi_open=True) for v in np.ravel(qs)])
        if not self.is_finite:
            return np.full(q.shape, math.inf)
        lo = np.full(q.shape, float(np.min(self.means - 9.0 * self.stds)))
        hi = np.full(q.shape, float(np.max(self.means + 9.0 * self.stds)))
        steps = np.linspace(0.0, 1.0, _GRID + 1)
        for _ in range(_ROUNDS):
            grid = lo[:, None] + (hi - lo)[:, None] * steps  # (k, GRID + 1)
            below = self.cdf(grid) < q[:, None]  # True up to the quantile (the cdf is monotone)
            i = np.clip(below.sum(axis=1) - 1, 0, _GRID - 1)
            rows = np.arange(len(q))
            lo, hi = grid[rows, i], grid[rows, i + 1]
        return 0.5 * (lo + hi)

    def quantile(self, q: float) -> float:
        """The ``q`` quantile [s] (``inf`` when not finite)."""
        return float(self.quantiles([q])[0])

    def interval(self, lo_q: float = 0.05, hi_q: float = 0.95) -> Interval:
        """The predictive interval ``[q_lo, q_hi]`` [s], clipped at 0 s."""
        if not self.is_finite:
            return Interval(math.inf, math.inf)
        lo, hi = (max(float(v), 0.0) for v in self.quantiles([lo_q, hi_q]))
        return Interval(lo, max(lo, hi))


def load_outcomes(alpha: float, beta: float, max_attempts: int) -> tuple[np.ndarray, float]:
    """``(p_first, p_fail)``: ``p_first[i]`` the probability that the first success comes at
    attempt ``i + 1`` and ``p_fail`` that all ``M`` attempts fail, under ``Beta(α, β)`` with the
    belief updated after each failure (the Beta-geometric law; ``Σ p_first + p_fail = 1``).

    Args:
        alpha, beta: Beta counts > 0 (successes and failures, prior included).
        max_attempts: ``M`` >= 1.
    """
    a = check_real("alpha", alpha, lo=0.0, lo_open=True)
    b = check_real("beta", beta, lo=0.0, lo_open=True)
    if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) or max_attempts < 1:
        raise ValueError(f"max_attempts must be an int >= 1, got {max_attempts!r}")
    p_first = np.empty(max_attempts)
    survive = 1.0  # P(the first i attempts all failed)
    for i in range(max_attempts):
        p_first[i] = survive * a / (a + b + i)
        survive *= (b + i) / (a + b + i)
    return p_first, survive


def first_blockage(hazards) -> tuple[np.ndarray, float]:
    """``(p_first, p_clear)``: ``p_first[i] = h_i Π_{j<i} (1 - h_j)``, the probability that the
    first unseen MO on a path is met at waypoint ``i``, and ``p_clear = Π (1 - h_i)`` that none is
    (``1 - p_clear`` is the paper's ``p(b|T, r)``, eq. 9).

    Args:
        hazards: (n,) per-waypoint blockage probabilities in [0, 1].
    """
    h = np.asarray(hazards, dtype=float).reshape(-1)
    if h.size and (np.any(~np.isfinite(h)) or np.any(h < 0.0) or np.any(h > 1.0)):
        raise ValueError("hazards must be probabilities in [0, 1]")
    clear_before = np.concatenate([[1.0], np.cumprod(1.0 - h)])
    return h * clear_before[:-1], float(clear_before[-1])
