"""BehaviorTree.CPP's control nodes as this executive builds them from XML: what each means
(reactive or with memory, the parallel's policies, the retry's count), the robot-clock
``Timeout`` and ``Sleep`` to the tick, the feedback each gives, and the errors for attributes
BT.CPP would not take.

The trees are parsed by py_trees' own XML parser with the mission's node registry; the leaves
are scripted (each returns the statuses it is given, one a tick), since the nodes around them
are what is tested.
"""

from __future__ import annotations

from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status
from py_trees.parsers import behaviour_tree_xml
from py_trees.ports import PortInformation, PortsMixin

from namo_bt import trees

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


class Scripted(PortsMixin, py_trees.behaviour.Behaviour, register=False):
    """Returns ``script``'s statuses one a tick (the last one from then on); counts its ticks.

    Args:
        name: node name
        script: the statuses, as letters: S, F, R
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, script: str = "S", behaviour_class_name: str | None = None):
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.script = [{"S": S, "F": F, "R": R}[c] for c in script]
        self.updates = 0
        self.stopped: list[Status] = []

    def update(self) -> Status:
        """The next status of the script."""
        status = self.script[min(self.updates, len(self.script) - 1)]
        self.updates += 1
        return status

    def terminate(self, new_status: Status) -> None:
        """Record how it ended."""
        self.stopped.append(new_status)


class Clock:
    """A robot clock the test sets [s]."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _tree(tmp_path: Path, xml: str, clock: Clock | None = None, blackboard: dict | None = None):
    path = tmp_path / "t.xml"
    path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">{xml}'
                    f'</BehaviorTree></root>')
    py_trees.blackboard.Blackboard.clear()
    for key, value in (blackboard or {}).items():
        py_trees.blackboard.Blackboard.set(key, value)
    registry = trees.node_registry(clock or Clock(), {"Scripted": Scripted})
    return behaviour_tree_xml.parse_behaviour_tree_xml(str(path), node_registry=registry)


def _leaf(root, name):
    return next(n for n in root.iterate() if n.name.split(".")[-1] == name)  # the parser prefixes the parent


# ----------------------------------------------------------------- sequences and fallbacks


def test_a_sequence_resumes_at_its_running_child(tmp_path):
    root = _tree(tmp_path, '<Sequence name="s"><Scripted name="a" script="S"/><Scripted name="b" script="RS"/></Sequence>')
    root.tick_once()
    root.tick_once()
    assert root.status == S
    assert _leaf(root, "a").updates == 1  # not ticked again while b ran


def test_a_reactive_sequence_re_ticks_its_earlier_children(tmp_path):
    root = _tree(tmp_path, '<ReactiveSequence name="s"><Scripted name="a" script="S"/>'
                           '<Scripted name="b" script="RS"/></ReactiveSequence>')
    root.tick_once()
    root.tick_once()
    assert root.status == S
    assert _leaf(root, "a").updates == 2


def test_a_fallback_resumes_at_its_running_child(tmp_path):
    root = _tree(tmp_path, '<Fallback name="f"><Scripted name="a" script="F"/><Scripted name="b" script="RS"/></Fallback>')
    root.tick_once()
    root.tick_once()
    assert root.status == S
    assert _leaf(root, "a").updates == 1


def test_a_reactive_fallback_re_ticks_its_earlier_children_and_stops_the_later_one(tmp_path):
    root = _tree(tmp_path, '<ReactiveFallback name="f"><Scripted name="a" script="FS"/>'
                           '<Scripted name="b" script="R"/></ReactiveFallback>')
    root.tick_once()
    assert root.status == R and root.name == "f"
    root.tick_once()  # a succeeds now: b, running, is stopped
    assert root.status == S
    assert _leaf(root, "a").updates == 2
    assert Status.INVALID in _leaf(root, "b").stopped
    assert [c.name.split(".")[-1] for c in root.children] == ["a", "b"]


# ------------------------------------------------------------------------------ parallel


def test_a_parallel_by_default_succeeds_when_all_children_do(tmp_path):
    root = _tree(tmp_path, '<Parallel name="p"><Scripted name="a" script="S"/><Scripted name="b" script="RS"/></Parallel>')
    root.tick_once()
    assert root.status == R
    root.tick_once()
    assert root.status == S


@pytest.mark.parametrize("count", ["-1", "2"])
def test_a_parallel_of_all_its_children_waits_for_all(tmp_path, count):
    root = _tree(tmp_path, f'<Parallel name="p" success_count="{count}"><Scripted name="a" script="S"/>'
                           '<Scripted name="b" script="RS"/></Parallel>')
    root.tick_once()
    assert root.status == R


def test_a_parallel_of_one_succeeds_with_its_first_child(tmp_path):
    root = _tree(tmp_path, '<Parallel name="p" success_count="1"><Scripted name="a" script="S"/>'
                           '<Scripted name="b" script="R"/></Parallel>')
    root.tick_once()
    assert root.status == S


def test_a_parallel_fails_with_any_failing_child(tmp_path):
    root = _tree(tmp_path, '<Parallel name="p" success_count="1"><Scripted name="a" script="R"/>'
                           '<Scripted name="b" script="F"/></Parallel>')
    root.tick_once()
    assert root.status == F


@pytest.mark.parametrize("attributes, said", [
    ('failure_count="2"', "Parallel 'p': failure_count=2; only 1 is supported"),
    ('success_count="3"', "Parallel 'p': success_count=3; use 1 or -1"),
    ('success_count="0"', "Parallel 'p': success_count=0; use 1 or -1"),
])
def test_a_parallel_refuses_counts_it_cannot_mean(tmp_path, attributes, said):
    with pytest.raises(Exception) as err:
        _tree(tmp_path, f'<Parallel name="p" {attributes}><Scripted name="a"/><Scripted name="b"/></Parallel>')
    assert said in str(err.value)


# ------------------------------------------------------------------------------- retry


def test_a_retry_runs_its_child_at_most_n_times_saying_which_attempt(tmp_path):
    root = _tree(tmp_path, '<RetryUntilSuccessful name="r" num_attempts="{n}"><Scripted name="a" script="RF"/>'
                           '</RetryUntilSuccessful>', blackboard={"/n": 2})
    said, statuses = [], []
    for _ in range(6):
        root.tick_once()
        said.append(root.feedback_message)
        statuses.append(root.status)
        if root.status != R:
            break
    a = _leaf(root, "a")
    assert statuses[-1] == F
    assert said[0] == "attempt 1 of at most 2"
    assert "attempt 2 of at most 2" in said
    assert said[-1] == "all 2 attempts failed"
    assert a.updates == 3  # R F, then F: the script goes on across attempts


def test_a_retry_that_succeeds_says_at_which_attempt(tmp_path):
    root = _tree(tmp_path, '<RetryUntilSuccessful name="r" num_attempts="3"><Scripted name="a" script="FS"/>'
                           '</RetryUntilSuccessful>')
    while True:
        root.tick_once()
        if root.status != R:
            break
    assert root.status == S
    assert root.feedback_message == "succeeded at attempt 2 of at most 3"


def test_a_retry_of_one_attempt_does_not_retry(tmp_path):
    root = _tree(tmp_path, '<RetryUntilSuccessful name="r" num_attempts="1"><Scripted name="a" script="F"/>'
                           '</RetryUntilSuccessful>')
    root.tick_once()
    assert root.status == F
    assert root.feedback_message == "all 1 attempts failed"
    assert _leaf(root, "a").updates == 1


def test_a_retry_reads_its_count_from_the_blackboard_at_each_start(tmp_path):
    root = _tree(tmp_path, '<RetryUntilSuccessful name="r" num_attempts="{n}"><Scripted name="a" script="F"/>'
                           '</RetryUntilSuccessful>', blackboard={"/n": 1})
    root.tick_once()
    assert root.status == F and _leaf(root, "a").updates == 1
    py_trees.blackboard.Blackboard.set("/n", 3)
    for _ in range(5):
        root.tick_once()
        if root.status != R:
            break
    assert root.feedback_message == "all 3 attempts failed"


def test_a_retry_of_no_attempts_is_an_error_naming_the_node(tmp_path):
    root = _tree(tmp_path, '<RetryUntilSuccessful name="r" num_attempts="0"><Scripted name="a"/></RetryUntilSuccessful>')
    with pytest.raises(ValueError, match=r"^r: num_attempts=0 must be >= 1$"):
        root.tick_once()


# ------------------------------------------------------------------- robot-clock timing


def test_a_timeout_fails_a_running_child_at_its_deadline_on_the_robot_clock(tmp_path):
    clock = Clock()
    clock.t = 10.0
    root = _tree(tmp_path, '<Timeout name="t" msec="1500"><Scripted name="a" script="R"/></Timeout>', clock)
    root.tick_once()
    assert root.status == R and root.deadline == pytest.approx(11.5)
    assert root.feedback_message == "1.50 s left"
    clock.t = 11.4
    root.tick_once()
    assert root.status == R and root.feedback_message == "0.10 s left"
    clock.t = 11.5
    root.tick_once()
    assert root.status == F
    assert root.feedback_message == "timed out at t=11.50 s"
    assert Status.INVALID in _leaf(root, "a").stopped  # the running child is stopped


def test_a_timeout_mirrors_a_child_that_ends_in_time(tmp_path):
    clock = Clock()
    root = _tree(tmp_path, '<Timeout name="t" msec="1000"><Scripted name="a" script="RF"/></Timeout>', clock)
    root.tick_once()
    clock.t = 0.5
    root.tick_once()
    assert root.status == F
    assert root.feedback_message == "child FAILURE"
    assert Status.INVALID not in _leaf(root, "a").stopped


def test_a_timeout_says_its_deadline_when_it_starts(tmp_path):
    clock = Clock()
    clock.t = 2.0
    root = _tree(tmp_path, '<Timeout name="t" msec="250"><Scripted name="a" script="R"/></Timeout>', clock)
    root.initialise()
    assert root.feedback_message == "deadline at t=2.25 s"


def test_a_sleep_runs_for_its_time_on_the_robot_clock_then_succeeds(tmp_path):
    clock = Clock()
    clock.t = 3.0
    root = _tree(tmp_path, '<Sleep name="z" msec="2000"/>', clock)
    root.tick_once()
    assert root.status == R and root.feedback_message == "2.0 s left"
    clock.t = 4.9
    root.tick_once()
    assert root.status == R and root.feedback_message == "0.1 s left"
    clock.t = 5.0
    root.tick_once()
    assert root.status == S and root.feedback_message == "slept"
