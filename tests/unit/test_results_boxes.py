"""``results_doc.boxes``: the box plots of the grid draw the missions that reached the goal and
count the failures (at 300 s) apart, so that an always-failing strategy (priority bypass in the
room) does not squash the others' boxes."""

from __future__ import annotations

from pathlib import Path

from namo_bt.bench.results_doc import FAILED_AT, boxes


def test_failures_are_counted_apart_from_the_boxes(tmp_path: Path):
    panels = {"room": {"namounc": [30.0, 34.0, 41.0, FAILED_AT], "priority_bypass": [FAILED_AT] * 5},
              "ABE": {"namounc": [26.0, 28.0, 47.0]}}
    ranges = boxes(tmp_path / "overall.png", "Overall comparison", panels)
    assert (tmp_path / "overall.png").stat().st_size > 0
    lo, hi = ranges["room"]
    assert lo < 30.0 and 41.0 < hi < 100.0, ranges  # the boxes' range, with headroom, not 300 s
    assert 47.0 < ranges["ABE"][1] < 60.0  # no failures: no headroom beyond matplotlib's margin


def test_nothing_to_draw_makes_no_picture(tmp_path: Path):
    assert boxes(tmp_path / "none.png", "empty", {"room": {"namounc": []}}) == {}
    assert not (tmp_path / "none.png").exists()
