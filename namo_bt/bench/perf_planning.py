"""Planner benchmark: one corner-to-corner query on the warehouse grid (issue 4 acceptance).

``planner_query_times(n)`` times ``n`` queries of :func:`namo_bt.planning.paths.plan_path` from
the free cell nearest the map's south-west corner to the one nearest its north-east corner, on
the warehouse static map rasterised at 0.05 m cells and inflated by the robot radius. Each
query is cold: it builds the MCP planner for the grid, searches, shortcuts and resamples, as a
blockage replan does on a freshly drawn grid. Wall-clock milliseconds [ms].

    python -m namo_bt.bench.perf_planning [N]
"""

from __future__ import annotations

import sys
import time

import numpy as np


def warehouse_planning_grid(resolution: float = 0.05):
    """The warehouse static map at ``resolution`` [m], inflated by the robot radius."""
    from namo_bt import world
    from namo_bt.config import load_robot_config

    static = world.rasterise("warehouse", resolution)
    return static.inflate(load_robot_config().base.radius)


def corner_points(grid) -> tuple[np.ndarray, np.ndarray]:
    """World points of the free cells nearest the south-west and north-east map corners."""
    free = np.argwhere(~grid.occupied)
    s = free[np.argmin(free.sum(axis=1))]
    g = free[np.argmax(free.sum(axis=1))]
    return grid.cell_to_world([s[0]], [s[1]])[0], grid.cell_to_world([g[0]], [g[1]])[0]


def planner_query_times(n: int = 50, warmup: int = 3) -> dict:
    """p50 and p99 [ms] of ``n`` corner-to-corner planner queries on the warehouse grid.

    Returns ``{"p50": ms, "p99": ms, "n": n, "grid_shape": [rows, cols], "path_length_m": L}``.
    """
    from namo_bt.planning.paths import plan_path

    grid = warehouse_planning_grid()
    start, goal = corner_points(grid)
    path = None
    for _ in range(warmup):
        path = plan_path(grid, start, goal)
    if path is None:
        raise RuntimeError("no corner-to-corner path on the warehouse grid")
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        plan_path(grid, start, goal)
        times[i] = (time.perf_counter() - t0) * 1e3
    return {
        "p50": float(np.percentile(times, 50)),
        "p99": float(np.percentile(times, 99)),
        "n": int(n),
        "grid_shape": list(grid.shape),
        "path_length_m": float(path.length),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(planner_query_times(int(sys.argv[1]) if len(sys.argv) > 1 else 50)))
