"""CarryToStock: carry the lifted MO to the removal plan's stock region (backing out first).

XML::

    <CarryToStock name="carry" plan="{removal_plan}" stock="{stock}"/>
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from namo_bt.failures import Failure
from namo_bt.behaviours.base import DriveLeaf
from namo_bt.control import wrap_angle
from namo_bt.planning.paths import GridPlanner
from namo_bt.planning.stock import StockPose
from namo_bt.planning.turn_sweep import LoadedFootprint, choose_turn, nudge_for_turn, scan_points
from namo_bt.pricing.removal_plan import (BACKOUT_MAX, CARRY_SNAP, RemovalPlan, carry_grid, leg_is_clear,
                                  stock_and_carry, stock_occupied)

#: the robot is at the plan's back-out point within this distance [m]
AT_BACKOUT_TOLERANCE = 0.3
#: a loaded turn in place goes the long way round when the short way swings the MO nearer
#: than this to what the lidar sees and the long way keeps more [m]
TURN_CLEARANCE = 0.05
#: when neither way round keeps TURN_CLEARANCE, the robot first drives straight ahead (where it
#: came from backing out, and where the MO stood) in steps of NUDGE_STEP up to NUDGE_MAX [m],
#: at the loaded reverse speed, the footprint keeping NUDGE_KEEP [m] on the way
NUDGE_STEP, NUDGE_MAX, NUDGE_KEEP = 0.05, 0.6, 0.02
#: the back-out stops when the robot would come within BACKOUT_WALL_GAP of a wall or shelf
#: this far behind it [m]
BACKOUT_LOOK, BACKOUT_WALL_GAP = 0.1, 0.03


class CarryToStock(DriveLeaf, register=False):
    """Carry the loaded MO off the way along the removal plan (paper section 4.3).

    The MO rides on the lift, so the loaded footprint is a larger disc. The robot first reverses
    straight away from where the MO stood for the plan's back-out distance (further while the
    loaded disc is not free, by at most ``AT_BACKOUT_TOLERANCE``, so that the plan's carry leg
    still holds; never where the robot would no longer fit behind it), then follows the plan's carry leg to the
    unload stand and faces the drop point; each turn in place goes the way round that the lidar
    shows keeps the MO clear (``TURN_CLEARANCE``, a ``turn`` event when it is the long way), and
    when neither way does before the first one, the robot drives straight ahead until one does
    (``NUDGE_MAX`` at most, a ``nudge`` event): the pose estimate can put a wall 10 cm off.
    The stock region and carry leg are replanned from
    where the robot is, with a ``replan`` event naming the reason, only when the world changed
    since the plan was priced: the robot is off the back-out point (a failed load moved it), the
    carry leg meets an obstacle, or the stock region is no longer free. Writes the stock pose
    for the unload. Fails when no stock region is left, and when stuck: backing out, driving or
    turning without progress for ``base.stuck_time``.

    Args:
        name: node name
        context: the mission context
    """

    INPUT_PORTS = {"plan": PortInformation(RemovalPlan, required=True,
                                           description="removal_plan.RemovalPlan to follow")}
    OUTPUT_PORTS = {"stock": PortInformation(StockPose, required=True,
                                             description="planning.stock.StockPose where the MO goes")}

    def initialise(self) -> None:
        """Start backing out."""
        self.plan = self.get_input("plan")
        k = self.ctx.knowledge
        self.track = k.tracks[self.plan.marker_id]
        self.origin = np.array(self.ctx.pose_tuple()[:2])
        self.backout_distance = float(np.hypot(*(self.plan.backout - self.plan.approach)))
        self.phase = "backout"
        self.replanned = ""
        self.carry_grid = carry_grid(k, self.plan.marker_id)
        # what the back-out clears the MO of: the map and the MOs it was loaded among; what only
        # the lidar sees is for the loaded turn to keep off (the turn check and the nudge read
        # the scan itself), and reversing on would only take the robot nearer to it
        self.loaded_among = carry_grid(k, self.plan.marker_id, lidar=False)
        self.touching = k.static.inflate(k.robot_radius + BACKOUT_WALL_GAP)  # the robot's centre here touches
        self._waiting_since, self._best_at = None, self.ctx.clock  # the stale-sensing wait
        self._backed = 0.0  # [m] the farthest backed out so far (the stuck timer's progress)
        self.begin_leg()

    def _why_replan(self, here: np.ndarray) -> str:
        """Why the priced stock region or carry leg no longer holds ("" when it holds)."""
        plan = self.plan
        if plan.stock is None or plan.carry is None:
            return "the plan has no stock region"
        if float(np.hypot(*(here - plan.backout))) > AT_BACKOUT_TOLERANCE:
            return "the robot is off the plan's back-out point"
        if stock_occupied(self.ctx.knowledge, plan):
            return "the stock region is occupied"
        if not leg_is_clear(self.carry_grid, plan.carry):
            return "an obstacle on the carry leg"
        return ""

    def _take_stock(self) -> bool:
        """Follow the priced carry leg, or replan it; write the stock pose."""
        k = self.ctx.knowledge
        here = np.array(self.ctx.pose_tuple()[:2])
        with self.ctx.deliberate():
            self.replanned = self._why_replan(here)
            plan = self._replan(k, here) if self.replanned else self.plan
        if self.replanned:
            self.emit("replan", mo=self.plan.marker_id, leg="carry", reason=self.replanned,
                      ok=plan is not None and plan.carry is not None)
        if plan is None:
            return False
        assert plan.stock is not None  # a priced plan is feasible, a replanned one has its stock
        self.plan = plan
        self._set_output("stock", plan.stock)
        self.emit("stock", mo=plan.marker_id, x=plan.stock.x, y=plan.stock.y, ok=plan.carry is not None)
        if plan.carry is None:
            return False
        self.start_drive(plan.carry.vertices, choose_turn=self._choose_turn)
        return True

    def _scan_points(self, fp: LoadedFootprint) -> np.ndarray | None:
        """The latest scan's returns near the loaded footprint, in base_link [m]."""
        scan = self.ctx.sensing.scan if self.ctx.sensing is not None else None
        if scan is None:
            return None
        return scan_points(scan.ranges, scan.angle_min, scan.angle_increment, fp.reach + NUDGE_MAX + 0.5)

    def _footprint(self) -> LoadedFootprint:
        k = self.ctx.knowledge
        return LoadedFootprint(k.robot_radius, k.robot.base.carry_offset, 0.5 * k.estimators.mo_size.mu)

    def _nudge_distance(self) -> float:
        """How far to drive straight ahead before the carry leg's first turn in place, so that
        the lidar shows one way round keeping ``TURN_CLEARANCE`` (0: no turn, or no need); a
        ``nudge`` event says so."""
        fp = self._footprint()
        points = self._scan_points(fp)
        if points is None:
            return 0.0
        x, y, th = self.ctx.pose_tuple()
        f = self.follower
        target = f.point_at(min(f.params.lookahead, f.length))
        alpha = wrap_angle(math.atan2(target[1] - y, target[0] - x) - th)
        if abs(alpha) <= f.params.rotate_in_place:
            return 0.0
        steps = np.arange(NUDGE_STEP, NUDGE_MAX + 1e-9, NUDGE_STEP)
        d, now, after = nudge_for_turn(alpha, points, fp, TURN_CLEARANCE, steps, NUDGE_KEEP)
        if d > 0.0:
            self.emit("nudge", mo=self.plan.marker_id, distance=round(d, 3), clearance=round(now, 3),
                      clearance_after=round(after, 3))
        return d

    def _choose_turn(self, alpha: float) -> float:
        """The way round a loaded turn in place by ``alpha`` [rad] goes: the short way unless
        the lidar shows it swings the MO nearer than ``TURN_CLEARANCE`` to something and the
        long way keeps more (:mod:`namo_bt.planning.turn_sweep`); a ``turn`` event says so."""
        fp = self._footprint()
        points = self._scan_points(fp)
        if points is None:
            return alpha
        turn, short, other = choose_turn(alpha, points, fp, TURN_CLEARANCE)
        if turn != alpha:
            self.emit("turn", mo=self.plan.marker_id, turn=round(turn, 3), short_clearance=round(short, 3),
                      long_clearance=round(other, 3))
        return turn

    def _replan(self, k, here: np.ndarray) -> RemovalPlan | None:
        """The plan with its carry leg replanned from ``here``: to the priced stock region while
        that is free and reachable (only the leg's start moved), else to a stock region
        searched from ``here``; None without one."""
        plan = self.plan
        if plan.stock is not None and plan.stand is not None and not stock_occupied(k, plan):
            carry = GridPlanner(self.carry_grid, spacing=k.estimators.blockage.waypoint_spacing,
                                snap_radius=CARRY_SNAP).plan(here, plan.stand)
            if carry is not None:
                return plan.with_stock(plan.stock, plan.stand, carry, here)
        through = plan.through if plan.through is not None else np.empty((0, 2))
        found = stock_and_carry(k, self.track, here, through, self.carry_grid)
        if found is None:
            return None
        stock, stand, carry = found
        return plan.with_stock(stock, stand, carry, here)

    def update(self) -> Status:
        """Back out, take the carry leg, drive, face the drop point."""
        mid = self.plan.marker_id
        if self.phase == "backout":
            if self.stale_sensing():
                return Status.RUNNING
            x, y, th = self.ctx.pose_tuple()
            here = np.array([x, y])
            behind = here - BACKOUT_LOOK * np.array([np.cos(th), np.sin(th)])
            moved = float(np.hypot(*(here - self.origin)))
            clear = bool(self.loaded_among.is_free(here[None, :])[0])
            # beyond the plan only as far as the carry leg still starts from here (a back-out
            # parallel to a wall never clears: reversing on would take the robot into a corner)
            further = min(BACKOUT_MAX, self.backout_distance + AT_BACKOUT_TOLERANCE)
            # nothing behind: neither the map nor what the lidar sees there (the world model is
            # kept current while the carry runs)
            behind_fits = (bool(self.touching.is_free(behind[None, :])[0])
                           and not self.ctx.knowledge.unknown_on(behind[None, :]))
            if behind_fits and (moved < self.backout_distance or (moved < further and not clear)):
                if moved > self._backed + self.PROGRESS_STEP:
                    self._backed, self._best_at = moved, self.ctx.clock
                elif self.ctx.clock - self._best_at > self.ctx.robot.base.stuck_time:
                    self.ctx.link.stop()
                    self.end_leg("backout", Status.FAILURE, self.plan)
                    return self.fail(Failure.STUCK, f"stuck backing out with MO {mid}")
                self.ctx.link.cmd_vel(-self.ctx.robot.base.reverse_speed, 0.0)
                self.feedback_message = f"backing out with MO {mid}: {moved:.2f} m"
                return Status.RUNNING
            self.ctx.link.stop()
            self.end_leg("backout", Status.SUCCESS, self.plan)
            self.begin_leg()
            if not self._take_stock():
                self.end_leg("carry", Status.FAILURE, self.plan, self.replanned)
                return self.fail(Failure.NOT_REMOVABLE, f"no stock region for MO {mid}")
            self.phase = "carry"
            self.nudge = self._nudge_distance()
            if self.nudge > 0.0:
                self.phase, self.nudge_from = "nudge", here
                self.nudge_until = self.ctx.clock + self.nudge / self.ctx.robot.base.reverse_speed + 3.0
        if self.phase == "nudge":
            if self.stale_sensing():
                return Status.RUNNING
            here = np.array(self.ctx.pose_tuple()[:2])
            moved = float(np.hypot(*(here - self.nudge_from)))
            if moved < self.nudge and self.ctx.clock < self.nudge_until:
                self.ctx.link.cmd_vel(self.ctx.robot.base.reverse_speed, 0.0)
                self.feedback_message = f"moving ahead {self.nudge - moved:.2f} m to turn with MO {mid} clear"
                return Status.RUNNING
            self.ctx.link.stop()
            self.phase = "carry"
        stock = self.plan.stock
        status = self.drive_then_face((stock.x, stock.y), stuck="stuck while carrying",
                                      driving=f"carrying MO {mid}: {{remaining:.1f}} m to go",
                                      turning="turning to the drop point",
                                      done=f"at the stock region ({stock.x:.2f}, {stock.y:.2f})")
        return self.end_leg("carry", status, self.plan, self.replanned)
