"""The planner benchmark runs and reports p50/p99 (the target is measured, not asserted)."""

import pytest


def test_planner_query_times_smoke():
    pytest.importorskip("namo_bt.world")
    from namo_bt.bench.perf_planning import planner_query_times

    out = planner_query_times(n=3, warmup=1)
    assert set(out) >= {"p50", "p99"} and 0 < out["p50"] <= out["p99"]
    assert out["path_length_m"] > 10.0
