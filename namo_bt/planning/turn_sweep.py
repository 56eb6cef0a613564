"""Which way to turn in place with an MO on the lift: the swept clearance seen by the lidar.

A differential-drive robot turning in place sweeps nothing new with its own round base, but
a carried MO rides off-centre (``base.carry_offset`` behind the base centre), so turning one
way can swing the MO towards a wall that turning the other way keeps it clear of. The map and
the pose estimate cannot tell a few centimetres apart (the localiser's error reaches 10 cm in
its tail), the lidar can: its returns are relative to the robot. So at the start of a loaded
turn the executive measures, on the latest scan, the clearance of both ways round and turns
the short way unless that one comes closer than ``needed`` and the long way keeps more.

Footprint (base_link, REP-103): the base disc of radius ``robot_radius`` [m] at the origin and
the carried MO, a square of half side ``mo_half`` [m] centred ``carry_offset`` [m] along x with
its sides along the base's axes (the lift puts it there, ``sim/actions.py``). Turning by
``phi`` [rad] turns the square about the origin: a scan point's distance from the turned
footprint is that of the point turned by ``-phi`` from the footprint as it stands. The lidar's
plane (0.2 m) lies below the lifted MO, so every return is something else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: angular step of the sampled sweep [rad]: a corner 0.38 m out moves 6.6 mm between samples
SWEEP_STEP = math.radians(1.0)


@dataclass(frozen=True)
class LoadedFootprint:
    """The loaded robot in base_link.

    Args:
        robot_radius: base disc [m]
        carry_offset: the carried MO's centre along x [m] (negative: behind the centre)
        mo_half: half the carried MO's side [m]
    """

    robot_radius: float
    carry_offset: float
    mo_half: float

    @property
    def reach(self) -> float:
        """The farthest the footprint reaches from the turning centre [m]."""
        return max(self.robot_radius, math.hypot(abs(self.carry_offset) + self.mo_half, self.mo_half))


def scan_points(ranges, angle_min: float, angle_increment: float, within: float) -> np.ndarray:
    """(N, 2) points [m] in base_link of the finite scan returns nearer than ``within`` [m]."""
    r = np.asarray(ranges, dtype=float)
    a = angle_min + angle_increment * np.arange(len(r))
    keep = np.isfinite(r) & (r < within)
    return np.column_stack([r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])])


def footprint_distance(points: np.ndarray, fp: LoadedFootprint, phi: np.ndarray | float = 0.0) -> np.ndarray:
    """Distance [m] of each point (N, 2) from the footprint turned by each ``phi`` (M,) [rad],
    (M, N); negative inside."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    ph = np.atleast_1d(np.asarray(phi, dtype=float))[:, None]
    base = np.hypot(p[:, 0], p[:, 1]) - fp.robot_radius
    c, s = np.cos(ph), np.sin(ph)
    # the points turned by -phi, in the square's frame
    qx = np.abs(c * p[None, :, 0] + s * p[None, :, 1] - fp.carry_offset) - fp.mo_half
    qy = np.abs(-s * p[None, :, 0] + c * p[None, :, 1]) - fp.mo_half
    square = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)
    return np.minimum(base[None, :], square)


def turn_clearance(points: np.ndarray, fp: LoadedFootprint, turn: float) -> float:
    """The least distance [m] between the points and the footprint while it turns by ``turn``
    [rad] (counter-clockwise positive) from where it stands; inf without points."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 0:
        return math.inf
    n = max(int(math.ceil(abs(turn) / SWEEP_STEP)), 1)
    return float(footprint_distance(p, fp, np.linspace(0.0, turn, n + 1)).min())


def choose_turn(alpha: float, points: np.ndarray, fp: LoadedFootprint, needed: float) -> tuple[float, float, float]:
    """The turn [rad] to make for a heading error ``alpha`` [rad] in (-pi, pi]: ``alpha``
    itself (the short way) unless its swept clearance is below ``needed`` [m] and the long way
    round (``alpha - 2 pi sign(alpha)``) keeps more. Returns (turn, short clearance, long
    clearance) [rad, m, m]."""
    long_turn = alpha - math.copysign(2.0 * math.pi, alpha)
    short = turn_clearance(points, fp, alpha)
    if short >= needed:
        return alpha, short, math.nan
    other = turn_clearance(points, fp, long_turn)
    return (long_turn if other > short else alpha), short, other


def best_turn_clearance(alpha: float, points: np.ndarray, fp: LoadedFootprint) -> float:
    """The larger swept clearance [m] of the two ways round a turn by ``alpha`` [rad]."""
    return max(turn_clearance(points, fp, alpha),
               turn_clearance(points, fp, alpha - math.copysign(2.0 * math.pi, alpha)))


def nudge_for_turn(alpha: float, points: np.ndarray, fp: LoadedFootprint, needed: float,
                   steps: np.ndarray, keep: float) -> tuple[float, float, float]:
    """How far [m] to drive straight ahead before a loaded turn by ``alpha`` [rad] so that one
    way round keeps ``needed`` [m]: the first of ``steps`` (increasing, > 0) that does, else the
    one that keeps most if that gains a centimetre, else 0. The straight move itself keeps
    ``keep`` [m]; the search ends at the first step it does not. Returns (distance, clearance
    now, clearance after) [m, m, m]."""
    now = best_turn_clearance(alpha, points, fp)
    if now >= needed or len(points) == 0:
        return 0.0, now, now
    best, best_d, done = now, 0.0, 0.0
    for d in steps:
        # the footprint slides from ``done`` to ``d``: its clearance on the way, a cell at a time
        way = np.linspace(done, d, max(int(math.ceil((d - done) / 0.02)), 1) + 1)
        if min(float(footprint_distance(points - [t, 0.0], fp).min()) for t in way) < keep:
            break
        done = d
        after = best_turn_clearance(alpha, points - [d, 0.0], fp)
        if after >= needed:
            return float(d), now, after
        if after > best:
            best, best_d = after, float(d)
    return (best_d, now, best) if best >= now + 0.01 else (0.0, now, now)
