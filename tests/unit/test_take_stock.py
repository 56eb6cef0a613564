"""``TakeStock``: the priced stock region and carry leg are kept while the world is as priced,
and replanned, with the reason in a ``replan`` event, when it is not: the robot off the back-out
point, the stock region occupied, an obstacle on the carry leg, no stock region in the plan.
With none left the removal fails and the ``carry`` leg ends there.

The leaf runs in a one-node tree built by py_trees' XML parser from the shipped trees' node, on
the world of ``test_removal_leaves`` (a corridor, MO 1 in it) with a priced removal plan.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import context, place
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.failures import Failure
from namo_bt.knowledge import CARRIED, MoTrack
from namo_bt.pricing.removal_plan import CARRY_SNAP, carry_grid
from namo_bt.planning.paths import GridPlanner
from safety_fakes import REMOVAL_GOAL, REMOVAL_MO, REMOVAL_START, removal_world, build, shipped

START, GOAL, MO = REMOVAL_START, REMOVAL_GOAL, REMOVAL_MO
CLOCK = 12.5  # [s] robot time the leaf runs at



def _take(tmp_path, k, plan, xy):
    ctx, events = context(k, (*xy, 0.0), GOAL)
    place(ctx, (*xy, 0.0), CLOCK)
    k.tracks[1].state = CARRIED
    leaf = build(tmp_path, ctx, shipped("namounc", "take_stock"), {"/removal_plan": plan})
    leaf.tick_once()
    return leaf, ctx, events


def _get(key):
    return py_trees.blackboard.Blackboard.get(key)


def _of(events, kind):
    return [f for k, f in events if k == kind]


def test_an_unchanged_world_keeps_the_priced_stock_and_carry_leg(tmp_path):
    k, plan = removal_world()
    leaf, ctx, events = _take(tmp_path, k, plan, plan.backout)
    assert leaf.status == Status.SUCCESS
    assert _get("/stock") is plan.stock and _get("/carry_plan") is plan
    assert _get("/carry_started") == CLOCK
    assert _get("/carry_replanned") == ""
    assert _of(events, "replan") == []
    assert _of(events, "stock") == [{"node": "take_stock", "mo": 1, "x": plan.stock.x, "y": plan.stock.y, "ok": True}]
    assert leaf.feedback_message == f"stock ({plan.stock.x:.2f}, {plan.stock.y:.2f}) for MO 1"
    assert _of(events, "leg") == []  # the carry leg ends later, at the stand


def test_off_the_back_out_point_the_carry_leg_is_replanned_from_here_to_the_same_stock(tmp_path):
    k, plan = removal_world()
    here = plan.backout + np.array([-0.4, 0.0])
    leaf, _, events = _take(tmp_path, k, plan, here)
    why = "the robot is off the plan's back-out point"
    assert leaf.status == Status.SUCCESS
    assert _of(events, "replan") == [{"node": "take_stock", "mo": 1, "leg": "carry", "reason": why, "ok": True}]
    assert _get("/carry_replanned") == why
    stock, carried = _get("/stock"), _get("/carry_plan")
    assert stock is plan.stock  # still free and reachable
    assert carried is not plan
    assert np.allclose(carried.carry.vertices[0], here, atol=0.06)
    assert np.allclose(carried.carry.vertices[-1], plan.stand, atol=0.06)
    assert leaf.feedback_message == (f"stock ({stock.x:.2f}, {stock.y:.2f}) for MO 1, carry leg replanned: {why}")


def test_an_occupied_stock_region_is_replaced_by_a_free_one(tmp_path):
    k, plan = removal_world()
    k.tracks[2] = MoTrack(2, plan.stock.xy + [-0.5, 0.2], np.eye(2) * 4e-4, SuccessBelief(7.0, 3.0))
    leaf, _, events = _take(tmp_path, k, plan, plan.backout)
    why = "the stock region is occupied"
    assert leaf.status == Status.SUCCESS
    assert [r["reason"] for r in _of(events, "replan")] == [why]
    stock = _get("/stock")
    assert stock is not plan.stock
    assert math.dist(stock.xy, k.tracks[2].mean) >= 2 * k.mo_radius
    [said] = _of(events, "stock")
    assert (said["x"], said["y"], said["ok"]) == (stock.x, stock.y, True)
    assert _get("/carry_plan").stock is stock


def test_an_obstacle_on_the_carry_leg_replans_it(tmp_path):
    k, plan = removal_world()
    # the fixture's carry leg is too short to be checked (its ends are not): a longer one, from
    # a back-out point 2 m further west
    backout = np.array([0.7, 0.8])
    carry = GridPlanner(carry_grid(k, 1), spacing=k.estimators.blockage.waypoint_spacing,
                        snap_radius=CARRY_SNAP).plan(backout, plan.stand)
    plan = dataclasses.replace(plan, backout=backout, carry=carry)
    leaf, _, events = _take(tmp_path, k, plan, backout)
    assert _of(events, "replan") == [], "the longer leg holds in the unchanged world"
    v = np.asarray(carry.vertices, dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(v, axis=0).T))])
    assert cum[-1] > 1.5
    half = 0.6  # [m] along the leg: past its unchecked start, away from the stock region
    on_it = np.array([np.interp(half, cum, v[:, 0]), np.interp(half, cum, v[:, 1])])
    k.tracks[3] = MoTrack(3, on_it, np.eye(2) * 4e-4, SuccessBelief(7.0, 3.0))
    leaf, _, events = _take(tmp_path, k, plan, backout)
    # replanned; here the new MO's keep-out covers the robot's own cell, so no leg is found
    assert _of(events, "replan") == [{"node": "take_stock", "mo": 1, "leg": "carry",
                                      "reason": "an obstacle on the carry leg", "ok": False}]
    assert leaf.status == Status.FAILURE and leaf.failure == Failure.NOT_REMOVABLE


def test_a_plan_without_a_stock_region_gets_one_searched_from_here(tmp_path):
    k, plan = removal_world()
    bare = dataclasses.replace(plan, stock=None, carry=None)
    leaf, _, events = _take(tmp_path, k, bare, plan.backout)
    assert leaf.status == Status.SUCCESS
    assert [r["reason"] for r in _of(events, "replan")] == ["the plan has no stock region"]
    assert _get("/stock") is not None and _get("/carry_plan").carry is not None


def test_with_no_stock_region_left_the_removal_fails_and_the_carry_leg_ends(tmp_path):
    k, plan = removal_world()
    bare = dataclasses.replace(plan, stock=None, carry=None)
    k.unknown[:] = True  # the lidar sees obstacles everywhere: nowhere to put an MO down
    leaf, _, events = _take(tmp_path, k, bare, plan.backout)
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "no stock region for MO 1"
    assert leaf.failure == Failure.NOT_REMOVABLE
    assert [(r["reason"], r["ok"]) for r in _of(events, "replan")] == [("the plan has no stock region", False)]
    [leg] = _of(events, "leg")
    assert leg["leg"] == "carry" and leg["ok"] is False and leg["mo"] == 1
    assert leg["replanned"] == "the plan has no stock region"
    assert leg["actual"] == 0.0
    assert _of(events, "stock") == []


@pytest.mark.parametrize("offset", [0.0, 0.02])
def test_within_the_back_out_tolerance_the_plan_holds(tmp_path, offset):
    k, plan = removal_world()
    leaf, _, events = _take(tmp_path, k, plan, plan.backout + np.array([offset, 0.0]))
    assert _of(events, "replan") == []
    assert _get("/carry_plan") is plan
