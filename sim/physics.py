"""The PyBullet side of the robot process: one physics client, its rate and its settings.

Physics runs at ``PHYSICS_HZ`` (100 Hz, ``DT`` = 10 ms): the robot clock is ``tick * DT``, so
every stamp is an exact multiple of 10 ms. PyBullet's own gravity is zero: the weight of each
MO on the floor is applied as an external force every tick (:func:`sim.world_builder.apply_weights`),
so the robot's drive constraint, whose ``maxForce`` bounds every row (the vertical one too),
needs no force to hold the robot up.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
from collections.abc import Iterator
from typing import Any

PHYSICS_HZ = 100
DT = 1.0 / PHYSICS_HZ  # [s] one physics tick
SOLVER_ITERATIONS = 10  # contacts and the drive constraint converge well within this at 100 Hz
GRAVITY = 9.81  # [m/s^2]
# Bullet's collision groups. A ray test skips a body before its narrow phase only when the
# body's mask lacks the ray's group, Bullet's DefaultFilter (pybullet's ``collisionFilterMask``
# argument filters hits after the narrow phase, which saves nothing). Every lidar ray starts
# inside the robot's bounding box, and testing 360 rays a scan against its cylinder, which no
# ray can hit (they start outside it, pointing away), tripled a scan's cost. So the robot's
# mask leaves out the rays' group, and the MOs, which had that group too, get one of their own:
# every pair of bodies collides as before. Static bodies keep Bullet's StaticFilter (2).
RAY_GROUP = 1  # btBroadphaseProxy::DefaultFilter: the group of pybullet's rays
ROBOT_GROUP = 4
ROBOT_MASK = -1 & ~RAY_GROUP
MO_GROUP = 8

# functions of the pybullet module that take no physicsClientId
_UNBOUND = ("getQuaternionFromEuler", "getEulerFromQuaternion")


class BulletClient:
    """The pybullet module bound to one physics client.

    Like ``pybullet_utils.BulletClient``, but the bound functions are cached (BulletClient builds
    a ``functools.partial`` on every attribute access, which the 100 Hz loop pays for).

    Args:
        module: the ``pybullet`` module
        client: the physics client id from ``pybullet.connect``
    """

    def __init__(self, module: Any, client: int):
        self._module, self._client = module, client

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._module, name)
        if callable(attr) and name not in _UNBOUND:
            attr = functools.partial(attr, physicsClientId=self._client)
        setattr(self, name, attr)
        return attr

    def disconnect(self) -> None:
        """Close the physics client (idempotent)."""
        try:
            self._module.disconnect(physicsClientId=self._client)
        except self._module.error:  # not connected any more
            pass


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null for the duration (pybullet prints banners there;
    the robot process keeps its stdout for the ready line)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no usable fd 1 (e.g. a closed or captured stdout)
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def connect(gui: bool = False) -> BulletClient:
    """A new physics client: PyBullet's window with ``gui``, else headless (DIRECT)."""
    import pybullet

    with quiet_stdout():
        return BulletClient(pybullet, pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT))


def reset_world(pb: BulletClient) -> None:
    """Empty the client and set the fixed step, zero gravity and deterministic contact order."""
    pb.resetSimulation()
    pb.setGravity(0, 0, 0)
    pb.setTimeStep(DT)
    pb.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, deterministicOverlappingPairs=1)
    if hasattr(pb, "configureDebugVisualizer"):
        pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0)
