"""map_server files: each malformed YAML field is refused with the file, the field, the value
found and what is wrong (the operator's message), and ``save_map`` writes what it documents."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import yaml

from namo_bt.config import ConfigError
from namo_bt.planning.grid import OccupancyGrid, load_map, save_map

GOOD = {"image": "m.pgm", "resolution": 0.1, "origin": [0.0, 0.0, 0.0]}
KNOWN = "['free_thresh', 'image', 'mode', 'negate', 'occupied_thresh', 'origin', 'resolution']"


def _grid() -> OccupancyGrid:
    occ = np.zeros((4, 5), bool)
    occ[0, 0] = occ[3, 4] = True
    return OccupancyGrid(occ, 0.1, (0.0, 0.0))


def _write(tmp_path, text: str):
    save_map(_grid(), tmp_path / "good.yaml", image_name="m.pgm")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    return bad


def _yaml(**fields) -> str:
    data = {**GOOD, **fields}
    return yaml.safe_dump({k: v for k, v in data.items() if v is not _DROP})


_DROP = object()


@pytest.mark.parametrize(
    "fields, field, value, problem",
    [
        ({"image": _DROP}, "image", None, "missing required key"),
        ({"image": ""}, "image", "", "expected a non-empty string"),
        ({"image": 5}, "image", 5, "expected a non-empty string"),
        ({"resolution": _DROP}, "resolution", None, "missing required key"),
        ({"resolution": True}, "resolution", True, "expected a finite number"),
        ({"resolution": "fine"}, "resolution", "fine", "expected a finite number"),
        ({"resolution": math.inf}, "resolution", math.inf, "expected a finite number"),
        ({"resolution": 0.0}, "resolution", 0.0, "must be > 0 m"),
        ({"resolution": -0.1}, "resolution", -0.1, "must be > 0 m"),
        ({"origin": _DROP}, "origin", None, "missing required key"),
        ({"origin": 5}, "origin", 5, "expected [x, y, yaw] numbers"),
        ({"origin": [0.0]}, "origin", [0.0], "expected [x, y, yaw] numbers"),
        ({"origin": [0.0, 0.0, 0.0, 0.0]}, "origin", [0.0, 0.0, 0.0, 0.0], "expected [x, y, yaw] numbers"),
        ({"origin": [0.0, True]}, "origin", [0.0, True], "expected [x, y, yaw] numbers"),
        ({"origin": [0.0, "a"]}, "origin", [0.0, "a"], "expected [x, y, yaw] numbers"),
        ({"origin": [0.0, math.inf, 0.0]}, "origin", [0.0, math.inf, 0.0], "expected [x, y, yaw] numbers"),
        ({"origin": [0.0, 0.0, 0.1]}, "origin", [0.0, 0.0, 0.1], "rotated maps (yaw != 0) are not supported"),
        ({"negate": 2}, "negate", 2, "must be 0 or 1"),
        ({"negate": 1.0}, "negate", 1.0, "must be 0 or 1"),
        ({"occupied_thresh": 1.5}, "occupied_thresh", 1.5, "must be in [0, 1]"),
        ({"free_thresh": -0.1}, "free_thresh", -0.1, "must be in [0, 1]"),
        ({"free_thresh": 0.7}, "free_thresh", 0.7, "must be < occupied_thresh"),
        ({"free_thresh": 0.65}, "free_thresh", 0.65, "must be < occupied_thresh"),
        ({"mode": "binary"}, "mode", "binary", "must be trinary, scale or raw"),
        ({"foo": 1}, "foo", 1, f"unknown key; known: {KNOWN}"),
    ],
)
def test_a_bad_map_field_is_refused_naming_the_file_field_value_and_problem(tmp_path, fields, field, value, problem):
    bad = _write(tmp_path, _yaml(**fields))
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    assert (err.value.file, err.value.field, err.value.problem) == (str(bad), field, problem)
    assert err.value.value == value and type(err.value.value) is type(value)


def test_a_map_file_that_is_not_a_mapping_is_refused_as_a_whole(tmp_path):
    bad = _write(tmp_path, "- image\n- m.pgm\n")
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    e = err.value
    assert (e.file, e.field, e.value, e.problem) == (str(bad), "", ["image", "m.pgm"], "expected a map_server mapping")


def test_an_unreadable_or_16_bit_image_is_refused_naming_the_image(tmp_path):
    (tmp_path / "junk.pgm").write_bytes(b"not an image")
    bad = _write(tmp_path, _yaml(image="junk.pgm"))
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    assert (err.value.field, err.value.value) == ("image", "junk.pgm")
    assert err.value.problem == f"cannot read image {tmp_path / 'junk.pgm'}"
    cv2.imwrite(str(tmp_path / "deep.png"), np.full((3, 3), 1000, np.uint16))
    bad = _write(tmp_path, _yaml(image="deep.png"))
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    assert (err.value.field, err.value.problem) == ("image", "expected an 8-bit image, got uint16")


def test_a_two_number_origin_and_defaults_load(tmp_path):
    img = np.full((2, 3), 254, np.uint8)
    img[0, 2] = 0  # top-right pixel: the north-east cell
    cv2.imwrite(str(tmp_path / "m.pgm"), img)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.5\norigin: [-1, 2]\n")
    g = load_map(tmp_path / "m.yaml")
    assert g.origin == (-1.0, 2.0) and g.resolution == 0.5 and g.shape == (2, 3)
    assert g.occupied.tolist() == [[False, False, False], [False, False, True]]


def test_an_absolute_image_path_is_read_where_it_points(tmp_path):
    save_map(_grid(), tmp_path / "src.yaml")
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "m.yaml").write_text(f"image: {tmp_path / 'src.pgm'}\nresolution: 0.1\norigin: [0, 0, 0]\n")
    assert np.array_equal(load_map(other / "m.yaml").occupied, _grid().occupied)


def test_thresholds_decide_free_against_occupied_and_unknown(tmp_path):
    # p = (255 - v) / 255: 0.0 free, about 0.196..0.65 unknown, above 0.65 occupied
    v = np.array([[255, 206, 204, 100, 0]], np.uint8)  # p = 0, 0.192, 0.2, 0.608, 1
    cv2.imwrite(str(tmp_path / "m.pgm"), v)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 1\norigin: [0, 0]\n")
    assert load_map(tmp_path / "m.yaml").occupied.tolist() == [[False, False, True, True, True]]
    # a laxer free threshold frees the p = 0.2 pixel, not the p = 0.608 one
    (tmp_path / "n.yaml").write_text("image: m.pgm\nresolution: 1\norigin: [0, 0]\nfree_thresh: 0.5\n")
    assert load_map(tmp_path / "n.yaml").occupied.tolist() == [[False, False, False, True, True]]


def test_raw_mode_reads_percent_occupancy_and_anything_else_as_unknown(tmp_path):
    v = np.array([[0, 19, 20, 100, 101, 255]], np.uint8)  # percent; 101 and 255 are not percentages
    cv2.imwrite(str(tmp_path / "m.pgm"), v)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 1\norigin: [0, 0]\nmode: raw\nfree_thresh: 0.196\n")
    # free iff below free_thresh * 100 = 19.6 %
    assert load_map(tmp_path / "m.yaml").occupied.tolist() == [[False, False, True, True, True, True]]


def test_a_colour_image_is_read_by_the_mean_of_its_colour_channels_ignoring_alpha(tmp_path):
    img = np.zeros((1, 3, 4), np.uint8)
    img[0, 0] = (255, 255, 255, 0)  # white, transparent: free
    img[0, 1] = (255, 255, 0, 255)  # mean 170: p = 0.33, unknown
    img[0, 2] = (252, 255, 255, 255)  # mean 254: free
    cv2.imwrite(str(tmp_path / "m.png"), img)
    (tmp_path / "m.yaml").write_text("image: m.png\nresolution: 1\norigin: [0, 0]\n")
    assert load_map(tmp_path / "m.yaml").occupied.tolist() == [[False, True, False]]


def test_save_map_marks_unknown_cells_205_and_they_load_as_occupied(tmp_path):
    g = OccupancyGrid(np.zeros((2, 3), bool), 0.1)
    unknown = np.zeros((2, 3), np.uint8)
    unknown[0, 1] = 1  # a 0/1 mask marks the same cells as a bool one
    save_map(g, tmp_path / "m.yaml", unknown=unknown)
    img = cv2.imread(str(tmp_path / "m.pgm"), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint8 and img.tolist() == [[254, 254, 254], [254, 205, 254]]  # row 0 at the bottom
    assert load_map(tmp_path / "m.yaml").occupied.tolist() == [[False, True, False], [False, False, False]]
    save_map(g, tmp_path / "n.yaml")  # no mask: nothing unknown
    assert (cv2.imread(str(tmp_path / "n.pgm"), cv2.IMREAD_UNCHANGED) == 254).all()


def test_save_map_writes_the_documented_yaml_keys_in_order(tmp_path):
    g = OccupancyGrid(np.zeros((2, 3), bool), 0.05, (1.5, -2.0))
    out = save_map(g, tmp_path / "m.yaml", image_name="m.png")
    assert out == tmp_path / "m.yaml" and (tmp_path / "m.png").exists()
    text = out.read_text(encoding="utf-8")
    keys = [line.split(":")[0] for line in text.splitlines() if not line.startswith("-")]
    assert keys == ["image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]
    assert yaml.safe_load(text) == {"image": "m.png", "mode": "trinary", "resolution": 0.05,
                                    "origin": [1.5, -2.0, 0.0], "negate": 0,
                                    "occupied_thresh": 0.65, "free_thresh": 0.196}


def test_save_map_into_a_missing_folder_raises_os_error_naming_the_image(tmp_path):
    with pytest.raises(OSError) as err:
        save_map(_grid(), tmp_path / "missing" / "m.yaml")
    assert str(err.value) == f"cannot write {tmp_path / 'missing' / 'm.pgm'}"


def test_edge_values_that_are_allowed_load(tmp_path):
    # a one-pixel map, the thresholds at the ends of [0, 1], and the scale mode (read like trinary)
    cv2.imwrite(str(tmp_path / "one.pgm"), np.array([[254]], np.uint8))
    (tmp_path / "m.yaml").write_text(
        "image: one.pgm\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 1.0\nfree_thresh: 0.0\n")
    g = load_map(tmp_path / "m.yaml")
    assert g.shape == (1, 1) and g.occupied.tolist() == [[True]]  # p = 0.004 is not < 0
    (tmp_path / "s.yaml").write_text("image: one.pgm\nresolution: 1\norigin: [0, 0, 0]\nmode: scale\n")
    assert load_map(tmp_path / "s.yaml").occupied.tolist() == [[False]]
