"""The water column beside a sealed face (game/physics/film.py), counted without a table of cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from game.physics.film import Columns


@pytest.mark.parametrize("up", [(0.0, 1.0), (math.sin(0.3), math.cos(0.3))])
def test_a_columns_count_and_wetness_are_those_of_its_cells(up):
    rng = np.random.default_rng(7)
    spacing = 0.02
    position = np.concatenate([rng.uniform((0.0, 0.0), (1.0, 0.3), (3000, 2)),  # a pool
                               rng.uniform((0.6, 0.5), (0.7, 0.6), (40, 2))])  # a drop above it
    columns = Columns(position, spacing, up)
    # every particle's cell, as the module's frame defines it
    height = position @ np.array(up)
    across = position[:, 1] * up[0] - position[:, 0] * up[1]
    cols = np.floor((across - columns.lo[0]) / spacing).astype(int)
    rows = np.floor((height - columns.lo[1]) / spacing).astype(int)
    assert cols.min() >= 0 and rows.min() >= 0  # the frame starts about a cell below and beside the water
    points = np.concatenate([rng.uniform((-0.2, -0.2), (1.2, 0.8), (200, 2)), position[:20]])
    wet = dry = 0
    for point in points:
        c, r = columns.cell(point)
        above, near = columns.at(point)
        assert above == np.count_nonzero((cols == c) & (rows >= max(r, 0)))
        assert near == bool(np.any((np.abs(cols - c) <= 1) & (np.abs(rows - r) <= 1)))
        wet += near
        dry += not near
    assert wet > 20 and dry > 20  # points in the water, beside it and in the air
    # a point under the pool's floor has its whole column above it
    c, r = columns.cell((0.5, -0.1))
    assert columns.at((0.5, -0.1))[0] == np.count_nonzero(cols == c) > 0
