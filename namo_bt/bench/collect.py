"""``namo-bench collect``: trajectory data for the bypass-time model (paper section 4.2).

The simulated robot is driven by the executive's own path follower (:mod:`namo_bt.control`)
along planned paths between random free points of the empty warehouse (geodesic distance
0.5-8 m: a removal's approach and carry legs are often shorter than 1.5 m, and start with a
turn of up to 180°, which a model trained on longer drives only extrapolates to), in lockstep
and seeded. Each drive starts and ends at rest, with whatever heading the
previous drive left, exactly as a detour or a removal leg does when the executive prices it.
One drive is one sample: the features (F_l, F_s, F_v) of the planned poses with the robot's
initial heading first (:func:`namo_bt.pricing.costs.path_poses`, so the initial turn counts)
and the robot-clock duration from the first command to arrival [s].

Departure from the paper, on purpose: the paper cuts random sub-segments out of long recorded
drives; those start and end at cruise speed, whereas every time the executive asks the model,
the robot stands still at both ends. Whole drives teach the model the case it is asked about.

Training and test drives come from disjoint seeds. Outputs (``--out``, default ``data/``):
``bypass_train.csv`` and ``bypass_test.csv`` (seed, leg, start and goal, F_l, F_s, F_v,
duration) and the fitted GLR model ``namo_bt/models/bypass_glr.json`` (the executive's default).
"""

from __future__ import annotations

import contextlib
import csv
import logging
import multiprocessing
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt import world as W
from namo_bt.pricing.costs import path_poses
from namo_bt.config import load_robot_config
from namo_bt.control import FollowerParams, PurePursuit
from namo_bt.estimators import bypass
from namo_bt.transport.link import LinkError, RobotLink
from namo_bt.transport.namo_wire import namo_link
from namo_bt.planning.paths import GridPlanner
from namo_bt.robot_process import RobotProcess, start_robot_process

log = logging.getLogger("namo_bt.bench.collect")

COLLECT_SCENARIO = "warehouse-empty"
CONTROL_DT = 0.1  # [s] follower period = lockstep step
DEFAULT_MODEL = Path(__file__).resolve().parent.parent / "models" / "bypass_glr.json"


@dataclass(frozen=True)
class Drive:
    """One recorded drive along a planned path, from rest to rest.

    Args:
        seed: scenario seed of the robot process run
        leg: index of the drive within that run
        poses: planned poses with the initial heading first (N, 3) [m, m, rad]
        arrived: the follower reached the end of the path
        duration: robot time from the first command to arrival (or abort) [s]
    """

    seed: int
    leg: int
    poses: np.ndarray
    arrived: bool
    duration: float

    def row(self) -> dict:
        f_l, f_s, f_v = bypass.trajectory_features(self.poses)
        return {"seed": self.seed, "leg": self.leg, "x0": self.poses[0, 0], "y0": self.poses[0, 1],
                "theta0": self.poses[0, 2], "x1": self.poses[-1, 0], "y1": self.poses[-1, 1],
                "F_l": f_l, "F_s": f_s, "F_v": f_v, "duration": self.duration}


@contextlib.contextmanager
def collect_robot(scenario: str, seed: int) -> Iterator[tuple[RobotProcess, RobotLink]]:
    """A lockstep robot process of ``scenario`` at ``seed`` and a link to it that has the robot's
    first pose; raises with the process's log tail if none comes within 30 s."""
    with start_robot_process(scenario, seed) as proc, namo_link(proc.endpoint) as link:
        if not link.wait_ready(30.0, step=CONTROL_DT):
            raise RuntimeError(f"robot process not ready:\n{proc.log_tail()}")
        yield proc, link


def reset_robot(proc: RobotProcess, link: RobotLink, scenario: str, seed: int) -> None:
    """Reset the robot process to ``scenario`` at ``seed`` and wait (10 s at most) for its pose."""
    link.reset(scenario, seed)
    if not link.wait_ready(10.0, step=CONTROL_DT):
        raise RuntimeError(f"no pose after reset to seed {seed}:\n{proc.log_tail()}")


def goal_candidates(planner: GridPlanner, start: np.ndarray, lo: float, hi: float) -> np.ndarray | None:
    """The free cells' centres (N, 2) [m] that ``planner`` reaches from ``start`` within
    [``lo``, ``hi``] [m] of path length; None when ``start`` reaches nothing."""
    dist = planner.distances_from(start)
    if dist is None:
        return None
    rows, cols = np.nonzero(~planner.grid.occupied)
    d = dist[rows, cols]
    keep = np.isfinite(d) & (d >= lo) & (d <= hi)
    return planner.grid.cell_to_world(rows[keep], cols[keep])


def _pose(link: RobotLink) -> P.Pose:
    """The robot's latest pose (there is one once ``wait_ready`` returned True)."""
    pose = link.snapshot().pose
    if pose is None:
        raise LinkError("no pose from the robot")
    return pose


def drive_path(link: RobotLink, polyline: np.ndarray, params: FollowerParams,
               time_limit: float, dt: float = CONTROL_DT) -> tuple[bool, float]:
    """Follow ``polyline`` in lockstep until the robot is at rest at its end; (arrived, duration)."""
    follower = PurePursuit(polyline, params)
    t0 = link.clock()
    while link.clock() - t0 < time_limit:
        pose = _pose(link)
        cmd = follower.command((pose.x, pose.y, pose.theta), dt)
        if cmd.arrived and abs(cmd.v) < 1e-6 and abs(cmd.w) < 1e-6:
            link.stop()
            return True, link.clock() - t0
        link.cmd_vel(cmd.v, cmd.w)
        link.step(dt)
    link.stop()
    link.step(dt)
    return False, link.clock() - t0


def collect_drives(seeds: list[int], legs_per_seed: int, spacing: float = 0.25,
                   min_length: float = 0.5, max_length: float = 8.0) -> list[Drive]:
    """Drive ``legs_per_seed`` random legs for each seed with one robot process."""
    robot = load_robot_config()
    grid = W.rasterise(W.load_scenario(COLLECT_SCENARIO).world)
    planner = GridPlanner(grid.inflate(robot.base.radius + robot.base.inflation_margin), spacing=spacing)
    params = FollowerParams.from_robot(robot.base)
    drives: list[Drive] = []
    started = time.monotonic()
    with collect_robot(COLLECT_SCENARIO, seeds[0]) as (proc, link):
        for seed in seeds:
            reset_robot(proc, link, COLLECT_SCENARIO, seed)
            rng = np.random.default_rng([seed, 17])
            for leg in range(legs_per_seed):
                pose = _pose(link)
                here = np.array([pose.x, pose.y])
                candidates = goal_candidates(planner, here, min_length, max_length)
                if candidates is None or len(candidates) == 0:
                    break
                path = planner.plan(here, candidates[int(rng.integers(len(candidates)))])
                if path is None or len(path.waypoints) < 2:
                    continue
                poses = path_poses(path, pose.theta)
                arrived, duration = drive_path(link, path.vertices, params, 120.0)
                drives.append(Drive(seed, leg, poses, arrived, duration))
            print(f"  seed {seed}: {len(drives)} drives so far "
                  f"({time.monotonic() - started:.0f} s wall)", flush=True)
    return drives


FIELDS = ["seed", "leg", "x0", "y0", "theta0", "x1", "y1", "F_l", "F_s", "F_v", "duration"]


def write_segments(path: Path, rows: list[dict]) -> None:
    """Write sample rows as CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in r.items()})


def read_segments(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Features (n, 3) and durations (n,) [s] from a samples CSV."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no samples")
    X = np.array([[float(r["F_l"]), float(r["F_s"]), float(r["F_v"])] for r in rows])
    y = np.array([float(r["duration"]) for r in rows])
    return X, y


def _collect_chunk(args: tuple[list[int], int]) -> list[Drive]:
    seeds, legs = args
    return collect_drives(seeds, legs)


def collect_parallel(seeds: list[int], legs: int, workers: int) -> list[Drive]:
    """Split ``seeds`` over ``workers`` processes (each with its own robot process)."""
    chunks = [seeds[i::workers] for i in range(workers) if seeds[i::workers]]
    if len(chunks) == 1:
        return _collect_chunk((chunks[0], legs))
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(len(chunks)) as pool:
        parts = pool.map(_collect_chunk, [(c, legs) for c in chunks])
    drives = [d for part in parts for d in part]
    return sorted(drives, key=lambda d: (d.seed, d.leg))


def run_collect(out: Path, train: int = 1500, test: int = 600, legs: int = 50, workers: int = 2,
                seed: int = 0, model_path: Path = DEFAULT_MODEL) -> dict:
    """Collect ``train`` + ``test`` drives, write the CSVs and fit the shipped GLR model."""
    started = time.monotonic()
    base = 1000 * seed
    n_train, n_test = -(-train // legs), -(-test // legs)
    print(f"collect: {n_train} + {n_test} seeds x {legs} drives, {workers} workers", flush=True)
    train_d = collect_parallel(list(range(base, base + n_train)), legs, workers)
    test_d = collect_parallel(list(range(base + 500, base + 500 + n_test)), legs, workers)
    train_rows = [d.row() for d in train_d if d.arrived]
    test_rows = [d.row() for d in test_d if d.arrived]
    out.mkdir(parents=True, exist_ok=True)
    write_segments(out / "bypass_train.csv", train_rows)
    write_segments(out / "bypass_test.csv", test_rows)
    X, y = read_segments(out / "bypass_train.csv")
    model = bypass.BypassTimeModel().fit(X, y)
    model_path.parent.mkdir(parents=True, exist_ok=True)
    model.save(model_path)
    summary = {"train_drives": len(train_d), "test_drives": len(test_d),
               "train_samples": len(train_rows), "test_samples": len(test_rows),
               "aborted": sum(not d.arrived for d in train_d + test_d),
               "wall_s": round(time.monotonic() - started, 1), "model": str(model_path)}
    print(f"collect: {summary}", flush=True)
    return summary
