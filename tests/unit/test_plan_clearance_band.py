"""The clearance band on hand-made grids: a path along a wall is moved off it to the band and
no farther, its ends stay where they are, a passage narrower than twice the band pulls both
sides towards its middle alike, a path with room to spare or no band is left alone, and the
clearance read at points is the distance to the occupied cells' edge."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.clearance import DEFAULT_BAND, _field, clearance_at, clearance_field, keep_clear
from namo_bt.planning.collision import polyline_free
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.paths import resample

RES = 0.05  # [m]


def _wall() -> OccupancyGrid:
    occ = np.zeros((40, 100), bool)
    occ[0:10, :] = True  # the floor's edge at y = 0.5
    return OccupancyGrid(occ, RES)


def _passage() -> OccupancyGrid:
    occ = np.zeros((40, 100), bool)
    occ[0:10, :] = True
    occ[13:, :] = True  # free y 0.5 .. 0.65: the middle is 7.5 cm from each side
    return OccupancyGrid(occ, RES)


ALONG = np.array([[0.3, 0.53], [4.0, 0.53]])  # 3 cm off the wall


def test_a_path_along_a_wall_is_moved_off_it_to_the_band():
    g = _wall()
    out = keep_clear(g, ALONG)
    assert polyline_free(g, out)
    dense = resample(out, 0.01)
    inner = dense[(dense[:, 0] > 0.3 + 0.15 + 0.4) & (dense[:, 0] < 4.0 - 0.15 - 0.4)]
    c = clearance_at(g, inner)
    assert c.min() >= DEFAULT_BAND  # the band kept
    assert c.max() <= DEFAULT_BAND + RES / 2  # and no farther than a cell's quantisation
    # the band's own value: a wider band moves it farther
    wide = resample(keep_clear(g, ALONG, band=0.2), 0.01)
    assert clearance_at(g, wide[(wide[:, 0] > 1.5) & (wide[:, 0] < 2.8)]).min() >= 0.2 - RES / 2
    # Douglas-Peucker: the straight stretch is two vertices, not one a cell
    assert len(out) <= 8


def test_the_first_and_last_end_keep_metres_stay_where_they_are():
    g = _wall()
    out = keep_clear(g, ALONG)
    assert out[0].tolist() == [0.3, 0.53] and out[-1].tolist() == [4.0, 0.53]
    # the samples within 0.15 m of an end are not pushed (the resampled ones after them are
    # measured along the pushed path, so only the first pass's are exactly on the line)
    assert out[1].tolist() == [0.4, 0.53] and out[-2].tolist() == pytest.approx([3.894, 0.53], abs=1e-3)
    longer = keep_clear(g, ALONG, end_keep=0.5)
    assert longer[1].tolist() == pytest.approx([0.8, 0.53])  # moved only past 0.5 m
    assert longer[-2].tolist() == pytest.approx([3.544, 0.53], abs=1e-3)  # and 0.5 m before the end
    assert (longer[2:-2, 1] > 0.56).all()


def test_the_samples_are_a_step_apart():
    g = _wall()
    # one sample a cell by default; with a 0.2 m step the first pushed sample is 0.2 m along
    assert keep_clear(g, ALONG)[2][0] < 0.3 + 0.2
    coarse = keep_clear(g, ALONG, step=0.2)
    assert coarse[1][0] == pytest.approx(0.5, abs=1e-3) and coarse[1][1] > 0.53


def test_a_passage_narrower_than_twice_the_band_pulls_both_sides_to_its_middle_alike():
    g = _passage()
    middle = 0.575
    ys = []
    for y in (0.52, 2 * middle - 0.52):
        out = keep_clear(g, np.array([[0.3, y], [4.0, y]]))
        assert polyline_free(g, out)
        dense = resample(out, 0.01)
        inner = dense[(dense[:, 0] > 1.0) & (dense[:, 0] < 3.3), 1]
        assert np.abs(inner - middle).max() < abs(y - middle) - 0.02  # towards the ridge
        ys.append(inner)
    assert np.allclose(ys[0], 2 * middle - ys[1], atol=1e-9)  # mirror images
    centred = np.array([[0.3, middle], [4.0, middle]])
    assert np.array_equal(keep_clear(g, centred), centred)  # on the ridge: nothing to gain


def test_a_path_with_room_to_spare_or_no_band_is_left_alone():
    g = _wall()
    clear = np.array([[0.3, 1.2], [2.0, 1.3], [4.0, 1.2]])
    assert np.array_equal(keep_clear(g, clear), clear)
    assert np.array_equal(keep_clear(g, ALONG, band=0.0), ALONG)
    assert np.array_equal(keep_clear(g, ALONG, band=-0.1), ALONG)
    assert np.array_equal(keep_clear(g, ALONG[:1]), ALONG[:1])
    assert keep_clear(g, [0.3, 0.53, 4.0, 0.53]).shape[1] == 2  # flat (x, y, x, y) is read as points
    # a path whose samples are all within end_keep of an end is not moved
    short = np.array([[1.0, 0.53], [1.25, 0.53]])
    assert np.array_equal(keep_clear(g, short), short)
    # samples off the map are not moved (the band needs the field there)
    off = np.array([[-1.0, 0.53], [-0.2, 0.53]])
    assert np.array_equal(keep_clear(g, off), off)


def test_clearance_at_points_is_the_distance_to_the_occupied_cells_edge():
    g = _wall()
    pts = np.array([[1.0, 0.525], [1.0, 0.61], [1.0, 0.45], [-0.1, 1.0], [1.0, 2.5]])
    assert clearance_at(g, pts) == pytest.approx([0.025, 0.125, 0.0, 0.0, 0.0])  # in, in, wall, off, off
    assert clearance_at(g, np.array([[2.03, 1.49]]))[0] == pytest.approx(1.475 - 0.5)


def test_the_field_is_computed_once_per_grid():
    g = _wall()
    first = clearance_field(g)
    again = clearance_field(g)
    assert all(a is b for a, b in zip(first, again, strict=True))
    assert _field(g).farthest == pytest.approx(float(first[0].max()))
    assert _field(g).farthest == pytest.approx(1.5)  # the top row's centre, 30 cells above row 9's
