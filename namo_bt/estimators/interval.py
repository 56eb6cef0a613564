"""Cost intervals ``[lo, hi]`` of the NAMOUnc method (paper section 4, the ``[ ]`` notation).

Every uncertain cost in the paper is a closed interval of time [s]: the bypass navigation time
``[C_nav^by] = [T_by - 2σ, T_by + 2σ]``, the removal cost ``[C_MO]``, the blockage cost
``[C_blocked] = p(b|T, r) × [C_MO]`` and the option sums ``[C_by]``, ``[C_re]`` (paper eqs. 11-12).
Intervals add endpoint-wise and scale by a non-negative number (a probability, a count).
An infinite end (``inf``) means "no way" (no path, no stock region).

The module also holds the small argument checks shared by the estimator modules, so that every
out-of-domain argument raises :class:`ValueError` naming the argument.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

__all__ = ["Interval", "INFEASIBLE", "N_SIGMA", "duration_interval", "check_real", "check_probability",
           "check_confidence"]

N_SIGMA = 2.0  # the paper's ±2σ (95.45% of a Gaussian)


def check_real(
    name: str,
    value: object,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    allow_inf: bool = False,
) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name``.

    NaN is always rejected; ``±inf`` only with ``allow_inf``; the range is ``[lo, hi]``
    (``lo_open`` / ``hi_open`` make an end strict).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if math.isnan(x):
        raise ValueError(f"{name} must not be NaN")
    if math.isinf(x) and not allow_inf:
        raise ValueError(f"{name} must be finite, got {x!r}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {x!r}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise ValueError(f"{name} must be {'<' if hi_open else '<='} {hi}, got {x!r}")
    return x


def check_probability(name: str, value: object) -> float:
    """A probability in ``[0, 1]`` as a float, else ``ValueError`` naming ``name``."""
    return check_real(name, value, lo=0.0, hi=1.0)


def check_confidence(name: str, value: object) -> float:
    """A confidence level in the open interval ``(0, 1)``, else ``ValueError`` naming ``name``."""
    return check_real(name, value, lo=0.0, hi=1.0, lo_open=True, hi_open=True)


def _scale(k: float, x: float) -> float:
    """``k * x`` with the measure-theory convention ``0 × inf = 0``."""
    return 0.0 if k == 0.0 else k * x


@dataclass(frozen=True, slots=True)
class Interval:
    """A closed cost interval ``[lo, hi]`` [s] (or any unit), immutable.

    ``lo <= hi`` is enforced, NaN is rejected, infinite ends are allowed. Arithmetic:

    - ``a + b`` with ``b`` an :class:`Interval` is ``[a.lo + b.lo, a.hi + b.hi]``; with ``b`` a
      number it is the shift ``[a.lo + b, a.hi + b]`` (paper eqs. 11-12: sums of costs);
    - ``k * a`` and ``a * k`` with ``k >= 0`` is ``[k a.lo, k a.hi]`` (paper eq. 10:
      ``p(b|T, r) × [C_MO]``), using ``0 × inf = 0``; a negative or NaN ``k`` raises ``ValueError``.

    ``lo, hi = interval`` unpacks; ``x in interval`` tests membership; :meth:`to_list` gives the
    JSON form ``[lo, hi]`` of the mission report.
    """

    lo: float
    hi: float

    def __post_init__(self) -> None:
        lo = check_real("lo", self.lo, allow_inf=True)
        hi = check_real("hi", self.hi, allow_inf=True)
        if lo > hi:
            raise ValueError(f"hi must be >= lo, got lo={lo!r} hi={hi!r}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def point(cls, value: float) -> "Interval":
        """The degenerate interval ``[value, value]``."""
        return cls(value, value)

    @property
    def mid(self) -> float:
        """Midpoint ``(lo + hi) / 2`` (the Laplace utility, paper eq. 13); ``inf`` if ``hi`` is.

        Raises ``ValueError`` for ``(-inf, inf)``, whose midpoint is undefined.
        """
        if self.lo == self.hi:
            return self.lo
        if math.isinf(self.lo) and math.isinf(self.hi):
            raise ValueError("the midpoint of (-inf, inf) is undefined")
        if math.isinf(self.lo) or math.isinf(self.hi):
            return self.lo if math.isinf(self.lo) else self.hi
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def width(self) -> float:
        """``hi - lo`` (``inf`` when an end is infinite)."""
        return self.hi - self.lo if self.lo != self.hi else 0.0

    @property
    def is_finite(self) -> bool:
        """True when both ends are finite."""
        return math.isfinite(self.lo) and math.isfinite(self.hi)

    def __add__(self, other: "Interval | float") -> "Interval":
        if isinstance(other, Interval):
            return Interval(self.lo + other.lo, self.hi + other.hi)
        if isinstance(other, numbers.Real) and not isinstance(other, bool):
            x = check_real("other", other, allow_inf=True)
            return Interval(self.lo + x, self.hi + x)
        return NotImplemented

    __radd__ = __add__  # addition is commutative; also makes sum([...], 0.0) work

    def __mul__(self, k: float) -> "Interval":
        if isinstance(k, Interval) or not isinstance(k, numbers.Real) or isinstance(k, bool):
            return NotImplemented
        k = check_real("k", k, lo=0.0, allow_inf=True)
        return Interval(_scale(k, self.lo), _scale(k, self.hi))

    __rmul__ = __mul__

    def __contains__(self, x: object) -> bool:
        return isinstance(x, numbers.Real) and self.lo <= float(x) <= self.hi

    def __iter__(self):
        yield self.lo
        yield self.hi

    def to_list(self) -> list[float]:
        """``[lo, hi]`` as plain floats (JSON: ``inf`` must be encoded by the caller)."""
        return [self.lo, self.hi]

    def __repr__(self) -> str:
        return f"Interval({self.lo!r}, {self.hi!r})"


INFEASIBLE = Interval(math.inf, math.inf)
"""The cost of an option with no way (no path, no stock region)."""


def duration_interval(mean: float, std: float, n_sigma: float = N_SIGMA) -> Interval:
    """``[T - kσ, T + kσ]`` [s] of a predicted duration (paper eq. 4, k = 2), both ends clipped
    at 0 s because a duration is never negative."""
    k = check_real("n_sigma", n_sigma, lo=0.0)
    m, s = float(mean), float(std)
    return Interval(max(m - k * s, 0.0), max(m + k * s, 0.0))

