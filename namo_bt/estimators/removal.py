"""Removal action uncertainty: the expected removal cost and its interval (paper section 4.3).

For a success rate ``p_a`` and at most ``M`` load attempts of ``T_MO`` [s] each, after which the
robot gives up and bypasses at cost ``C_by`` [s]::

    C_MO = T_MO Σ_{i=1}^{M} i p_a (1 - p_a)^{i-1} + (M T_MO + C_by)(1 - p_a)^M          (eq. 4)

The success rate is uncertain: ``p_a^t ~ Beta(α + s, β + f)`` after ``s`` successes and ``f``
failures, and at confidence ``T_conf`` it lies in
``[Beta.ppf((1 - T_conf)/2), Beta.ppf((1 + T_conf)/2)]`` (eq. 5). ``C_MO`` decreases in
``p_a`` and increases in ``T_MO`` and ``C_by``, so the cost interval's low end takes the high SR
bound with the low ``T_MO`` and ``C_by``, and its high end the opposite.

Design rule (section 4): when no detour exists, ``C_by = inf``, the failure term uses the mission
time limit (``give_up_cost``, 300 s) as the cost of giving up, so the interval stays finite.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
from scipy.special import betaincinv

from namo_bt.estimators.interval import Interval, check_confidence, check_probability, check_real

__all__ = [
    "expected_attempts",
    "expected_removal_cost",
    "success_interval",
    "removal_cost_interval",
    "SuccessBelief",
    "GIVE_UP_COST",
]

GIVE_UP_COST = 300.0  # [s] the mission time limit of the paper's experiments


def _attempts(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    return int(value)


def expected_attempts(p_success: float, max_attempts: int) -> float:
    """Expected number of load attempts ``E[min(G, M)] = Σ_{i=0}^{M-1} (1 - p)^i`` with ``G`` the
    geometric trial of the first success (dimensionless).

    It equals ``Σ_{i=1}^{M} i p (1-p)^{i-1} + M (1-p)^M``, the ``T_MO`` coefficient of eq. 4; the
    sum form is exact at ``p = 0`` (``M``) where the closed form ``(1 - (1-p)^M)/p`` is 0/0.
    """
    p = check_probability("p_success", p_success)
    m = _attempts("max_attempts", max_attempts)
    q = 1.0 - p
    total, term = 0.0, 1.0
    for _ in range(m):
        total += term
        term *= q
    return total


def _cost(t_mo: float, p: float, m: int, c_by: float) -> float:
    """Eq. 5 for validated numbers: ``T_MO Σ_{i<M} q^i + C_by q^M`` with ``q = 1 - p``."""
    q = 1.0 - p
    total, term = 0.0, 1.0
    for _ in range(m):
        total += term
        term *= q
    fail = 0.0 if term == 0.0 else c_by * term  # q^M = 0: certain success, no failure term
    run = 0.0 if t_mo == 0.0 else t_mo * total
    return run + fail


def _bypass(c_bypass: float, give_up_cost: float | None) -> float:
    if math.isinf(c_bypass) and give_up_cost is not None:
        return give_up_cost
    return c_bypass


def expected_removal_cost(
    t_mo: float,
    p_success: float,
    max_attempts: int,
    c_bypass: float,
    *,
    give_up_cost: float | None = GIVE_UP_COST,
) -> float:
    """Expected removal cost ``C_MO`` [s] (paper eq. 4).

    ``C_MO = T_MO Σ_{i=1}^{M} i p (1-p)^{i-1} + (M T_MO + C_by)(1-p)^M``, computed as the
    equivalent ``T_MO Σ_{i=0}^{M-1} (1-p)^i + C_by (1-p)^M``.

    Args:
        t_mo: ``T_MO`` [s] >= 0, the time of one removal (navigate, load, carry, unload, return);
            ``inf`` when removal is infeasible (no stock region).
        p_success: ``p_a`` in [0, 1].
        max_attempts: ``M`` >= 1.
        c_bypass: ``C_by`` [s] >= 0, the bypass cost paid after ``M`` failures; may be ``inf``.
        give_up_cost: [s] used in place of an infinite ``C_by`` (design section 4: the mission
            time limit); ``None`` keeps ``inf``.
    """
    t = check_real("t_mo", t_mo, lo=0.0, allow_inf=True)
    p = check_probability("p_success", p_success)
    m = _attempts("max_attempts", max_attempts)
    c = check_real("c_bypass", c_bypass, lo=0.0, allow_inf=True)
    g = None if give_up_cost is None else check_real("give_up_cost", give_up_cost, lo=0.0)
    return _cost(t, p, m, _bypass(c, g))


def _beta_params(alpha: object, beta: object) -> tuple[float, float]:
    a = check_real("alpha", alpha, lo=0.0, lo_open=True)
    b = check_real("beta", beta, lo=0.0, lo_open=True)
    return a, b


def _sr_bounds(a: float, b: float, conf: float) -> tuple[float, float]:
    lo = float(betaincinv(a, b, 0.5 * (1.0 - conf)))
    hi = float(betaincinv(a, b, 0.5 * (1.0 + conf)))
    return min(max(lo, 0.0), 1.0), min(max(hi, lo), 1.0)


def success_interval(alpha: float, beta: float, confidence: float = 0.95) -> Interval:
    """Success-rate interval ``[Beta.ppf((1-T_conf)/2), Beta.ppf((1+T_conf)/2)]`` (paper eq. 5).

    Args:
        alpha, beta: Beta counts > 0 (successes and failures, prior included).
        confidence: ``T_conf`` in (0, 1).

    The ppf is ``scipy.special.betaincinv``, the inverse regularised incomplete beta function
    that ``scipy.stats.beta.ppf`` wraps, without the distribution-object overhead.
    """
    a, b = _beta_params(alpha, beta)
    conf = check_confidence("confidence", confidence)
    return Interval(*_sr_bounds(a, b, conf))


def _ends(name: str, value: object) -> tuple[float, float]:
    if isinstance(value, Interval):
        if value.lo < 0.0:
            raise ValueError(f"{name} must be >= 0 s, got {value!r}")
        return value.lo, value.hi
    x = check_real(name, value, lo=0.0, allow_inf=True)
    return x, x


def removal_cost_interval(
    t_mo: float | Interval,
    alpha: float,
    beta: float,
    max_attempts: int,
    c_bypass: float | Interval,
    confidence: float = 0.95,
    *,
    give_up_cost: float | None = GIVE_UP_COST,
) -> Interval:
    """Removal cost interval ``[C_MO]`` [s] (paper eqs. 4-5).

    ``lo = C_MO(T_MO.lo, p_hi, M, C_by.lo)`` and ``hi = C_MO(T_MO.hi, p_lo, M, C_by.hi)`` where
    ``[p_lo, p_hi]`` is :func:`success_interval` ``(alpha, beta, confidence)``: eq. 4 decreases
    in ``p`` and increases in ``T_MO`` and ``C_by``, so these corners are the extremes.

    Args:
        t_mo: ``T_MO`` [s], a number or an :class:`Interval` (e.g. from the bypass-time model).
        alpha, beta: Beta counts > 0 of the current success belief.
        max_attempts: ``M`` >= 1.
        c_bypass: ``C_by`` [s], number or :class:`Interval`; ``inf`` ends are replaced by
            ``give_up_cost`` (design section 4; ``None`` keeps them infinite).
        confidence: ``T_conf`` in (0, 1).
    """
    t_lo, t_hi = _ends("t_mo", t_mo)
    a, b = _beta_params(alpha, beta)
    m = _attempts("max_attempts", max_attempts)
    c_lo, c_hi = _ends("c_bypass", c_bypass)
    conf = check_confidence("confidence", confidence)
    g = None if give_up_cost is None else check_real("give_up_cost", give_up_cost, lo=0.0)
    p_lo, p_hi = _sr_bounds(a, b, conf)
    lo = _cost(t_lo, p_hi, m, _bypass(c_lo, g))
    hi = _cost(t_hi, p_lo, m, _bypass(c_hi, g))
    return Interval(lo, max(lo, hi))


@dataclass
class SuccessBelief:
    """Beta belief ``p_a^t ~ Beta(α + s, β + f)`` on a load action's success rate (section 4.3).

    ``alpha`` and ``beta`` are the counts including the prior, both > 0. :meth:`update` changes
    the belief in place and returns it (so both ``b.update(ok)`` and ``b = b.update(ok)`` work);
    :meth:`copy` keeps a snapshot.
    """

    alpha: float
    beta: float

    def __post_init__(self) -> None:
        self.alpha, self.beta = _beta_params(self.alpha, self.beta)

    def update(self, success: bool) -> "SuccessBelief":
        """The posterior after one attempt (section 4.3, ``Beta(α + s, β + f)``): ``α += 1`` on
        success, ``β += 1`` on failure. Mutates and returns ``self``."""
        if not isinstance(success, (bool, np.bool_)):
            raise ValueError(f"success must be a bool, got {success!r}")
        if success:
            self.alpha += 1.0
        else:
            self.beta += 1.0
        return self

    def copy(self) -> "SuccessBelief":
        """An independent copy."""
        return SuccessBelief(self.alpha, self.beta)

    @property
    def mean(self) -> float:
        """Posterior mean success rate ``α / (α + β)``."""
        return self.alpha / (self.alpha + self.beta)

    def interval(self, confidence: float = 0.95) -> Interval:
        """The SR interval of eq. 5 for this belief."""
        return success_interval(self.alpha, self.beta, confidence)
