"""The shipped trees: they load with the mission leaves, their TreeNodesModel is current, and the
NAMOUnc tree has the structure of design section 4."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import py_trees
import pytest

from namo_bt import trees
from namo_bt.behaviours.registry import LEAVES, mission_leaves
from namo_bt.trees import TreeError

SHIPPED = sorted(trees.trees_dir().glob("*.xml"))


def _registry():
    return trees.node_registry(lambda: 0.0, mission_leaves(context=None))


def test_the_four_strategy_trees_are_shipped():
    assert {p.stem for p in SHIPPED} >= {"namounc", "priority_bypass", "priority_removal", "random_choice"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_tree_loads_with_every_node_named(path):
    py_trees.blackboard.Blackboard.clear()
    root = trees.load_tree(path, _registry())
    names = [n.name for n in root.iterate()]
    assert len(names) == len(set(names))
    assert all(not n.startswith(("Sequence", "Fallback")) for n in names)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_tree_nodes_model_is_up_to_date(path):
    """Regenerate with namo_bt.trees.write_tree_nodes_model when a leaf's ports change."""
    assert trees.check_tree_nodes_model(path, trees.node_registry(lambda: 0.0, LEAVES)), (
        f"{path.name}: <TreeNodesModel> is stale")


def test_namounc_retries_the_load_m_times_then_bypasses():
    root = ET.parse(trees.trees_dir() / "namounc.xml").getroot()
    retry = root.find(".//RetryUntilSuccessful[@name='load_attempts']")
    assert retry is not None and retry.get("num_attempts") == "{max_attempts}"
    assert [c.tag for c in retry.find("Sequence")] == ["ApproachMO", "LoadMO"]
    choice = root.find(".//Fallback[@name='remove_or_bypass']")
    assert [c.get("name") for c in choice] == ["remove", "take_bypass"], "bypass after the removal fails"
    assert [c.tag for c in choice[1]] == ["MarkBypassed", "PlanPath"]
    assert choice[1][0].get("mo") == choice[1][1].get("bypass") == "{blocking_mo}"
    navigate = root.find(".//Parallel[@name='navigate']")
    assert [c.tag for c in navigate] == ["FollowPath", "DetectMOs"]


def test_an_unknown_decision_strategy_is_a_tree_error(tmp_path):
    text = (trees.trees_dir() / "random_choice.xml").read_text().replace('strategy="random"', 'strategy="coin"')
    bad = tmp_path / "coin.xml"
    bad.write_text(text)
    with pytest.raises(TreeError, match="strategy"):
        trees.load_tree(bad, _registry())
