"""Design section 5: every public estimator name exists with its documented parameters."""

import inspect

import pytest

from namo_bt.estimators import blockage, bypass, decision, observation, removal
from namo_bt.estimators.interval import Interval

SIGNATURES = [
    (observation.observe, ["robot_pose", "robot_cov", "measurement", "measurement_cov"]),
    (observation.fuse, ["mean", "cov", "obs_mean", "obs_cov"]),
    (observation.belief_ellipse, ["mean", "cov", "confidence"]),
    (observation.Ellipse.contains, ["self", "points", "margin"]),
    (bypass.trajectory_features, ["poses"]),
    (bypass.BypassTimeModel.fit, ["self", "X", "y"]),
    (bypass.BypassTimeModel.predict, ["self", "X"]),
    (removal.expected_removal_cost, ["t_mo", "p_success", "max_attempts", "c_bypass"]),
    (removal.success_interval, ["alpha", "beta", "confidence"]),
    (removal.removal_cost_interval, ["t_mo", "alpha", "beta", "max_attempts", "c_bypass", "confidence"]),
    (removal.SuccessBelief.update, ["self", "success"]),
    (removal.SuccessBelief.interval, ["self", "confidence"]),
    (blockage.blockage_given_size, ["l_mo", "width", "robot_radius"]),
    (blockage.corridor_blockage, ["width", "robot_radius", "mu", "sigma", "rng"]),
    (blockage.trajectory_blockage, ["widths", "robot_radius", "mu", "sigma", "k", "free_area", "rng"]),
    (blockage.blockage_cost, ["p_block", "c_mo"]),
    (decision.laplace_utility, ["interval"]),
    (decision.decide, ["options"]),
]


@pytest.mark.parametrize("fn, params", SIGNATURES, ids=lambda v: getattr(v, "__qualname__", ""))
def test_signature_starts_with_the_design_parameters(fn, params):
    names = list(inspect.signature(fn).parameters)
    assert names[: len(params)] == params


def test_defaults_of_the_design():
    assert inspect.signature(observation.belief_ellipse).parameters["confidence"].default == 0.95
    assert inspect.signature(observation.Ellipse.contains).parameters["margin"].default == 0.0
    assert inspect.signature(removal.success_interval).parameters["confidence"].default == 0.95
    assert inspect.signature(blockage.corridor_blockage).parameters["rng"].default is None


def test_models_share_the_interface():
    for cls in (bypass.BypassTimeModel, bypass.AverageSpeedModel, bypass.TrapezoidModel):
        for name in ("fit", "predict", "interval", "intervals", "save", "load"):
            assert callable(getattr(cls, name)), (cls, name)


def test_interval_surface():
    iv = Interval(1.0, 3.0)
    assert iv.mid == 2.0 and (iv + iv) == Interval(2.0, 6.0) and (0.5 * iv) == Interval(0.5, 1.5)
    belief = removal.SuccessBelief(2.0, 2.0)
    assert isinstance(belief.interval(0.95), Interval) and belief.mean == 0.5
