"""The options at a blockage priced as expected robot time with recourse (``namounc_expected``).

The same options, paths, removal plans, GLR legs, Beta beliefs and blockage hazards as the
paper's intervals (:mod:`namo_bt.pricing.costs`), priced as what executing each option costs
(:mod:`namo_bt.estimators.recourse` has the distributions):

- **removal** of MO m: approach, then loads at the stand until one succeeds (the attempt count
  Beta-geometric, at most M), then back-out, carry, unload and the way on to the goal; after M
  failures the detour from the stand::

      E = approach + E[attempts]·T_load + P(success ≤ M)·(back-out + carry + unload + after)
          + P(M failures)·(detour from the stand)

- **blockage** on a path still unexplored (the detour, or a removal's way on): a first unseen MO
  met at waypoint i (hazards of eqs. 8-9) costs the drive to where the robot stops in front of
  it, then the cheaper of removing it there and driving on, or driving back and taking the next
  best option (for the detour: the best removal; for a removal's way on: the detour from the
  stand);
- an unseen MO is removed like the option's own MO (or the cheapest known removal): its loads,
  back-out, carry and unload, and the drive back from the stock region to the path.

The choice is the smallest expected time; each option's 5-95% predictive interval stands beside
it (``options``), and its terms go to the ``estimate`` event as ``recourse``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from namo_bt.pricing.costs import BYPASS, CostSettings, OptionEstimate
from namo_bt.estimators.interval import Interval
from namo_bt.estimators.recourse import TimeDistribution, first_blockage, load_outcomes

if TYPE_CHECKING:
    from namo_bt.knowledge import Knowledge
    from namo_bt.planning.paths import Path

PREDICTIVE = (0.05, 0.95)  # the predictive interval's quantiles
Gauss = TimeDistribution.of_interval


def leg_time(iv: Interval, model: Any) -> TimeDistribution:
    """A GLR-priced leg's duration as this robot drives it (``estimators.yaml`` ``expected``,
    measured by ``namo-bench legs``): the mean times ``scale``, the σ scaled and ``extra_sd`` added."""
    d = Gauss(iv)
    if not d.is_finite:
        return d
    return TimeDistribution.gaussian(d.mean * model.scale, math.hypot(float(d.stds[0]) * model.scale,
                                                                      model.extra_sd))


def loads_then(alpha: float, beta: float, max_attempts: int, t_load: float,
               success: TimeDistribution, failure: TimeDistribution) -> tuple[TimeDistribution, dict]:
    """Loads at the stand until the first success (then ``success``) or M failures (then
    ``failure``), and the terms: expected attempts and P(M failures)."""
    p_first, p_fail = load_outcomes(alpha, beta, max_attempts)
    parts = [(float(p), TimeDistribution.gaussian((i + 1) * t_load).then(success))
             for i, p in enumerate(p_first)]
    parts.append((p_fail, TimeDistribution.gaussian(max_attempts * t_load).then(failure)))
    attempts = float(np.dot(np.arange(1, max_attempts + 1), p_first) + max_attempts * p_fail)
    return TimeDistribution.mixture(parts), {"expected_attempts": attempts, "p_all_fail": p_fail}


def along_path(nav: TimeDistribution, path: Path | None, hazards: np.ndarray, stop_before: float,
               unseen_removal: TimeDistribution, turn_back: TimeDistribution | None,
               turn_around: float = 0.0) -> tuple[TimeDistribution, dict]:
    """Driving ``path`` (``nav`` [s]) when an unseen MO may be met on it, and the terms.

    A first MO met at waypoint i (``hazards``) stops the robot ``stop_before`` [m] ahead of it,
    at the fraction f of the path: then either remove it (``unseen_removal``, from the stop) and
    drive the rest, or turn around (``turn_around`` [s]), drive back (f again) and take
    ``turn_back``, whichever is cheaper in expectation."""
    if path is None or hazards.size == 0 or not hazards.any() or not nav.is_finite:
        return nav, {"p_block": 0.0, "blocked_extra": 0.0}
    p_first, p_clear = first_blockage(hazards)
    n = len(hazards)
    length = max(float(path.length), 1e-9)
    arc = np.minimum(np.arange(n) * length / max(n - 1, 1), length)
    frac = np.clip((arc - stop_before) / length, 0.0, 1.0)
    nav1 = nav.collapsed()
    on = nav1.then(unseen_removal.collapsed())  # to the stop, the removal, the rest: the path once
    back = None if turn_back is None or not turn_back.is_finite else turn_back.collapsed()
    parts = [(p_clear, nav1)]
    removed_there = 0.0
    for i in np.flatnonzero(p_first > 0.0):
        f = float(frac[i])
        if back is not None and 2.0 * f * nav1.mean + turn_around + back.mean < on.mean:
            parts.append((float(p_first[i]), nav1.scaled(2.0 * f).then(back).then(
                TimeDistribution.gaussian(turn_around))))
        else:
            removed_there += float(p_first[i])
            parts.append((float(p_first[i]), on))
    d = TimeDistribution.mixture(parts)
    return d, {"p_block": 1.0 - p_clear, "blocked_extra": d.mean - nav1.mean,
               "p_removed_there": removed_there}


def stop_to_stand_time(k: Knowledge, stop_before: float) -> float:
    """From the stop in front of a newly met MO to its loading stand, facing it [s]: the rest of
    ``stop_before`` beyond the stand-off at full speed, the speed-up and slow-down, a quarter turn."""
    from namo_bt.pricing.removal_plan import standoff

    b = k.robot.base
    run = max(stop_before - standoff(k), 0.0)
    return run / b.max_linear_speed + b.max_linear_speed / b.max_linear_accel + 0.5 * math.pi / b.max_angular_speed


def turn_around_time(k: Knowledge) -> float:
    """Turning back on the spot [s]: half a turn at the yaw-rate limit."""
    return math.pi / k.robot.base.max_angular_speed


def unseen_removal_time(k: Knowledge, est: OptionEstimate, alpha: float, beta: float,
                        max_attempts: int, stop_before: float) -> TimeDistribution:
    """Removing an unseen MO met on the way, priced on a known removal plan's legs: from the stop
    to its stand, loads, back-out, carry, unload, and the carry's length again back to the path."""
    assert est.removal is not None
    p = est.removal.predicted
    carry = leg_time(p["carry"], k.estimators.expected.carry)
    on = Gauss(p["backout"]).then(carry).then(Gauss(p["unload"])).then(carry)
    d, _ = loads_then(alpha, beta, max_attempts, p["load"].mid, on, carry.then(carry))
    return TimeDistribution.gaussian(stop_to_stand_time(k, stop_before)).then(d)


def removal_with_recourse(k: Knowledge, est: OptionEstimate, s: CostSettings,
                          give_up: TimeDistribution, unseen: TimeDistribution) -> tuple[TimeDistribution, dict]:
    """A removal option's time with recourse (module docstring) and its terms; ``unseen`` is
    the removal of an unseen MO met on its way on (:func:`unseen_removal_time` of this option)."""
    assert est.removal is not None
    p = est.removal.predicted
    belief = k.tracks[est.removal.marker_id].belief
    legs = k.estimators.expected
    m = s.max_attempts if s.action_uncertainty else 1
    alpha, beta = (belief.alpha, belief.beta) if s.action_uncertainty else (1e9, 1e-9)
    detour = (leg_time(est.fallback, legs.bypass) if est.fallback is not None and est.fallback.is_finite
              else give_up)
    after, blocked = along_path(leg_time(p["after"], legs.after), est.path,
                                _hazards(est), s.stop_before, unseen, detour, turn_around_time(k))
    on = Gauss(p["backout"]).then(leg_time(p["carry"], legs.carry)).then(Gauss(p["unload"])).then(after)
    loads, terms = loads_then(alpha, beta, m, p["load"].mid, on, detour)
    d = leg_time(p["approach"], legs.approach).then(loads)
    terms.update(blocked)
    terms.update({"approach": p["approach"].mid, "after_success": on.mean,
                  "fallback": detour.mean if detour.is_finite else None})
    return d, terms


def _hazards(est: OptionEstimate) -> np.ndarray:
    """The option's per-waypoint hazards (none without blockage uncertainty)."""
    return np.zeros(0) if est.hazards is None else est.hazards


def price_with_recourse(k: Knowledge, options: dict[str, OptionEstimate], s: CostSettings) -> None:
    """Set each option's ``expected`` time, its predictive interval as ``cost`` and its
    ``recourse`` terms (removals first: the detour's blockage recourse is the best removal)."""
    give_up = TimeDistribution.gaussian(s.time_limit)
    times: dict[str, TimeDistribution] = {}
    removals = [e for e in options.values() if e.removal is not None and e.c_mo is not None
                and e.c_mo.is_finite and e.nav.is_finite]
    # an unseen MO is priced like each removal's own MO (on its way on), and like the best
    # removal's on the detour: made once per removal
    unseen: dict[str, TimeDistribution] = {}
    for est in removals:
        belief = k.tracks[est.removal.marker_id].belief  # type: ignore[union-attr]
        unseen[est.name] = unseen_removal_time(k, est, belief.alpha, belief.beta, s.max_attempts,
                                               s.stop_before)
        times[est.name], est.recourse = removal_with_recourse(k, est, s, give_up, unseen[est.name])
    bypass = options[BYPASS]
    best = min(removals, key=lambda e: times[e.name].mean, default=None)
    if bypass.nav.is_finite:
        times[BYPASS], bypass.recourse = along_path(
            leg_time(bypass.nav, k.estimators.expected.bypass), bypass.path, _hazards(bypass),
            s.stop_before, unseen[best.name] if best is not None else give_up,
            times[best.name] if best is not None else None, turn_around_time(k))
    for name, est in options.items():
        d = times.get(name)
        if d is None:
            est.expected, est.cost = math.inf, Interval(math.inf, math.inf)
            est.recourse = est.recourse or {}
            continue
        est.expected = d.mean
        est.cost = d.interval(*PREDICTIVE)
        est.recourse = {key: (round(v, 4) if isinstance(v, float) else v)
                        for key, v in (est.recourse or {}).items()}
