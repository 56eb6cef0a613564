"""Path following: pure pursuit with rotate-in-place, within speed and acceleration limits.

Pure pursuit (Coulter, *Implementation of the Pure Pursuit Path Tracking Algorithm*, CMU-RI-TR-92-01,
1992): steer along the arc through a look-ahead point on the path, curvature κ = 2 sin(α) / L_d,
where α is the bearing of the look-ahead point in the robot frame and L_d its distance [m].
When |α| is large the robot turns in place first (a differential drive can), so that sharp corners
of grid paths are taken without cutting them. The commanded speed is limited by

- the speed limits v_max [m/s], ω_max [rad/s] (and v ≤ ω_max / |κ| so the arc stays feasible),
- the stopping distance to the end of the path, v ≤ sqrt(2 a_max d) [m/s],
- the acceleration limits a_max [m/s²], α_max [rad/s²] relative to the previous command.

The follower is a pure object driven by poses: the executive's follow-path leaf feeds it the
latest pose estimate and sends what it returns on ``cmd/vel``; the data collection drives the
robot with the very same code, so the bypass-time model learns the behaviour it will price.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from namo_bt.geometry import wrap_angle


@dataclass(frozen=True)
class FollowerParams:
    """Gains and limits of the path follower.

    Args:
        max_linear_speed: v_max [m/s]
        max_angular_speed: ω_max [rad/s]
        max_linear_accel: a_max [m/s²]
        max_angular_accel: α_max [rad/s²]
        lookahead: look-ahead distance L_d [m]
        rotate_in_place: turn on the spot while |α| exceeds this [rad]
        sharp_turn: a waypoint whose heading change exceeds this is a stop point: the robot
            drives to it, stops and turns, instead of cutting the corner [rad]
        goal_tolerance: arrival radius around the last waypoint [m]
        heading_gain: ω = gain · α while turning in place [1/s]
    """

    max_linear_speed: float = 0.5
    max_angular_speed: float = 1.2
    max_linear_accel: float = 0.8
    max_angular_accel: float = 2.5
    lookahead: float = 0.4
    rotate_in_place: float = 0.45
    sharp_turn: float = 0.45
    goal_tolerance: float = 0.12
    heading_gain: float = 2.5

    @classmethod
    def from_robot(cls, base, **overrides) -> "FollowerParams":
        """Limits from a :class:`namo_bt.config.BaseConfig`, gains at their defaults."""
        values = dict(
            max_linear_speed=base.max_linear_speed,
            max_angular_speed=base.max_angular_speed,
            max_linear_accel=base.max_linear_accel,
            max_angular_accel=base.max_angular_accel,
        )
        values.update(overrides)
        return cls(**values)


@dataclass(frozen=True)
class FollowCommand:
    """One follower output.

    Args:
        v: linear velocity command [m/s]
        w: angular velocity command [rad/s]
        progress: path length already covered [m]
        remaining: path length left to the last waypoint [m]
        arrived: the robot is within the goal tolerance of the last waypoint
    """

    v: float
    w: float
    progress: float
    remaining: float
    arrived: bool


def turn_remaining(alpha: float, way: float) -> float:
    """The turn [rad] left to a heading error ``alpha`` [rad] in (-π, π] when the robot keeps
    turning ``way`` (+1 counter-clockwise, -1 clockwise; 0: whichever way is shorter)."""
    if way == 0.0 or alpha * way >= 0.0:
        return alpha
    return alpha + way * 2.0 * math.pi


def _rate_limit(target: float, previous: float, max_rate: float, dt: float) -> float:
    step = max_rate * dt
    return min(max(target, previous - step), previous + step)


class PurePursuit:
    """Pure-pursuit follower of one path.

    Args:
        path: waypoints (N, 2) in the map frame [m], N >= 1
        params: gains and limits
        choose_turn: asked at the start of each turn in place with the heading error α [rad],
            returns the turn to make [rad]; when that is the long way round, the robot keeps
            turning that way until the turn is done (a carried MO, see
            :mod:`namo_bt.planning.turn_sweep`). None: always the short way.
    """

    def __init__(self, path: np.ndarray, params: FollowerParams,
                 choose_turn: Callable[[float], float] | None = None):
        path = np.asarray(path, dtype=float).reshape(-1, 2)
        if len(path) == 0 or not np.all(np.isfinite(path)):
            raise ValueError("path: need at least one finite waypoint")
        if len(path) == 1:
            path = np.vstack([path, path])
        self.path = path
        self.params = params
        seg = np.diff(path, axis=0)
        self._seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self._cum = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self.length = float(self._cum[-1])
        self._stops = self._sharp_vertices()
        self._next_stop = 0
        self._progress = 0.0
        self._last = (0.0, 0.0)
        self.choose_turn = choose_turn
        self._turning = False  # in a turn in place
        self._way = 0.0  # the way round a long turn in place goes (+1 / -1), 0: the short way

    def _sharp_vertices(self) -> np.ndarray:
        """Arc lengths of interior waypoints where the heading turns by more than ``sharp_turn``."""
        keep = self._seg_len > 1e-9
        if keep.sum() < 2:
            return np.empty(0)
        seg = np.diff(self.path, axis=0)[keep]
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
        ends = self._cum[1:][keep][:-1]
        return ends[turn > self.params.sharp_turn]

    def reset_command(self, v: float = 0.0, w: float = 0.0) -> None:
        """Set the previous command the acceleration limits start from."""
        self._last = (float(v), float(w))

    def _project(self, xy: np.ndarray) -> float:
        """Arc length of the closest path point, searched forward of the current progress."""
        a, b = self.path[:-1], self.path[1:]
        d = b - a
        denom = np.maximum(self._seg_len**2, 1e-12)
        t = np.clip(np.einsum("ij,ij->i", xy - a, d) / denom, 0.0, 1.0)
        closest = a + t[:, None] * d
        dist = np.hypot(*(closest - xy).T)
        s = self._cum[:-1] + t * self._seg_len
        # Only look a little behind the progress so that a path crossing itself is not skipped.
        dist = np.where(s + 1e-9 >= self._progress - 0.25, dist, np.inf)
        i = int(np.argmin(dist))
        return float(s[i])

    def point_at(self, s: float) -> np.ndarray:
        """The path point at arc length ``s`` [m] (clamped to the ends)."""
        s = min(max(s, 0.0), self.length)
        i = int(np.searchsorted(self._cum, s, side="right") - 1)
        i = min(i, len(self._seg_len) - 1)
        seg = self._seg_len[i]
        t = 0.0 if seg <= 0 else (s - self._cum[i]) / seg
        return self.path[i] + t * (self.path[i + 1] - self.path[i])

    def command(self, pose, dt: float) -> FollowCommand:
        """The (v, ω) to send now, given the pose estimate (x [m], y [m], θ [rad]) and the period dt [s]."""
        p = self.params
        x, y, theta = (float(c) for c in pose)
        xy = np.array([x, y])
        self._progress = max(self._progress, self._project(xy))
        goal = self.path[-1]
        to_goal = float(np.hypot(*(goal - xy)))
        remaining = max(self.length - self._progress, 0.0)
        if to_goal <= p.goal_tolerance and self._progress >= self.length - p.lookahead:
            v = _rate_limit(0.0, self._last[0], p.max_linear_accel, dt)
            w = _rate_limit(0.0, self._last[1], p.max_angular_accel, dt)
            self._last = (v, w)
            return FollowCommand(v, w, self.length, 0.0, True)

        horizon = self.length
        while self._next_stop < len(self._stops):
            stop_s = self._stops[self._next_stop]
            near = np.hypot(*(self.point_at(stop_s) - xy)) <= p.goal_tolerance
            if near or self._progress > stop_s + p.goal_tolerance:
                self._next_stop += 1
                continue
            horizon = stop_s
            break
        s_target = min(self._progress + p.lookahead, horizon)
        target = goal if s_target >= self.length else self.point_at(s_target)
        dx, dy = target - xy
        dist = math.hypot(dx, dy)
        # Distance in which the robot must be able to stop: the next stop point or the goal.
        to_stop = dist if horizon < self.length else max(remaining, to_goal)
        alpha = wrap_angle(math.atan2(dy, dx) - theta) if dist > 1e-9 else 0.0

        if abs(alpha) > p.rotate_in_place:
            if not self._turning and self.choose_turn is not None:
                turn = self.choose_turn(alpha)
                self._way = math.copysign(1.0, turn) if turn * alpha < 0.0 else 0.0
            self._turning = True
            alpha = turn_remaining(alpha, self._way)
            v_target = 0.0
            w_target = math.copysign(min(p.max_angular_speed, p.heading_gain * abs(alpha)), alpha)
        else:
            self._turning, self._way = False, 0.0
            curvature = 2.0 * math.sin(alpha) / max(dist, 1e-6)
            v_target = p.max_linear_speed
            if abs(curvature) > 1e-9:
                v_target = min(v_target, p.max_angular_speed / abs(curvature))
            v_target = min(v_target, math.sqrt(2.0 * p.max_linear_accel * to_stop))
            w_target = curvature * v_target
        v = _rate_limit(v_target, self._last[0], p.max_linear_accel, dt)
        w = _rate_limit(w_target, self._last[1], p.max_angular_accel, dt)
        v = min(max(v, 0.0), p.max_linear_speed)
        w = min(max(w, -p.max_angular_speed), p.max_angular_speed)
        self._last = (v, w)
        return FollowCommand(v, w, self._progress, remaining, False)
