"""Removals beside shelf corners on the realistic robot (drifting localisation, imperfect drive):
the approach, the back-out, the carry and the unload touch neither shelf nor wall nor another MO.

The MO stands in the south mouth of aisle 2-3, 8 cm from the corner of shelf 3; MOs at A and C
close the neighbouring aisles. ``priority_removal`` always removes, so every mission drives every
removal leg there (lockstep, seeded, real robot process).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from namo_bt.config import config_path
from namo_bt.mission import MissionOptions, run_mission

CORNER_MO = {"name": "K", "x": 2.95, "y": 0.30, "yaw": 0.0}  # its east face 8.5 cm from shelf 3


def _scenario(tmp_path: Path) -> Path:
    world = yaml.safe_load(config_path("worlds", "warehouse.yaml").read_text())
    world["name"] = "warehouse-corner"
    world["regions"].append(dict(CORNER_MO))
    (tmp_path / "warehouse-corner.yaml").write_text(yaml.safe_dump(world))
    mo = {"marker_id": 0, "size": 0.45, "success_rate": 0.9, "jitter_xy": 0.02, "jitter_yaw": 0.1, "mass": 40.0}
    scenario = {
        "name": "warehouse-corner-K", "world": str(tmp_path / "warehouse-corner.yaml"),
        "description": "an MO in the mouth of aisle 2-3 beside the corner of shelf 3",
        "time_limit": 300.0, "prior": {"alpha": 7.0, "beta": 3.0},
        "start": {"area": "south", "theta_min": 1.07, "theta_max": 2.07, "clearance": 0.45},
        "goal": {"area": "G", "clearance": 0.35, "tolerance": 0.3},
        "mos": [dict(mo, region="K", marker_id=2), dict(mo, region="A", marker_id=1),
                dict(mo, region="C", marker_id=3)],
    }
    path = tmp_path / "warehouse-corner-K.yaml"
    path.write_text(yaml.safe_dump(scenario))
    return path


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_removal_legs_beside_a_shelf_corner_touch_nothing(tmp_path, seed):
    report = run_mission(MissionOptions(scenario=str(_scenario(tmp_path)), strategy="priority_removal",
                                        seed=seed, out=tmp_path / "run", quiet=True)).report
    assert report["success"], report["reason"]
    removals = [d for d in report["decisions"] if d["choice"].startswith("remove")]
    assert removals, report["decisions"]
    legs = {leg["name"] for d in removals for leg in d["legs"]}
    assert {"approach", "load", "backout", "carry", "unload"} <= legs, legs
    assert report["collisions"] == 0, report["contacts"]
    assert report["localisation"]["p95_position_error"] >= 0.03  # the drifting localiser, not the ideal
