"""LaMB's planning (planning/lamb.py, planning/lamb_lattice.py, behaviours/lamb_plan.py) on
small hand-made grids and on the room: the visibility constraint refuses a path through unseen
space and allows it once a pose on it has looked; the relaxed search goes through unseen space
at a price; the tourist search finds a viewing pose; the back-chaining removes the room's MO.
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
from hypothesis import given, settings, strategies as st
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge
from namo_bt import world as W
from namo_bt.planning import lamb as L
from namo_bt.planning.explored import ExploredMap
from namo_bt.planning.grid import OccupancyGrid, load_map
from namo_bt.planning.lamb_lattice import HEADINGS, MOVES, Lattice, from_bits, heading_index, to_bits
from safety_fakes import FakeRobot, build, mission_context

RADIUS = 0.3


def _lattice(grid: OccupancyGrid, view_range: float = 6.0, fov: float = 1.2, mos=()) -> Lattice:
    return Lattice(grid.inflate(RADIUS + 0.05), grid, mos, 0.32, RADIUS, fov, view_range)


def _corridor():
    """A 6 x 1.4 m corridor, walled: the robot goes from its west end to its east end."""
    return corridor_grid(6.0, 1.4)


def _search(lat, start_xy, goal_xy, seen, relaxed=False, theta=0.0):
    start = lat.nearest_free(start_xy[0], start_xy[1], theta)
    h = lambda s: math.hypot(lat.pose(s)[0] - goal_xy[0], lat.pose(s)[1] - goal_xy[1])  # noqa: E731
    return L.astar(lat, start, seen, L.near_goal(lat, goal_xy, 0.1), h, relaxed=relaxed)


def _start_disc(lat, xy, r=0.6):
    return lat.disc(xy[0], xy[1], r) | lat.no_need


def test_a_path_through_unseen_space_is_refused_and_allowed_once_a_pose_on_it_has_looked():
    grid = _corridor()
    # a camera that sees less far than the footprint reaches in one move: only what was
    # already seen can be entered
    lat = _lattice(grid, view_range=0.3)
    start, goal = (0.6, 0.7), (5.4, 0.7)
    seen = _start_disc(lat, start)
    assert _search(lat, start, goal, seen).states is None
    # the robot looked down the corridor from a pose on the path: the same path is allowed
    explored = ExploredMap(grid, 1.2, 6.0)
    explored.update((0.6, 0.7, 0.0))
    seen_after = lat.seen_from(explored.explored) | seen
    found = _search(lat, start, goal, seen_after)
    assert found.states is not None
    # and every move of it stays in cells seen
    for a, b in zip(found.states, found.states[1:], strict=False):
        assert (lat.footprint(a) | lat.footprint(b)) & ~seen_after == 0


def test_the_cones_of_earlier_poses_on_the_path_count_as_seen():
    grid = _corridor()
    lat = _lattice(grid)  # the robot's camera: 1.2 rad, 6 m
    start, goal = (0.6, 0.7), (5.4, 0.7)
    seen = _start_disc(lat, start)
    # facing west, away from the goal: the path must first turn in place to look east
    found = _search(lat, start, goal, seen, theta=math.pi)
    assert found.states is not None
    first_move = next(i for i, (a, b) in enumerate(zip(found.states, found.states[1:], strict=False))
                      if a // 16 != b // 16)
    assert first_move > 0  # turned before it moved
    heading = HEADINGS[lat.ijk(found.states[first_move])[2]]
    assert abs(math.remainder(heading, 2 * math.pi)) <= 0.5 * 1.2 + 1e-9  # the cone faced the way it went


def test_the_relaxed_search_goes_through_unseen_space_at_a_price():
    grid = _corridor()
    lat = _lattice(grid, view_range=0.3)
    start, goal = (0.6, 0.7), (5.4, 0.7)
    seen = _start_disc(lat, start)
    relaxed = _search(lat, start, goal, seen, relaxed=True)
    assert relaxed.states is not None
    length = sum(float(lat.step_len[lat.ijk(a)[2]]) for a, b in zip(relaxed.states, relaxed.states[1:], strict=False)
                 if a // 16 != b // 16)
    assert relaxed.cost > 2 * length  # unseen moves cost (unseen cells + 1) x step
    needed = L.swept_cells(lat, relaxed.states) & ~seen
    assert needed != 0


def test_the_tourist_search_finds_a_viewing_pose_of_the_cells_behind_a_corner():
    # an L: west-east corridor along the south, then north up the east end; the north arm is
    # hidden behind the block until the robot stands at the corner and looks north
    grid = corridor_grid(6.0, 6.0, wall=(0.0, 4.6, 1.4, 6.0))
    lat = _lattice(grid)
    start = (0.6, 0.7)
    explored = ExploredMap(grid, 1.2, 6.0)
    explored.update((0.6, 0.7, 0.0))  # looked east along the south arm
    seen = lat.seen_from(explored.explored) | _start_disc(lat, start)
    wanted = lat.disc(5.3, 5.0, 0.3) & ~seen  # cells at the top of the north arm
    assert wanted != 0
    s0 = lat.nearest_free(start[0], start[1], 0.0)
    view = L.tourist(lat, s0, seen, wanted, 200_000)
    assert view.states is not None
    end = view.states[-1]
    assert lat.cone(end) & wanted != 0  # it sees some of them from there
    x, y, th = lat.pose(end)
    assert x > 4.0 and math.sin(th) > 0.3  # near the corner, looking up the north arm
    for a, b in zip(view.states, view.states[1:], strict=False):
        assert (lat.footprint(a) | lat.footprint(b)) & wanted == 0  # it never drives into them


def test_back_chaining_removes_the_one_mo_of_the_room(tmp_path):
    world = W.load_world("room")
    _, map_yaml = W.write_world_map(world, tmp_path / "map")
    k = knowledge(load_map(map_yaml), {7: (2.5, 3.55)})
    start, goal = (1.0, 1.2, math.pi / 2), (4.45, 0.9)
    ctx, events = mission_context(k, FakeRobot(start), goal)
    root = build(tmp_path, ctx, '<LambPlan name="lamb_plan" path="{path}" lattice_path="{lattice_path}" '
                                'choice="{choice}" plans="{plans}"/>')
    root.tick_once()
    assert root.status == Status.SUCCESS, root.feedback_message
    assert py_trees.blackboard.Blackboard.get("/choice") == "remove:7"
    plan = py_trees.blackboard.Blackboard.get("/plans")[7]
    assert plan.feasible  # a stand, a stock pose and the carry to it with the MO on the lift
    lattice_path = py_trees.blackboard.Blackboard.get("/lattice_path")
    end = lattice_path.points[-1]
    assert 0.32 < math.hypot(end[0] - plan.approach[0], end[1] - plan.approach[1]) <= 0.6 + 1e-9
    record = [f for kind, f in events if kind == "lamb_plan"][0]
    assert record["steps"][:3] == ["constrained:none", "relaxed:none", "through_mos:found"]
    assert record["wall"] > 0 and record["cpu"] > 0 and record["lattice"] > 0 and record["expansions"] > 0


def test_an_mo_that_cannot_be_removed_is_marked_impassable_once(tmp_path):
    world = W.load_world("room")
    _, map_yaml = W.write_world_map(world, tmp_path / "map")
    k = knowledge(load_map(map_yaml), {7: (2.5, 3.55)})
    k.tracks[7].state = "bypassed"  # its removal failed before
    ctx, events = mission_context(k, FakeRobot((1.0, 1.2, math.pi / 2)), (4.45, 0.9))
    root = build(tmp_path, ctx, '<LambPlan name="lamb_plan" path="{path}" lattice_path="{lattice_path}" '
                                'choice="{choice}"/>')
    root.tick_once()
    assert root.status == Status.FAILURE and "no path" in root.feedback_message
    record = [f for kind, f in events if kind == "lamb_plan"][0]
    assert record["plan"] == "none" and record["impassable"] == [7]
    assert "through_mos:found" not in record["steps"]


@given(st.lists(st.integers(0, 299), max_size=40, unique=True))
@settings(max_examples=50, deadline=None)
def test_bit_sets_round_trip(cells):
    bits = to_bits(np.array(cells, dtype=np.int64), 300)
    assert bits.bit_count() == len(cells)
    assert sorted(np.flatnonzero(from_bits(bits, 300)).tolist()) == sorted(cells)


@given(st.floats(-10, 10, allow_nan=False))
def test_heading_index_is_the_nearest_lattice_heading(theta):
    k = heading_index(theta)
    err = abs(math.remainder(theta - HEADINGS[k], 2 * math.pi))
    assert all(err <= abs(math.remainder(theta - h, 2 * math.pi)) + 1e-12 for h in HEADINGS)
    assert err <= math.pi / 8  # 16 headings within 4 degrees of k pi/8: never more than a step off
    assert len(MOVES) == 16


def test_segments_turn_in_place_where_the_plan_looks_around():
    lat = _lattice(_corridor())
    s = lat.nearest_free(1.0, 0.7, 0.0)
    i, j, _ = lat.ijk(s)
    # forward 3, look left (turn +2), back (turn -2), forward 2
    states = [lat.state(i, j, 0), lat.state(i, j + 1, 0), lat.state(i, j + 2, 0), lat.state(i, j + 3, 0),
              lat.state(i, j + 3, 1), lat.state(i, j + 3, 2), lat.state(i, j + 3, 1), lat.state(i, j + 3, 0),
              lat.state(i, j + 4, 0), lat.state(i, j + 5, 0)]
    segs = L.segments(lat, states)
    faces = [sg.face for sg in segs]
    assert faces[0] == HEADINGS[2] and faces[1] == HEADINGS[0] and faces[-1] is None
    assert len(segs[0].vertices) == 4 and len(segs[-1].vertices) == 3


# ---------------------------------------------------------------------- execution


def _follow(tmp_path, extra_seen: int | None):
    """FollowLattice on a hand-made plan that drives 1 m west from (3, 0.7) with the robot facing
    east: the cells it enters are behind the camera."""
    from namo_bt.behaviours.lamb_plan import LatticePath
    from safety_fakes import run

    k = knowledge(_corridor())
    ctx, events = mission_context(k, FakeRobot((3.0, 0.7, 0.0)), (2.0, 0.7))
    lat = _lattice(k.static)
    s = lat.nearest_free(3.0, 0.7, 0.0)
    i, j, _ = lat.ijk(s)
    states = [lat.state(i, j - n, 0) for n in range(11)]
    plan = LatticePath(lat, states, L.segments(lat, states), (1 << lat.n_cells) - 1 if extra_seen else 0, "goal")
    root = build(tmp_path, ctx, '<FollowLattice name="follow" plan="{plan}"/>', {"/plan": plan})
    return run(root, ctx, ctx.link, 60.0), root, ctx, events


def test_the_executor_stops_before_a_step_into_unseen_space(tmp_path):
    status, root, ctx, events = _follow(tmp_path, extra_seen=None)
    assert status == Status.FAILURE and "unseen" in root.feedback_message
    assert [f["reason"] for kind, f in events if kind == "lamb_stop"] == ["unseen"]
    x, _, _ = ctx.pose_tuple()
    assert x > 2.95  # it did not move into them


def test_the_executor_drives_a_plan_through_seen_space_to_its_end(tmp_path):
    status, root, ctx, events = _follow(tmp_path, extra_seen=1)
    assert status == Status.SUCCESS, root.feedback_message
    x, y, _ = ctx.pose_tuple()
    assert math.hypot(x - 2.0, y - 0.7) < 0.2
    assert not [f for kind, f in events if kind == "lamb_stop"]


def test_a_plan_that_starts_by_turning_turns_in_place_first():
    lat = _lattice(_corridor())
    s = lat.nearest_free(1.0, 0.7, 0.0)
    i, j, _ = lat.ijk(s)
    states = [lat.state(i, j, 15), lat.state(i, j, 0), lat.state(i, j + 1, 0), lat.state(i, j + 2, 0)]
    segs = L.segments(lat, states)
    assert len(segs[0].vertices) == 1 and segs[0].face == HEADINGS[0]  # look first, then go
    assert segs[-1].face is None and len(segs[-1].vertices) == 3
