"""Small numba helpers shared by the solvers: neighbour ranges and pair directions."""

from __future__ import annotations

import math

import numba as nb

GOLDEN = 0.6180339887498949


@nb.njit(cache=True)
def assign_cells(cell_start, ncells, particle_cell):
    """``particle_cell[k]`` = the cell that sorted slot ``k`` lies in (after Grid.sort)."""
    for c in range(ncells):
        for k in range(cell_start[c], cell_start[c + 1]):
            particle_cell[k] = c


@nb.njit(cache=True, inline="always")
def row_range(cell_start, nx, ny, cell, dy):
    """Slot range [lo, hi) of the three cells left, at and right of ``cell``, shifted by ``dy`` rows."""
    cy = cell // nx + dy
    if cy < 0 or cy >= ny:
        return 0, 0
    cx = cell % nx
    left = cx - 1 if cx > 0 else 0
    right = cx + 1 if cx < nx - 1 else nx - 1
    row = cy * nx
    return cell_start[row + left], cell_start[row + right + 1]


@nb.njit(cache=True, inline="always")
def separation_direction(id_i, id_j):
    """Unit vector from particle i toward j for two particles at the same point.

    Deterministic and antisymmetric (j's direction to i is the opposite), so coincident
    particles separate the same way on every run and momentum stays balanced.
    """
    lo = id_i if id_i < id_j else id_j
    hi = id_j if id_i < id_j else id_i
    angle = 2.0 * math.pi * (((lo * 7919 + hi * 104729) * GOLDEN) % 1.0)
    sign = 1.0 if id_i < id_j else -1.0
    return sign * math.cos(angle), sign * math.sin(angle)
