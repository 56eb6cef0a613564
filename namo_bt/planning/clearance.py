"""Keep a smoothed path off the edge of the free space where there is room (a clearance band).

Line-of-sight shortcutting gives the shortest path on the inflated grid, so it runs tangent to
every inflated corner: the robot passes shelf corners at exactly its radius plus the inflation
margin. A drifting localisation (several centimetres) and the follower's tracking error are
then enough for a contact. Real planners weigh the distance to obstacles (Nav2's inflation-layer
cost, the elastic band of Quinlan and Khatib, *Elastic Bands: Connecting Path Planning and
Control*, ICRA 1993); this is the smallest form of the band's repulsion:

1. sample the path every ``step`` [m] (a cell by default; the first and last ``end_keep`` [m] stay where they are:
   the start is the robot, the end a stand the robot must reach);
2. for each sample closer than ``band`` [m] to an occupied cell of the (inflated) grid, move it
   along the gradient of the grid's distance transform by half the missing clearance, the push
   fading out over ``TAPER`` of arc length on either side (so the path bends off gently, not in
   a kink); resample and repeat a few times, so that samples settle on the ridge where a passage is narrower
   than twice the band;
3. keep the result only if it is still free on the grid, else the shortcut path; drop the
   samples of straight stretches (Douglas-Peucker, 1 cm).

The distance transform is the exact Euclidean one of the free cells (SciPy), computed once per
grid; a grid grown from another by a few obstacles (an MO's belief region drawn on the map) has
its parent's field updated around them, to the same numbers. Units: metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from namo_bt.planning.collision import polyline_free
from namo_bt.planning.grid import OccupancyGrid, occupied_box

#: [m] extra clearance kept beyond the inflated footprint where the free space allows it
DEFAULT_BAND = 0.06
ITERATIONS = 8
RELAXATION = 0.5
TAPER = 0.4  # [m] of arc length over which a push fades out
SIMPLIFY_TOLERANCE = 0.01  # [m]


SMOOTHING = 1.0  # [cells] the Gaussian the gradient is taken on
_REACH = int(4.0 * SMOOTHING + 0.5)  # [cells] its kernel's radius (SciPy's truncate = 4)


@dataclass(frozen=True)
class _Field:
    """The distance transform [m] of a grid's free cells and the gradient (d/dx, d/dy) of its
    smoothed copy, with its largest distance [m]."""

    dist: np.ndarray
    d_x: np.ndarray
    d_y: np.ndarray

    @cached_property
    def farthest(self) -> float:
        """The largest distance [m], computed once (every region grown on this field asks)."""
        return float(self.dist.max())


def clearance_field(grid: OccupancyGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance [m] of every cell centre to the nearest occupied cell, and its gradient
    (d/dx, d/dy, unitless), cached on the grid (grids are immutable)."""
    f = _field(grid)
    return f.dist, f.d_x, f.d_y


def _field(grid: OccupancyGrid) -> _Field:
    cached = getattr(grid, "_clearance_field", None)
    if cached is None:
        grown = getattr(grid, "grown_from", None)
        cached = _full_field(grid) if grown is None else _grown_field(grid, *grown)
        object.__setattr__(grid, "_clearance_field", cached)
    return cached


def _full_field(grid: OccupancyGrid) -> _Field:
    dist = ndimage.distance_transform_edt(~grid.occupied) * grid.resolution
    # the gradient of a cell-quantised field is noisy: taken on a field smoothed over a cell
    d_rows, d_cols = np.gradient(ndimage.gaussian_filter(dist, SMOOTHING), grid.resolution)
    return _Field(dist, d_cols, d_rows)  # rows grow with y, columns with x


def _grow(box: tuple[slice, slice], by: int, shape: tuple[int, int]) -> tuple[slice, slice]:
    rs, cs = box
    return (slice(max(rs.start - by, 0), min(rs.stop + by, shape[0])),
            slice(max(cs.start - by, 0), min(cs.stop + by, shape[1])))


def _inner(inner: tuple[slice, slice], outer: tuple[slice, slice]) -> tuple[slice, slice]:
    """``inner`` as a window of the array cut out by ``outer``."""
    return (slice(inner[0].start - outer[0].start, inner[0].stop - outer[0].start),
            slice(inner[1].start - outer[1].start, inner[1].stop - outer[1].start))


def _outer(inner: tuple[slice, slice], outer: tuple[slice, slice]) -> tuple[slice, slice]:
    """A window ``inner`` of the array cut out by ``outer`` as a window of the whole array."""
    return (slice(outer[0].start + inner[0].start, outer[0].start + inner[0].stop),
            slice(outer[1].start + inner[1].start, outer[1].start + inner[1].stop))


def _reached(parent: _Field, box: tuple[slice, slice], res: float) -> tuple[slice, slice]:
    """The window of cells that new obstacles inside ``box`` can come nearer to than the
    parent's nearest obstacle: a cell farther from the box than its parent distance keeps it."""
    shape = parent.dist.shape
    near = _grow(box, int(math.ceil(parent.farthest / res)) + 1, shape)
    rows = np.arange(near[0].start, near[0].stop)[:, None]
    cols = np.arange(near[1].start, near[1].stop)[None, :]
    d_r = np.maximum(np.maximum(box[0].start - rows, rows - (box[0].stop - 1)), 0)
    d_c = np.maximum(np.maximum(box[1].start - cols, cols - (box[1].stop - 1)), 0)
    reach = parent.dist[near] > np.hypot(d_r, d_c) * res - 1e-9  # (never smaller by rounding)
    found = occupied_box(reach)
    if found is None:
        return box
    window = _outer(found, near)
    return (slice(min(window[0].start, box[0].start), max(window[0].stop, box[0].stop)),
            slice(min(window[1].start, box[1].start), max(window[1].stop, box[1].stop)))


def _grown_field(grid: OccupancyGrid, parent_grid: OccupancyGrid, boxes) -> _Field:
    """The field of ``parent_grid`` with obstacles added inside ``boxes``, updated where they
    reach: the same arrays as :func:`_full_field` (the distance to a union of obstacles is the
    smaller of the distances to each part; the smoothing and the gradient are local), for a
    fraction of the map."""
    added = grid.occupied & ~parent_grid.occupied
    if (parent_grid.occupied & ~grid.occupied).any():
        return _full_field(grid)  # not a grown grid after all
    shape, res = grid.shape, grid.resolution
    covered = np.zeros(shape, dtype=bool)
    tight = []
    for box in boxes:
        covered[box] = True
        found = occupied_box(added[box])
        if found is not None:
            tight.append(_outer(found, box))
    if (added & ~covered).any():
        return _full_field(grid)  # obstacles outside the boxes
    parent = _field(parent_grid)
    if not tight:
        return parent
    windows = [_reached(parent, b, res) for b in tight]
    if sum((w[0].stop - w[0].start) * (w[1].stop - w[1].start) for w in windows) > grid.occupied.size // 2:
        return _full_field(grid)
    dist = parent.dist.copy()
    for w in windows:
        # every new obstacle of this box is inside the window: its distances there are exact
        np.minimum(dist[w], ndimage.distance_transform_edt(~grid.occupied[w]) * res, out=dist[w])
    d_x, d_y = parent.d_x.copy(), parent.d_y.copy()
    for w in windows:
        # the distances changed in the window: the smoothing kernel carries that _REACH cells
        # further and the gradient one more; each is computed on a cut-out wide enough that its
        # edges do not reach what is written (or that ends at the map's edge, as the map does)
        keep, cut = _grow(w, _REACH + 1, shape), _grow(w, 2 * _REACH + 2, shape)
        d_rows, d_cols = np.gradient(ndimage.gaussian_filter(dist[cut], SMOOTHING), res)
        d_x[keep], d_y[keep] = d_cols[_inner(keep, cut)], d_rows[_inner(keep, cut)]
    return _Field(dist, d_x, d_y)


def clearance_at(grid: OccupancyGrid, xy: np.ndarray) -> np.ndarray:
    """Distance [m] from points (N, 2) to the nearest occupied cell's edge (0 outside the map)."""
    dist, _, _ = clearance_field(grid)
    rows, cols = grid.world_to_cell(xy)
    inside = grid.in_bounds(rows, cols)
    out = np.zeros(len(rows))
    out[inside] = np.maximum(dist[rows[inside], cols[inside]] - 0.5 * grid.resolution, 0.0)
    return out


def _sample(vertices: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) every ``step`` [m] along the polyline and its end, and their arc lengths [m]."""
    seg = np.hypot(*np.diff(vertices, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(0.0, float(cum[-1]), step)
    # the stations rise and stay below the end, which then follows them (no sort needed); a
    # last station rounded onto or past the end is left to np.unique
    s = np.append(s, cum[-1]) if len(s) and s[-1] < cum[-1] else np.unique(np.append(s, cum[-1]))
    return np.column_stack([np.interp(s, cum, vertices[:, 0]), np.interp(s, cum, vertices[:, 1])]), s


def tapered(need: np.ndarray, s: np.ndarray, taper: float) -> np.ndarray:
    """The push each sample gets [m]: the largest of its neighbours' needs, each falling off
    linearly to 0 over ``taper`` [m] of arc length, so a pushed stretch joins the rest of the
    path at a slope of band / taper instead of a kink."""
    # only the samples that need a push weigh, and only on neighbours within ``taper``: pairs of
    # those, not the (N, N) matrix of all pairs
    out = need.copy()
    pushed = np.flatnonzero(need > 0.0)
    if len(pushed) == 0:
        return out
    lo = np.searchsorted(s, s[pushed] - taper, side="left")
    hi = np.searchsorted(s, s[pushed] + taper, side="right")
    counts = hi - lo
    j = np.repeat(pushed, counts)
    i = np.repeat(lo, counts) + np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    weight = np.clip(1.0 - np.abs(s[i] - s[j]) / taper, 0.0, None)
    np.maximum.at(out, i, weight * need[j])
    return out


def simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Douglas-Peucker: the points (N, 2) [m] of a polyline that keep every dropped point within
    ``tolerance`` [m] of the simplified one (its ends always kept).

    The same points as ``skimage.measure.approximate_polygon`` (a test compares them), with
    every segment of one level of the recursion split at once: a point is kept or dropped by
    its own segment alone, so the order the segments are taken in does not matter, and a path
    of hundreds of samples costs a few levels instead of a loop step per kept point. Each
    distance is the same expression as skimage's (perpendicular inside the segment's span,
    else to the nearer end)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(p)
    if tolerance <= 0 or n <= 2:
        return p
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    starts, ends = np.array([0]), np.array([n - 1])
    while len(starts):
        inner = ends - starts - 1
        live = inner > 0
        starts, ends, inner = starts[live], ends[live], inner[live]
        if not len(starts):
            break
        # every interior point with its segment's ends (segment k owns points starts[k]+1 ..)
        seg = np.repeat(np.arange(len(starts)), inner)
        idx = np.repeat(starts + 1, inner) + np.arange(int(inner.sum())) - np.repeat(np.cumsum(inner) - inner, inner)
        r0, c0 = p[starts, 0], p[starts, 1]
        r1, c1 = p[ends, 0], p[ends, 1]
        dr, dc = r1 - r0, c1 - c0
        angle = -np.arctan2(dr, dc)
        cos, sin = np.cos(angle), np.sin(angle)
        line = c0 * sin + r0 * cos
        pr, pc = p[idx, 0], p[idx, 1]
        dr0, dc0 = pr - r0[seg], pc - c0[seg]
        dr1, dc1 = pr - r1[seg], pc - c1[seg]
        perp = ((dr0 * dr[seg] + dc0 * dc[seg]) > 0) & ((-dr1 * dr[seg] - dc1 * dc[seg]) > 0)
        d = np.where(perp, np.abs(pr * cos[seg] + pc * sin[seg] - line[seg]),
                     np.minimum(np.sqrt(dc0 ** 2 + dr0 ** 2), np.sqrt(dc1 ** 2 + dr1 ** 2)))
        first = np.cumsum(inner) - inner  # each segment's first entry in d
        worst = np.maximum.reduceat(d, first)
        split = worst > tolerance
        if not split.any():
            break
        # the first point of largest distance, as np.argmax takes it
        at = np.flatnonzero(d == worst[seg])
        at = at[np.unique(seg[at], return_index=True)[1]]
        new = idx[at][split]
        keep[new] = True
        starts, ends = (np.concatenate([starts[split], new]), np.concatenate([new, ends[split]]))
    return p[keep]


def keep_clear(grid: OccupancyGrid, vertices: np.ndarray, band: float = DEFAULT_BAND,
               step: float | None = None, end_keep: float = 0.15) -> np.ndarray:
    """The path (N, 2) [m] moved up to ``band`` [m] away from the free space's edge where it
    runs closer than that (see the module docstring); ``vertices`` itself when nothing is
    moved or the moved path would leave the free space."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if band <= 0.0 or len(v) < 2:
        return v
    # one sample a cell, resampled after every pass: samples pushed off a convex corner fan
    # out, and the chord between two of them would cut the corner again
    step = grid.resolution if step is None else step
    dist, gx, gy = clearance_field(grid)
    out, changed = v, False
    for _ in range(ITERATIONS):
        pts, s = _sample(out, step)
        rows, cols = grid.world_to_cell(pts)
        ok = (s > end_keep) & (s < s[-1] - end_keep) & grid.in_bounds(rows, cols)
        r, c = np.where(ok, rows, 0), np.where(ok, cols, 0)
        # the distance transform is centre to centre: the free space's edge is half a cell nearer
        need = np.where(ok, np.clip(band - (dist[r, c] - 0.5 * grid.resolution), 0.0, None), 0.0)
        if not (need > 1e-6).any():
            break
        g = np.column_stack([gx[r, c], gy[r, c]])
        norm = np.hypot(g[:, 0], g[:, 1])
        go = ok & (norm > 1e-6)
        # half the missing clearance a pass: samples settle on the ridge of a passage narrower
        # than twice the band instead of jumping across it
        push = RELAXATION * tapered(need, s, TAPER)
        pts[go] += g[go] / norm[go, None] * push[go, None]
        out, changed = pts, True
    if not changed or not polyline_free(grid, out):
        return v
    # Douglas-Peucker: the samples of straight stretches go, the bends stay
    simple = simplify(out, SIMPLIFY_TOLERANCE)
    return simple if polyline_free(grid, simple) else out
