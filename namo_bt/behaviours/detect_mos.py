"""DetectMOs: fail when a known MO's belief region, or an obstacle only the lidar sees, meets the path ahead.

XML::

    <DetectMOs name="detect_mos" path="{path}" blocking_mo="{blocking_mo}" horizon="2.0"
               unknown_horizon="1.0"/>
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import MissionLeaf


class DetectMOs(MissionLeaf, register=False):
    """Watch the path ahead in the world model; FAIL when something blocks it.

    Perception runs outside the tree (:mod:`namo_bt.perception`: the markers fused into MO
    tracks, the explored view, the lidar's obstacle layer, every tick); this node only reads the
    world model it keeps. It keeps RUNNING while the path ahead is clear (beside ``FollowPath``
    in a ``Parallel``) and FAILS, writing ``blocking_mo``, when the 95% belief region of a known
    MO, dilated by the MO and robot radii, meets the path within ``horizon``. It also FAILS
    (``blocking_mo`` -1) when the lidar sees something the map and the known MOs do not explain
    on the path within ``unknown_horizon`` (an MO whose marker the camera has not read yet): the
    bypass then plans around it. That horizon is shorter, so that the robot drives on towards
    such an obstacle while it is farther: coming closer, the camera usually reads its marker,
    and only an identified MO can be priced for removal (where no detour exists, an
    unidentified obstacle leaves no option at all). The robot is stopped on either failure.

    Args:
        name: node name
        context: the mission context
        horizon: how far ahead along the path to look for known MOs [m]
        unknown_horizon: how far ahead along the path an obstacle only the lidar sees blocks [m]
    """

    INPUT_PORTS = {"path": PortInformation(object, required=True,
                                           description="planning.paths.Path being followed")}
    OUTPUT_PORTS = {"blocking_mo": PortInformation(int, required=False, default_value=-1,
                                                   description="marker id of the blocking MO")}

    def __init__(self, name: str, context, horizon: float = 2.0, unknown_horizon: float = 1.0,
                 behaviour_class_name=None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        self.horizon = float(horizon)
        self.unknown_horizon = float(unknown_horizon)

    def initialise(self) -> None:
        """Start with the current path; no blockage yet."""
        self.path = np.asarray(self.get_input("path").waypoints, dtype=float).reshape(-1, 2)
        self._set_output("blocking_mo", -1)

    def ahead(self, horizon: float | None = None) -> np.ndarray:
        """The robot's position and the path's waypoints up to ``horizon`` (default: the
        node's) along it."""
        horizon = self.horizon if horizon is None else horizon
        x, y, _ = self.ctx.pose_tuple()
        d = np.hypot(self.path[:, 0] - x, self.path[:, 1] - y)
        i = int(np.argmin(d))
        seg = np.hypot(*np.diff(self.path[i:], axis=0).T) if len(self.path) - i > 1 else np.zeros(0)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        pts = self.path[i:][s <= horizon]
        return np.vstack([[x, y], pts])

    def update(self) -> Status:
        """Check the path ahead against the known MOs, then against the lidar's obstacles."""
        k = self.ctx.knowledge
        with self.ctx.deliberate():
            blocking = k.blocking(self.ahead(), margin_slack=k.static.resolution)
            unknown = blocking is None and k.unknown_on(self.ahead(self.unknown_horizon)[1:])
        n = len(k.tracks)
        if unknown:
            self.ctx.link.stop()
            self.emit("blockage", mo=-1, stamp=self.ctx.clock, unknown=True)
            return self.fail(Failure.BLOCKED, "the lidar sees an obstacle off the map on the path ahead")
        if blocking is None:
            self.feedback_message = f"path clear ({n} MOs known)"
            return Status.RUNNING
        self._set_output("blocking_mo", blocking)
        self.ctx.link.stop()
        self.emit("blockage", mo=blocking, stamp=self.ctx.clock)
        return self.fail(Failure.BLOCKED, f"MO {blocking} blocks the path ahead")
