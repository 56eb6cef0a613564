"""A worker that fails ends the experiment with its error, at once: the driver does not wait for
a result that cannot come (found when a grid hung for good on a worker's ConfigError)."""

from __future__ import annotations

import threading

import pytest

from namo_bt.bench.experiments import Rows, _run_local
from namo_bt.bench.worker import Cell
from namo_bt.inputs import ConfigError


def test_a_worker_s_config_error_reaches_the_driver_as_a_config_error(tmp_path):
    bad = tmp_path / "estimators.yaml"
    bad.write_text("blockage: {k: not-a-number}\n")
    cells = [[Cell("overall", "room", "namounc", 0, 0)]]
    raised: list[BaseException] = []

    def drive():
        try:
            _run_local(cells, tmp_path / "out", str(bad), Rows(tmp_path / "out" / "results.csv"), lambda: None)
        except BaseException as e:  # noqa: BLE001 - the test looks at what came back
            raised.append(e)

    (tmp_path / "out").mkdir()
    t = threading.Thread(target=drive, daemon=True)
    t.start()
    t.join(120.0)
    assert not t.is_alive(), "the driver is still waiting for the failed worker"
    assert raised and isinstance(raised[0], ConfigError), raised
    assert str(bad) in str(raised[0])
    with pytest.raises(FileNotFoundError):
        (tmp_path / "out" / "results.csv").read_text()  # no row for the mission that failed
