"""map_server files: a pixel exactly at the free threshold is not free (map_server's p <
free_thresh), in every mode, and the negated scale is v / 255; an image that is not 8-bit is
refused naming the file and the image."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from namo_bt.config import ConfigError
from namo_bt.planning.grid import load_map


def _load(tmp_path, pixels, extra):
    cv2.imwrite(str(tmp_path / "m.pgm"), np.array([pixels], np.uint8))
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 1\norigin: [0, 0]\n" + extra)
    return load_map(tmp_path / "m.yaml").occupied[0].tolist()


def test_a_pixel_at_exactly_the_free_threshold_is_not_free(tmp_path):
    # trinary: p = (255 - 204) / 255 = 0.2 exactly; raw: 20 % against 0.2
    assert _load(tmp_path, [205, 204], "free_thresh: 0.2\n") == [False, True]
    assert _load(tmp_path, [19, 20], "mode: raw\nfree_thresh: 0.2\n") == [False, True]


def test_a_negated_image_reads_p_as_v_over_255(tmp_path):
    # p = 40 / 255 = 0.157 is free, 50 / 255 = 0.196078 just above 0.196 is not
    assert _load(tmp_path, [0, 40, 50, 255], "negate: 1\n") == [False, False, True, True]


def test_an_image_that_is_not_8_bit_is_refused_naming_the_file_and_image(tmp_path):
    cv2.imwrite(str(tmp_path / "deep.png"), np.full((2, 2), 1000, np.uint16))
    bad = tmp_path / "m.yaml"
    bad.write_text("image: deep.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    assert (err.value.file, err.value.field, err.value.value) == (str(bad), "image", "deep.png")
