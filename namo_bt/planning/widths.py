"""Passage width along a path by perpendicular ray casting (NAMOUnc paper section 4.4).

The blockage uncertainty needs the width W_i of the passage at each waypoint pt_i: the length
of the traversal line through pt_i perpendicular to the path (the red dash line of the
paper's blocking figure). Two rays, left and right of the path heading, are marched on the
*static, non-inflated* grid until the first occupied (or out-of-map) cell; W_i is the sum of
the two hit distances, each capped at ``max_range``.

All waypoints and both sides are cast at once: the exact grid traversal of every ray
(:func:`namo_bt.planning.collision.crossed_cells`, one vectorised call) gives where each ray
enters each cell; the distance is the entry into the first occupied (or out-of-map) cell, so a
ray grazing a cell corner is caught, as a sampled march would not.

Units: metres [m], radians [rad].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.collision import crossed_cells

DEFAULT_MAX_RANGE = 3.0  # [m] per side; W > 4r + l_MO already gives zero blockage


def ray_distances(
    grid: OccupancyGrid,
    origins: Any,
    angles: Any,
    max_range: float = DEFAULT_MAX_RANGE,
) -> np.ndarray:
    """Distance [m] from each origin (N, 2) along each angle (N,) to the first occupied cell.

    Exact on the grid: the entry distance into the first occupied cell the ray crosses. A
    ray that starts in an occupied cell has distance 0; one leaving the map stops at the edge
    (the map edge counts as an obstacle); one that hits nothing returns ``max_range``.
    """
    o = np.asarray(origins, dtype=float).reshape(-1, 2)
    a = np.asarray(angles, dtype=float).reshape(-1)
    if len(o) != len(a):
        raise ValueError(f"{len(o)} origins but {len(a)} angles")
    if len(o) == 0:
        return np.zeros(0)
    end = o + max_range * np.stack([np.cos(a), np.sin(a)], axis=1)
    seg, rows, cols, t = crossed_cells(grid, o, end, return_t=True)
    inside = grid.in_bounds(rows, cols)
    blocked = np.ones(len(seg), dtype=bool)
    blocked[inside] = grid.occupied[rows[inside], cols[inside]]
    dist = np.full(len(o), float(max_range))
    np.minimum.at(dist, seg[blocked], t[blocked] * max_range)
    return dist


def passage_widths(
    grid: OccupancyGrid,
    poses: Any,
    max_range: float = DEFAULT_MAX_RANGE,
) -> np.ndarray:
    """Width W_i [m] of the passage at each pose (N, 3) (x, y, heading [rad]).

    Rays are cast at heading +- pi/2 on the static grid; W_i = left + right distance, each
    capped at ``max_range`` (so W_i <= 2 * max_range).
    """
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    xy = np.concatenate([p[:, :2], p[:, :2]])
    ang = np.concatenate([p[:, 2] + np.pi / 2, p[:, 2] - np.pi / 2])
    d = ray_distances(grid, xy, ang, max_range)
    return d[: len(p)] + d[len(p) :]


def blockage_widths(
    static_grid: OccupancyGrid,
    poses: Any,
    explored: Any = None,
    max_range: float = DEFAULT_MAX_RANGE,
) -> np.ndarray:
    """Widths [m] at the waypoints that count for the blockage estimate (design section 4).

    Only waypoints in *unexplored* cells contribute (an unseen MO can only be there):
    ``explored`` is a :class:`namo_bt.planning.explored.ExploredMap` (anything with
    ``is_explored(points)``) or None (nothing explored yet). Feed the result to
    ``blockage.trajectory_blockage(widths, ...)``.
    """
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    if explored is not None:
        p = p[~np.asarray(explored.is_explored(p[:, :2]), dtype=bool)]
    return passage_widths(static_grid, p, max_range)
