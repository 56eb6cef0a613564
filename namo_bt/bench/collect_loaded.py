"""``namo-bench collect --drives loaded``: what a load does to this robot's drive, measured.

The executive prices a removal's loaded legs (the back-out and the carry) with two figures that
no spec gives: how much slower the robot drives with an MO on its lift, and how much a back-out's
duration spreads. This command measures both on the robot (the simulated one here, whose truth
the executive never reads), over seeds >= 1000, disjoint from the protocol's 0-69.

Each seed is one **pair** of runs of the scenario ``warehouse-carry`` (an MO of the missions'
kind, 0.45 m and 40 kg, standing right in front of the robot's start on the open south floor),
in lockstep, reset between them so that both start from the same state:

- **loaded**: load the MO, back out straight for a distance ``d`` at the spec's reverse speed
  (as :class:`namo_bt.behaviours.back_out.BackOut` does: timed from the first command until the
  localised robot has moved ``d``), stop, then follow a planned path (the executive's own
  follower and carry grid) to a random point 0.5-8 m away, timed from the first command to the
  robot at rest at its end (as ``namo-bench collect`` times a bypass drive);
- **unloaded**: the same without the load: the same ``d``, the same path.

So each pair differs only by the load. The **loaded slowdown** is the median over pairs of the
loaded drive's duration over the unloaded one's (with a bootstrap 95% CI over pairs); the **back-out ratio** is each loaded
back-out over the spec's rest-to-rest reverse time of ``d``
(:func:`namo_bt.pricing.removal_plan.reverse_time`), kept as mean -+ 2 sd. Written to
``namo_bt/models/drive_model.json`` (:mod:`namo_bt.pricing.drive_model`) with its source, and
every pair to ``<out>/drive_pairs.csv``.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from namo_bt import world as W
from namo_bt.bench.collect import CONTROL_DT, _pose, collect_robot, drive_path, goal_candidates, reset_robot
from namo_bt.config import load_estimator_config, load_robot_config
from namo_bt.control import FollowerParams
from namo_bt.knowledge import Knowledge
from namo_bt.planning.paths import GridPlanner
from namo_bt.pricing.drive_model import DEFAULT_DRIVE_MODEL
from namo_bt.pricing.removal_plan import BACKOUT_MAX, carried_radius, reverse_time
from namo_bt.transport.link import RobotLink

CARRY_SCENARIO = "warehouse-carry"
MIN_SEED = 1000  # the protocol's seeds are 0-69: these figures are made on others
BACKOUT_RANGE = (0.3, min(BACKOUT_MAX, 1.0))  # [m] of the back-outs driven
LOAD_TIMEOUT = 30.0  # [s robot clock] for a load to finish
REST_TIME = 0.5  # [s] standing after a back-out: the next drive sets off from rest, as in a mission
KEEP_OFF_MO = 0.85  # [m] a path's waypoints keep this far from the MO's stand (it stands there unloaded)


@dataclass(frozen=True)
class Pair:
    """One seed's loaded and unloaded runs (durations on the robot clock [s]).

    Args:
        seed: scenario seed of both runs
        backout_distance: reversed [m]
        backout_spec: the spec's rest-to-rest reverse time of that distance [s]
        backout_unloaded: the unloaded back-out [s]
        backout_loaded: the loaded back-out [s]
        path_length: the planned path's length [m]
        drive_unloaded: the unloaded drive along it [s]
        drive_loaded: the loaded drive along it [s]
        arrived: both drives reached the path's end
    """

    seed: int
    backout_distance: float
    backout_spec: float
    backout_unloaded: float
    backout_loaded: float
    path_length: float
    drive_unloaded: float
    drive_loaded: float
    arrived: bool


def _load(link: RobotLink, marker_id: int) -> None:
    """Load the MO ``marker_id`` (the robot stands in front of it); raises when it fails."""
    handle = link.load(marker_id)
    if not handle.accepted:
        raise RuntimeError(f"load refused: {handle.reason}")
    t0 = link.clock()
    while link.clock() - t0 < LOAD_TIMEOUT:
        link.step(CONTROL_DT)
        status = link.snapshot().statuses.get(handle.goal_id)
        if status is not None and status.get("state") == "succeeded":
            return
        if status is not None and status.get("state") in ("failed", "canceled"):
            raise RuntimeError(f"load {status.get('state')}: {status.get('reason')}")
    raise RuntimeError("load did not finish")


def _back_out(link: RobotLink, distance: float, speed: float, time_limit: float = 30.0) -> float:
    """Reverse straight until the localised robot moved ``distance`` [m]; its duration [s]."""
    p = _pose(link)
    origin = np.array([p.x, p.y])
    t0 = link.clock()
    while link.clock() - t0 < time_limit:
        p = _pose(link)
        if float(np.hypot(p.x - origin[0], p.y - origin[1])) >= distance:
            break
        link.cmd_vel(-speed, 0.0)
        link.step(CONTROL_DT)
    duration = link.clock() - t0
    link.stop()
    t1 = link.clock()
    while link.clock() - t1 < REST_TIME:
        link.step(CONTROL_DT)
    return duration


def _path(planner: GridPlanner, start: np.ndarray, mo: np.ndarray, rng: np.random.Generator):
    """A planned path from ``start`` to a random free point 0.5-8 m away that keeps off the
    MO's stand (None when none is found in 50 draws)."""
    candidates = goal_candidates(planner, start, 0.5, 8.0)
    for _ in range(50):
        if candidates is None or len(candidates) == 0:
            return None
        path = planner.plan(start, candidates[int(rng.integers(len(candidates)))])
        if path is None or len(path.waypoints) < 2:
            continue
        if np.min(np.hypot(*(np.asarray(path.waypoints)[:, :2] - mo).T)) >= KEEP_OFF_MO:
            return path
    return None


def collect_pairs(seeds: list[int]) -> list[Pair]:
    """One :class:`Pair` for each seed, with one robot process."""
    robot, est = load_robot_config(), load_estimator_config()
    base = robot.base
    scenario = W.load_scenario(CARRY_SCENARIO)
    (mo_spec,) = scenario.mos
    grid = W.rasterise(scenario.world)
    k = Knowledge(grid, robot, est, (1.0, 1.0))
    # the executive's carry grid: the loaded footprint, both runs on the same path
    planner = GridPlanner(k.planning_grid(extra_radius=carried_radius(k) - k.robot_radius), spacing=0.25)
    params = FollowerParams.from_robot(base)
    pairs: list[Pair] = []
    started = time.monotonic()
    with collect_robot(CARRY_SCENARIO, seeds[0]) as (proc, link):
        for seed in seeds:
            mission = W.draw_mission(scenario, seed)
            mo = np.array([mission.mos[0].x, mission.mos[0].y])
            rng = np.random.default_rng([seed, 29])
            d = float(rng.uniform(*BACKOUT_RANGE))
            sx, sy, sth = mission.start
            stand = np.array([sx, sy]) - d * np.array([math.cos(sth), math.sin(sth)])
            path = _path(planner, stand, mo, rng)
            if path is None:
                print(f"  seed {seed}: no path, skipped", flush=True)
                continue
            runs = {}
            for loaded in (False, True):
                reset_robot(proc, link, CARRY_SCENARIO, seed)
                if loaded:
                    _load(link, mo_spec.marker_id)
                t_back = _back_out(link, d, base.reverse_speed)
                arrived, t_drive = drive_path(link, path.vertices, params, 120.0)
                runs[loaded] = (t_back, t_drive, arrived)
            pairs.append(Pair(seed, d, reverse_time(base, d), runs[False][0], runs[True][0],
                              float(path.length), runs[False][1], runs[True][1],
                              runs[False][2] and runs[True][2]))
            print(f"  seed {seed}: back-out {runs[False][0]:.2f} / {runs[True][0]:.2f} s, drive "
                  f"{runs[False][1]:.2f} / {runs[True][1]:.2f} s ({time.monotonic() - started:.0f} s wall)",
                  flush=True)
    return pairs


def estimate(pairs: list[Pair], boot: int = 2000) -> dict:
    """The drive model's figures from the pairs that arrived (see the module docstring)."""
    ok = [p for p in pairs if p.arrived]
    if len(ok) < 2:
        raise RuntimeError(f"{len(ok)} complete pairs: too few to estimate")
    u = np.array([p.drive_unloaded for p in ok])
    lo_ = np.array([p.drive_loaded for p in ok])
    # the median of the paired ratios: a follower that loops once in one run of a pair (seen on
    # dev seed 1016: 6.5 s unloaded against 3.7 s loaded on a 0.8 m path) is not the load's doing,
    # and moves a ratio of means by a third of the effect
    paired = lo_ / u
    rng = np.random.default_rng(0)  # the bootstrap's own stream: the figures repeat
    idx = rng.integers(0, len(ok), size=(boot, len(ok)))
    ratios = np.median(paired[idx], axis=1)
    back = np.array([p.backout_loaded / p.backout_spec for p in ok])
    straight = np.array([p.backout_loaded for p in ok]).mean() / np.array([p.backout_unloaded for p in ok]).mean()
    mean, sd = float(back.mean()), float(back.std(ddof=1))
    return {
        "loaded_slowdown": round(float(np.median(paired)), 4),
        "ratio_of_means": round(float(lo_.mean() / u.mean()), 4),
        "loaded_slowdown_ci": [round(float(np.percentile(ratios, 2.5)), 4),
                               round(float(np.percentile(ratios, 97.5)), 4)],
        "backout_ratio_lo": round(max(mean - 2.0 * sd, 0.1), 4),
        "backout_ratio_hi": round(mean + 2.0 * sd, 4),
        "backout_ratio_mean": round(mean, 4),
        "straight_slowdown": round(float(straight), 4),
        "n": len(ok),
    }


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=10, cwd=Path(__file__).resolve().parent)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def write_pairs(path: Path, pairs: list[Pair]) -> None:
    """Every pair as a CSV row."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(asdict(pairs[0]).keys()) if pairs else list(Pair.__dataclass_fields__)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=names)
        w.writeheader()
        for p in pairs:
            w.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in asdict(p).items()})


def read_pairs(path: Path) -> list[Pair]:
    """The pairs of a ``drive_pairs.csv``."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [Pair(int(r["seed"]), float(r["backout_distance"]), float(r["backout_spec"]),
                 float(r["backout_unloaded"]), float(r["backout_loaded"]), float(r["path_length"]),
                 float(r["drive_unloaded"]), float(r["drive_loaded"]), r["arrived"] == "True") for r in rows]


def run_collect_loaded(out: Path, seeds: list[int], command: str,
                       model_path: Path = DEFAULT_DRIVE_MODEL, reuse: Path | None = None) -> dict:
    """Measure ``seeds`` (each >= 1000), write ``drive_pairs.csv`` into ``out`` and the drive model;
    with ``reuse`` (a folder of an earlier run of the same seeds) its pairs are estimated again
    instead of driven (lockstep and seeded: driving them again gives the same pairs)."""
    if not seeds or min(seeds) < MIN_SEED:
        raise ValueError(f"collect --drives loaded uses seeds >= {MIN_SEED}, got {min(seeds or [0])}")
    started = time.monotonic()
    print(f"collect --drives loaded: {len(seeds)} pairs, seeds {seeds[0]}-{seeds[-1]}", flush=True)
    if reuse is not None:
        pairs = [p for p in read_pairs(reuse / "drive_pairs.csv") if p.seed in set(seeds)]
        if sorted(p.seed for p in pairs) != sorted(seeds):
            raise ValueError(f"{reuse / 'drive_pairs.csv'}: holds other seeds than {seeds[0]}-{seeds[-1]}")
    else:
        pairs = collect_pairs(seeds)
    write_pairs(out / "drive_pairs.csv", pairs)
    fig = estimate(pairs)
    scenario = W.load_scenario(CARRY_SCENARIO)
    model = {k: fig[k] for k in ("loaded_slowdown", "loaded_slowdown_ci", "backout_ratio_lo",
                                 "backout_ratio_hi", "backout_ratio_mean")}
    model["mass"] = float(scenario.mos[0].mass)
    model["source"] = {"command": command, "seeds": [p.seed for p in pairs if p.arrived], "n": fig["n"],
                       "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d"), "commit": _commit()}
    model_path.parent.mkdir(parents=True, exist_ok=True)
    model_path.write_text(json.dumps(model, indent=2) + "\n")
    summary = {**fig, "pairs": len(pairs), "wall_s": round(time.monotonic() - started, 1), "model": str(model_path)}
    (out / "drive_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"collect --drives loaded: {summary}", flush=True)
    return summary
