"""``namo-bench soak``'s summary (issue 29): the RSS growth from the first sample (after mission
1) and after the warm-up (from the sample after mission ``WARMUP``), both to the last sample,
each against the 30 MB aim."""

from __future__ import annotations

from namo_bt.bench.soak import AIM_RSS_MB, WARMUP, _summary


def _sample(after: int, executive: float, robot: float = 100.0) -> dict:
    return {"after": after, "executive_rss_mb": executive, "executive_fds": 22,
            "robot_rss_mb": robot, "robot_fds": 19}


def _rows(n: int, wall=lambda i: 10.0, cpu=lambda i: 4.0) -> list[dict]:
    return [{"mission": i + 1, "seed": i % 20, "success": 1, "reason": "goal reached", "wall_time": wall(i),
             "mission_time": 30.0, "cpu_executive_s": cpu(i), "cpu_robot_s": 2.0} for i in range(n)]


def test_the_growth_is_given_from_mission_1_and_after_the_warm_up():
    # a warm-up that costs 51 MB, then 10 MB more over the rest
    samples = [_sample(1, 247.0), _sample(WARMUP, 298.0, 101.0), _sample(100, 290.0), _sample(200, 308.0, 104.0)]
    s = _summary(_rows(200), samples, "room", "namounc")
    assert s["warmup_missions"] == WARMUP == 20
    assert s["rss_growth_mb"] == {"executive": 61.0, "robot": 4.0}
    assert s["rss_growth_after_warmup_mb"] == {"executive": 10.0, "robot": 3.0}
    assert s["aims_met"]["rss"] is False and s["aims_met"]["rss_after_warmup"] is True
    over = [_sample(1, 247.0), _sample(WARMUP, 250.0), _sample(200, 250.0 + AIM_RSS_MB + 0.1)]
    assert _summary(_rows(200), over, "room", "namounc")["aims_met"]["rss_after_warmup"] is False


def test_no_warm_up_figure_before_a_sample_after_it_and_a_later_one():
    assert _summary(_rows(3), [_sample(1, 247.0), _sample(3, 250.0)], "room", "namounc")[
        "rss_growth_after_warmup_mb"] is None
    ends_at_warmup = [_sample(1, 247.0), _sample(WARMUP, 298.0)]
    assert _summary(_rows(WARMUP), ends_at_warmup, "room", "namounc")["rss_growth_after_warmup_mb"] is None


def test_the_speed_aims_compare_the_first_and_last_20_in_wall_and_in_cpu_time():
    """A busier machine at the end slows the wall time, not the CPU seconds a mission costs."""
    samples = [_sample(1, 247.0), _sample(200, 250.0)]
    busy_end = _summary(_rows(200, wall=lambda i: 12.0 if i >= 180 else 10.0), samples, "room", "namounc")
    assert busy_end["slowdown"] == 0.2 and busy_end["aims_met"]["speed"] is False
    assert busy_end["first_window_cpu_s"] == busy_end["last_window_cpu_s"] == 6.0  # both processes
    assert busy_end["cpu_slowdown"] == 0.0 and busy_end["aims_met"]["speed_cpu"] is True
    # the executive costs 0.7 s more a mission at the end: +11.7% of 6 s, past the 10% aim
    costlier = _summary(_rows(200, cpu=lambda i: 4.7 if i >= 180 else 4.0), samples, "room", "namounc")
    assert costlier["cpu_slowdown"] == 0.117 and costlier["aims_met"]["speed_cpu"] is False
    assert costlier["aims_met"]["speed"] is True  # the wall time alone did not see it
    # the windows are the first and the last 20, not all 200
    middle = _summary(_rows(200, cpu=lambda i: 9.0 if 20 <= i < 180 else 4.0), samples, "room", "namounc")
    assert middle["cpu_slowdown"] == 0.0
