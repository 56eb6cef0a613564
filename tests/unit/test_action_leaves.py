"""The robot-action leaves (``LoadMO``, ``UnloadMO``) as py_trees' non-blocking pattern:
``initialise`` sends the goal, ``update`` polls it, ``terminate(INVALID)`` cancels it.

Each leaf runs in a one-node tree built by py_trees' XML parser from the shipped trees' node, on
the world model of ``test_removal_leaves``. The robot is a stand-in whose goals answer only what
the test tells them (pending, running, succeeded, failed, refused, a link error), so every branch
of the polling is reached: its status, its feedback, its failure code, the belief it learns, the
cancel it sends and the events it records.
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from fixtures_world import corridor_grid, knowledge
from namo_bt.behaviours.base import ActionLeaf
from namo_bt.failures import Failure
from namo_bt.knowledge import CARRIED, REMOVED
from namo_bt.planning.stock import StockPose
from namo_bt.pricing.removal_plan import unload_standoff
from namo_bt.transport.link import GoalHandle, LinkError
from safety_fakes import FakeRobot, build, mission_context, sense

MO = (3.6, 0.7)
STAND = (2.9, 0.7, 0.0)  # facing the MO


class ScriptedRobot(FakeRobot):
    """A :class:`FakeRobot` whose goals report only what the test sets with :meth:`answer`.

    Args:
        refuse: the robot refuses every goal with this reason (None: it accepts)
        broken: sending a goal raises :class:`LinkError` with this text (None: it does not)
    """

    def __init__(self, *args, refuse: str | None = None, broken: str | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.refuse, self.broken = refuse, broken
        self.cancelled: list[str | None] = []
        self.status_reads = 0

    def _goal(self, action: str, args: tuple) -> GoalHandle:
        if self.broken is not None:
            raise LinkError(self.broken)
        self.goals.append((action, args))
        if self.refuse is not None:
            return GoalHandle(action, None, False, self.refuse)
        return GoalHandle(action, f"{action}-{len(self.goals)}", True)

    def answer(self, state: str, reason: str = "") -> None:
        """The robot's status of its latest goal from now on."""
        goal_id = f"{self.goals[-1][0]}-{len(self.goals)}"
        self.statuses[goal_id] = {"state": state, "reason": reason, "stamp": self.t}

    def goal_status(self, handle: GoalHandle) -> dict | None:
        self.status_reads += 1
        return super().goal_status(handle)

    def cancel(self, handle: GoalHandle) -> None:
        self.cancelled.append(handle.goal_id)


def _world():
    return knowledge(corridor_grid(10.0, 5.0, wall=(3.0, 7.0, 1.4, 3.6)), {1: MO})


def _load(tmp_path, robot: ScriptedRobot, timeout: str | None = "2.0"):
    k = _world()
    ctx, events = mission_context(k, robot, (9.0, 0.7))
    attr = "" if timeout is None else f' timeout="{timeout}"'
    root = build(tmp_path, ctx, f'<LoadMO name="load" target="{{target_mo}}"{attr}/>', {"/target_mo": 1})
    return root, ctx, k, events


def _tick(root, ctx, robot, n: int = 1) -> Status:
    """``n`` ticks of robot time (step, sense, tick) after the first; the leaf's status."""
    for _ in range(n):
        robot.step(ctx.dt)
        sense(ctx)
        root.tick_once()
    return root.status


def _of(events, kind):
    return [f for k, f in events if k == kind]


# ------------------------------------------------------------------- sending and polling


def test_a_load_is_sent_once_with_the_robot_stopped_and_runs_while_the_goal_runs(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot)
    root.tick_once()
    assert robot.goals == [("load", (1,))]
    assert robot.stops and robot.stops[0] == 0.0  # stopped before the goal went out
    assert root.status == Status.RUNNING
    assert root.feedback_message == "load pending"  # no status yet
    robot.answer("running")
    assert _tick(root, ctx, robot) == Status.RUNNING
    assert root.feedback_message == "load running"
    assert robot.goals == [("load", (1,))]  # polled, not sent again
    assert k.tracks[1].attempts == 0 and _of(events, "load") == []


def test_a_load_that_succeeds_carries_the_mo_and_learns_a_success(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot)
    alpha, beta = k.tracks[1].belief.alpha, k.tracks[1].belief.beta
    root.tick_once()
    robot.answer("succeeded")
    assert _tick(root, ctx, robot) == Status.SUCCESS
    assert root.feedback_message == "load succeeded"  # no reason: no trailing ": "
    track = k.tracks[1]
    assert track.state == CARRIED and track.attempts == 1
    assert (track.belief.alpha, track.belief.beta) == (alpha + 1, beta)
    [load] = _of(events, "load")
    assert load["success"] is True and load["attempted"] is True and load["learned"] is True
    assert load["reason"] == "" and load["mo"] == 1
    [leg] = _of(events, "leg")
    assert leg["leg"] == "load" and leg["ok"] is True and leg["mo"] == 1
    assert leg["actual"] == pytest.approx(ctx.dt)
    assert leg["predicted"] == [k.robot.base.load_duration] * 2
    assert robot.cancelled == []


def test_a_load_that_fails_says_why_with_its_code_and_learns_a_failure(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot)
    alpha, beta = k.tracks[1].belief.alpha, k.tracks[1].belief.beta
    root.tick_once()
    robot.answer("failed", "slipped")
    assert _tick(root, ctx, robot) == Status.FAILURE
    assert root.feedback_message == "load failed: slipped"
    assert root.failure == Failure.LOAD_FAILED
    assert py_trees.blackboard.Blackboard.get("/failure") == {
        "code": Failure.LOAD_FAILED.value, "node": "load", "message": "load failed: slipped"}
    track = k.tracks[1]
    assert track.state != CARRIED and track.attempts == 1
    assert (track.belief.alpha, track.belief.beta) == (alpha, beta + 1)
    [load] = _of(events, "load")
    assert load["success"] is False and load["reason"] == "slipped" and load["learned"] is True
    [leg] = _of(events, "leg")
    assert leg["ok"] is False


def test_a_goal_that_never_reports_fails_at_its_deadline_exactly_and_is_cancelled(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot, timeout="2.0")
    alpha, beta = k.tracks[1].belief.alpha, k.tracks[1].belief.beta
    root.tick_once()
    ticks = round(2.0 / ctx.dt)
    assert _tick(root, ctx, robot, ticks - 1) == Status.RUNNING  # 0.1 s before the deadline
    assert robot.cancelled == []
    assert _tick(root, ctx, robot) == Status.FAILURE  # at the deadline, not a tick after
    assert robot.t == pytest.approx(2.0)
    assert root.feedback_message == "load timed out after 2 s"
    assert root.failure == Failure.LOAD_FAILED
    assert robot.cancelled == ["load-1"]
    track = k.tracks[1]
    assert track.attempts == 1  # an attempt that hung ...
    assert (track.belief.alpha, track.belief.beta) == (alpha, beta)  # ... teaches nothing
    assert track.state != CARRIED
    [load] = _of(events, "load")
    assert load["reason"] == "timeout" and load["attempted"] is True and load["learned"] is False
    assert load["success"] is False
    [leg] = _of(events, "leg")
    assert leg["ok"] is False and leg["replanned"] == ""


def test_the_default_timeout_is_thirty_seconds(tmp_path):
    root, *_ = _load(tmp_path, ScriptedRobot(STAND), timeout=None)
    assert isinstance(root, ActionLeaf)
    assert root.timeout == 30.0


# ----------------------------------------------------------------- refusals and link errors


@pytest.mark.parametrize("reason, said", [("out of reach", "out of reach"), ("", "refused")])
def test_a_refused_load_fails_at_once_and_is_no_attempt(tmp_path, reason, said):
    robot = ScriptedRobot(STAND, refuse=reason)
    root, ctx, k, events = _load(tmp_path, robot)
    alpha, beta = k.tracks[1].belief.alpha, k.tracks[1].belief.beta
    root.tick_once()
    assert root.status == Status.FAILURE
    assert root.feedback_message == f"load refused: {said}"
    assert root.failure == Failure.GOAL_REFUSED
    assert robot.status_reads == 0  # a refused goal has no status to poll
    track = k.tracks[1]
    assert track.attempts == 0 and (track.belief.alpha, track.belief.beta) == (alpha, beta)
    [load] = _of(events, "load")
    assert load["attempted"] is False and load["learned"] is False and load["reason"] == said
    assert load["success"] is False


def test_a_link_error_on_sending_is_a_refusal_naming_the_error(tmp_path):
    robot = ScriptedRobot(STAND, broken="robot unreachable")
    root, ctx, k, events = _load(tmp_path, robot)
    root.tick_once()
    assert root.status == Status.FAILURE
    assert root.feedback_message == "load refused: robot unreachable"
    assert root.failure == Failure.GOAL_REFUSED
    assert k.tracks[1].attempts == 0
    assert _of(events, "load")[0]["reason"] == "robot unreachable"


def test_a_refusal_is_forgotten_by_the_next_attempt(tmp_path):
    robot = ScriptedRobot(STAND, refuse="busy")
    root, ctx, k, _ = _load(tmp_path, robot)
    root.tick_once()
    assert root.status == Status.FAILURE
    robot.refuse = None
    robot.step(ctx.dt)
    sense(ctx)
    root.tick_once()  # a new attempt: initialise again
    assert root.status == Status.RUNNING
    assert root.feedback_message == "load pending"
    assert root.refused == ""


# ------------------------------------------------------------------------- cancelling


def test_an_interrupted_load_cancels_its_running_goal(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, _, _ = _load(tmp_path, robot)
    root.tick_once()
    robot.answer("running")
    _tick(root, ctx, robot)
    root.stop(Status.INVALID)
    assert robot.cancelled == ["load-1"]
    assert root.handle is None


def test_an_interrupted_load_with_no_status_yet_cancels_it_too(tmp_path):
    robot = ScriptedRobot(STAND)
    root, _, _, _ = _load(tmp_path, robot)
    root.tick_once()
    root.stop(Status.INVALID)
    assert robot.cancelled == ["load-1"]


@pytest.mark.parametrize("state", ["succeeded", "failed"])
def test_a_finished_goal_is_not_cancelled(tmp_path, state):
    robot = ScriptedRobot(STAND)
    root, ctx, _, _ = _load(tmp_path, robot)
    root.tick_once()
    robot.answer(state, "slipped")
    _tick(root, ctx, robot)
    root.stop(Status.INVALID)
    assert robot.cancelled == []


def test_a_refused_goal_is_not_cancelled(tmp_path):
    robot = ScriptedRobot(STAND, refuse="busy")
    root, _, _, _ = _load(tmp_path, robot)
    root.tick_once()
    root.stop(Status.INVALID)
    assert robot.cancelled == [] and robot.status_reads == 0


def test_an_ended_leaf_does_not_cancel_on_a_later_success_status(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, _, _ = _load(tmp_path, robot)
    root.tick_once()
    robot.answer("running")
    _tick(root, ctx, robot)
    root.stop(Status.SUCCESS)  # not an interruption
    assert robot.cancelled == []


# ---------------------------------------------------------------------------- unloading


def _unload(tmp_path, robot: ScriptedRobot, stock: StockPose):
    k = _world()
    k.tracks[1].state = CARRIED
    ctx, events = mission_context(k, robot, (9.0, 0.7))
    root = build(tmp_path, ctx, '<UnloadMO name="unload" target="{target_mo}" stock="{stock}" timeout="5.0"/>',
                 {"/target_mo": 1, "/stock": stock})
    return root, ctx, k, events


def _stock(x: float, y: float) -> StockPose:
    return StockPose(x, y, 0.0, carry_distance=2.0, path_distance=1.0, width=2.0, clearance=0.5)


def test_an_unload_drops_the_mo_on_the_line_to_the_stock_pose_at_the_stand_off(tmp_path):
    robot = ScriptedRobot((5.0, 4.0, 0.0))
    root, ctx, k, events = _unload(tmp_path, robot, _stock(5.0, 6.0))
    root.tick_once()
    [(action, (x, y))] = robot.goals
    d = unload_standoff(k)
    assert action == "unload"
    assert (x, y) == pytest.approx((5.0, 4.0 + d))  # north, towards the stock pose
    robot.answer("succeeded")
    assert _tick(root, ctx, robot) == Status.SUCCESS
    assert root.feedback_message == "unload succeeded"
    track = k.tracks[1]
    assert track.state == REMOVED
    assert track.mean == pytest.approx([5.0, 4.0 + d])
    pose_cov = np.asarray(ctx.pose.cov)[:2, :2]
    assert track.cov == pytest.approx(pose_cov + np.eye(2) * 1e-4)
    [unload] = _of(events, "unload")
    assert unload["success"] is True and unload["mo"] == 1
    [leg] = _of(events, "leg")
    assert leg["leg"] == "unload" and leg["predicted"] == [k.robot.base.unload_duration] * 2


def test_an_unload_on_the_stock_pose_itself_drops_ahead_of_the_robot(tmp_path):
    heading = 0.5
    robot = ScriptedRobot((5.0, 4.0, heading))
    root, _, k, _ = _unload(tmp_path, robot, _stock(5.0, 4.0))
    root.tick_once()
    [(_, (x, y))] = robot.goals
    d = unload_standoff(k)
    assert (x, y) == pytest.approx((5.0 + d * math.cos(heading), 4.0 + d * math.sin(heading)))


def test_a_failed_unload_leaves_the_mo_carried_and_says_why(tmp_path):
    robot = ScriptedRobot((5.0, 4.0, 0.0))
    root, ctx, k, events = _unload(tmp_path, robot, _stock(6.0, 4.0))
    before = k.tracks[1].mean.copy()
    root.tick_once()
    robot.answer("failed", "blocked")
    assert _tick(root, ctx, robot) == Status.FAILURE
    assert root.feedback_message == "unload failed: blocked"
    assert root.failure == Failure.UNLOAD_FAILED
    assert k.tracks[1].state == CARRIED
    assert k.tracks[1].mean == pytest.approx(before)
    [unload] = _of(events, "unload")
    assert unload["success"] is False and unload["reason"] == "blocked"


def test_an_unload_that_never_reports_times_out_with_the_unload_code(tmp_path):
    robot = ScriptedRobot((5.0, 4.0, 0.0))
    root, ctx, k, _ = _unload(tmp_path, robot, _stock(6.0, 4.0))
    root.tick_once()
    assert _tick(root, ctx, robot, round(5.0 / ctx.dt)) == Status.FAILURE
    assert root.feedback_message == "unload timed out after 5 s"
    assert root.failure == Failure.UNLOAD_FAILED
    assert robot.cancelled == ["unload-1"]


# ------------------------------------------------------ learning, cancelling and the records


def test_a_load_with_a_belief_store_persists_the_attempt_and_takes_its_counts(tmp_path):
    from namo_bt.belief_store import BeliefStore

    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot)
    store = BeliefStore(tmp_path / "state")
    k.store = store
    # earlier missions left MO 1 at Beta(2, 6): the attempt counts on from there
    store.record(1, True, k.prior)
    for _ in range(5):
        store.record(1, False, k.prior)
    before = store.belief(1, k.prior)
    root.tick_once()
    robot.answer("failed", "slipped")
    _tick(root, ctx, robot)
    after = store.belief(1, k.prior)
    assert after == (before[0], before[1] + 1)  # persisted, against MO 1
    track = k.tracks[1]
    assert (track.belief.alpha, track.belief.beta) == after
    [load] = _of(events, "load")
    assert (load["alpha"], load["beta"]) == after
    assert load["stamp"] == ctx.clock and load["mo"] == 1
    store.close()


@pytest.mark.parametrize("words", ["canceled", "canceled by request"])  # the second: sim/actions.py's
def test_a_cancelled_load_is_no_attempt(tmp_path, words):
    # e.g. the robot's lease lapsed in an outage, and the re-claim's grant tells the cancel
    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot)
    alpha, beta = k.tracks[1].belief.alpha, k.tracks[1].belief.beta
    root.tick_once()
    robot.answer("canceled", words)
    assert _tick(root, ctx, robot) == Status.FAILURE
    assert root.feedback_message == f"load canceled: {words}"
    track = k.tracks[1]
    assert track.attempts == 0 and (track.belief.alpha, track.belief.beta) == (alpha, beta)
    [load] = _of(events, "load")
    assert load["attempted"] is False and load["learned"] is False


def test_a_load_records_when_the_mo_was_picked_up(tmp_path):
    robot = ScriptedRobot(STAND)
    root, ctx, k, events = _load(tmp_path, robot)
    root.tick_once()
    robot.answer("succeeded")
    _tick(root, ctx, robot)
    assert k.tracks[1].moved_at == ctx.clock
    [load] = _of(events, "load")
    assert (load["alpha"], load["beta"]) == (k.tracks[1].belief.alpha, k.tracks[1].belief.beta)


def test_an_unload_close_to_the_stock_pose_still_drops_towards_it(tmp_path):
    robot = ScriptedRobot((5.0, 4.0, 0.0))  # facing east, the stock pose 0.6 m north
    root, _, k, _ = _unload(tmp_path, robot, _stock(5.0, 4.6))
    root.tick_once()
    [(_, (x, y))] = robot.goals
    assert (x, y) == pytest.approx((5.0, 4.0 + unload_standoff(k)))


def test_an_unload_records_when_and_where_the_mo_was_put_down(tmp_path):
    robot = ScriptedRobot((5.0, 4.0, 0.0))
    root, ctx, k, events = _unload(tmp_path, robot, _stock(5.0, 6.0))
    k.tracks[1].cov_camera = np.eye(2) * 0.01  # its camera part, from before the load
    root.tick_once()
    robot.answer("succeeded")
    _tick(root, ctx, robot)
    track = k.tracks[1]
    assert track.moved_at == ctx.clock
    assert track.cov_camera == pytest.approx(np.eye(2) * 1e-4)  # the drop point is the robot's pose
    [unload] = _of(events, "unload")
    assert unload["stamp"] == ctx.clock and unload["reason"] == ""
    [leg] = _of(events, "leg")
    assert leg["mo"] == 1 and leg["ok"] is True
