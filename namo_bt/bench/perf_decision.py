"""The estimate-and-decide step at a warehouse blockage, timed (``namo-bench perf``, issue 5).

The executive's world model is set up as at the first decision of ``warehouse-ABE`` (seed 0):
the robot at the start pose, the MOs at A and B observed from there (one detection each, with
the camera's stated noise), the view from the start explored. One cycle is what the tree does
at a blockage: every option's interval (bypass, and each removal that opens a shorter way,
with stock search, removal legs, GLR intervals and blockage terms), then the Laplace decision.
"""

from __future__ import annotations

import math
import time

import numpy as np

from namo_bt.transport import protocol as P
from namo_bt import world as W
from namo_bt.pricing.costs import CostSettings
from namo_bt.pricing.options import estimate_options
from namo_bt.config import load_estimator_config, load_robot_config
from namo_bt.estimators import decision
from namo_bt.knowledge import Knowledge


#: the covariances of a pose and of a marker sighting like those the shipped robot publishes
#: (the executive reads them off the wire; their source, robot-truth.yaml, is the robot process's):
#: pose σ 2.5 cm per axis and 0.8°; sighting σ_d = 2 cm + 1 cm/m, σ_φ = 1°
POSE_SIGMA_XY, POSE_SIGMA_THETA = 0.025, 0.014  # [m], [rad]
SIGHTING_SIGMA_RANGE, SIGHTING_SIGMA_PER_M, SIGHTING_SIGMA_BEARING = 0.02, 0.01, 0.01745  # [m], [m/m], [rad]


def blockage_world(scenario: str = "warehouse-ABE", seed: int = 0, seen: tuple[str, ...] = ("A", "B")):
    """(knowledge, pose, goal) as at the first blockage of ``scenario``."""
    robot, est = load_robot_config(), load_estimator_config()
    mission = W.draw_mission(scenario, seed)
    k = Knowledge(W.rasterise(mission.world), robot, est, mission.prior)
    x, y, th = mission.start
    cov = np.diag([POSE_SIGMA_XY ** 2] * 2 + [POSE_SIGMA_THETA ** 2])
    pose = P.Pose(0.0, 0, x, y, th, cov.tolist())
    detections = []
    for mo in mission.mos:
        if mo.region not in seen:
            continue
        d = math.hypot(mo.x - x, mo.y - y)
        s_d = SIGHTING_SIGMA_RANGE + SIGHTING_SIGMA_PER_M * d
        detections.append(P.Detection(mo.marker_id, d, math.atan2(mo.y - y, mo.x - x) - th,
                                      [[s_d ** 2, 0.0], [0.0, SIGHTING_SIGMA_BEARING ** 2]]))
    k.observe(pose, detections, 0.0)
    k.look(pose)
    return k, (x, y, th), mission.goal, mission


def decision_cycle_times(n: int = 30, model=None, criterion: str = "laplace") -> dict:
    """Wall time [ms] of one estimate-and-decide cycle: p50, p99 and the options seen;
    ``criterion`` ``laplace`` (the paper's intervals) or ``expected`` (with recourse).
    ``cpu_p50`` [ms] is the same cycle's CPU time (``time.process_time``): on a shared machine
    the wall time also counts the other processes' turns."""
    from namo_bt.mission import load_bypass_model

    model = model or load_bypass_model()
    k, pose, goal, mission = blockage_world()
    est = k.estimators
    settings = CostSettings(model, est.max_attempts, est.confidence, mission.time_limit, criterion=criterion)
    blocking = min(k.tracks)  # A or B: the first id
    estimate_options(k, pose, goal, blocking, settings)  # warm-up (caches, BLAS)
    times, cpu = [], []
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.process_time()
        options = estimate_options(k, pose, goal, blocking, settings)
        if criterion == "expected":
            expected = {name: math.inf if o.expected is None else o.expected for name, o in options.items()}
            choice = min(sorted(expected), key=expected.__getitem__)
        else:
            choice = decision.decide({name: o.cost for name, o in options.items()})
        times.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.process_time() - c0))
    t = np.array(times)
    return {"p50": float(np.percentile(t, 50)), "p99": float(np.percentile(t, 99)), "n": n,
            "cpu_p50": float(np.percentile(cpu, 50)),
            "options": sorted(options), "choice": choice}
