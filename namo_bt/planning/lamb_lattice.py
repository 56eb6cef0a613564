"""The search space of LaMB: a lattice of (x, y, θ) and its camera-visibility model.

LaMB (Muguira-Iturralde, Curtis, Du, Kaelbling, Lozano-Pérez, *Visibility-Aware Navigation
Among Movable Obstacles*, ICRA 2023) searches a lattice of robot configurations under a
visibility constraint: the robot may only move through space it has seen, or will have seen
from earlier poses of the same path. This module is that lattice for this robot:

- **lattice**: points every ``xy_resolution`` [m] on the map (on fine cell centres), 16
  headings; a differential-drive base moves forward along its heading to the lattice point
  in that direction ((1, 0), (2, 1), (1, 1), (1, 2), ... in lattice steps: headings within 4.1°
  of k·π/8) or turns in place by one heading step. A move is free when both ends and the
  segment between are free on the collision grid (the planning grid, robot at a point).
- **visibility cells**: a coarser grid (``vision_resolution`` [m], the authors' voxels); sets
  of cells are Python ints used as bit sets (bit ``a * nb + b`` is cell (a, b)), so the union
  of what a path sees is one ``|``.
- **footprint** of a lattice point: the cells the robot's disc overlaps; **cone** of a
  configuration: the cells the camera (field of view, range) would see from it, occluded by
  the static map and the known MOs only (optimistic: what is unseen is assumed empty).
- **seen**: a cell is seen once the executive's explored map (its camera's view, occluded by
  the map) has entered it; cells with no free space in them need no seeing.

Units: metres [m], radians [rad].
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from namo_bt.planning.grid import OccupancyGrid

#: the 16 forward moves (dx, dy) in lattice steps, heading k is atan2(dy, dx) of move k
MOVES: tuple[tuple[int, int], ...] = (
    (1, 0), (2, 1), (1, 1), (1, 2), (0, 1), (-1, 2), (-1, 1), (-2, 1),
    (-1, 0), (-2, -1), (-1, -1), (-1, -2), (0, -1), (1, -2), (1, -1), (2, -1))
N_HEADINGS = len(MOVES)
HEADINGS = np.array([math.atan2(dy, dx) for dx, dy in MOVES])


def to_bits(flat: np.ndarray, n: int) -> int:
    """The bit set (int) of the flat cell indices ``flat`` among ``n`` cells."""
    if len(flat) == 0:
        return 0
    mask = np.zeros(n, dtype=bool)
    mask[flat] = True
    return int.from_bytes(np.packbits(mask, bitorder="little").tobytes(), "little")


def from_bits(bits: int, n: int) -> np.ndarray:
    """bool (n,) of a bit set."""
    raw = np.frombuffer(bits.to_bytes((n + 7) // 8, "little"), dtype=np.uint8)
    return np.unpackbits(raw, bitorder="little")[:n].astype(bool)


def _compress(da: np.ndarray, db: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray samples (n_rays, n_s) of cell offsets with each ray's repeats of one cell dropped
    (padded with its last cell) and identical rays merged: the same cells, fewer lookups."""
    rays = []
    for ra, rb in zip(da, db, strict=True):
        keep = np.concatenate([[True], (np.diff(ra) != 0) | (np.diff(rb) != 0)])
        rays.append((ra[keep], rb[keep]))
    n = max(len(ra) for ra, _ in rays)
    a = np.array([np.pad(ra, (0, n - len(ra)), mode="edge") for ra, _ in rays])
    b = np.array([np.pad(rb, (0, n - len(rb)), mode="edge") for _, rb in rays])
    both = np.unique(np.concatenate([a, b], axis=1), axis=0)
    return both[:, :n], both[:, n:]


def heading_index(theta: float) -> int:
    """The lattice heading nearest to ``theta`` [rad]."""
    d = np.abs(np.angle(np.exp(1j * (HEADINGS - theta))))
    return int(np.argmin(d))


def block_reduce(mask: np.ndarray, step: int, how: str) -> np.ndarray:
    """``mask`` (rows, cols) reduced by ``step`` x ``step`` blocks (padded with False):
    ``any``, ``all`` or ``half`` (at least half of the block True)."""
    rows, cols = mask.shape
    na, nb = -(-rows // step), -(-cols // step)
    pad = np.zeros((na * step, nb * step), dtype=bool)
    pad[:rows, :cols] = mask
    blocks = pad.reshape(na, step, nb, step)
    if how == "any":
        return np.asarray(blocks.any(axis=(1, 3)))
    if how == "all":
        return np.asarray(blocks.all(axis=(1, 3)))
    return np.asarray(blocks.sum(axis=(1, 3)) * 2 >= step * step)


class Lattice:
    """The (x, y, θ) lattice of one collision grid, with the camera model.

    Args:
        collision: the grid the robot's centre must stay free on (fine cells)
        static: the static map (fine cells, the same geometry): what occludes the camera
        mo_centres: (M, 2) centres of the known MOs on the floor [m] (they occlude too)
        mo_radius: radius of an MO's occluding disc [m]
        robot_radius: footprint radius [m]
        fov: camera's horizontal field of view [rad]
        view_range: camera's range [m]
        xy_resolution: lattice step [m] (a multiple of the grid's cell)
        vision_resolution: visibility cell [m] (a multiple of the grid's cell)
        turn_cost: cost of turning in place [m/rad]
    """

    def __init__(self, collision: OccupancyGrid, static: OccupancyGrid, mo_centres: Iterable,
                 mo_radius: float, robot_radius: float, fov: float, view_range: float,
                 xy_resolution: float = 0.1, vision_resolution: float = 0.2, turn_cost: float = 0.01):
        f = collision.resolution
        self.grid, self.static = collision, static
        self.L = max(int(round(xy_resolution / f)), 1)
        self.V = max(int(round(vision_resolution / f)), 1)
        self.res, self.vres = self.L * f, self.V * f
        rows, cols = collision.shape
        self.ni, self.nj = -(-rows // self.L), -(-cols // self.L)
        self.robot_radius, self.fov, self.range = float(robot_radius), float(fov), float(view_range)
        self.turn_step = float(turn_cost) * 2 * math.pi / N_HEADINGS
        # ---- collision: free lattice points and free forward moves (vectorised over the lattice)
        ii, jj = np.mgrid[0:self.ni, 0:self.nj]
        fr, fc = np.minimum(ii * self.L, rows - 1), np.minimum(jj * self.L, cols - 1)
        self.free = ~collision.occupied[fr, fc]
        self.move_ok = np.zeros((N_HEADINGS, self.ni, self.nj), dtype=bool)
        self.step_len = np.array([math.hypot(dx, dy) * self.res for dx, dy in MOVES])
        for k, (dx, dy) in enumerate(MOVES):
            i2, j2 = ii + dy, jj + dx
            ok = self.free & (i2 >= 0) & (i2 < self.ni) & (j2 >= 0) & (j2 < self.nj)
            i2c, j2c = np.clip(i2, 0, self.ni - 1), np.clip(j2, 0, self.nj - 1)
            ok &= self.free[i2c, j2c]
            n = int(math.ceil(math.hypot(dx, dy) * self.L * 2)) + 1
            for t in np.linspace(0.0, 1.0, n)[1:-1]:
                r = np.clip(np.floor((ii + t * dy) * self.L + 0.5).astype(int), 0, rows - 1)
                c = np.clip(np.floor((jj + t * dx) * self.L + 0.5).astype(int), 0, cols - 1)
                ok &= ~collision.occupied[r, c]
            self.move_ok[k] = ok
        # ---- visibility cells
        self.na, self.nb = -(-rows // self.V), -(-cols // self.V)
        self.n_cells = self.na * self.nb
        occluder = block_reduce(static.occupied, self.V, "half")
        self.has_free = block_reduce(~static.occupied, self.V, "any")
        centres = np.asarray(list(mo_centres), dtype=float).reshape(-1, 2)
        if len(centres):
            aa, bb = np.mgrid[0:self.na, 0:self.nb]
            cx = static.origin[0] + (bb + 0.5) * self.vres
            cy = static.origin[1] + (aa + 0.5) * self.vres
            for x, y in centres:
                occluder |= np.hypot(cx - x, cy - y) <= mo_radius
        self.occluder = occluder
        #: cells that need no seeing (no free space in them)
        self.no_need = to_bits(np.flatnonzero(~self.has_free.ravel()), self.n_cells)
        n_rays = int(math.ceil(self.fov * self.range / (0.5 * self.vres))) + 1
        s = np.arange(0.0, self.range + 1e-9, 0.5 * self.vres)
        self._rays = []
        for th in HEADINGS:
            ang = th + np.linspace(-0.5 * self.fov, 0.5 * self.fov, n_rays)
            self._rays.append((np.cos(ang)[:, None] * s[None, :], np.sin(ang)[:, None] * s[None, :]))
        # a lattice point sits at one of (V / L)^2 phases in its visibility cell: per phase and
        # heading the ray samples' cell offsets are fixed integers
        self._offsets: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._cones: dict[int, int] = {}
        self._feet: dict[int, int] = {}
        #: states whose cone is known already (the robot looked from there): they add nothing
        self.looked: set[int] = set()

    # ------------------------------------------------------------------ states
    @property
    def size(self) -> int:
        """Number of configurations of the lattice (points x headings)."""
        return self.ni * self.nj * N_HEADINGS

    def state(self, i: int, j: int, k: int) -> int:
        return (i * self.nj + j) * N_HEADINGS + k

    def ijk(self, s: int) -> tuple[int, int, int]:
        p, k = divmod(s, N_HEADINGS)
        i, j = divmod(p, self.nj)
        return i, j, k

    def xy(self, i: int, j: int) -> tuple[float, float]:
        """World position [m] of lattice point (i, j)."""
        f, o = self.grid.resolution, self.grid.origin
        return (o[0] + (j * self.L + 0.5) * f, o[1] + (i * self.L + 0.5) * f)

    def pose(self, s: int) -> tuple[float, float, float]:
        i, j, k = self.ijk(s)
        x, y = self.xy(i, j)
        return (x, y, float(HEADINGS[k]))

    def nearest_free(self, x: float, y: float, theta: float, radius: float = 0.3) -> int | None:
        """The free lattice state nearest to (x, y) within ``radius`` [m], heading nearest θ."""
        f, o = self.grid.resolution, self.grid.origin
        ci, cj = (y - o[1]) / f / self.L, (x - o[0]) / f / self.L
        k = int(math.ceil(radius / self.res)) + 1
        i0, j0 = int(round(ci)), int(round(cj))
        best, best_d = None, math.inf
        for i in range(max(i0 - k, 0), min(i0 + k + 1, self.ni)):
            for j in range(max(j0 - k, 0), min(j0 + k + 1, self.nj)):
                if not self.free[i, j]:
                    continue
                px, py = self.xy(i, j)
                d = math.hypot(px - x, py - y)
                if d < best_d and d <= radius:
                    best, best_d = (i, j), d
        if best is None:
            return None
        return self.state(best[0], best[1], heading_index(theta))

    def successors(self, s: int) -> list[tuple[int, float, bool]]:
        """(next state, cost [m], moves) of the three moves from ``s``: forward, turns."""
        i, j, k = self.ijk(s)
        out = [(self.state(i, j, (k + 1) % N_HEADINGS), self.turn_step, False),
               (self.state(i, j, (k - 1) % N_HEADINGS), self.turn_step, False)]
        if self.move_ok[k, i, j]:
            dx, dy = MOVES[k]
            out.append((self.state(i + dy, j + dx, k), float(self.step_len[k]), True))
        return out

    # ------------------------------------------------------------------ visibility
    def cell_bits_of_points(self, xy: np.ndarray) -> int:
        """The visibility cells holding world points (N, 2) [m]."""
        a, b = self._cells(np.asarray(xy, dtype=float).reshape(-1, 2))
        ok = (a >= 0) & (a < self.na) & (b >= 0) & (b < self.nb)
        return to_bits(a[ok] * self.nb + b[ok], self.n_cells)

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = self.static.origin
        return (np.floor((xy[:, 1] - o[1]) / self.vres).astype(np.int64),
                np.floor((xy[:, 0] - o[0]) / self.vres).astype(np.int64))

    def disc(self, x: float, y: float, radius: float) -> int:
        """Cells a disc of ``radius`` [m] at (x, y) overlaps."""
        o = self.static.origin
        a0, a1 = int((y - radius - o[1]) // self.vres), int((y + radius - o[1]) // self.vres)
        b0, b1 = int((x - radius - o[0]) // self.vres), int((x + radius - o[0]) // self.vres)
        a0, a1, b0, b1 = max(a0, 0), min(a1, self.na - 1), max(b0, 0), min(b1, self.nb - 1)
        if a0 > a1 or b0 > b1:  # wholly off the map (np.mgrid refuses the negative extent)
            return 0
        aa, bb = np.mgrid[a0:a1 + 1, b0:b1 + 1]
        lox, loy = o[0] + bb * self.vres, o[1] + aa * self.vres
        nx = np.clip(x, lox, lox + self.vres)
        ny = np.clip(y, loy, loy + self.vres)
        inside = np.hypot(nx - x, ny - y) < radius
        return to_bits((aa[inside] * self.nb + bb[inside]).ravel(), self.n_cells)

    def footprint(self, s: int) -> int:
        """Cells the robot's disc overlaps at the lattice point of ``s``."""
        p = s // N_HEADINGS
        bits = self._feet.get(p)
        if bits is None:
            i, j = divmod(p, self.nj)
            bits = self.disc(*self.xy(i, j), self.robot_radius)
            self._feet[p] = bits
        return bits

    def cone(self, s: int) -> int:
        """Cells the camera would see from ``s``: field of view and range, occluded by the
        static map and the known MOs (the first occluding cell on a ray is seen)."""
        if s in self.looked:
            return 0
        bits = self._cones.get(s)
        if bits is None:
            bits = self.cone_at(*self.pose(s), heading=self.ijk(s)[2])
            if len(self._cones) > 400_000:
                self._cones.clear()
            self._cones[s] = bits
        return bits

    def cone_at(self, x: float, y: float, theta: float, heading: int | None = None) -> int:
        """:meth:`cone` from any pose (the ray fan of the nearest lattice heading)."""
        k = heading_index(theta) if heading is None else heading
        o = self.static.origin
        ua, ub = (y - o[1]) / self.vres, (x - o[0]) / self.vres
        a0, b0 = int(math.floor(ua)), int(math.floor(ub))
        key = (k, int(round((ua - a0) * 8)), int(round((ub - b0) * 8)))
        off = self._offsets.get(key)
        if off is None:
            dx, dy = self._rays[k]
            fa, fb = key[1] / 8 + 1e-9, key[2] / 8 + 1e-9
            off = _compress(np.floor(fa + dy / self.vres).astype(np.int64),
                            np.floor(fb + dx / self.vres).astype(np.int64))
            self._offsets[key] = off
        a, b = a0 + off[0], b0 + off[1]
        inside = (a >= 0) & (a < self.na) & (b >= 0) & (b < self.nb)
        ac, bc = np.where(inside, a, 0), np.where(inside, b, 0)
        block = self.occluder[ac, bc] | ~inside
        before = np.zeros_like(block)
        before[:, 1:] = np.logical_or.accumulate(block, axis=1)[:, :-1]
        seen = ~before & inside
        return to_bits(ac[seen] * self.nb + bc[seen], self.n_cells)

    def seen_from(self, explored: np.ndarray) -> int:
        """The cells seen, from the explored map (bool, the static grid's shape): a cell is seen
        once the camera's view has entered its free space; cells without free space need none."""
        entered = block_reduce(explored & ~self.static.occupied, self.V, "any")
        return to_bits(np.flatnonzero(entered.ravel()), self.n_cells) | self.no_need
