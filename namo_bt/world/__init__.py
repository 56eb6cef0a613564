"""World and scenario files, the per-seed mission draw, and the static occupancy map.

``configs/worlds/<name>.yaml`` describes the static world (walls, shelves, furniture as boxes,
the named MO regions and start/goal areas); ``configs/scenarios/<name>.yaml`` puts MOs in it
with their hidden success rates and gives the executive's prior and time limit. The robot
process builds PyBullet from the same :class:`World` that :func:`rasterise` turns into the
prior map, so the two cannot disagree.

Modules: :mod:`~namo_bt.world.model` (the world file), :mod:`~namo_bt.world.scenario`
(scenario files, the mission draw), :mod:`~namo_bt.world.occupancy` (the static map and its
map_server files); ``python -m namo_bt.world`` writes a world's map files or prints a mission.
Every name is importable from ``namo_bt.world`` itself.

Frames: REP-103 ``map`` frame, x east, y north, z up, metres, yaw CCW from x.

numpy, PyYAML and the standard library only (the robot process imports this package); the map
is a :class:`namo_bt.planning.grid.OccupancyGrid`, and its files are written by
:mod:`namo_bt.planning.grid` (cv2), both imported when needed.
"""

from __future__ import annotations

from namo_bt.world.model import Area, Bounds, Box, Region, World, list_worlds, load_world, world_path
from namo_bt.world.occupancy import rasterise, write_world_map
from namo_bt.world.scenario import (
    BetaPrior,
    GoalSpec,
    Mission,
    MoSpec,
    MoTruth,
    Scenario,
    StartSpec,
    draw_mission,
    list_scenarios,
    load_scenario,
    scenario_path,
)

__all__ = [
    "Area", "BetaPrior", "Bounds", "Box", "GoalSpec", "Mission", "MoSpec", "MoTruth",
    "Region", "Scenario", "StartSpec", "World", "draw_mission", "list_scenarios", "list_worlds",
    "load_scenario", "load_world", "rasterise", "scenario_path", "world_path",
    "write_world_map",
]
