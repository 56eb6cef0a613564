"""The executive knows of its robot only its spec and what it measured (issue 24, part 3).

``configs/robot.yaml`` (:class:`namo_bt.config.RobotConfig`) is the spec both processes read;
``configs/robot-truth.yaml`` (:class:`sim.truth.RobotTruth`) the simulator's truth, which only the
robot process reads. The import-linter contract in ``pyproject.toml`` keeps ``namo_bt`` from
importing ``sim``; these tests keep the executive from naming a truth field at all (by attribute
or by key, in code, not in prose), keep the two schemas disjoint, and check that an old robot.yaml
with a truth field is refused with a pointer to where the field went.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest
import yaml

from namo_bt import config
from namo_bt.config import ConfigError, RobotConfig, config_path
from namo_sim.truth import RobotTruth, load_truth_config

ROOT = Path(__file__).resolve().parents[2]


def _leaves(cls: type, prefix: str = "") -> dict[str, object]:
    """Dotted field names of a config dataclass, with their defaults."""
    out: dict[str, object] = {}
    for f in dataclasses.fields(cls):
        sub = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default  # type: ignore[misc]
        if dataclasses.is_dataclass(sub):
            out.update(_leaves(type(sub), f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = sub
    return out


TRUTH_FIELDS = _leaves(RobotTruth)
# names of truth fields no other schema of the project uses (a scenario's MO has its own
# ``jitter_xy``, the lidar's truth ``sigma`` is any std): the executive may name none of them
DISTINCT = {name.rsplit(".", 1)[1] for name in TRUTH_FIELDS} - {"jitter_xy", "sigma"}


def test_the_spec_and_the_truth_share_no_field():
    spec = _leaves(RobotConfig)
    assert TRUTH_FIELDS and spec
    assert not set(spec) & set(TRUTH_FIELDS)


def test_the_shipped_truth_is_the_realistic_robot_and_the_ideal_one_is_exact():
    truth = load_truth_config()
    assert truth.base.slip_per_kg == 0.004 and truth.base.speed_scale_sigma == 0.06
    assert truth.localisation.correlation_time == 2.5
    ideal = load_truth_config(config_path("robot-truth-ideal.yaml"))
    assert ideal.base.slip_per_kg == ideal.base.speed_scale_sigma == ideal.base.yaw_rate_bias_sigma == 0.0
    assert ideal.localisation.correlation_time == 0.0


@pytest.mark.parametrize("dotted", sorted(TRUTH_FIELDS))
def test_a_truth_field_in_robot_yaml_is_refused_with_where_it_went(tmp_path, dotted):
    data = yaml.safe_load(config_path("robot.yaml").read_text())
    section, key = dotted.split(".")
    data.setdefault(section, {})[key] = TRUTH_FIELDS[dotted]
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        config.load_robot_config(path)
    text = str(err.value)
    assert str(path) in text and dotted in text and "robot-truth.yaml" in text


def test_a_bad_truth_file_names_file_field_and_value(tmp_path):
    path = tmp_path / "truth.yaml"
    path.write_text("base:\n  slip_per_kg: 0.5\n")
    with pytest.raises(ConfigError) as err:
        load_truth_config(path)
    assert str(path) in str(err.value) and "base.slip_per_kg" in str(err.value) and "0.5" in str(err.value)


def _named_truth_fields(source: str, names: set[str] = DISTINCT) -> list[tuple[int, str]]:
    """(line, name) of every attribute access or string constant in ``source``'s code that
    names one of ``names`` (by default the distinct truth fields; docstrings and comments are
    prose, not code)."""
    tree = ast.parse(source)
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in names:
            found.append((node.lineno, node.attr))
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings
              and (node.value in names or (node.value.endswith("robot-truth.yaml") and " " not in node.value))):
            found.append((node.lineno, node.value))
    return found


def test_the_executive_names_no_truth_field():
    # namo_bt.config keeps the truth's names only to point an old robot.yaml at robot-truth.yaml
    allowed = {ROOT / "namo_bt" / "config.py"}
    hits = {str(p.relative_to(ROOT)): found for p in sorted((ROOT / "namo_bt").rglob("*.py"))
            if p not in allowed and (found := _named_truth_fields(p.read_text(encoding="utf-8")))}
    assert hits == {}


def test_only_the_informed_reference_and_the_evaluation_read_an_mos_true_success_rate():
    # A scenario file holds each MO's true SR, and the executive loads the scenario (for its map,
    # start and goal). The SR it decides with is its Beta belief; the true one may be read only
    # where the scenario draws it, by the informed reference (told the truth by definition) and
    # by the evaluation's picture of the report's truth block.
    allowed = {ROOT / "namo_bt" / p for p in ("world/scenario.py", "behaviours/reveal_truth.py",
                                               "observe/plots.py")}
    hits = {str(p.relative_to(ROOT)): found for p in sorted((ROOT / "namo_bt").rglob("*.py"))
            if p not in allowed and (found := _named_truth_fields(p.read_text(encoding="utf-8"), {"success_rate"}))}
    assert hits == {}
    assert _named_truth_fields("p = mo.success_rate\n", {"success_rate"}) == [(1, "success_rate")]


def test_the_scan_sees_a_truth_field_read():
    # the check above is only worth something if it finds a read: by attribute and by key
    assert _named_truth_fields("x = robot.base.slip_per_kg\n") == [(1, "slip_per_kg")]
    assert _named_truth_fields("x = cfg['localisation']['sigma_xy']\n") == [(1, "sigma_xy")]
    assert _named_truth_fields("p = config_path('robot-truth.yaml')\n") == [(1, "robot-truth.yaml")]
    assert _named_truth_fields('"""slip_per_kg in prose"""\n') == []
