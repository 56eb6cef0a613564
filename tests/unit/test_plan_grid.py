"""Occupancy grid: map_server I/O (row flip), world<->cell, exact inflation, belief regions."""

from __future__ import annotations


import cv2
import numpy as np
import pytest

from namo_bt.config import ConfigError
from namo_bt.estimators.observation import Ellipse, belief_ellipse
from namo_bt.planning.grid import (
    OccupancyGrid,
    disc_kernel,
    draw_regions,
    inflate,
    load_map,
    region_mask,
    save_map,
)


def _asymmetric_grid() -> OccupancyGrid:
    occ = np.zeros((6, 9), bool)
    occ[0, 0] = True  # south-west corner cell
    occ[5, 8] = True  # north-east
    occ[2, 4:7] = True
    return OccupancyGrid(occ, 0.1, (-1.0, 2.0))


def test_world_cell_roundtrip_and_convention():
    g = _asymmetric_grid()
    rows, cols = g.world_to_cell([[-1.0 + 1e-9, 2.0 + 1e-9], [-0.05, 2.55], [-1.0 + 0.89, 2.0 + 0.59]])
    assert rows.tolist() == [0, 5, 5] and cols.tolist() == [0, 9, 8]
    rr, cc = np.mgrid[0:6, 0:9]
    xy = g.cell_to_world(rr.ravel(), cc.ravel())
    r2, c2 = g.world_to_cell(xy)
    assert np.array_equal(r2, rr.ravel()) and np.array_equal(c2, cc.ravel())
    assert np.allclose(xy[0], [-0.95, 2.05])
    # y grows with the row index
    assert g.is_occupied([[-0.95, 2.05]])[0] and g.is_occupied([[-1.0 + 0.85, 2.0 + 0.55]])[0]
    assert g.is_occupied([[-5.0, 0.0]])[0]  # outside counts as occupied


def test_map_server_roundtrip_flips_rows(tmp_path):
    g = _asymmetric_grid()
    save_map(g, tmp_path / "m.yaml")
    img = cv2.imread(str(tmp_path / "m.pgm"), cv2.IMREAD_UNCHANGED)
    # image row 0 is the TOP (north): the north-east occupied cell is the image's top-right pixel
    assert img[0, 8] == 0 and img[5, 0] == 0 and img[0, 0] == 254
    back = load_map(tmp_path / "m.yaml")
    assert np.array_equal(back.occupied, g.occupied)
    assert back.resolution == pytest.approx(0.1) and back.origin == pytest.approx((-1.0, 2.0))


def test_load_png_negate_thresholds_and_unknown(tmp_path):
    img = np.full((3, 4), 254, np.uint8)
    img[0, 0] = 0  # occupied (top-left = north-west)
    img[1, 1] = 205  # unknown -> occupied for planning
    img[2, 3] = 100  # p = 0.61: between the thresholds -> unknown
    cv2.imwrite(str(tmp_path / "a.png"), img)
    (tmp_path / "a.yaml").write_text(
        "image: a.png\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    g = load_map(tmp_path / "a.yaml")
    expect = np.zeros((3, 4), bool)
    expect[2, 0] = expect[1, 1] = expect[0, 3] = True
    assert np.array_equal(g.occupied, expect)
    # negate: 1 swaps black and white
    (tmp_path / "b.yaml").write_text(
        "image: a.png\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    gn = load_map(tmp_path / "b.yaml")
    assert gn.occupied[2, 0] == False and gn.occupied[0, 0] == True  # noqa: E712


def test_world_map_files_load_like_rasterise(tmp_path):
    world = pytest.importorskip("namo_bt.world")
    for name in world.list_worlds():
        grid = world.rasterise(name)
        _, yaml_path = world.write_world_map(name, tmp_path / name)
        g = load_map(yaml_path)
        assert np.array_equal(g.occupied, grid.occupied), name
        assert g.origin == grid.origin and g.resolution == grid.resolution
        _, png_yaml = world.write_world_map(name, tmp_path / f"{name}_png", image_format="png")
        assert np.array_equal(load_map(png_yaml).occupied, g.occupied)


@pytest.mark.parametrize(
    "text, field",
    [
        ("resolution: 0.1\norigin: [0, 0, 0]\n", "image"),
        ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0.5]\n", "origin"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 2\n", "negate"),
        ("image: missing.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "image"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfoo: 1\n", "foo"),
        ("image: [\n", ""),
    ],
)
def test_bad_map_files_raise_config_error(tmp_path, text, field):
    save_map(_asymmetric_grid(), tmp_path / "good.yaml", image_name="m.pgm")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    assert err.value.field == field
    assert err.value.file == str(bad)


def test_unreadable_image_raises(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"not an image")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(ConfigError):
        load_map(tmp_path / "m.yaml")


def _brute_inflate(occ: np.ndarray, radius_cells: float) -> np.ndarray:
    obst = np.argwhere(occ)
    rr, cc = np.mgrid[0 : occ.shape[0], 0 : occ.shape[1]]
    cells = np.stack([rr.ravel(), cc.ravel()], axis=1)
    if len(obst) == 0:
        return np.zeros_like(occ)
    d2 = ((cells[:, None, :] - obst[None, :, :]) ** 2).sum(axis=2).min(axis=1)
    return (d2 <= radius_cells**2 + 1e-9).reshape(occ.shape)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("radius", [0.0, 0.05, 0.12, 0.3, 0.33])
def test_inflation_equals_brute_force(seed, radius):
    rng = np.random.default_rng(seed)
    occ = rng.random((37, 41)) < 0.03
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    got = inflate(g, radius).occupied
    assert np.array_equal(got, _brute_inflate(occ, radius / 0.05))


def test_disc_kernel_radius():
    k = disc_kernel(6.0)
    assert k.shape == (13, 13) and k[6, 0] == 1 and k[0, 0] == 0 and k.sum() == 113


def test_belief_region_is_exact_minkowski_sum_on_bbox():
    g = OccupancyGrid(np.zeros((120, 140), bool), 0.05, (-3.0, -2.0))
    e = belief_ellipse([0.4, 0.6], [[0.09, 0.05], [0.05, 0.05]])
    margin = 0.55
    out = draw_regions(g, [e], margin).occupied
    rr, cc = np.mgrid[0:120, 0:140]
    full = e.contains(g.cell_to_world(rr.ravel(), cc.ravel()), margin).reshape(g.shape)
    assert full.any() and np.array_equal(out, full)
    # evaluated only on the region's bounding box
    rs, cs, inside = region_mask(g, e, margin)
    assert inside.size < 0.5 * full.size and inside.sum() == full.sum()
    # and it is not "semi-axes + margin" (that ellipse differs from the Minkowski sum)
    a, b = e.semi_axes
    grown = Ellipse(e.center, (a + margin, b + margin), e.angle).contains(
        g.cell_to_world(rr.ravel(), cc.ravel())
    ).reshape(g.shape)
    assert not np.array_equal(grown, full)


def test_regions_with_duck_typed_object_and_per_region_margins():
    class Disc:  # no center/semi_axes: the whole grid is evaluated
        def __init__(self, c):
            self.c = np.asarray(c, float)

        def contains(self, pts, margin=0.0):
            return np.hypot(*(np.asarray(pts) - self.c).T) <= margin

    g = OccupancyGrid(np.zeros((40, 40), bool), 0.1, (0.0, 0.0))
    out = draw_regions(g, [Disc([1.0, 1.0]), Disc([3.0, 3.0])], [0.2, 0.5])
    assert out.is_occupied([[1.0, 1.15], [3.0, 3.45]]).all()
    assert not out.is_occupied([[1.0, 1.35], [3.0, 3.6]]).any()
    assert not g.occupied.any()  # the input grid is not modified


def test_window_keeps_world_coordinates():
    g = _asymmetric_grid()
    w, r0, c0 = g.window([-0.45, 2.25], 0.15)
    assert (r0, c0) == (0, 3)
    assert np.array_equal(w.occupied, g.occupied[0:5, 3:8])
    assert np.allclose(w.cell_to_world([2], [1]), g.cell_to_world([2 + r0], [1 + c0]))
