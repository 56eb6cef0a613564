"""DetectMOs: fuse marker detections into MO tracks; fail when a belief region meets the path ahead.

XML::

    <DetectMOs name="detect_mos" path="{path}" blocking_mo="{blocking_mo}" horizon="2.0"
               unknown_horizon="1.0"/>
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.behaviours.base import MissionLeaf


class DetectMOs(MissionLeaf, register=False):
    """Observation uncertainty in the loop (paper section 4.1).

    Every marker message is turned into an MO position and covariance from the pose it was taken
    at, fused into that marker's track, and the camera's view is marked explored. The node keeps
    RUNNING while the path ahead is clear and FAILS, writing ``blocking_mo``, when the 95% belief
    region of a known MO, dilated by the MO and robot radii, meets the path within ``horizon``.
    It also FAILS (``blocking_mo`` -1) when the lidar sees something the map and the known MOs do
    not explain on the path within ``unknown_horizon`` (an MO whose marker the camera has not
    read yet): the bypass then plans around it. That horizon is shorter, so that the robot
    drives on towards such an obstacle while it is farther: coming closer, the camera usually
    reads its marker, and only an identified MO can be priced for removal (where no detour
    exists, an unidentified obstacle leaves no option at all).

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
    LOOK_STEP = (0.1, 0.1)  # [m], [rad]: re-mark the view after this much motion

    def __init__(self, name: str, context, horizon: float = 2.0, unknown_horizon: float = 1.0,
                 behaviour_class_name=None):
        super().__init__(name=name, context=context, behaviour_class_name=behaviour_class_name)
        self.horizon = float(horizon)
        self.unknown_horizon = float(unknown_horizon)
        self._looked: tuple[float, float, float] | None = None

    def initialise(self) -> None:
        """Start with the current path; no blockage yet."""
        self.path = np.asarray(self.get_input("path").waypoints, dtype=float).reshape(-1, 2)
        self._set_output("blocking_mo", -1)
        self._scan_seq = -1

    def _fuse(self) -> None:
        k = self.ctx.knowledge
        max_age = self.ctx.robot.sensing.max_pose_age
        for pose, markers in self.ctx.take_markers():
            if abs(markers.stamp - pose.stamp) > max_age:
                continue  # taken where no pose tells: placing it at an old pose would misplace the MO
            known = set(k.tracks)
            for mid in k.observe(pose, markers.detections, markers.stamp):
                if mid not in known:
                    t = k.tracks[mid]
                    self.emit("mo_seen", mo=mid, x=float(t.mean[0]), y=float(t.mean[1]),
                              stamp=markers.stamp)
        x, y, th = self.ctx.pose_tuple()
        if (self._looked is None or math.hypot(x - self._looked[0], y - self._looked[1]) > self.LOOK_STEP[0]
                or abs(math.remainder(th - self._looked[2], 2 * math.pi)) > self.LOOK_STEP[1]):
            k.look(self.ctx.pose)
            self._looked = (x, y, th)
        scan = self.ctx.sensing.scan if self.ctx.sensing is not None else None
        if scan is not None and abs(scan.stamp - self.ctx.pose.stamp) > max_age:
            scan = None  # the same: an obstacle layer drawn from the wrong pose holds phantoms
        if scan is not None and scan.seq != self._scan_seq:
            k.scan(self.ctx.pose, scan)
            self._scan_seq = scan.seq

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
        """Fuse what was seen; check the path ahead."""
        with self.ctx.deliberate():
            self._fuse()
            blocking = self.ctx.knowledge.blocking(self.ahead(),
                                                   margin_slack=self.ctx.knowledge.static.resolution)
            unknown = blocking is None and self.ctx.knowledge.unknown_on(self.ahead(self.unknown_horizon)[1:])
        n = len(self.ctx.knowledge.tracks)
        if unknown:
            self.ctx.link.stop()
            self.feedback_message = "the lidar sees an obstacle off the map on the path ahead"
            self.emit("blockage", mo=-1, stamp=self.ctx.clock, unknown=True)
            return Status.FAILURE
        if blocking is None:
            self.feedback_message = f"path clear ({n} MOs known)"
            return Status.RUNNING
        self._set_output("blocking_mo", blocking)
        self.ctx.link.stop()
        self.feedback_message = f"MO {blocking} blocks the path ahead"
        self.emit("blockage", mo=blocking, stamp=self.ctx.clock)
        return Status.FAILURE
