"""The drive model: the loaded slowdown and back-out spread the executive measured of its robot
(``namo_bt/models/drive_model.json``, written by ``namo-bench collect --drives loaded``)."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt.bench.collect_loaded import MIN_SEED, Pair, estimate
from namo_bt.config import ConfigError
from namo_bt.pricing.costs import CostSettings
from namo_bt.pricing.drive_model import DEFAULT_DRIVE_MODEL, DriveModel, load_drive_model


def _pair(seed: int, unloaded: float, slowdown: float, spec: float, back_ratio: float) -> Pair:
    return Pair(seed, 0.5, spec, spec, spec * back_ratio, 2.0, unloaded, unloaded * slowdown, True)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 2.0), st.floats(0.8, 2.0),
       st.lists(st.floats(1.0, 30.0), min_size=3, max_size=30), st.floats(1.0, 5.0))
def test_the_estimate_recovers_a_slowdown_and_back_out_ratio_it_was_given(slowdown, ratio, unloaded, spec):
    pairs = [_pair(MIN_SEED + i, u, slowdown, spec, ratio) for i, u in enumerate(unloaded)]
    fig = estimate(pairs)
    assert fig["loaded_slowdown"] == pytest.approx(slowdown, abs=1e-4)
    lo, hi = fig["loaded_slowdown_ci"]
    assert lo - 1e-4 <= slowdown <= hi + 1e-4
    # every back-out the same ratio: no spread
    assert fig["backout_ratio_lo"] == pytest.approx(ratio, abs=1e-4)
    assert fig["backout_ratio_hi"] == pytest.approx(ratio, abs=1e-4)
    assert fig["n"] == len(pairs)


def test_the_back_out_spread_is_two_sd_of_the_measured_ratios_and_unfinished_pairs_do_not_count():
    ratios = [1.1, 1.2, 1.3, 1.4]
    pairs = [_pair(MIN_SEED + i, 10.0, 1.2, 2.0, r) for i, r in enumerate(ratios)]
    pairs.append(Pair(MIN_SEED + 9, 0.5, 2.0, 2.0, 99.0, 2.0, 10.0, 99.0, False))  # stuck: left out
    fig = estimate(pairs)
    mean = sum(ratios) / 4
    sd = math.sqrt(sum((r - mean) ** 2 for r in ratios) / 3)
    assert fig["backout_ratio_mean"] == pytest.approx(mean, abs=1e-4)
    assert fig["backout_ratio_lo"] == pytest.approx(mean - 2 * sd, abs=1e-4)
    assert fig["backout_ratio_hi"] == pytest.approx(mean + 2 * sd, abs=1e-4)
    assert fig["n"] == 4 and fig["loaded_slowdown"] == pytest.approx(1.2, abs=1e-4)


def test_the_back_out_interval_scales_the_spec_time():
    m = DriveModel(loaded_slowdown=1.2, backout_ratio_lo=1.1, backout_ratio_hi=1.5, backout_ratio_mean=1.3)
    iv = m.backout(4.0)
    assert (iv.lo, iv.hi) == pytest.approx((4.4, 6.0))


def test_the_shipped_model_is_measured_on_seeds_apart_from_the_protocols_and_names_its_source():
    m = load_drive_model()
    assert m.source.command.startswith("namo-bench collect --drives loaded")
    assert m.source.seeds and min(m.source.seeds) >= MIN_SEED and m.source.n == len(m.source.seeds) >= 20
    assert len(m.source.date) == 10 and m.mass > 0.0
    assert m.loaded_slowdown > 1.0 and m.backout_ratio_lo <= m.backout_ratio_mean <= m.backout_ratio_hi
    assert m.loaded_slowdown_ci[0] <= m.loaded_slowdown <= m.loaded_slowdown_ci[1]
    # and the pricing reads it when it is given no other
    assert CostSettings(None, 5, 0.95, 300.0).drive == m


@pytest.mark.parametrize("field,value,needle", [
    ("loaded_slowdown", -1.0, "must be >= 0.5"),
    ("backout_ratio_lo", 2.0, "must be <= backout_ratio_hi"),
    ("mass", "heavy", "expected float"),
    ("slip_per_kg", 0.004, "unknown key"),
])
def test_a_bad_drive_model_names_file_field_and_value(tmp_path, field, value, needle):
    data = json.loads(DEFAULT_DRIVE_MODEL.read_text())
    data[field] = value
    path = tmp_path / "drive_model.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as err:
        load_drive_model(path)
    text = str(err.value)
    assert str(path) in text and field in text and str(value) in text and needle in text


def test_a_missing_drive_model_says_how_to_make_one(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_drive_model(tmp_path / "none.json")
    assert "namo-bench collect --drives loaded" in str(err.value)
