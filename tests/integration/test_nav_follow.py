"""The path follower drives the simulated robot to planned goals in the warehouse without contacts;
the shipped bypass-time model's intervals cover about 95% of held-out drive durations."""

from __future__ import annotations

import numpy as np

from namo_bt import world as W
from namo_bt.bench.collect import COLLECT_SCENARIO, CONTROL_DT, drive_path, read_segments
from namo_bt.bench.regression import DATA_DIR
from namo_bt.config import load_robot_config
from namo_bt.control import FollowerParams
from namo_bt.transport.namo_wire import namo_link
from namo_bt.mission import TruthRecorder, load_bypass_model
from namo_bt.planning.paths import GridPlanner
from namo_bt.robot_process import start_robot_process


def test_twenty_seeded_warehouse_drives_arrive_with_zero_contacts():
    robot = load_robot_config()
    grid = W.rasterise("warehouse")
    planner = GridPlanner(grid.inflate(robot.base.radius + 0.1))
    rows, cols = np.nonzero(~planner.grid.occupied)
    free_xy = grid.cell_to_world(rows, cols)
    params = FollowerParams.from_robot(robot.base)
    rng = np.random.default_rng(2026)
    results = []
    with start_robot_process(COLLECT_SCENARIO, seed=7) as proc, namo_link(proc.endpoint) as link:
        truth = TruthRecorder(link.session, link.robot)
        assert link.wait_ready(20.0, step=CONTROL_DT), proc.log_tail()
        for _ in range(20):
            pose = link.snapshot().pose
            here = np.array([pose.x, pose.y])
            d = planner.distances_from(here)[rows, cols]
            goal = free_xy[rng.choice(np.flatnonzero(np.isfinite(d) & (d > 3.0)))]
            path = planner.plan(here, goal)
            assert path is not None
            arrived, duration = drive_path(link, path.vertices, params, 120.0)
            end = link.snapshot().pose
            results.append((arrived, float(np.hypot(end.x - goal[0], end.y - goal[1])), duration))
        assert truth.wait_for(link.step(CONTROL_DT))
        contacts = truth.contacts()
    assert all(r[0] for r in results), results
    assert max(r[1] for r in results) <= params.goal_tolerance + 0.05
    assert contacts == 0, truth.collisions


def test_shipped_model_intervals_cover_about_95_percent_of_held_out_drives():
    model = load_bypass_model()
    X, y = read_segments(DATA_DIR / "bypass_test.csv")
    mean, std = model.predict(X)
    inside = np.abs(y - mean) <= 2.0 * std
    assert len(y) >= 600
    # binomial 99% band around the nominal 95.45% for n samples
    p, n = 0.9545, len(y)
    half = 2.576 * np.sqrt(p * (1 - p) / n)
    assert p - half - 0.02 <= inside.mean() <= 1.0, inside.mean()


def test_glr_beats_both_baselines_on_the_committed_data(tmp_path):
    from namo_bt.bench.regression import run_regression

    s = run_regression(tmp_path)
    assert s["n_train"] >= 1500 and s["n_test"] >= 600
    glr, avg, trap = s["glr"], s["average_speed"], s["trapezoid"]
    assert glr["median_abs_error"] <= 0.5 * avg["median_abs_error"]
    assert glr["median_abs_error"] < trap["median_abs_error"]
    assert glr["iqr"] < avg["iqr"] and glr["iqr"] < trap["iqr"]
    assert (tmp_path / "regression_abs_error.png").stat().st_size > 1000
    assert "| GLR |" in (tmp_path / "summary.md").read_text()
