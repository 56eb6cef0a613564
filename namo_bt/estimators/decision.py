"""Decision making with uncertainty intervals: the Laplace criterion (paper section 4.5).

Each option's cost ``[C]`` (``[C_by] = [C_nav^by] + [C_blocked^by]``,
``[C_re] = [C_MO] + [C_nav^re] + [C_blocked^re]``, eqs. 11-12) is taken as uniformly
distributed over its interval, so its expected cost is the midpoint::

    U = ∫_{min[C]}^{max[C]} x p(x) dx = (max[C] + min[C]) / 2                            (eq. 13)

and the option with the smaller ``U`` is chosen.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

from namo_bt.estimators.interval import Interval

__all__ = ["laplace_utility", "utilities", "rank", "decide", "is_feasible"]


def _as_interval(name: str, value: Interval | Iterable[float]) -> Interval:
    if isinstance(value, Interval):
        return value
    try:
        lo, hi = value  # a (lo, hi) pair, as in report.json
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an Interval or a (lo, hi) pair, got {value!r}") from None
    return Interval(lo, hi)


def laplace_utility(interval: Interval) -> float:
    """Laplace utility ``U = (min[C] + max[C]) / 2`` [s] of a cost interval (paper eq. 13).

    An infinite high end gives ``inf`` (an option with no way). Accepts an :class:`Interval`
    or a ``(lo, hi)`` pair.
    """
    return _as_interval("interval", interval).mid


def _key(name: str, iv: Interval) -> tuple[float, float, str]:
    return (iv.mid, iv.hi, name)


def rank(options: Mapping[str, Interval]) -> list[tuple[str, float]]:
    """Options as ``(name, utility)`` from best to worst, ordered like :func:`decide`."""
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be a mapping name -> Interval, got {type(options).__name__}")
    items = []
    for name, value in options.items():
        if not isinstance(name, str):
            raise ValueError(f"options keys must be str, got {name!r}")
        items.append((name, _as_interval(f"options[{name!r}]", value)))
    items.sort(key=lambda item: _key(*item))
    return [(name, iv.mid) for name, iv in items]


def utilities(options: Mapping[str, Interval]) -> dict[str, float]:
    """``{name: U}`` for every option (the ``utilities`` field of a report's decision)."""
    return dict(rank(options))


def decide(options: Mapping[str, Interval]) -> str:
    """The option with the smallest Laplace utility (paper section 4.5).

    Ties are broken deterministically: smaller utility, then smaller ``hi`` (the smaller worst
    case), then the name in ``str`` order. If every option is infinite the first by name is
    returned; the caller checks ``laplace_utility(options[choice])`` is finite before acting.

    Raises:
        ValueError: ``options`` is empty or holds something that is not an interval.
    """
    ranked = rank(options)
    if not ranked:
        raise ValueError("options must not be empty")
    return ranked[0][0]


def is_feasible(interval: Interval) -> bool:
    """True when the option's utility is finite (there is a way)."""
    return math.isfinite(_as_interval("interval", interval).mid)
