"""LambPlan: one LaMB decision, the visibility-aware plan of what to do next.

XML::

    <LambPlan name="lamb_plan" path="{path}" lattice_path="{lattice_path}" choice="{choice}"
              plans="{removal_plans}"/>
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation
from scipy import ndimage

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf
from namo_bt.knowledge import CARRIED
from namo_bt.planning import lamb as L
from namo_bt.planning.clearance import keep_clear
from namo_bt.planning.lamb_lattice import Lattice
from namo_bt.planning.paths import GridPlanner, Path, path_length, poses_from_points, resample
from namo_bt.planning.routes import routes_to
from namo_bt.pricing.costs import removal_option
from namo_bt.pricing.removal_plan import plan_removal

#: [m] the lattice path to an MO's stand ends this near it, but farther than ApproachMO's 0.3 m
#: "at the stand" (so that ApproachMO drives the rest of the removal plan's approach)
STAND_TOLERANCE, STAND_MIN = 0.6, 0.32
#: [m] extra clearance the executed path is pushed to beyond the lattice's collision grid
EXEC_BAND = 0.1


class LatticePath:
    """A LaMB plan to execute: the lattice states, the drives and turns they make, and what
    the executor needs to check the next step against the seen cells.

    Args:
        lattice: the lattice it was planned on
        states: the lattice states from the start
        segments: the drives and turns in place (:func:`namo_bt.planning.lamb.segments`)
        extra_seen: cells counted as seen beside the explored map (around the start) [bit set]
        kind: goal, view or remove
    """

    def __init__(self, lattice: Lattice, states: list[int], segments: list[L.Segment],
                 extra_seen: int, kind: str):
        self.lattice, self.states, self.segments = lattice, states, segments
        self.extra_seen, self.kind = extra_seen, kind
        self.points = np.array([lattice.pose(s)[:2] for s in states])


class LambPlan(MissionLeaf, register=False):
    """Plan the next LaMB step from here (:func:`namo_bt.planning.lamb.lamb`).

    A path to the goal under the visibility constraint (``choice`` ``goal``); else a path to
    a pose that looks at the unseen cells a relaxed path needs (``view``); else, through the
    MOs, the path to the stand of the first MO in the way that can be removed (``remove:<id>``,
    its removal plan in ``plans``, made by :func:`namo_bt.pricing.removal_plan.plan_removal`:
    stand, stock pose and carry with the MO on the lift). MOs marked bypassed (their removal
    failed) are impassable. Fails when none of these exists. Each decision is a ``lamb_plan``
    event with its planning cost: wall and CPU time, expansions, lattice size.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS = {
        "path": PortInformation(object, required=True, description="planning.paths.Path of the drive (for DetectMOs)"),
        "lattice_path": PortInformation(object, required=True, description="lamb_plan.LatticePath to execute"),
        "choice": PortInformation(str, required=True, description="'goal', 'view' or 'remove:<marker id>'"),
        "plans": PortInformation(dict, required=False, default_value={},
                                 description="marker id -> removal_plan.RemovalPlan of the MO to remove"),
    }

    def __init__(self, name: str, context, behaviour_class_name=None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        self._start: tuple[float, float] | None = None
        self._looked: set[tuple[int, int, int]] = set()  # lattice (i, j, k) the robot planned from
        self._cones: dict[tuple, dict[int, int]] = {}
        self._h: dict[tuple, np.ndarray] = {}
        self._last_fail: tuple | None = None

    def update(self) -> Status:
        """Plan once; write the path, the choice and a removal's plan, or fail."""
        k = self.ctx.knowledge
        cfg = self.ctx.estimators.lamb
        pose = self.ctx.pose_tuple()
        if self._start is None:
            self._start = (pose[0], pose[1])
        # what the camera sees from here, marked now (perception marks it every 0.1 m): the
        # cone of this pose counts as seen, not as optimistic
        k.look(self.ctx.pose)
        state_key = (round(pose[0], 1), round(pose[1], 1), round(pose[2], 1), len(k.tracks),
                     int(k.explored.explored.sum()), tuple(sorted(t.marker_id for t in k.obstacles())))
        if state_key == self._last_fail:  # nothing changed since the last search found nothing
            return self.fail(Failure.NO_WAY, "LaMB: no path, no view and no removable MO (unchanged)")
        plans: dict = {}
        with self.ctx.deliberate():
            result = self._plan(pose, plans)
        lat = result.lattice
        self.emit("lamb_plan", plan=result.kind, mo=result.mo, wall=round(result.wall, 4),
                  cpu=round(result.cpu, 4), expansions=result.stats.expansions,
                  searches=result.stats.searches, capped=result.stats.capped,
                  lattice=lat.size if lat is not None else 0, steps=result.steps,
                  impassable=result.impassable)
        if result.kind == L.NONE or lat is None or not result.states:
            self._last_fail = state_key
            return self.fail(Failure.NO_WAY, "LaMB: no path, no view and no removable MO")
        self._last_fail = None
        pushed = []
        for n, seg in enumerate(L.segments(lat, result.states)):
            v = np.array(seg.vertices, dtype=float)
            if n == 0:
                v[0] = pose[:2]  # the drive starts where the robot is, not at its lattice point
            if len(v) > 1:
                v = keep_clear(lat.grid, v, EXEC_BAND)
            pushed.append(L.Segment(np.asarray(v, dtype=float).reshape(-1, 2), seg.face, seg.index))
        extra = lat.disc(self._start[0], self._start[1], cfg.start_vision_radius)
        lattice_path = LatticePath(lat, result.states, pushed, extra, result.kind)
        vertices = np.vstack([s.vertices for s in pushed])
        vertices = vertices[np.concatenate([[True], np.hypot(*np.diff(vertices, axis=0).T) > 1e-9])]
        path = _path(vertices, self.ctx.estimators.blockage.waypoint_spacing)
        choice = removal_option(result.mo) if result.kind == L.REMOVE else result.kind
        self._set_output("path", path)
        self._set_output("lattice_path", lattice_path)
        self._set_output("choice", choice)
        self._set_output("plans", plans)
        self.feedback_message = (f"LaMB {choice}: {len(result.states)} states, {path.length:.1f} m, "
                                 f"{result.stats.expansions} expansions in {result.wall:.2f} s")
        return Status.SUCCESS

    # ------------------------------------------------------------------ the pieces of lamb()
    def _plan(self, pose, plans: dict) -> L.LambResult:
        k = self.ctx.knowledge
        cfg = self.ctx.estimators.lamb
        cam = self.ctx.robot.camera
        obstacles = [t for t in k.tracks.values() if t.state != CARRIED]
        known = [t.marker_id for t in obstacles]
        centres = [t.mean for t in obstacles]
        occl_key = tuple(sorted((t.marker_id, round(float(t.mean[0]), 1), round(float(t.mean[1]), 1)) for t in obstacles))
        if occl_key not in self._cones:
            self._cones = {occl_key: {}}  # cones depend on the occluders only
        cones = self._cones[occl_key]
        slack = int(round(cfg.collision_slack / k.static.resolution))
        lattices: dict[frozenset, Lattice] = {}

        def lattice_for(excluded: frozenset) -> Lattice:
            if excluded not in lattices:
                grid = k.planning_grid(exclude=excluded, lidar=False)  # LaMB sees with its camera
                if slack > 0:
                    grid = grid.with_occupied(ndimage.binary_erosion(grid.occupied, iterations=slack,
                                                                     border_value=1))
                lat = Lattice(grid, k.static, centres, k.mo_radius, k.robot_radius, cam.horizontal_fov,
                              cam.range_max, cfg.xy_resolution, cfg.vision_resolution, cfg.turn_cost)
                lat._cones = cones
                lat.looked = {lat.state(*ijk) for ijk in self._looked}
                lattices[excluded] = lat
            return lattices[excluded]

        start_lat = lattice_for(frozenset())
        here = start_lat.nearest_free(*pose)
        if here is not None:
            self._looked.add(start_lat.ijk(here))
            start_lat.looked.add(here)
        assert self._start is not None
        start = self._start

        def seen_of(lat: Lattice) -> int:
            return lat.seen_from(k.explored.explored) | lat.disc(start[0], start[1], cfg.start_vision_radius)

        def h_of(lat: Lattice):
            return L.distance_heuristic(lat, self._to_goal(lat))

        def first_mo_on(xy: np.ndarray) -> int | None:
            return k.blocking(xy, margin_slack=k.static.resolution)

        def stand_of(mo: int):
            plan = self._removal_plan(mo)
            if plan is None or not plan.feasible:
                return None
            plans[mo] = plan
            return (float(plan.approach[0]), float(plan.approach[1]))

        impassable = {t.marker_id for t in obstacles if t.state == "bypassed"}
        return L.lamb(lattice_for, pose, self.ctx.goal, seen_of, h_of, known, impassable, first_mo_on,
                      stand_of, goal_tolerance=max(0.1, start_lat.res), max_expansions=cfg.max_expansions,
                      stand_tolerance=STAND_TOLERANCE, stand_min=STAND_MIN)

    def _to_goal(self, lat: Lattice) -> np.ndarray:
        """Geodesic distance [m] to the goal on the static map (a lower bound for every lattice)."""
        key = (round(float(self.ctx.goal[0]), 3), round(float(self.ctx.goal[1]), 3), lat.grid.shape)
        if key not in self._h:
            k = self.ctx.knowledge
            cfg = self.ctx.estimators.lamb
            grid = k.inflated
            slack = int(round(cfg.collision_slack / k.static.resolution))
            if slack > 0:
                grid = grid.with_occupied(ndimage.binary_erosion(grid.occupied, iterations=slack, border_value=1))
            d = GridPlanner(grid).distances_from(self.ctx.goal)
            self._h[key] = d if d is not None else np.full(grid.shape, math.inf)
        return self._h[key]

    def _removal_plan(self, mo: int):
        """The removal plan of ``mo`` from here (as PlanRemoval makes one): the back-chaining."""
        k = self.ctx.knowledge
        track = k.tracks[mo]
        here = np.array(self.ctx.pose_tuple()[:2])
        planner = GridPlanner(k.planning_grid(exclude=[mo]), spacing=k.estimators.blockage.waypoint_spacing)
        routes = routes_to(planner, self.ctx.goal, base=k.static_routes_to(self.ctx.goal))
        if routes is None:
            return None
        return plan_removal(k, track, here, routes, planner, routes.cells_from(here))


def _path(vertices: np.ndarray, spacing: float) -> Path:
    """A :class:`Path` along ``vertices`` (N, 2) [m]."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    waypoints = resample(v, spacing)
    return Path(waypoints=waypoints, poses=poses_from_points(waypoints), vertices=v,
                length=path_length(v), grid_length=path_length(v), start=v[0].copy(), goal=v[-1].copy())
