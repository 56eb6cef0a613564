"""Hypothesis-generated tree, scenario and config files never produce a traceback: each loads or
raises ConfigError (the commands' exit 2) naming the file."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from namo_bt import trees
from namo_bt import world as W
from namo_bt.behaviours.registry import mission_leaves
from namo_bt.config import ConfigError, EstimatorConfig, config_path, from_mapping

REGISTRY = trees.node_registry(lambda: 0.0, mission_leaves(context=None))
TAGS = sorted(REGISTRY) + ["SubTree", "Bogus", "sequence", "Retry"]
ATTRS = ["name", "num_attempts", "msec", "path", "choice", "strategy", "target", "ID", "timeout",
         "success_count", "blocking_mo", "horizon"]
VALUES = st.one_of(st.sampled_from(["{path}", "{x}", "5", "-1", "laplace", "1e9", "", "{", "a.b"]),
                   st.text(max_size=6))


def _element(depth: int):
    leaf = st.builds(lambda tag, attrs: (tag, attrs, []), st.sampled_from(TAGS),
                     st.dictionaries(st.sampled_from(ATTRS), VALUES, max_size=3))
    if depth == 0:
        return leaf
    return st.one_of(leaf, st.builds(lambda tag, attrs, kids: (tag, attrs, kids),
                                     st.sampled_from(TAGS),
                                     st.dictionaries(st.sampled_from(ATTRS), VALUES, max_size=3),
                                     st.lists(_element(depth - 1), max_size=3)))


def _xml(node) -> ET.Element:
    tag, attrs, kids = node
    e = ET.Element(tag, attrs)
    e.extend(_xml(k) for k in kids)
    return e


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(body=_element(3), main=st.sampled_from(["Main", "Other"]), fmt=st.sampled_from(["4", "3"]),
       cut=st.integers(0, 40))
def test_generated_trees_load_or_raise_a_tree_error(tmp_path, body, main, fmt, cut):
    root = ET.Element("root", {"BTCPP_format": fmt, "main_tree_to_execute": main})
    ET.SubElement(root, "BehaviorTree", {"ID": "Main"}).append(_xml(body))
    text = ET.tostring(root, encoding="unicode")
    if cut:
        text = text[: max(1, len(text) - cut)]  # truncated files too
    path = tmp_path / "generated.xml"
    path.write_text(text)
    try:
        trees.load_tree(path, REGISTRY)
    except ConfigError as err:
        assert "generated.xml" in str(err)


_yaml_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-5, 60), st.floats(allow_nan=True),
              st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["name", "world", "start", "goal", "mos", "prior", "time_limit", "extends",
                            "nonsense"]),
       sub=st.one_of(st.none(), st.sampled_from(["area", "region", "marker_id", "success_rate", "alpha"])),
       value=_yaml_values)
def test_generated_scenarios_load_or_raise_a_config_error(tmp_path, key, sub, value):
    data = yaml.safe_load(config_path("scenarios", "warehouse-AB.yaml").read_text())
    if sub is None or not isinstance(data.get(key), (dict, list)):
        data[key] = value
    elif isinstance(data[key], dict):
        data[key][sub] = value
    else:
        data[key][0] = dict(data[key][0], **{sub: value}) if isinstance(data[key][0], dict) else value
    path = tmp_path / "generated.yaml"
    path.write_text(yaml.safe_dump(data))
    try:
        W.draw_mission(W.load_scenario(path), 0)
    except ConfigError as err:
        assert "generated.yaml" in str(err)


@settings(max_examples=100, deadline=None)
@given(data=st.dictionaries(st.sampled_from(["confidence", "max_attempts", "blockage", "mo_size", "prior",
                                             "mission", "x"]), _yaml_values, max_size=4))
def test_generated_estimator_configs_load_or_raise_a_config_error(data):
    try:
        from_mapping(EstimatorConfig, data, "generated.yaml")
    except ConfigError as err:
        assert "generated.yaml" in str(err)
