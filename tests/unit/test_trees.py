"""BT.CPP node semantics through py_trees' own parser, the tree checks, and the TreeNodesModel."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import py_trees
import pytest
from py_trees.common import Status
from py_trees.ports import PortInformation, PortsMixin

from namo_bt import trees
from namo_bt.trees import TreeError

TICKS: dict[str, int] = {}


class Scripted(PortsMixin, py_trees.behaviour.Behaviour, register=False):
    """Test leaf: returns the statuses of ``script`` ("R,F,S") one per tick, the last one forever.

    Args:
        name: node name
        script: comma-separated R (running), S (success), F (failure)
    """

    INPUT_PORTS = {"label": PortInformation(str, required=False, default_value="x",
                                            description="a documented port")}
    OUTPUT_PORTS = {"ticks": PortInformation(int, required=False, description="tick count")}
    CODES = {"R": Status.RUNNING, "S": Status.SUCCESS, "F": Status.FAILURE}

    def __init__(self, name: str, script: str = "S", behaviour_class_name: str | None = None):
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.script = [self.CODES[c] for c in script.split(",")]
        self.i = 0

    def update(self) -> Status:
        """Play the next scripted status."""
        leaf = self.name.rsplit(".", 1)[-1]  # the parser prefixes parent names
        TICKS[leaf] = TICKS.get(leaf, 0) + 1
        status = self.script[min(self.i, len(self.script) - 1)]
        self.i += 1
        self.feedback_message = status.value
        return status


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _xml(tmp_path, body: str, extra: str = "") -> str:
    path = tmp_path / "t.xml"
    path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="Main">'
                    f'<BehaviorTree ID="Main">{body}</BehaviorTree>{extra}</root>')
    return str(path)


def _build(tmp_path, body, clock=None, inputs=None):
    TICKS.clear()
    py_trees.blackboard.Blackboard.enable_activity_stream(100)
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(clock or Clock(), {"Scripted": Scripted})
    root = trees.load_tree(_xml(tmp_path, body), registry, inputs=inputs)
    tree = py_trees.trees.BehaviourTree(root)
    return tree


def test_sequence_resumes_at_the_running_child(tmp_path):
    tree = _build(tmp_path, '<Sequence name="seq"><Scripted name="a" script="S"/>'
                            '<Scripted name="b" script="R,R,S"/></Sequence>')
    for _ in range(3):
        tree.tick()
    assert tree.root.status == Status.SUCCESS
    assert TICKS == {"a": 1, "b": 3}


def test_reactive_sequence_reticks_earlier_children(tmp_path):
    tree = _build(tmp_path, '<ReactiveSequence name="seq"><Scripted name="a" script="S"/>'
                            '<Scripted name="b" script="R,R,S"/></ReactiveSequence>')
    for _ in range(3):
        tree.tick()
    assert tree.root.status == Status.SUCCESS
    assert TICKS == {"a": 3, "b": 3}


def test_fallback_tries_the_next_child_after_a_failure(tmp_path):
    tree = _build(tmp_path, '<Fallback name="fb"><Scripted name="a" script="F"/>'
                            '<Scripted name="b" script="R,S"/></Fallback>')
    tree.tick()
    tree.tick()
    assert tree.root.status == Status.SUCCESS
    assert TICKS == {"a": 1, "b": 2}


@pytest.mark.parametrize("attempts,expected", [("3", Status.SUCCESS), ("2", Status.FAILURE)])
def test_retry_takes_num_attempts_from_the_blackboard(tmp_path, attempts, expected):
    body = ('<RetryUntilSuccessful name="retry" num_attempts="{max_attempts}">'
            '<Scripted name="load" script="F,F,S"/></RetryUntilSuccessful>')
    TICKS.clear()
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(Clock(), {"Scripted": Scripted})
    root = trees.load_tree(_xml(tmp_path, body), registry)
    py_trees.blackboard.Blackboard.set("/max_attempts", int(attempts))
    tree = py_trees.trees.BehaviourTree(root)
    for _ in range(5):
        tree.tick()
        if tree.root.status != Status.RUNNING:
            break
    assert tree.root.status == expected
    assert TICKS["load"] == int(attempts)


def test_retry_with_a_constant(tmp_path):
    tree = _build(tmp_path, '<RetryUntilSuccessful name="retry" num_attempts="2">'
                            '<Scripted name="load" script="F"/></RetryUntilSuccessful>')
    tree.tick()
    assert tree.root.status == Status.RUNNING
    tree.tick()
    assert tree.root.status == Status.FAILURE


def test_timeout_runs_on_the_injected_robot_clock(tmp_path):
    clock = Clock()
    tree = _build(tmp_path, '<Timeout name="to" msec="1500"><Scripted name="slow" script="R"/></Timeout>',
                  clock=clock)
    tree.tick()
    clock.t = 1.4
    tree.tick()
    assert tree.root.status == Status.RUNNING
    clock.t = 1.5
    tree.tick()
    assert tree.root.status == Status.FAILURE
    assert tree.root.children[0].status == Status.INVALID, "the running child was stopped"


def test_parallel_success_on_one(tmp_path):
    tree = _build(tmp_path, '<Parallel name="par" success_count="1" failure_count="1">'
                            '<Scripted name="follow" script="R,S"/><Scripted name="watch" script="R"/>'
                            '</Parallel>')
    tree.tick()
    assert tree.root.status == Status.RUNNING
    tree.tick()
    assert tree.root.status == Status.SUCCESS


@pytest.mark.parametrize(
    "body,needle",
    [
        ('<Sequence name="s"><Teleport name="t"/></Sequence>', "unknown tree node"),
        ('<Sequence><Scripted name="a"/></Sequence>', "every node must be named"),
        ('<Sequence name="s"><Scripted name="a" colour="red"/></Sequence>', "unknown attribute"),
        ('<Inverter name="i"/>', "exactly one child"),
        ('<Scripted name="a"><Scripted name="b"/></Scripted>', "leaf cannot have children"),
        ('<Sequence name="s"/>', "at least one child"),
        ('<SubTree ID="Nope" name="n"/>', "unknown BehaviorTree ID"),
    ],
)
def test_bad_trees_name_the_node_and_the_problem(tmp_path, body, needle):
    with pytest.raises(TreeError) as err:
        _build(tmp_path, body)
    assert needle in str(err.value)
    assert "t.xml" in str(err.value)


def test_malformed_and_foreign_files(tmp_path):
    registry = trees.node_registry(Clock(), {"Scripted": Scripted})
    bad = tmp_path / "bad.xml"
    bad.write_text("<root BTCPP_format='4'><BehaviorTree ID='Main'>")
    with pytest.raises(TreeError, match="malformed XML"):
        trees.load_tree(bad, registry)
    v3 = tmp_path / "v3.xml"
    v3.write_text('<root BTCPP_format="3" main_tree_to_execute="Main"><BehaviorTree ID="Main">'
                  '<Scripted name="a"/></BehaviorTree></root>')
    with pytest.raises(TreeError, match="BTCPP_format"):
        trees.load_tree(v3, registry)
    with pytest.raises(TreeError, match="no such tree file"):
        trees.load_tree("does_not_exist", registry)


def test_tree_nodes_model_lists_leaf_ports_and_detects_staleness(tmp_path):
    registry = trees.node_registry(Clock(), {"Scripted": Scripted})
    model = trees.tree_nodes_model(registry)
    (action,) = list(model)
    assert action.tag == "Action" and action.get("ID") == "Scripted"
    ports = {p.get("name"): p for p in action}
    assert ports["label"].tag == "input_port" and ports["label"].get("default") == "x"
    assert ports["label"].text == "a documented port"
    assert ports["ticks"].tag == "output_port" and ports["ticks"].get("type") == "int"
    path = _xml(tmp_path, '<Scripted name="a"/>')
    assert not trees.check_tree_nodes_model(path, registry)
    trees.write_tree_nodes_model(path, registry)
    assert trees.check_tree_nodes_model(path, registry)
    assert ET.parse(path).getroot().find("TreeNodesModel") is not None
    trees.load_tree(path, registry)  # the model does not disturb the parser


def test_sleep_runs_on_the_robot_clock(tmp_path):
    clock = Clock()
    tree = _build(tmp_path, '<Sequence name="s"><Sleep name="nap" msec="2000"/><Scripted name="after" script="S"/></Sequence>',
                  clock=clock)
    tree.tick()
    clock.t = 1.9
    tree.tick()
    assert tree.root.status == Status.RUNNING and "after" not in TICKS
    clock.t = 2.0
    tree.tick()
    assert tree.root.status == Status.SUCCESS and TICKS["after"] == 1


def test_the_tree_built_is_the_one_checked_not_the_file_read_again(tmp_path):
    """A file swapped in after the bounded check (issue 29, part 6) is never what is built."""
    registry = trees.node_registry(Clock(), {"Scripted": Scripted})
    path = _xml(tmp_path, '<Sequence name="seq"><Scripted name="checked" script="S"/></Sequence>')
    checked = trees.check_tree_file(path, registry)
    _xml(tmp_path, '<Sequence name="seq"><Scripted name="swapped" script="F"/>' + "<Sequence/>" * 3 + "</Sequence>")
    root = trees.build_tree(path, checked, registry)
    assert [n.name.rsplit(".", 1)[-1] for n in root.iterate()] == ["checked", "seq"]
