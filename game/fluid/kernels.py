"""Small numba helpers shared by the solvers: neighbour ranges and pair directions."""

from __future__ import annotations

import math

import numba as nb

GOLDEN = 0.6180339887498949
COINCIDENT = 1e-9  # pairs closer than this (m) separate along a deterministic direction
# A relaxation pass removes a fixed fraction of the density error whatever the step, so the
# velocity it leaves (move / dt) would grow without bound as substeps get shorter: an overlap from
# an emitter or a squeeze against a wall would then blow up. The passes of one substep together
# move no particle faster than this (m/s, both solvers, :func:`capped_move`), of the order of a
# game water's sound speed: a cap per pass would let a squeeze add it once per pass, and more
# substeps (which the CFL limit adds for the fast particle it makes) would add it more often.
CORRECTION_SPEED = 20.0
# The neighbour loops may reorder and fuse floating-point operations (they then compile to vector
# instructions) but keep IEEE semantics for NaN, infinities and signed zeros. Each particle sums
# only its own pairs, in the grid's order, so the result does not depend on the thread count.
FAST = {"reassoc", "contract", "arcp"}
# The neighbour loops index particles with unsigned integers: numba wraps a negative index around
# (a compare and an add on every load), which an unsigned one cannot be; the density pass ran 30 %
# faster for it (1.38 -> 0.96 ms at 10k on one thread), with the same bits. Only for indexing and
# comparing with each other: arithmetic mixing it with signed integers gives floats.
INDEX = nb.uintp


# The neighbour grid's cells are a kernel radius high and 1 / COLUMNS of it wide: a particle's
# neighbours then lie in 2 COLUMNS + 1 cells of each of three rows, a span of (2 + 1 / COLUMNS) h
# instead of 3 h for square cells (a fifth fewer candidates at 3), while every row's candidates
# stay contiguous (:mod:`game.fluid.grid`). A density pass at 10k on one thread: 87 ns per particle
# with square cells, 78 with 2 or 3 columns, 77 with 4 (docs/performance.md).
COLUMNS = 3


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def row_range(cell_start, nx, ny, cell, dy):
    """Slot range [lo, hi) of the cells within :data:`COLUMNS` left and right of ``cell``, shifted
    by ``dy`` rows: every particle within a kernel radius of one in ``cell`` lies in the three.

    The bounds are unsigned (as the neighbour loops' particle index, see :data:`INDEX`), so a
    loop over them indexes arrays without the check for a negative index."""
    cy = cell // nx + dy
    if cy < 0 or cy >= ny:
        return INDEX(0), INDEX(0)
    cx = cell % nx
    left = cx - COLUMNS if cx > COLUMNS else 0
    right = cx + COLUMNS if cx < nx - 1 - COLUMNS else nx - 1
    row = cy * nx
    return INDEX(cell_start[row + left]), INDEX(cell_start[row + right + 1])


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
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


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def pair_direction(xs, ys, ids, i, j, kernel_radius):
    """For the branching neighbour loops: (inside, w, ux, uy) of the pair i, j, with w = 1 - r / h
    and u the unit vector from i toward j; a pair at the very same point takes the deterministic
    :func:`separation_direction`. ``inside`` is False for j == i and beyond the kernel radius."""
    if j == i:
        return False, 0.0, 0.0, 0.0
    rx = xs[j] - xs[i]
    ry = ys[j] - ys[i]
    r2 = rx * rx + ry * ry
    if r2 >= kernel_radius * kernel_radius:
        return False, 0.0, 0.0, 0.0
    r = math.sqrt(r2)
    if r < COINCIDENT:
        ux, uy = separation_direction(ids[i], ids[j])
    else:
        ux = rx / r
        uy = ry / r
    return True, 1.0 - r / kernel_radius, ux, uy


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def capped_move(dx, dy, max_move, budget, i):
    """A pass's move (dx, dy) of particle ``i``, shortened to ``max_move`` and to what is left of
    the particle's budget for this substep, which it then spends. Returns (dx, dy, scale)."""
    limit = min(max_move, budget[i])
    length = math.sqrt(dx * dx + dy * dy)
    scale = 1.0
    if length > limit:
        scale = limit / length if length > 0.0 else 0.0
    budget[i] -= length * scale
    return dx * scale, dy * scale, scale


@nb.njit(cache=True, no_cfunc_wrapper=True)
def density_errors(density, count, rest_density, active):
    """(largest, mean absolute) relative deviation rho / rho_0 - 1 over the active particles, in a
    fixed order (sleeping water far from moving water has no density computed)."""
    largest = -math.inf
    total = 0.0
    counted = 0
    inv = 1.0 / rest_density
    for i in range(count):
        if not active[i]:
            continue
        e = density[i] * inv - 1.0
        if e > largest:
            largest = e
        total += abs(e)
        counted += 1
    if counted == 0:
        return 0.0, 0.0
    return largest, total / counted
