"""The robot's imperfections: a drifting localisation with an honest covariance, and a drive
that does not track its commands exactly (``robot.yaml`` localisation and base sections).

Both are on in the shipped robot-truth.yaml; ``configs/robot-truth-ideal.yaml`` is the white-noise
localiser and exact drive, which these tests also pin.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from namo_bt.transport import protocol as P
from namo_bt.config import config_path, load_robot_config
from namo_bt.world import load_scenario
from namo_sim.sensors import Localiser
from namo_sim.truth import load_truth_config

CHI2_2_95 = 5.991  # 95% quantile of chi-square with 2 degrees of freedom


def _errors(cfg, n: int, dt: float = 0.05, seed: int = 1) -> np.ndarray:
    loc = Localiser(cfg, np.random.default_rng(seed))
    out = []
    for k in range(n):
        x, y, th, cov = loc.estimate(1.0, 2.0, 0.5, k * dt)
        out.append((x - 1.0, y - 2.0, math.remainder(th - 0.5, 2 * math.pi)))
    return np.array(out), np.array(cov)


def _autocorrelation(e: np.ndarray, lag: int) -> float:
    return float(np.corrcoef(e[:-lag], e[lag:])[0, 1])


def _drifting(tau: float = 2.0, sigma: float = 0.04, sigma_theta: float = 0.02):
    cfg = load_truth_config()
    loc = replace(cfg.localisation, correlation_time=tau, sigma_xy=sigma, sigma_theta=sigma_theta)
    return replace(cfg, localisation=loc)


def test_the_drifting_error_is_correlated_over_its_correlation_time():
    e, _ = _errors(_drifting(tau=2.0), 40000)
    lag = 20  # 1 s at 20 Hz
    assert _autocorrelation(e[:, 0], lag) == pytest.approx(math.exp(-0.5), abs=0.06)
    assert _autocorrelation(e[:, 2], lag) == pytest.approx(math.exp(-0.5), abs=0.06)
    assert e[:, 0].std() == pytest.approx(0.04, rel=0.15)


def _ideal():
    return load_truth_config(config_path("robot-truth-ideal.yaml"))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_shipped_localiser_errs_like_a_real_one_over_a_mission(seed):
    # a 300 s mission at 20 Hz: the bands, on the shipped robot-truth.yaml
    e, cov = _errors(load_truth_config(), 6000, seed=seed)
    p95 = float(np.percentile(np.hypot(e[:, 0], e[:, 1]), 95))
    assert 0.05 <= p95 <= 0.15  # [m]
    p95_th = math.degrees(float(np.percentile(np.abs(e[:, 2]), 95)))
    assert 1.0 <= p95_th <= 3.0  # [deg]
    d2 = np.einsum("ij,jk,ik->i", e[:, :2], np.linalg.inv(cov[:2, :2]), e[:, :2])
    assert 0.85 <= float(np.mean(d2 <= CHI2_2_95)) <= 0.99
    assert _autocorrelation(e[:, 0], 20) > 0.5  # correlated over a second, not white


def test_the_localisers_score_is_what_it_published():
    loc = Localiser(load_truth_config(), np.random.default_rng(4))
    for k in range(400):
        loc.estimate(1.0, 2.0, 0.5, k * 0.05)
    e = np.array(loc.errors)
    score = loc.score()
    assert score["n"] == 400
    assert score["p95_position_error"] == pytest.approx(np.percentile(np.hypot(e[:, 0], e[:, 1]), 95), abs=1e-4)
    assert score["p95_heading_error"] == pytest.approx(np.percentile(np.abs(e[:, 2]), 95), abs=1e-5)
    d2 = np.einsum("ij,jk,ik->i", e[:, :2], np.linalg.inv(np.array(loc.cov)[:2, :2]), e[:, :2])
    assert score["inside_95"] == pytest.approx(np.mean(d2 <= CHI2_2_95), abs=1e-4)
    assert Localiser(load_truth_config(), np.random.default_rng(4)).score()["n"] == 0


def test_the_ideal_localiser_draws_a_fresh_error_every_message():
    cfg = _ideal()
    assert cfg.localisation.correlation_time == 0.0
    e, _ = _errors(cfg, 20000)
    assert abs(_autocorrelation(e[:, 0], 20)) < 0.05


def test_the_published_covariance_is_honest_about_the_drift():
    e, cov = _errors(_drifting(tau=2.0), 40000)
    inv = np.linalg.inv(cov[:2, :2])
    d2 = np.einsum("ij,jk,ik->i", e[:, :2], inv, e[:, :2])
    inside = float(np.mean(d2 <= CHI2_2_95))
    assert 0.90 <= inside <= 0.99  # the truth in the published 95% region
    p95 = float(np.percentile(np.hypot(e[:, 0], e[:, 1]), 95))
    assert 0.05 <= p95 <= 0.15  # 5-15 cm, the band for sigma 4 cm


def _drive(truth, seed: int, ticks: int = 40, v: float = 0.3) -> float:
    """Distance [m] the true base covers in ``ticks`` physics ticks of a constant command."""
    from namo_sim.engine import Simulator

    sim = Simulator(load_robot_config(), truth=truth)
    try:
        sim.reset(replace(load_scenario("warehouse-ABC"), mos=[]), seed)
        x0, y0, _ = sim.base.pose()
        for k in range(ticks):
            sim.on_cmd_vel(P.encode_cmd_vel(P.CmdVel(k, v, 0.0)))
            sim.step(0.05)
        x1, y1, _ = sim.base.pose()
        return math.hypot(x1 - x0, y1 - y0)
    finally:
        sim.close()


def test_the_exact_drive_covers_the_same_way_every_time_and_the_imperfect_one_does_not():
    exact = _ideal()
    assert exact.base.speed_scale_sigma == 0.0 and exact.base.yaw_rate_bias_sigma == 0.0
    a, b = _drive(exact, 1), _drive(exact, 2)
    assert a == pytest.approx(b, abs=1e-6)
    noisy = replace(exact, base=replace(exact.base, speed_scale_sigma=0.1, yaw_rate_bias_sigma=0.05))
    runs = [_drive(noisy, s) for s in (1, 2, 3)]
    assert max(runs) - min(runs) > 0.01  # each drive its own speed scale
    assert _drive(noisy, 2) == pytest.approx(runs[1], abs=1e-9)  # seeded: repeats exactly


def test_a_carried_mo_slows_the_robot_by_its_mass():
    from namo_sim.engine import Simulator

    cfg = _ideal()
    sim = Simulator(load_robot_config(), truth=replace(cfg, base=replace(cfg.base, slip_per_kg=0.004)))
    try:
        sim.reset(replace(load_scenario("warehouse-ABC"), mos=[]), 1)
        assert sim.base._tracked(0.3, 0.1) == pytest.approx((0.3, 0.1))  # nothing carried
        sim.base.load_mass = 40.0  # what the engine sets each tick while an MO of 40 kg is carried
        v, w = sim.base._tracked(0.3, 0.1)
        assert v == pytest.approx(0.3 * (1.0 - 0.004 * 40.0)) and w == pytest.approx(0.1)
    finally:
        sim.close()
