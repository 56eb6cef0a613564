"""``PlanPath``: the first plan on the static map alone, later plans around the known MOs, the
loaded footprint while an MO rides on the lift, and the ``plan`` event and feedback of each.

The leaf runs in a one-node tree built by py_trees' XML parser, on hand-made grids: an open room
with an MO in the way, and a wall with a door wide enough for the robot but not for the robot
carrying an MO.
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import RES, context, corridor_grid, knowledge
from namo_bt.failures import Failure
from namo_bt.knowledge import CARRIED
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.pricing.removal_plan import carried_radius
from safety_fakes import build

START, GOAL = (1.0, 2.5, 0.0), (9.0, 2.5)
MO = (5.0, 2.5)  # on the straight line from START to GOAL


def _plan(tmp_path, k, pose=START, goal=GOAL, attributes: str = ""):
    ctx, events = context(k, pose, goal)
    leaf = build(tmp_path, ctx, f'<PlanPath name="plan_path" path="{{path}}"{attributes}/>')
    leaf.tick_once()
    return leaf, [f for kind, f in events if kind == "plan"]


def _path():
    return py_trees.blackboard.Blackboard.get("/path")


def _distance_to(path, xy) -> float:
    """Least distance [m] from ``xy`` to the path's polyline, sampled every centimetre."""
    v = np.asarray(path.vertices, dtype=float)
    pts = [a + (b - a) * s for a, b in zip(v[:-1], v[1:], strict=True) for s in np.linspace(0.0, 1.0, 200)]
    return float(min(math.dist(p, xy) for p in pts))


def _door_world(door: float):
    """A room 10 x 5 m cut by a wall at x = 5 m with a door ``door`` [m] wide at y = 2.5 m."""
    grid = corridor_grid(10.0, 5.0)
    occ = grid.occupied.copy()
    col = int(5.0 / RES)
    occ[:, col - 2:col + 2] = True
    lo, hi = int((2.5 - door / 2) / RES), int((2.5 + door / 2) / RES)
    occ[lo:hi, col - 2:col + 2] = False
    return knowledge(OccupancyGrid(occ, RES, (0.0, 0.0)), {7: (1.0, 4.2)})


def test_the_first_plan_on_the_static_map_runs_through_a_known_mo(tmp_path):
    k = knowledge(corridor_grid(10.0, 5.0), {1: MO})
    leaf, plans = _plan(tmp_path, k, attributes=' static_only="true"')
    assert leaf.status == Status.SUCCESS
    path = _path()
    assert path.length == pytest.approx(8.0, abs=0.1)  # straight
    assert _distance_to(path, MO) < 0.1
    assert leaf.feedback_message == f"path of {path.length:.1f} m, {len(path.waypoints)} waypoints on the static map"
    assert plans == [{"node": "plan_path", "ok": True, "bypass": -1, "length": path.length,
                      "vertices": path.vertices.tolist()}]


def test_a_later_plan_goes_around_the_known_mo(tmp_path):
    k = knowledge(corridor_grid(10.0, 5.0), {1: MO})
    leaf, plans = _plan(tmp_path, k, attributes=' bypass="1"')
    assert leaf.status == Status.SUCCESS
    path = _path()
    assert _distance_to(path, MO) >= k.mo_radius + k.robot_radius
    assert path.length > 8.1
    assert leaf.feedback_message == f"path of {path.length:.1f} m, {len(path.waypoints)} waypoints"
    assert plans[0]["bypass"] == 1 and plans[0]["ok"] is True


def test_a_plan_starts_where_the_robot_is_and_ends_at_the_goal(tmp_path):
    k = knowledge(corridor_grid(10.0, 5.0))
    leaf, _ = _plan(tmp_path, k, pose=(2.0, 1.0, 0.0), goal=(8.0, 4.0))
    v = _path().vertices
    assert np.allclose(v[0], (2.0, 1.0), atol=0.06) and np.allclose(v[-1], (8.0, 4.0), atol=0.06)


def _door_for_robot_not_load(k) -> float:
    robot, loaded = k.clearance, k.clearance + carried_radius(k) - k.robot_radius
    assert loaded > robot + 0.1, "the fixture needs a loaded footprint wider than the robot"
    return 2 * robot + 0.1 + 2 * RES  # passable for the robot alone, too narrow with a load


@pytest.mark.parametrize("static_only", ["false", "true"])
def test_while_an_mo_rides_on_the_lift_the_path_is_for_the_loaded_footprint(tmp_path, static_only):
    k = _door_world(1.0)
    door = _door_for_robot_not_load(k)
    k = _door_world(door)
    leaf, plans = _plan(tmp_path, k, attributes=f' static_only="{static_only}"')
    assert leaf.status == Status.SUCCESS, "the robot alone passes the door"
    k.tracks[7].state = CARRIED
    leaf, plans = _plan(tmp_path, k, attributes=f' static_only="{static_only}"')
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "no path to the goal around the known MOs"
    assert leaf.failure == Failure.NO_WAY
    assert plans == [{"node": "plan_path", "ok": False, "bypass": -1}]


def test_no_way_around_the_known_mos_fails_with_no_way(tmp_path):
    k = knowledge(corridor_grid(10.0, 5.0, wall=(4.0, 6.0, 0.0, 3.5)), {1: (5.0, 4.25)})  # the gap beside the wall is the MO's
    leaf, plans = _plan(tmp_path, k, goal=(9.0, 1.0), attributes=' bypass="1"')
    assert leaf.status == Status.FAILURE
    assert leaf.failure == Failure.NO_WAY
    assert plans == [{"node": "plan_path", "ok": False, "bypass": 1}]
    leaf, plans = _plan(tmp_path, k, goal=(9.0, 1.0), attributes=' static_only="true"')
    assert leaf.status == Status.SUCCESS, "the static map alone has the way"
