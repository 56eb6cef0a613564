"""``DetectMOs``: a known MO whose dilated belief region meets the path within ``horizon`` ahead
of the robot blocks it (``blocking_mo``, the robot stopped, a ``blockage`` event); one farther
along, or behind the robot, does not; an obstacle only the lidar sees blocks within the shorter
``unknown_horizon``.

The leaf runs in a one-node tree built by py_trees' XML parser, on an empty corridor with a
straight path along y = 2.5 m, with the stand-in robot of :mod:`safety_fakes`.
"""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge
from namo_bt.failures import Failure
from namo_bt.planning.paths import GridPlanner
from safety_fakes import FakeRobot, build, mission_context

Y = 2.5  # [m] the path runs east along this line


def _detect(tmp_path, mos: dict, x: float = 1.0, attributes: str = "", obstacles=()):
    k = knowledge(corridor_grid(10.0, 5.0), mos)
    path = GridPlanner(k.inflated, spacing=k.estimators.blockage.waypoint_spacing).plan((1.0, Y), (9.0, Y))
    robot = FakeRobot((x, Y, 0.0), obstacles=obstacles)
    ctx, events = mission_context(k, robot, (9.0, Y))
    leaf = build(tmp_path, ctx, f'<DetectMOs name="detect" path="{{path}}" blocking_mo="{{blocking_mo}}"{attributes}/>',
                 {"/path": path})
    leaf.tick_once()
    return leaf, robot, [f for kind, f in events if kind == "blockage"]


def _blocking():
    return py_trees.blackboard.Blackboard.get("/blocking_mo")


def test_a_known_mo_on_the_path_close_ahead_blocks_it(tmp_path):
    leaf, robot, blockages = _detect(tmp_path, {4: (2.5, Y)})
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == "MO 4 blocks the path ahead"
    assert leaf.failure == Failure.BLOCKED
    assert _blocking() == 4
    assert blockages == [{"node": "detect", "mo": 4, "stamp": 0.0}]
    assert robot.stops == [0.0]


def test_a_known_mo_beyond_the_horizon_does_not_block_yet(tmp_path):
    # 3.5 m along the path from the robot: its region (~0.7 m) is past the default 2 m horizon
    leaf, robot, blockages = _detect(tmp_path, {4: (4.5, Y)})
    assert leaf.status == Status.RUNNING
    assert leaf.feedback_message == "path clear (1 MOs known)"
    assert _blocking() == -1 and blockages == [] and robot.stops == []


def test_the_horizon_is_a_port(tmp_path):
    leaf, _, _ = _detect(tmp_path, {4: (4.5, Y)}, attributes=' horizon="3.5"')
    assert leaf.status == Status.FAILURE and _blocking() == 4


def test_an_mo_off_the_path_does_not_block(tmp_path):
    leaf, _, _ = _detect(tmp_path, {4: (2.5, Y + 1.6)})
    assert leaf.status == Status.RUNNING


def test_an_mo_on_the_path_behind_the_robot_does_not_block(tmp_path):
    # the robot is 4 m along the path; the MO stands where it came from
    leaf, _, _ = _detect(tmp_path, {4: (2.0, Y)}, x=5.0)
    assert leaf.status == Status.RUNNING
    assert leaf.feedback_message == "path clear (1 MOs known)"


def test_the_robot_where_the_path_starts_sees_the_mo_ahead_of_it(tmp_path):
    leaf, _, _ = _detect(tmp_path, {4: (6.5, Y)}, x=5.0)
    assert leaf.status == Status.FAILURE and _blocking() == 4


@pytest.mark.parametrize("at, blocks", [(1.1, True), (2.6, False)])
def test_an_obstacle_only_the_lidar_sees_blocks_within_the_shorter_horizon(tmp_path, at, blocks):
    # a box 0.25 m in radius, its near side this far ahead [m]
    leaf, robot, blockages = _detect(tmp_path, {}, obstacles=[(1.0 + at, Y, 0.25)])
    if blocks:
        assert leaf.status == Status.FAILURE
        assert leaf.feedback_message == "the lidar sees an obstacle off the map on the path ahead"
        assert leaf.failure == Failure.BLOCKED
        assert _blocking() == -1
        assert blockages == [{"node": "detect", "mo": -1, "stamp": 0.0, "unknown": True}]
    else:
        assert leaf.status == Status.RUNNING and blockages == []
        assert leaf.feedback_message == "path clear (0 MOs known)"
