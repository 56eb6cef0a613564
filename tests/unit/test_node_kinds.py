"""The one node-kind table (behaviours/btcpp.py NODE_KINDS): BT.CPP's type of every node the
registry builds, and the marks of the dumps, agree with what each user read before."""

from __future__ import annotations

import functools
import inspect

import py_trees
import pytest

from namo_bt import trees
from namo_bt.behaviours.btcpp import NODE_KINDS, btcpp_type, node_kind
from namo_bt.behaviours.registry import mission_leaves


def _classes():
    registry = trees.node_registry(lambda: 0.0, mission_leaves(context=None))
    return [e.func if isinstance(e, functools.partial) else e for e in registry.values()]


@pytest.mark.parametrize("cls", _classes(), ids=lambda c: c.__name__)
def test_btcpp_types_of_the_registry(cls):
    if issubclass(cls, py_trees.composites.Composite):
        assert btcpp_type(cls) == "Control"
    elif issubclass(cls, py_trees.decorators.Decorator):
        assert btcpp_type(cls) == "Decorator"
    else:
        assert btcpp_type(cls) == getattr(cls, "BT_KIND", "Action")
        assert node_kind(cls).name == "leaf"


def test_every_py_trees_composite_has_a_kind_of_its_own():
    """A composite must not fall through to the leaf row (it would be an Action to Groot2)."""
    composites = [c for _, c in inspect.getmembers(py_trees.composites, inspect.isclass)
                  if issubclass(c, py_trees.composites.Composite) and c is not py_trees.composites.Composite]
    assert composites
    for c in composites:
        assert node_kind(c).btcpp == "Control", c


def test_a_node_and_its_class_have_one_kind():
    node = py_trees.composites.Selector("f", memory=True)
    assert node_kind(node) is node_kind(type(node)) is NODE_KINDS[0]
    assert [k.mark for k in NODE_KINDS] == ["{o}", "{-}", "/_/", "-^-", "-->"]
    assert btcpp_type(py_trees.behaviours.Success("s")) == "Action"
