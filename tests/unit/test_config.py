"""The validated configuration: shipped files load; every kind of bad input names file, field, value."""

from __future__ import annotations

import dataclasses

import math
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt import config
from namo_bt.config import ConfigError, EstimatorConfig, RobotConfig


def _write(tmp_path: Path, name: str, data) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _shipped(name: str) -> dict:
    return yaml.safe_load(config.config_path(name).read_text())


def test_shipped_files_load_with_the_papers_values():
    est = config.load_estimator_config()
    assert est.confidence == 0.95
    assert est.max_attempts == 5
    assert est.mission.time_limit == 300.0
    robot = config.load_robot_config()
    assert 0.25 <= robot.base.radius <= 0.35
    assert robot.lidar.rays == 360
    assert (robot.camera.width, robot.camera.height) == (320, 240)


def test_shipped_files_state_every_field():
    """The YAML files are the reference: each dataclass field appears in them explicitly."""
    from namo_sim.truth import RobotTruth

    for name, cls in (("robot.yaml", RobotConfig), ("estimators.yaml", EstimatorConfig),
                      ("robot-truth.yaml", RobotTruth)):
        loaded = config.from_mapping(cls, _shipped(name), name)
        assert loaded == config.load(cls, config.config_path(name))
        data = _shipped(name)
        assert set(data) == {f.name for f in dataclasses.fields(cls)}, name
        for section, value in data.items():
            if isinstance(value, dict):
                sub = getattr(loaded, section)
                # fields only: a schema's MOVED (ClassVar) names where an old key went
                assert set(value) == {f.name for f in dataclasses.fields(type(sub))}, (name, section)


def test_unknown_key_names_file_field_and_value(tmp_path):
    data = _shipped("robot.yaml")
    data["base"]["wheel_count"] = 4
    path = _write(tmp_path, "robot.yaml", data)
    with pytest.raises(ConfigError) as err:
        config.load_robot_config(path)
    assert err.value.field == "base.wheel_count"
    assert err.value.value == 4
    assert str(path) in str(err.value) and "unknown key" in str(err.value)


def test_wrong_type_is_rejected(tmp_path):
    data = _shipped("estimators.yaml")
    data["max_attempts"] = "five"
    with pytest.raises(ConfigError) as err:
        config.load_estimator_config(_write(tmp_path, "e.yaml", data))
    assert err.value.field == "max_attempts" and err.value.value == "five"


def test_bool_is_not_a_number(tmp_path):
    data = _shipped("robot.yaml")
    data["lidar"]["rays"] = True
    with pytest.raises(ConfigError, match="lidar.rays"):
        config.load_robot_config(_write(tmp_path, "r.yaml", data))


@pytest.mark.parametrize(
    "section,key,value",
    [
        ("base", "radius", 0.0),
        ("base", "radius", -0.3),
        ("base", "max_linear_speed", math.inf),
        ("camera", "width", 8),
        ("lidar", "range_min", 50.0),
        ("link", "grace", -1.0),
        ("link", "grace", math.inf),
        ("link", "grace", 601.0),
        ("link", "grace", "3 s"),
        ("link", "grace", True),
    ],
)
def test_out_of_range_robot_values(tmp_path, section, key, value):
    data = _shipped("robot.yaml")
    data[section][key] = value
    with pytest.raises(ConfigError) as err:
        config.load_robot_config(_write(tmp_path, "r.yaml", data))
    assert err.value.field == f"{section}.{key}"


@pytest.mark.parametrize("value", [0.0, 1.0, 1.5, -0.1, float("nan")])
def test_confidence_must_lie_in_the_open_unit_interval(tmp_path, value):
    data = _shipped("estimators.yaml")
    data["confidence"] = value
    with pytest.raises(ConfigError) as err:
        config.load_estimator_config(_write(tmp_path, "e.yaml", data))
    assert err.value.field == "confidence"


def test_malformed_yaml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="malformed YAML"):
        config.load_robot_config(_write(tmp_path, "bad.yaml", "base: [1, 2\n"))
    with pytest.raises(ConfigError, match="cannot read"):
        config.load_robot_config(tmp_path / "absent.yaml")
    with pytest.raises(ConfigError, match="expected a mapping"):
        config.load_robot_config(_write(tmp_path, "list.yaml", "- 1\n- 2\n"))


def test_partial_file_keeps_defaults(tmp_path):
    cfg = config.load_estimator_config(_write(tmp_path, "e.yaml", {"max_attempts": 3}))
    assert cfg.max_attempts == 3 and cfg.confidence == 0.95


_yaml_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
    st.text(max_size=8),
)
_yaml_values = st.recursive(
    _yaml_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8,
)


@settings(max_examples=150, deadline=None)
@given(section=st.sampled_from(["base", "lidar", "camera", "localisation", "nonsense"]),
       key=st.text(max_size=12), value=_yaml_values)
def test_any_mutation_either_loads_or_raises_config_error(section, key, value):
    """No input produces anything but a valid config or a ConfigError (never a traceback)."""
    data = _shipped("robot.yaml")
    data.setdefault(section, {})
    if isinstance(data[section], dict):
        data[section][key] = value
    try:
        cfg = config.from_mapping(RobotConfig, data, "robot.yaml")
    except ConfigError as err:
        assert "robot.yaml" in str(err)
    else:
        assert isinstance(cfg, RobotConfig)
