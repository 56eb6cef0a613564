"""map_server files: a threshold that is not a number is refused naming the file it is in."""

from __future__ import annotations

import pytest

from namo_bt.config import ConfigError
from namo_bt.planning.grid import load_map


@pytest.mark.parametrize("key", ["occupied_thresh", "free_thresh"])
@pytest.mark.parametrize("value", ["high", "true", ".nan"])
def test_a_threshold_that_is_not_a_finite_number_is_refused_with_its_file(tmp_path, key, value):
    bad = tmp_path / "m.yaml"
    bad.write_text(f"image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n{key}: {value}\n")
    with pytest.raises(ConfigError) as err:
        load_map(bad)
    assert (err.value.file, err.value.field, err.value.problem) == (str(bad), key, "expected a finite number")
