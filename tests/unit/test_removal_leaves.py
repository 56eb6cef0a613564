"""The removal leaves follow the priced plan and replan only when the world changed.

Each leaf runs in a one-node tree built by py_trees' own XML parser, its ports wired to the
blackboard as in ``trees/namounc.xml``, on the fixture world of ``test_option_costs`` with a link
that records the commands (the leaf is what is tested, not the robot).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status
from py_trees.parsers import behaviour_tree_xml

from fixtures_world import context, corridor_grid, knowledge, place, settings
from safety_fakes import shipped
from namo_bt import trees
from namo_bt.pricing.costs import removal_option
from namo_bt.pricing.options import estimate_options
from namo_bt.behaviours.registry import mission_leaves
from namo_bt.knowledge import MoTrack
from namo_bt.estimators.removal import SuccessBelief

START, GOAL, MO = (1.0, 0.7, 0.0), (9.0, 0.7), (3.6, 0.7)


def _world():
    k = knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO})
    plan = estimate_options(k, START, GOAL, 1, settings(k))[removal_option(1)].removal
    return k, plan


def _leaf(tmp_path, ctx, xml: str, blackboard: dict):
    """A one-leaf tree from ``xml``, with ``blackboard`` entries set."""
    path = tmp_path / "leaf.xml"
    path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
                    f'{xml}</BehaviorTree></root>')
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(lambda: ctx.clock, mission_leaves(ctx))
    root = behaviour_tree_xml.parse_behaviour_tree_xml(str(path), node_registry=registry)
    for key, value in blackboard.items():
        py_trees.blackboard.Blackboard.set(key, value)
    return root


def _replans(events):
    return [f for kind, f in events if kind == "replan"]


def test_approach_follows_the_priced_leg_when_nothing_changed(tmp_path):
    k, plan = _world()
    ctx, events = context(k, START, GOAL)
    leaf = _leaf(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>',
                 {"/removal_plan": plan})
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    assert leaf.path is plan.to_mo
    assert _replans(events) == []
    v, _ = ctx.link.commands[-1]
    assert v > 0.0  # driving off along it


def test_approach_replans_around_an_mo_seen_on_the_priced_leg(tmp_path):
    k, plan = _world()
    mid = plan.to_mo.vertices[len(plan.to_mo.vertices) // 2]
    on_leg = np.asarray(plan.to_mo.poses)[len(plan.to_mo.poses) // 2, :2] if len(plan.to_mo.vertices) < 3 else mid
    k.tracks[2] = MoTrack(2, np.array(on_leg), np.eye(2) * 4e-4, SuccessBelief(7.0, 3.0))
    ctx, events = context(k, START, GOAL)
    leaf = _leaf(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>',
                 {"/removal_plan": plan})
    leaf.tick_once()
    replans = _replans(events)
    assert [r["reason"] for r in replans] == ["an obstacle on the approach leg"]
    assert leaf.path is not plan.to_mo
    if leaf.path is not None:  # the new leg keeps clear of the new MO
        d = np.hypot(*(np.asarray(leaf.path.poses)[:, :2] - on_leg).T)
        assert d.min() > k.robot_radius


def test_a_retry_from_the_stand_only_turns_to_the_mo(tmp_path):
    k, plan = _world()
    facing_away = math.atan2(plan.approach[1] - MO[1], plan.approach[0] - MO[0])
    ctx, events = context(k, (*plan.approach, facing_away), GOAL, clock=12.0)
    leaf = _leaf(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>',
                 {"/removal_plan": plan})
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    assert _replans(events) == []
    v, w = ctx.link.commands[-1]
    assert v == 0.0 and w != 0.0


def test_approach_from_elsewhere_replans_from_where_the_robot_is(tmp_path):
    k, plan = _world()
    ctx, events = context(k, (1.0, 4.0, 0.0), GOAL)
    leaf = _leaf(tmp_path, ctx, '<ApproachMO name="approach" plan="{removal_plan}"/>',
                 {"/removal_plan": plan})
    leaf.tick_once()
    assert [r["reason"] for r in _replans(events)] == ["the robot is not where the plan starts"]
    assert leaf.path is not None
    assert np.allclose(leaf.path.vertices[-1], plan.approach, atol=0.06)


def _carry(tmp_path, k, plan, pose):
    """The shipped tree's carry (back out, take the stock, nudge, carry to the stand), ticked once."""
    ctx, events = context(k, pose, GOAL)
    carry = _leaf(tmp_path, ctx, shipped("namounc", "carry"), {"/removal_plan": plan})
    k.tracks[1].state = "carried"
    carry.tick_once()
    return ctx, events, carry


def test_carry_takes_the_priced_stock_region_and_leg(tmp_path):
    k, plan = _world()
    ctx, events, leaf = _carry(tmp_path, k, plan, (*plan.backout, 0.0))
    assert _replans(events) == []
    assert py_trees.blackboard.Blackboard.get("/stock") is plan.stock
    assert py_trees.blackboard.Blackboard.get("/carry_plan").carry is plan.carry
    legs = [f["leg"] for kind, f in events if kind == "leg"]
    assert legs == ["backout"]


def test_carry_backs_out_the_planned_distance_not_further(tmp_path):
    k, plan = _world()
    away = (plan.approach - plan.mo) / np.hypot(*(plan.approach - plan.mo))
    plan = dataclasses.replace(plan, backout=plan.approach + 0.5 * away)  # a 0.5 m back-out
    heading = math.atan2(-away[1], -away[0])  # facing the MO
    ctx, events, leaf = _carry(tmp_path, k, plan, (*plan.approach, heading))
    assert ctx.link.commands and ctx.link.commands[-1][0] < 0  # reversing
    # the loaded footprint nowhere free (as beside a wall it backs out along): reversing goes
    # on past the plan's point only by AT_BACKOUT_TOLERANCE, so the priced carry leg holds
    backout = leaf.children[0]
    backout.loaded_among = backout.loaded_among.with_occupied(np.ones_like(backout.loaded_among.occupied))
    place(ctx, (*(plan.approach + 0.6 * away), heading), 1.0)
    leaf.tick_once()
    assert ctx.link.commands[-1][0] < 0  # 0.6 m: within the tolerance, still reversing
    n = len(ctx.link.commands)
    place(ctx, (*(plan.approach + 0.85 * away), heading), 2.0)
    leaf.tick_once()
    assert all(v >= 0 for v, _ in ctx.link.commands[n:]), ctx.link.commands[n:]
    assert [f["leg"] for kind, f in events if kind == "leg"][:1] == ["backout"]


def test_carry_does_not_back_out_into_a_wall(tmp_path):
    k, plan = _world()
    # the robot loaded with its back 3 cm from the west wall (x = 0.05): no reverse at all
    ctx, events, leaf = _carry(tmp_path, k, plan, (0.05 + k.robot_radius + 0.03, 0.7, 0.0))
    assert all(v >= 0 for v, _ in ctx.link.commands), ctx.link.commands
    assert [f["leg"] for kind, f in events if kind == "leg"][:1] == ["backout"]


def test_carry_replans_when_the_stock_region_is_taken(tmp_path):
    k, plan = _world()
    # a newly seen MO beside the stock pose, closer than two MO radii
    k.tracks[2] = MoTrack(2, plan.stock.xy + [-0.5, 0.2], np.eye(2) * 4e-4, SuccessBelief(7.0, 3.0))
    ctx, events, leaf = _carry(tmp_path, k, plan, (*plan.backout, 0.0))
    assert [r["reason"] for r in _replans(events)] == ["the stock region is occupied"], events
    stock = py_trees.blackboard.Blackboard.get("/stock")
    assert stock is not plan.stock
    assert math.dist(stock.xy, k.tracks[2].mean) >= 2 * k.mo_radius


def test_plan_removal_hands_on_the_priced_plan_or_plans_one(tmp_path):
    k, plan = _world()
    ctx, events = context(k, START, GOAL)
    xml = '<PlanRemoval name="plan" target="{target_mo}" plans="{removal_plans}" plan="{removal_plan}"/>'
    leaf = _leaf(tmp_path, ctx, xml, {"/target_mo": 1, "/removal_plans": {1: plan}})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert py_trees.blackboard.Blackboard.get("/removal_plan") is plan
    assert _replans(events) == []
    leaf = _leaf(tmp_path, ctx, xml, {"/target_mo": 1, "/removal_plans": {}})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    made = py_trees.blackboard.Blackboard.get("/removal_plan")
    assert [r["reason"] for r in _replans(events)] == ["no priced plan for this MO"]
    assert np.allclose(made.approach, plan.approach) and made.stock == plan.stock


def test_decide_takes_the_smallest_midpoint_not_the_smallest_low_end(tmp_path):
    from namo_bt.estimators.interval import Interval

    k, _ = _world()
    ctx, events = context(k, START, GOAL)
    options = {"bypass": Interval(20.0, 22.0), "remove:1": Interval(10.0, 40.0)}  # mids 21, 25
    leaf = _leaf(tmp_path, ctx, '<Decide name="decide" options="{options}" blocking_mo="{blocking_mo}" '
                 'choice="{choice}"/>', {"/options": options, "/blocking_mo": 1})
    leaf.tick_once()
    assert py_trees.blackboard.Blackboard.get("/choice") == "bypass"
    options = {"bypass": Interval(20.0, 30.0), "remove:1": Interval(22.0, 26.0)}  # mids 25, 24
    py_trees.blackboard.Blackboard.set("/options", options)
    leaf.tick_once()
    assert py_trees.blackboard.Blackboard.get("/choice") == "remove:1"
    decision = [f for kind, f in events if kind == "decision"][-1]
    assert decision["utilities"] == {"bypass": 25.0, "remove:1": 24.0}


@pytest.mark.parametrize("edit, problem", [
    (lambda s: s.replace('<EstimateOptions name="estimate" blocking_mo="{blocking_mo}" options="{options}" '
                         'plans="{removal_plans}" />', ''), "Decide[decide]@options"),
    (lambda s: s.replace('<ApproachMO name="approach" plan="{removal_plan}" />',
                         '<ApproachMO name="approach" plan="{plan}" />'), "ApproachMO[approach]@plan"),
    (lambda s: s.replace('<PlanRemoval name="removal_plan" target="{target_mo}" plans="{removal_plans}" '
                         'plan="{removal_plan}" />', ''), "ApproachMO[approach]@plan"),
    (lambda s: s.replace('<UnloadMO name="unload" target="{target_mo}" stock="{stock}" />',
                         '<UnloadMO name="unload" target="{target_mo}" />'), "UnloadMO[unload]@stock"),
])
def test_a_removed_or_rewired_node_is_an_error_when_the_tree_is_loaded(tmp_path, edit, problem):
    text = trees.resolve_tree_path("namounc").read_text()
    edited = edit(text)
    assert edited != text
    path = tmp_path / "edited.xml"
    path.write_text(edited)
    registry = trees.node_registry(lambda: 0.0, mission_leaves(context=None))
    with pytest.raises(trees.TreeError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        trees.load_tree(path, registry)
