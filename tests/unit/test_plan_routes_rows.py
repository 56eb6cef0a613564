"""Routes: the remembering copy of an unsnapped goal says it was not snapped; hand-made routes
remember their traces by default; points given as (1, 2) rows give (2,) end points and the right
snapped flags."""

from __future__ import annotations

import numpy as np

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.routes import routes_to

RES = 0.1  # [m]


def _planner(occ: np.ndarray) -> GridPlanner:
    return GridPlanner(OccupancyGrid(occ, RES, (0.0, 0.0)))



def test_the_remembering_copy_of_an_unsnapped_goal_says_it_was_not_snapped():
    routes = routes_to(_planner(np.zeros((20, 30), bool)), (2.55, 0.55), remember=False)
    path = routes.remembering().path_from((0.55, 0.55))
    assert not path.goal_snapped and not path.start_snapped and path.goal.tolist() == [2.55, 0.55]


def test_routes_made_by_hand_remember_their_traces_by_default():
    from skimage.graph import MCP_Geometric

    from namo_bt.planning.routes import RoutesTo

    p = _planner(np.zeros((20, 30), bool))
    mcp = MCP_Geometric(p.costs, fully_connected=True)
    cum, _ = mcp.find_costs([(5, 25)])
    goal = np.array([2.55, 0.55])
    routes = RoutesTo(p, mcp, cum, goal, goal)
    assert routes.route((0.55, 0.55))[1] is routes.route((0.55, 0.55))[1]


def test_points_given_as_a_row_give_points_and_the_right_snapped_flags():
    occ = np.zeros((20, 30), bool)
    routes = routes_to(_planner(occ), (2.55, 0.55))
    start, upto = np.array([[0.55, 0.55]]), np.array([[1.05, 0.62]])  # (1, 2) rows
    path = routes.path_from(start)
    assert path.start.shape == (2,) and not path.start_snapped and not path.goal_snapped
    along = routes.path_along(start, routes.cells_from(start), upto)
    assert along.start.shape == (2,) and along.goal.shape == (2,) and not along.goal_snapped
    assert along.goal.tolist() == [1.05, 0.62]
