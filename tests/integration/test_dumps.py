"""tree.dot, tree.svg and snapshots.txt: labelled by node name, with legends, named after the tree."""

from __future__ import annotations

import shutil

import py_trees
import pytest
from py_trees.common import Status

from namo_bt import trees
from namo_bt.observe import dumps
from namo_bt.behaviours.btcpp import Sequence
from namo_bt.behaviours.registry import mission_leaves
from namo_bt.observe.recording import SnapshotLog


def _shipped(name: str = "namounc"):
    path = trees.resolve_tree_path(name)
    return trees.load_tree(path, trees.node_registry(lambda: 0.0, mission_leaves(context=None))), path


def _colliding():
    """Two leaves named ``bypass`` under different parents, named as py_trees' parser does."""
    a = Sequence("mission.a", children=[py_trees.behaviours.Success("mission.a.bypass")])
    b = Sequence("mission.b", children=[py_trees.behaviours.Success("mission.b.bypass"),
                                        py_trees.behaviours.Success("mission.b.wait")])
    return Sequence("mission", children=[a, b])


def test_labels_are_names_with_a_dotted_path_only_where_two_collide():
    labels = dumps.node_labels(_colliding())
    assert labels == {"mission": "mission", "mission.a": "a", "mission.b": "b",
                      "mission.a.bypass": "a.bypass", "mission.b.bypass": "b.bypass",
                      "mission.b.wait": "wait"}


def test_tree_dot_is_named_after_the_tree_and_labelled_by_node_name():
    root, path = _shipped()
    dot = dumps.tree_dot(root, trees.main_tree_id(path))
    assert dot.startswith('digraph "NAMOUnc" {') and "pastafarianism" not in dot
    assert 'label="follow_path\\nFollowPath"' in dot
    assert 'label="until_goal_reached\\nRetryUntilSuccessful"' in dot
    assert "navigate_or_handle_blockage.navigate" not in dot  # no dotted paths: no name collides
    assert "shapes: cyan octagon Fallback, orange box Sequence" in dot  # the legend line
    assert dot.count(" -> ") == sum(1 for _ in root.iterate()) - 1


class _Publisher:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)


def test_snapshots_name_the_nodes_and_explain_the_marks(tmp_path):
    root = _colliding()
    root.tick_once()
    with SnapshotLog(tmp_path / "snapshots.txt", _Publisher(), "Demo") as log:
        assert log.record(root, 1, 12.5, mission_time=2.5)
    text = (tmp_path / "snapshots.txt").read_text()
    assert text.startswith("# tree Demo:")
    assert "# status: [*] running, [✓] success, [✕] failure, [-] not ticked" in text
    assert "--- tick 1  t=2.50 s (robot clock 12.50 s) ---" in text
    assert "\n    {-} a [✓]\n        --> a.bypass [✓] -- success\n" in text
    assert "        --> wait [✓]" in text and "mission.b.wait" not in text


def test_retry_feedback_counts_attempts_in_words(tmp_path):
    path = tmp_path / "retry.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
                    '<RetryUntilSuccessful name="until" num_attempts="3">'
                    '<AlwaysFailure name="fails"/></RetryUntilSuccessful></BehaviorTree></root>')
    retry = trees.load_tree(path, trees.node_registry(lambda: 0.0))
    seen = []
    for _ in range(3):
        retry.tick_once()
        seen.append((retry.status, retry.feedback_message))
    assert seen == [(Status.RUNNING, "attempt 2 of at most 3"), (Status.RUNNING, "attempt 3 of at most 3"),
                    (Status.FAILURE, "all 3 attempts failed")]


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed (.ci/run installs it)")
def test_tree_svg_is_written_where_graphviz_is_installed(tmp_path):
    root, path = _shipped()
    said: list[str] = []
    assert dumps.write_tree_dot(root, "NAMOUnc", tmp_path / "tree.dot", say=said.append)
    assert said == [] and "follow_path" in (tmp_path / "tree.svg").read_text()
