"""Uniform neighbour grid of cells h high and h / COLUMNS wide, built by counting sort.

After :meth:`Grid.sort` the particle arrays are permuted into cell order, row by row, and
within a cell by particle id. That order is canonical: it depends only on where the
particles are and which ids they carry, never on the order the arrays had before, so
every neighbour sum adds the same numbers in the same order and the state is bit-for-bit
independent of how slots were arranged. It also keeps neighbours close in memory.

A particle's neighbours are the particles of the cells within ``COLUMNS`` left and right of its own,
in its row and the rows above and below (:func:`game.fluid.kernels.row_range`); the cells of a row
are contiguous in the sorted arrays, so a kernel visits three index ranges.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from game.fluid.kernels import COLUMNS


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def cell_of(px, py, origin_x, origin_y, inv_width, inv_height, nx, ny):
    """Cell coordinates of a point, clamped into the grid."""
    cx = int(np.floor((px - origin_x) * inv_width))
    cy = int(np.floor((py - origin_y) * inv_height))
    if cx < 0:
        cx = 0
    elif cx >= nx:
        cx = nx - 1
    if cy < 0:
        cy = 0
    elif cy >= ny:
        cy = ny - 1
    return cx, cy


@nb.njit(cache=True, no_cfunc_wrapper=True)
def counting_sort(position, ids, count, origin_x, origin_y, inv_width, inv_height, nx, ny, cell_start, order, cell):
    """Fill ``cell_start`` (ncells + 1), ``order`` (slot of the k-th particle in cell order) and
    ``cell`` (the cell of the k-th particle in that order; on the way, the cell of each slot).

    Stable counting sort by cell, then an insertion sort by id inside each cell (cells hold a
    handful of particles, already nearly in id order).
    """
    ncells = nx * ny
    for c in range(ncells + 1):
        cell_start[c] = 0
    for i in range(count):
        cx, cy = cell_of(position[i, 0], position[i, 1], origin_x, origin_y, inv_width, inv_height, nx, ny)
        c = cy * nx + cx
        cell[i] = c
        cell_start[c] += 1
    for c in range(1, ncells):
        cell_start[c] += cell_start[c - 1]  # the end of each cell
    cell_start[ncells] = count
    # scatter from the last slot down, each cell's end counting down to its start (stable, and no
    # scratch array)
    for i in range(count - 1, -1, -1):
        c = cell[i]
        cell_start[c] -= 1
        order[cell_start[c]] = i
    for c in range(ncells):
        lo = cell_start[c]
        hi = cell_start[c + 1]
        for k in range(lo + 1, hi):
            slot = order[k]
            key = ids[slot]
            m = k - 1
            while m >= lo and ids[order[m]] > key:
                order[m + 1] = order[m]
                m -= 1
            order[m + 1] = slot
        for k in range(lo, hi):
            cell[k] = c


@nb.njit(cache=True, no_cfunc_wrapper=True)
def gather(order, count, rows, values, position, previous, velocity, pressure, ids, calm, awake, active):
    """Every carried array ``= array[order]`` over ``count`` slots, through the scratch ``rows``
    (count x 2) and ``values`` (int64; the sleeping state packed into one slot per particle). One
    kernel for all of them: each kernel costs the first start a compile of its own."""
    for source in (position, previous, velocity):
        for k in range(count):
            j = order[k]
            rows[k, 0] = source[j, 0]
            rows[k, 1] = source[j, 1]
        for k in range(count):
            source[k, 0] = rows[k, 0]
            source[k, 1] = rows[k, 1]
    for k in range(count):
        rows[k, 0] = pressure[order[k]]
    for k in range(count):
        pressure[k] = rows[k, 0]
    for k in range(count):
        values[k] = ids[order[k]]
    for k in range(count):
        ids[k] = values[k]
    for k in range(count):
        j = order[k]
        values[k] = (np.int64(calm[j]) << 2) | (np.int64(awake[j]) << 1) | np.int64(active[j])
    for k in range(count):
        packed = values[k]
        calm[k] = packed >> 2
        awake[k] = (packed >> 1) & 1 != 0
        active[k] = packed & 1 != 0


class Grid:
    """A uniform grid over a rectangle (the world plus a margin) with cells ``cell_size`` (the
    kernel radius) high and ``cell_size / COLUMNS`` wide: ``nx`` counts the narrow columns."""

    def __init__(self, lower: tuple[float, float], upper: tuple[float, float], cell_size: float):
        self.cell_size = float(cell_size)
        self.inv_cell = 1.0 / self.cell_size
        self.columns = COLUMNS
        self.inv_width = COLUMNS / self.cell_size
        self.origin = (float(lower[0]), float(lower[1]))
        self.nx = max(1, int(np.ceil((upper[0] - lower[0]) * self.inv_width)))
        self.ny = max(1, int(np.ceil((upper[1] - lower[1]) / cell_size)))
        self.cell_start = np.zeros(self.nx * self.ny + 1, dtype=np.int32)
        self.particle_cell = np.zeros(0, dtype=np.int32)
        self._order = np.zeros(0, dtype=np.int32)
        self._rows = np.zeros((0, 2))
        self._ints = np.zeros(0, dtype=np.int64)

    def _scratch(self, capacity: int) -> None:
        if len(self._order) < capacity:
            self._order = np.zeros(capacity, dtype=np.int32)
            self.particle_cell = np.zeros(capacity, dtype=np.int32)
            # scratch, one buffer seen two ways (the gather's rows and its integers); the sort's
            # per-slot cells go in particle_cell, which it fills with the sorted slots' cells at its end
            self._rows = np.zeros((capacity, 2))
            self._ints = self._rows.reshape(-1).view(np.int64)[:capacity]

    def rows(self, capacity: int) -> np.ndarray:
        """The sort's (capacity, 2) scratch, lent to a solver for what its passes compute between
        one sort and the next (displacements, new velocities): one buffer fewer per particle."""
        self._scratch(capacity)
        return self._rows

    def sort(self, particles) -> None:
        """Bin the alive particles and permute every carried array into canonical cell order."""
        n = particles.count
        self._scratch(particles.capacity)
        counting_sort(
            particles.position, particles.ids, n, self.origin[0], self.origin[1], self.inv_width,
            self.inv_cell, self.nx, self.ny, self.cell_start, self._order, self.particle_cell,
        )
        gather(self._order, n, self._rows, self._ints, particles.position, particles.previous, particles.velocity,
               particles.pressure, particles.ids, particles.calm, particles.awake, particles.active)
