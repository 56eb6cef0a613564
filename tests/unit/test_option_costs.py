"""The option intervals of ``estimate_options`` on a fixture world, term by term (paper 4.5).

The world: a 10 m x 5 m room with a 4 m x 2.2 m block in the middle, so two 1.4 m corridors
lead from the west to the east; an MO stands in the mouth of the southern one, on the robot's
way. Its removal opens the southern corridor; the bypass takes the northern one, unexplored, so
both options carry a blockage term. The bypass-time model is linear (T = length / 0.5 m/s,
σ = 0.4 s), so every leg's interval is computed here by hand from the plan's legs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fixtures_world import corridor_grid, hand_interval, knowledge, settings
from namo_bt.pricing.costs import (BYPASS, OptionEstimate, blockage_reference, option_target,
                                   path_blockage, path_poses, removal_option, removal_time)
from namo_bt.pricing.options import estimate_options
from namo_bt.estimators import blockage, removal
from namo_bt.estimators.interval import Interval
from namo_bt.pricing.drive_model import DriveModel
from namo_bt.pricing.removal_plan import backout_time

START, GOAL, MO = (1.0, 0.7, 0.0), (9.0, 0.7), (3.6, 0.7)
ABS = 1e-9


#: a measured drive model of made-up figures, so that the loaded legs' arithmetic shows
DRIVE = DriveModel(loaded_slowdown=1.25, backout_ratio_lo=1.05, backout_ratio_hi=1.6, backout_ratio_mean=1.3)


def _world(**kw):
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO})
    return k, estimate_options(k, START, GOAL, 1, settings(k, drive=DRIVE, **kw))


def _same(iv: Interval, lo: float, hi: float) -> None:
    assert iv.lo == pytest.approx(lo, abs=1e-6) and iv.hi == pytest.approx(hi, abs=1e-6), (iv, lo, hi)


def test_the_bypass_costs_its_navigation_interval_plus_its_blockage_term():
    k, opts = _world()
    by = opts[BYPASS]
    _same(by.nav, *hand_interval(path_poses(by.path, START[2])))
    assert 0.0 < by.p_block < 1.0  # the northern corridor is unexplored and narrow
    c_ref = opts[removal_option(1)].c_mo  # an unseen MO is priced like the one at hand (eq. 7)
    _same(by.blocked, by.p_block * c_ref.lo, by.p_block * c_ref.hi)
    _same(by.cost, by.nav.lo + by.blocked.lo, by.nav.hi + by.blocked.hi)


def test_each_leg_of_the_removal_plan_is_priced_from_its_own_path():
    k, opts = _world()
    plan = opts[removal_option(1)].removal
    assert plan is not None and plan.feasible
    base = k.robot.base
    p = plan.predicted
    # each driven leg from the heading the robot sets off with: now, facing the MO, facing the drop
    _same(p["approach"], *hand_interval(path_poses(plan.to_mo, START[2])))
    to_mo = np.asarray(plan.mo) - np.asarray(plan.approach)
    loaded = DRIVE.loaded_slowdown  # a loaded leg is slower, as measured
    lo, hi = hand_interval(path_poses(plan.carry, math.atan2(to_mo[1], to_mo[0])))
    _same(p["carry"], lo * loaded, hi * loaded)
    _same(p["after"], *hand_interval(path_poses(plan.after, plan.stock.theta)))
    _same(p["load"], base.load_duration, base.load_duration)
    _same(p["unload"], base.unload_duration, base.unload_duration)
    reverse = backout_time(k, math.dist(plan.backout, plan.approach))
    _same(p["backout"], reverse * DRIVE.backout_ratio_lo, reverse * DRIVE.backout_ratio_hi)  # loaded, measured
    assert p["approach"].hi > 0 and p["carry"].hi > 0 and p["after"].hi > 0


def test_a_back_out_is_priced_from_the_measured_drive_model_and_the_spec_reverse_time():
    # the fixture's MO needs no back-out (its plan reverses 0 m): give the plan one of 3 s
    from namo_bt.pricing.costs import _removal_estimate

    k, opts = _world()
    plan = replace(opts[removal_option(1)].removal, reverse_time=3.0)
    legs = [Interval(5.0, 7.0), Interval(4.0, 6.0), Interval(8.0, 9.0)]
    est = _removal_estimate(k, plan, legs, Interval(20.0, 30.0), settings(k, drive=DRIVE))
    p = est.removal.predicted
    _same(p["backout"], 3.0 * DRIVE.backout_ratio_lo, 3.0 * DRIVE.backout_ratio_hi)
    _same(p["carry"], 4.0 * DRIVE.loaded_slowdown, 6.0 * DRIVE.loaded_slowdown)
    _same(est.t_mo, 5.0 + 4.0 * DRIVE.loaded_slowdown + k.robot.base.load_duration + k.robot.base.unload_duration
          + 3.0 * DRIVE.backout_ratio_lo,
          7.0 + 6.0 * DRIVE.loaded_slowdown + k.robot.base.load_duration + k.robot.base.unload_duration
          + 3.0 * DRIVE.backout_ratio_hi)


def test_the_removal_costs_expected_removal_plus_route_plus_blockage():
    k, opts = _world()
    by, re = opts[BYPASS], opts[removal_option(1)]
    p = re.removal.predicted
    t_lo = sum(p[n].lo for n in ("approach", "load", "backout", "carry", "unload"))
    t_hi = sum(p[n].hi for n in ("approach", "load", "backout", "carry", "unload"))
    _same(re.t_mo, t_lo, t_hi)
    e = k.estimators
    c_mo = removal.removal_cost_interval(re.t_mo, 7.0, 3.0, e.max_attempts, by.nav, e.confidence,
                                         give_up_cost=e.mission.time_limit)
    _same(re.c_mo, c_mo.lo, c_mo.hi)
    assert re.c_mo.hi > re.t_mo.hi  # the failed attempts and the bypass after them cost
    _same(re.nav, p["after"].lo, p["after"].hi)
    assert 0.0 < re.p_block < 1.0
    blocked = blockage.blockage_cost(re.p_block, re.c_mo)
    _same(re.blocked, blocked.lo, blocked.hi)
    _same(re.cost, re.c_mo.lo + re.nav.lo + re.blocked.lo, re.c_mo.hi + re.nav.hi + re.blocked.hi)


def test_without_action_uncertainty_a_removal_costs_t_mo_alone():
    _, opts = _world(action=False)
    re = opts[removal_option(1)]
    _same(re.c_mo, re.t_mo.lo, re.t_mo.hi)
    assert re.success.lo == re.success.hi == pytest.approx(0.7)


def test_without_blockage_uncertainty_no_option_has_a_blockage_term():
    _, opts = _world(blockage=False)
    for est in opts.values():
        assert est.p_block == 0.0
        assert est.blocked == Interval(0.0, 0.0)
        assert est.cost == est.nav + (est.c_mo if est.c_mo is not None else 0.0)


def test_an_mo_whose_removal_opens_no_shorter_way_is_not_an_option():
    # beside the southern corridor's mouth, off every way to the goal
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO, 2: (1.5, 4.2)})
    opts = estimate_options(k, START, GOAL, 1, settings(k))
    assert set(opts) == {BYPASS, removal_option(1)}


def test_no_stock_region_makes_the_removal_infeasible():
    # a 1.4 m corridor with no room to put the MO down: removal costs inf
    k = knowledge(corridor_grid(10.0, 1.4), {1: (5.0, 0.7)})
    opts = estimate_options(k, (1.0, 0.7, 0.0), (9.0, 0.7), 1, settings(k))
    assert not opts[BYPASS].cost.is_finite  # no detour either
    assert not opts[removal_option(1)].cost.is_finite
    assert opts[removal_option(1)].removal.stock is None


# ----------------------------------------------------------------- the parts, one at a time


def _est(name: str, c_mo: Interval | None) -> OptionEstimate:
    return OptionEstimate(name, Interval(0.0, 0.0), Interval(0.0, 0.0), c_mo=c_mo)


def test_the_blockage_reference_is_the_blocking_mos_removal_else_the_cheapest_else_giving_up():
    removals = {1: _est("remove:1", Interval(30.0, 50.0)), 2: _est("remove:2", Interval(10.0, 60.0)),
                3: _est("remove:3", Interval(math.inf, math.inf))}
    assert blockage_reference(removals, 1, 300.0) == Interval(30.0, 50.0)
    # the blocking MO cannot be removed, or none blocks: the cheapest by midpoint (35 < 40)
    assert blockage_reference(removals, 3, 300.0) == Interval(10.0, 60.0)
    assert blockage_reference(removals, None, 300.0) == Interval(10.0, 60.0)
    assert blockage_reference(removals, 9, 300.0) == Interval(10.0, 60.0)
    assert blockage_reference({3: removals[3]}, 3, 300.0) == Interval(300.0, 300.0)
    assert blockage_reference({}, None, 250.0) == Interval(250.0, 250.0)


def test_path_poses_start_with_the_robots_heading_unwrapped_next_to_the_paths():
    path = type("P", (), {"poses": np.array([[1.0, 2.0, 0.1], [2.0, 2.0, 0.3], [3.0, 2.5, 0.4]])})()
    poses = path_poses(path, 6.0)  # 6.0 rad is -0.283 rad: next to 0.1, not 2 pi away
    assert poses.shape == (4, 3)
    assert poses[0] == pytest.approx([1.0, 2.0, 0.1 + math.remainder(6.0 - 0.1, 2 * math.pi)])
    assert poses[0, 2] == pytest.approx(6.0 - 2 * math.pi)
    assert poses[1:] == pytest.approx(path.poses)
    single = type("P", (), {"poses": np.array([[1.0, 2.0, 0.1]])})()
    assert path_poses(single, 6.0)[0] == pytest.approx([1.0, 2.0, 6.0])
    two = type("P", (), {"poses": np.array([[1.0, 2.0, 0.1], [2.0, 2.0, 0.3]])})()
    assert path_poses(two, 6.0)[0, 2] == pytest.approx(6.0 - 2 * math.pi)


def test_a_path_blocks_only_where_it_is_unexplored():
    k, opts = _world()
    assert path_blockage(k, None) == 0.0
    by = opts[BYPASS].path
    p = path_blockage(k, by)
    assert 0.0 < p < 1.0
    i = len(by.waypoints) // 2  # mid-way along the northern corridor
    one = type("P", (), {"waypoints": by.waypoints[i:i + 1], "poses": by.poses[i:i + 1]})()
    assert path_blockage(k, one) > 0.0  # one unexplored waypoint in a narrow corridor
    k.explored.explored[:] = True
    assert path_blockage(k, by) == 0.0


def test_option_names_and_their_targets():
    assert removal_option(7) == "remove:7"
    assert option_target("remove:7") == 7 and option_target("remove:12") == 12
    assert option_target(BYPASS) is None


def test_an_option_as_plain_data():
    k, opts = _world()
    d = opts[removal_option(1)].to_dict()
    re = opts[removal_option(1)]
    assert d["cost"] == re.cost.to_list() and d["nav"] == re.nav.to_list()
    assert d["p_block"] == re.p_block and d["blocked"] == re.blocked.to_list()
    assert d["c_mo"] == re.c_mo.to_list() and d["t_mo"] == re.t_mo.to_list()
    assert d["success"] == re.success.to_list()
    assert d["plan"]["mo"] == 1 and d["plan"]["predicted"]["carry"] == re.removal.predicted["carry"].to_list()
    by = opts[BYPASS].to_dict()
    assert set(by) == {"cost", "nav", "p_block", "blocked"}


def test_a_plan_with_a_leg_that_has_no_path_costs_inf_at_both_ends():
    _, opts = _world()
    plan = opts[removal_option(1)].removal
    broken = plan.priced({**plan.predicted, "carry": Interval(1.0, math.inf)})
    assert removal_time(broken) == Interval(math.inf, math.inf)
    assert removal_time(plan) == opts[removal_option(1)].t_mo


def test_the_removal_interval_uses_the_settings_confidence():
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO})
    s = replace(settings(k), confidence=0.8)
    opts = estimate_options(k, START, GOAL, 1, s)
    re = opts[removal_option(1)]
    c_mo = removal.removal_cost_interval(re.t_mo, 7.0, 3.0, s.max_attempts, opts[BYPASS].nav, 0.8,
                                         give_up_cost=s.time_limit)
    _same(re.c_mo, c_mo.lo, c_mo.hi)
    _same(re.success, *removal.success_interval(7.0, 3.0, 0.8))


def test_with_no_detour_the_failed_removal_is_priced_at_the_mission_time_limit():
    # a 1.4 m corridor with a bay above it west of the MO: no way round, room to put it down
    from namo_bt.planning.grid import OccupancyGrid

    res = 0.05
    occ = np.zeros((80, 200), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[28:, :] = True
    occ[28:-1, 40:100] = False
    k = knowledge(OccupancyGrid(occ, res, (0.0, 0.0)), {1: (6.0, 0.7)})
    s = replace(settings(k), time_limit=200.0)
    opts = estimate_options(k, (1.0, 0.7, 0.0), (9.0, 0.7), 1, s)
    assert not opts[BYPASS].cost.is_finite
    re = opts[removal_option(1)]
    assert re.cost.is_finite
    c_mo = removal.removal_cost_interval(re.t_mo, 7.0, 3.0, s.max_attempts, opts[BYPASS].nav,
                                         s.confidence, give_up_cost=s.time_limit)
    _same(re.c_mo, c_mo.lo, c_mo.hi)
    half = removal.removal_cost_interval(re.t_mo, 7.0, 3.0, s.max_attempts, opts[BYPASS].nav,
                                         s.confidence, give_up_cost=s.time_limit / 2)
    assert re.c_mo.hi > half.hi  # the give-up cost is in it


def test_an_unseen_mo_is_priced_like_the_blocking_one_not_the_cheapest():
    # both corridors closed: A in the southern mouth, a second MO in the northern one
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO, 2: (3.6, 4.3)})
    opts = estimate_options(k, START, GOAL, 2, settings(k))  # MO 2 blocks
    one, two = opts[removal_option(1)], opts[removal_option(2)]
    assert one.c_mo.mid < two.c_mo.mid  # removing MO 1 is cheaper, yet MO 2 is the reference
    blocked = blockage.blockage_cost(one.p_block, two.c_mo)
    _same(one.blocked, blocked.lo, blocked.hi)


def test_each_option_keeps_its_name_and_path_at_the_configured_spacing():
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO})
    spacing = 0.2
    k.estimators = replace(k.estimators, blockage=replace(k.estimators.blockage, waypoint_spacing=spacing))
    opts = estimate_options(k, START, GOAL, 1, settings(k))
    by, re = opts[BYPASS], opts[removal_option(1)]
    assert by.name == BYPASS and re.name == removal_option(1)
    assert re.path is re.removal.after
    for path in (by.path, re.path):
        steps = np.hypot(*np.diff(np.asarray(path.waypoints), axis=0).T)
        assert np.median(steps) == pytest.approx(spacing, abs=0.01)
