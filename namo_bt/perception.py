"""Perception outside the tree: the world model kept current from every tick's sensing.

As Nav2 keeps its costmaps out of its behaviour tree, the tick loop hands each tick's sensing
snapshot to :meth:`Perception.update` before the tree ticks, whatever node is running: a
removal's leaves see the world as it is, not as it was when the robot last drove.

Each tick (paper section 4.1, observation uncertainty):

- every marker message is turned into an MO position and covariance from the pose of the tick
  it arrived in, and fused into that marker's track (a first sighting is the event ``mo_seen``);
  a message taken where no pose tells (its stamp farther than ``max_pose_age`` [s] from the
  pose's) is skipped: placing it at an old pose would misplace the MO;
- the camera's view is marked explored, again after every 0.1 m or 0.1 rad of motion;
- a new scan draws the lidar's obstacle layer (skipped when it is older than ``max_pose_age``
  against the pose: a layer drawn from the wrong pose holds phantoms).
"""

from __future__ import annotations

import math
from typing import Callable

from namo_bt.knowledge import Knowledge
from namo_bt.transport.link import Sensing


class Perception:
    """Keeps a :class:`~namo_bt.knowledge.Knowledge` current from sensing snapshots.

    Args:
        knowledge: the executive's world model
        max_pose_age: the largest stamp gap between a measurement and the pose it is placed
            from [s] (``robot.yaml`` ``sensing.max_pose_age``)
        emit: records a mission event: ``emit(kind, **fields)``
    """

    LOOK_STEP = (0.1, 0.1)  # [m], [rad]: re-mark the view after this much motion

    def __init__(self, knowledge: Knowledge, max_pose_age: float, emit: Callable[..., None]):
        self.knowledge = knowledge
        self.max_pose_age = float(max_pose_age)
        self.emit = emit
        self._looked: tuple[float, float, float] | None = None
        self._scan_seq = -1

    def update(self, sensing: Sensing) -> None:
        """Fuse the snapshot's markers, mark the view, draw a new scan (nothing without a pose)."""
        pose = sensing.pose
        if pose is None:
            return
        k = self.knowledge
        for markers in sensing.markers:
            if abs(markers.stamp - pose.stamp) > self.max_pose_age:
                continue
            known = set(k.tracks)
            for mid in k.observe(pose, markers.detections, markers.stamp):
                if mid not in known:
                    t = k.tracks[mid]
                    self.emit("mo_seen", mo=mid, x=float(t.mean[0]), y=float(t.mean[1]), stamp=markers.stamp)
        if self._moved(pose.x, pose.y, pose.theta):
            k.look(pose)
            self._looked = (pose.x, pose.y, pose.theta)
        scan = sensing.scan
        if scan is not None and abs(scan.stamp - pose.stamp) <= self.max_pose_age and scan.seq != self._scan_seq:
            k.scan(pose, scan)
            self._scan_seq = scan.seq

    def _moved(self, x: float, y: float, theta: float) -> bool:
        """Whether the robot moved enough since the view was last marked (or never was)."""
        if self._looked is None:
            return True
        lx, ly, lth = self._looked
        return (math.hypot(x - lx, y - ly) > self.LOOK_STEP[0]
                or abs(math.remainder(theta - lth, 2 * math.pi)) > self.LOOK_STEP[1])
