"""Collision checks of straight segments on an occupancy grid: which cells a segment crosses
(exact grid traversal, Amanatides & Woo 1987, vectorised over many segments), whether segments
and polylines stay in free cells.

Units: metres [m] in the map frame; cells as (row, col) of :class:`OccupancyGrid`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from namo_bt.planning.grid import OccupancyGrid


def _line_crossings(u0: np.ndarray, du: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Where segments u0[i] -> u0[i] + du[i] (cell units) cross the grid lines normal to
    ``axis`` strictly inside their span: (segment index, parameter t in (0, 1)), by segment."""
    m = len(u0)
    lo = np.minimum(u0[:, axis], u0[:, axis] + du[:, axis])
    hi = np.maximum(u0[:, axis], u0[:, axis] + du[:, axis])
    kmin = np.floor(lo) + 1.0
    n = np.maximum(np.ceil(hi) - kmin, 0).astype(np.int64)
    n[np.abs(du[:, axis]) < 1e-12] = 0
    total = int(n.sum())
    seg = np.repeat(np.arange(m), n)
    k = np.arange(total) - np.repeat(np.cumsum(n) - n, n)
    return seg, (kmin[seg] + k - u0[seg, axis]) / du[seg, axis]


def crossed_cells(grid: OccupancyGrid, p0: Any, p1: Any, return_t: bool = False) -> tuple[np.ndarray, ...]:
    """Cells whose interior each segment p0[i] -> p1[i] crosses (exact, vectorised).

    Each piece of a segment between grid-line crossings lies in one cell, named by the point
    just past where the piece starts: the start point, and each crossing moved on by 1e-7 of a
    cell along the segment. A segment through a grid vertex therefore enters the diagonal cell
    and does not touch the two cells that only share that vertex; a piece shorter than 1e-9 of
    the segment is none. Cells may be out of bounds. Returns (segment index, rows,
    cols), (K,) int arrays, a cell may repeat; with ``return_t`` also the segment parameter
    in [0, 1] (K,) where each piece enters its cell."""
    a = np.asarray(p0, dtype=float).reshape(-1, 2)
    b = np.asarray(p1, dtype=float).reshape(-1, 2)
    m = len(a)
    u0 = (a - grid.origin) / grid.resolution
    du = (b - a) / grid.resolution
    nudge = 1e-7 / np.maximum(np.abs(du).max(axis=1), 1e-9)  # [segment parameter]
    zero = np.flatnonzero(np.hypot(du[:, 0], du[:, 1]) < 1e-12)  # occupies its own cell too
    ts, ids = [np.minimum(nudge, 0.5), np.zeros(len(zero))], [np.arange(m), zero]
    enters = [np.zeros(m), np.zeros(len(zero))]
    for axis in (0, 1):
        seg, t = _line_crossings(u0, du, axis)
        keep = t < 1.0 - 1e-9  # a piece shorter than that is none
        ts.append(t[keep] + nudge[seg[keep]])
        enters.append(t[keep])
        ids.append(seg[keep])
    seg = np.concatenate(ids)
    pts = u0[seg] + np.minimum(np.concatenate(ts), 1.0)[:, None] * du[seg]
    rows, cols = np.floor(pts[:, 1]).astype(np.int64), np.floor(pts[:, 0]).astype(np.int64)
    if return_t:
        return seg, rows, cols, np.concatenate(enters)
    return seg, rows, cols


def segments_free(grid: OccupancyGrid, p0: Any, p1: Any) -> np.ndarray:
    """bool (M,): segment i crosses only free, in-bounds cells of ``grid``."""
    a = np.asarray(p0, dtype=float).reshape(-1, 2)
    seg, rows, cols = crossed_cells(grid, a, p1)
    inside = grid.in_bounds(rows, cols)
    blocked = np.ones(len(seg), dtype=bool)
    blocked[inside] = grid.occupied[rows[inside], cols[inside]]
    out = np.ones(len(a), dtype=bool)
    out[seg[blocked]] = False
    return out


def polyline_free(grid: OccupancyGrid, points: Any) -> bool:
    """Whether every segment of an (N, 2) polyline is collision-free on ``grid``."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 1:
        return bool(grid.is_free(p)[0])
    return bool(segments_free(grid, p[:-1], p[1:]).all())
