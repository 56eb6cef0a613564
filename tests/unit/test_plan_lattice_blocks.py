"""``block_reduce``'s ``half`` at the block sizes of visibility cells (3 x 3, 4 x 4 fine cells):
a block is True when at least half of its cells are, not fewer."""

from __future__ import annotations

import numpy as np
import pytest

from namo_bt.planning.lamb_lattice import block_reduce


@pytest.mark.parametrize("step", [3, 4, 5])
def test_half_is_at_least_half_of_a_block(step):
    cells = step * step
    for n in range(cells + 1):
        m = np.zeros((step, step), bool)
        m.flat[:n] = True
        assert block_reduce(m, step, "half").tolist() == [[2 * n >= cells]], n
