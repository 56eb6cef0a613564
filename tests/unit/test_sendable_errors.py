"""An experiment worker's error reaches its driver: ConfigError and TreeError survive the pickle
that multiprocessing sends them in, and one that would not is sent as a RuntimeError instead (a
result the pool cannot rebuild kills its result thread and leaves the driver waiting for good)."""

from __future__ import annotations

import pickle

from namo_bt.bench.experiments import sendable
from namo_bt.inputs import ConfigError
from namo_bt.trees import TreeError


def test_a_config_error_keeps_its_file_field_value_and_problem_through_a_pickle():
    e = ConfigError("configs/robot.yaml", "camera.mount_x", [0.31], "unknown field")
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is ConfigError
    assert (back.file, back.field, back.value, back.problem) == (e.file, e.field, e.value, e.problem)
    assert str(back) == str(e) == "configs/robot.yaml: camera.mount_x: unknown field (got [0.31])"


def test_a_tree_error_comes_back_a_tree_error():
    e = TreeError("trees/namounc.xml", "Decide", "unknown port", "crit")
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is TreeError and back.field == "Decide" and back.value == "crit"
    assert str(back) == str(e)


class _NeedsTwo(Exception):
    def __init__(self, a, b):
        super().__init__(f"{a} and {b}")


def test_an_error_that_does_not_unpickle_is_sent_as_a_runtime_error_with_its_type_and_message():
    out = sendable(_NeedsTwo(1, 2))
    assert type(out) is RuntimeError and str(out) == "_NeedsTwo: 1 and 2"
    pickle.loads(pickle.dumps(out))


def test_an_error_that_unpickles_is_sent_as_it_is():
    e = ConfigError("scenario.yaml", "goal.area", "nowhere", "no such area")
    assert sendable(e) is e
    v = ValueError("plain")
    assert sendable(v) is v
