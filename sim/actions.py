"""The robot's manipulation actions: ``load {marker_id}`` and ``unload {x, y[, theta]}``.

Pure bookkeeping and the seeded outcome RNG live here (testable without PyBullet); the
physical attach / place is done by :class:`sim.engine.Simulator` through the hooks below.

Rules (all distances between footprint centres, in the map frame):

- ``load``: accepted when no goal is running, nothing is carried, and the MO with that marker
  is within ``base.load_reach`` of the robot centre and within ``base.load_bearing_tolerance``
  of its heading. The attempt takes ``base.load_duration`` seconds of robot time, during which
  the base is held still; it then succeeds with the MO's TRUE success rate: outcome
  ``u < success_rate`` with ``u`` the next draw of ``numpy.random.default_rng([seed, 13])``
  (one draw per completed attempt). On success the MO is attached to the robot by a fixed
  constraint and lifted by ``base.lift_travel`` onto the top of the base (centre at
  ``base.carry_offset`` = -0.08 m along x,
  i.e. behind the base centre), where it hides neither the camera nor the lidar plane.
- ``unload``: accepted when something is carried and the target centre is between
  ``base.radius + size/2`` and ``base.load_reach + size/2`` from the robot centre, keeps
  ``size/2`` from every static box and does not overlap another MO. It takes
  ``base.unload_duration``; the MO is then placed on the floor at (x, y) with yaw ``theta``
  (default: the robot's heading).
- ``cancel`` ends the running goal as ``canceled`` without any effect.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LOAD_STREAM = 13


class LoadOutcomes:
    """The seeded load-outcome stream: one uniform draw per completed load attempt."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng([int(seed), LOAD_STREAM])
        self.draws = 0

    def draw(self, success_rate: float) -> bool:
        self.draws += 1
        return bool(self.rng.random() < success_rate)


@dataclass
class Goal:
    goal_id: str
    action: str
    params: dict
    start: float
    end: float
    state: str = "running"
    reason: str = ""


@dataclass
class ActionServer:
    """At most one goal runs at a time (load and unload share the lift)."""

    counter: int = 0
    current: Goal | None = None
    history: list = field(default_factory=list)

    def busy(self) -> bool:
        return self.current is not None

    def start(self, action: str, params: dict, now: float, duration: float) -> Goal:
        self.counter += 1
        g = Goal(f"{action}-{self.counter}", action, params, now, now + duration)
        self.current = g
        return g

    def due(self, now: float) -> Goal | None:
        """The running goal if its duration has elapsed at ``now``."""
        g = self.current
        if g is not None and now >= g.end - 1e-9:
            return g
        return None

    def finish(self, state: str, reason: str) -> Goal:
        g = self.current
        assert g is not None
        g.state, g.reason = state, reason
        self.history.append(g)
        self.current = None
        return g

    def cancel(self, goal_id: str | None) -> tuple[bool, str | None, str]:
        g = self.current
        if g is None:
            return False, goal_id, "no goal running"
        if goal_id is not None and goal_id != g.goal_id:
            return False, goal_id, f"goal {goal_id} is not running (running: {g.goal_id})"
        self.finish("canceled", "canceled by request")
        return True, g.goal_id, ""
