"""Stock search: the widths are checked a batch at a time, best first across batches, so the
batch size changes nothing; the width bar turns down the candidates beside a pillar and the
search goes on to the first wide enough one; the default path clearance is MO radius + robot
radius + 0.15 m, binding in the open room."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.stock import find_stock_pose
from test_plan_stock_search import APPROACH, MO, MO_R, PATH, RES, ROBOT_R, _search


def _pillared(**kw):
    occ = np.zeros((120, 200), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[24:28, 70:110] = True  # a 2 m long pillar at y 1.2 .. 1.4, below the best candidates
    static = OccupancyGrid(occ, RES, (0.0, 0.0))
    return find_stock_pose(static.inflate(ROBOT_R), static, MO, APPROACH, PATH, MO_R, ROBOT_R, **kw)


def test_candidates_beside_the_pillar_are_too_narrow_and_the_first_wide_one_is_taken():
    near = _pillared()
    assert near.y < 3.0  # without a width bar: the south side, between path and pillar
    wide = _pillared(min_width=5.0)
    assert wide.width >= 5.0 and not (3.5 <= wide.x <= 5.5 and wide.y < 3.0)  # not over the pillar
    assert wide.carry_distance + wide.path_distance > near.carry_distance + near.path_distance
    asked = []
    assert _pillared(min_width=5.0, accept=lambda s: asked.append(s) or True) == wide and len(asked) == 1


@pytest.mark.parametrize("batch", [1, 2, 7, 64])
def test_the_batch_size_does_not_change_the_stock_pose(batch):
    assert _pillared(min_width=5.0, batch=batch) == _pillared(min_width=5.0)
    assert _pillared(batch=batch) == _pillared()


def test_the_default_path_clearance_is_mo_radius_plus_robot_radius_plus_15_cm():
    default = _search()
    assert default.path_distance == pytest.approx(MO_R + ROBOT_R + 0.15)  # binding: as near the path as allowed
    assert _search(path_clearance=MO_R + ROBOT_R + 0.15) == default
    assert _search(path_clearance=MO_R + ROBOT_R + 0.2) != default
    assert _search(path_clearance=MO_R + ROBOT_R + 0.1) != default
