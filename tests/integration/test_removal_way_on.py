"""A removal leaves the robot a way on: the stock region does not box it in, the back-out does not
reverse into a wall, and the room's removals on a reused robot process touch no wall.

Found by ``namo-bench all`` on the realistic robot: in the room, a back-out along the north wall
never freed the loaded footprint, so the robot reversed into the north-west corner, and the stock
region searched from there put the MO between the robot and the only way on (seed 7 failed with
"no way", seed 4 removed the same MO twice and scraped the wall for 48 s).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fixtures_world import knowledge
from namo_bt.estimators.removal import SuccessBelief
from namo_bt.knowledge import REMOVED, MoTrack
from namo_bt.mission import MissionOptions, run_mission
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import routes_to
from namo_bt.planning.stock import find_stock_pose
from namo_bt.estimators.observation import Ellipse
from namo_bt.planning.stock import StockPose
from namo_bt.pricing.removal_plan import (DROP_SLACK, backout_point, carry_grid, drop_standpoint,
                                  route_stays_free, stock_and_carry, stock_clearance,
                                  unload_standoff, way_on_after_unload)
from namo_bt.robot_process import start_robot_process
from namo_bt.world import load_world, rasterise

GOAL = np.array([4.45, 0.8])  # the room's goal area G
CORNER = np.array([0.5, 3.45])  # where the robot stood after reversing along the north wall
MO = (1.9, 3.1)  # the MO on the lift, just in front of the robot as it backed out


def _room():
    static = rasterise(load_world("room"), 0.05)
    return knowledge(static, {7: MO})


def _way_on_with_the_mo_down(k, stock, stand) -> bool:
    """What the executive does after the unload, independently of the removal plan: the track
    is where the MO was put down, and the path to the goal is planned on the planning grid."""
    track = k.tracks[7]
    track.mean, track.cov, track.state = stock.xy.copy(), np.eye(2) * 7.5e-4, REMOVED
    k._forget_known()
    return GridPlanner(k.planning_grid()).plan(stand, GOAL) is not None


def test_the_nearest_stock_region_from_the_corner_would_box_the_robot_in():
    k = _room()
    grid = carry_grid(k, 7)
    through = np.array([[2.2, 3.55], [4.45, 3.55], [4.45, 0.8]])
    stock = find_stock_pose(grid, k.static, k.tracks[7].mean, CORNER, through, k.mo_radius,
                            k.robot_radius, path_clearance=stock_clearance(k))
    assert stock is not None
    stand = drop_standpoint(stock, unload_standoff(k))
    assert not way_on_after_unload(k, 7, stock, stand, GOAL)
    assert not _way_on_with_the_mo_down(k, stock, stand)


def test_the_stock_region_searched_from_the_corner_leaves_a_way_on():
    k = _room()
    through = np.array([[2.2, 3.55], [4.45, 3.55], [4.45, 0.8]])
    found = stock_and_carry(k, k.tracks[7], CORNER, through, carry_grid(k, 7))
    assert found is not None
    stock, stand, carry = found
    assert carry is not None
    assert _way_on_with_the_mo_down(k, stock, stand)


def test_the_stock_search_takes_the_best_candidate_its_caller_accepts():
    occ = np.zeros((80, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    static = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    grid = static.inflate(0.3)
    mo, approach, path = np.array([3.0, 2.0]), np.array([2.35, 2.0]), np.array([[2.35, 2.0], [5.5, 2.0]])
    best = find_stock_pose(grid, static, mo, approach, path, 0.25, 0.3)
    asked: list[np.ndarray] = []

    def not_the_best(stock):
        asked.append(stock.xy)
        return math.dist(stock.xy, best.xy) > 0.5

    second = find_stock_pose(grid, static, mo, approach, path, 0.25, 0.3, accept=not_the_best)
    assert second is not None and math.dist(second.xy, best.xy) > 0.5
    assert np.allclose(asked[0], best.xy)  # asked best first
    assert all(math.dist(a, b) >= 0.25 for i, a in enumerate(asked[:-1]) for b in asked[:i])

    calls = []
    assert find_stock_pose(grid, static, mo, approach, path, 0.25, 0.3, max_rejected=5,
                           accept=lambda s: calls.append(s) and False) is None
    assert len(calls) == 5


def test_a_back_out_towards_a_corner_stops_before_the_wall():
    k = _room()
    k.tracks[7] = MoTrack(7, np.array([1.03, 2.98]), np.eye(2) * 4e-4, SuccessBelief(7.0, 3.0))
    k._forget_known()
    # north-west of the MO, beside the north wall: the loaded footprint is not free here, and
    # straight back from the MO runs into the corner
    approach = np.array([0.7, 3.55])
    grid, robot_grid = carry_grid(k, 7), k.planning_grid(exclude=[7])
    assert not grid.is_free(approach[None])[0]
    p = backout_point(k.tracks[7].mean, approach, grid, robot_grid)
    assert robot_grid.is_free(np.linspace(approach, p, 10)).all()  # the robot fits all the way back
    assert p[0] - k.robot_radius > 0.0 and p[1] + k.robot_radius < 4.0  # inside the room's walls


@pytest.mark.parametrize("seeds", [(3, 4), (7,)])
def test_room_removals_on_a_reused_robot_process_touch_no_wall(tmp_path, seeds):
    """As ``namo-bench`` runs them: one robot process, a ``sim/reset`` per mission."""
    with start_robot_process("room", 0, log_dir=tmp_path / "logs") as robot:
        for seed in seeds:
            report = run_mission(MissionOptions(scenario="room", strategy="namounc", seed=seed,
                                                out=Path(tmp_path / f"run-{seed}"), connect=robot.endpoint,
                                                reset=True, quiet=True)).report
            assert report["success"], report["reason"]
            walls = [c for c in report["contacts"] if "walls" in c["what"]]
            assert walls == [], walls
            removals = [d for d in report["decisions"] if d["choice"].startswith("remove")]
            assert len(removals) == 1, report["decisions"]  # the dropped MO blocks nothing


def test_the_way_on_answers_from_the_routes_as_the_search_does():
    """The way-on test reads the route to the goal instead of searching when that route misses
    the dropped MO: it must answer what the search answers, for stock poses on the route, beside
    it and in dead ends of the warehouse, and it must take the shortcut for some of them."""
    from namo_bt.planning.routes import SharedRoutes

    static = rasterise(load_world("warehouse"), 0.05)
    k = knowledge(static, {1: (0.96, 0.36), 2: (2.82, 0.31), 5: (4.65, 4.4)})  # ABE, seed 0
    goal_in = np.array([2.83, 2.46])
    planner = GridPlanner(k.planning_grid(exclude=[1]))
    routes = routes_to(planner, goal_in, base=k.static_routes_to(goal_in))
    assert isinstance(routes, SharedRoutes)
    goal = planner.grid.cell_to_world(*planner.grid.world_to_cell(routes.goal))[0]
    rng = np.random.default_rng(3)
    free = np.argwhere(~carry_grid(k, 1).occupied)
    shortcuts = answers = 0
    for r, c in free[rng.choice(len(free), 60, replace=False)]:
        xy = planner.grid.cell_to_world([r], [c])[0]
        stock = StockPose(float(xy[0]), float(xy[1]), float(rng.uniform(-np.pi, np.pi)), 0.0, 0.0, 1.0, 1.0)
        stand = drop_standpoint(stock, unload_standoff(k))
        searched = way_on_after_unload(k, 1, stock, stand, goal)
        assert way_on_after_unload(k, 1, stock, stand, goal, routes) == searched
        answers += searched
        grid = k.planning_grid(exclude=[1]).with_regions(
            [Ellipse(stock.xy, (0.0, 0.0), 0.0)], k.mo_radius + k.clearance + DROP_SLACK)
        shortcuts += route_stays_free(routes, GridPlanner(grid), stand, goal)
    assert shortcuts > 10 and 0 < answers < 60
    # routes on a grid with an obstacle this one lacks (MO 1) say nothing about this one
    fuller = routes_to(GridPlanner(k.planning_grid()), goal_in)
    assert fuller is not None and fuller.route(goal + [0.0, -1.0]) is not None
    assert not route_stays_free(fuller, GridPlanner(k.planning_grid(exclude=[1])), goal + [0.0, -1.0], goal)
