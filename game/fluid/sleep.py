"""Sleeping regions: water that has come to rest stops costing anything.

The world is cut into square regions of ``REGION_CELLS`` x ``REGION_CELLS`` cells (the neighbour
grid's, or a grid solver's own).
After every step each particle counts how many steps in a row it has been slower than the fluid's
``sleep_speed`` (``Particles.calm``); a region is *restless* while it holds a particle that has not
been calm for ``SLEEP_SECONDS``, or while something that moves water overlaps it (a dynamic or
kinematic body, a stream, a drain). Then:

- a particle is **awake** (predicted, relaxed, swept, given viscosity) when its region or one
  next to it is restless;
- it is **active** (its density and pressure are computed, so that awake neighbours feel it as
  water and not as a hole) when its region lies within two regions of a restless one;
- everything else sleeps: it stays where it is, at rest, and costs no kernel work. When no
  particle is awake the fluid part of the step is skipped altogether.

A particle falling asleep loses the little speed it had (it was below ``sleep_speed``). A region
wakes the step after a fast particle, a body, a stream or a drain comes near; the ring of awake
regions around every restless one makes sure that a disturbance reaches sleeping water through
water that moves. Everything depends only on the state, so sleeping keeps the simulation
deterministic. ``sleep_speed = 0`` (the default of a level that does not ask for it) never sleeps.

A grid solver's water sleeps all at once (``whole``): a region frozen in its pressure solve would
be a wall the solve did not know, so every particle is awake while any region is.
"""

from __future__ import annotations

import math

import numpy as np

REGION_CELLS = 4  # cells per region side (a region is 4 kernel radii wide, or 4 of a grid solver's cells)
SLEEP_SECONDS = 0.5  # how long a particle must stay slower than sleep_speed before it may sleep


def _regions(points, origin, inv_region, last, columns, work):
    """The flat region index of every row (x, y) of ``points``, clamped to the grid (``origin`` its
    corner, ``last`` its last column and row), computed in ``work`` (a float (len(points), 2)
    array of double or single precision, overwritten) and returned as a view into it (integers of
    the same width in its first column). The coordinates are finite here: the substeps screened
    them."""
    for axis in range(2):
        np.subtract(points[:, axis], origin[axis], out=work[:, axis])
    work *= inv_region
    np.floor(work, out=work)
    np.fmax(work, 0.0, out=work)
    for axis in range(2):
        np.fmin(work[:, axis], float(last[axis]), out=work[:, axis])
    work[:, 1] *= columns
    work[:, 1] += work[:, 0]  # the index, exact in floating point: far below 2^24
    ints = work.view(_integers(work))
    np.copyto(ints[:, 0], work[:, 1], casting="unsafe")
    return ints[:, 0]


def _integers(work):
    """The integer type as wide as the float scratch ``work``'s."""
    return np.int64 if work.dtype.itemsize == 8 else np.int32


def _spread(source, out):
    """``out`` (both 2-D): every region within one region (the 3 x 3 around it) of a marked one of ``source``."""
    out[...] = source
    out[:, 1:] |= source[:, :-1]
    out[:, :-1] |= source[:, 1:]
    rows = out.copy()
    out[1:] |= rows[:-1]
    out[:-1] |= rows[1:]


def settle(position, previous, velocity, calm, awake, active, count, limit2, sleep_steps, origin, inv_region, last,
           boxes, restless, awake_region, active_region, work, whole=False):
    """One step's bookkeeping, in array operations (it runs once a step, and a kernel's first
    compile would cost the start-up more than this costs the frames):

    1. every particle's calm count, and the regions holding one not yet calm marked restless;
    2. every region a box of ``boxes`` (rows lo_x, lo_y, hi_x, hi_y) overlaps marked restless;
    3. the restless regions spread by one region into the awake ones, those by one more into the
       active ones;
    4. every particle given its region's state; one falling asleep comes to rest. With ``whole``,
       every particle is awake when one is (all the water sleeps at once, or none of it).

    The regions are 2-D arrays (rows, columns), ``restless`` with one more row whose first entry
    takes the calm particles' marks; ``origin`` and ``last`` are the grid's corner and its last
    column and row. ``work`` is a float (count, 2) array free until the next substep (the neighbour
    grid's scratch, or a grid solver's): the bookkeeping allocates nothing per particle but a few
    boolean columns. Returns how many particles are awake."""
    n = count
    rny, columns = awake_region.shape
    work = work[:n]
    np.square(velocity[:n], out=work)
    np.add(work[:, 0], work[:, 1], out=work[:, 0])
    slow = work[:, 0] <= limit2  # NaN counts as fast
    calm_ = calm[:n]
    calm_ += calm_ < sleep_steps
    calm_ *= slow
    if whole and n and int(calm_.min()) < sleep_steps:
        # a particle not yet calm wakes all the water: no region needs to be found
        awake_region[...] = True
        active_region[...] = True
        awake[:n] = True
        active[:n] = True
        return n
    region = _regions(position[:n], origin, inv_region, last, columns, work)
    # the regions of particles not yet calm marked restless (the calm ones all mark one spare entry)
    marks = work.view(_integers(work))[:, 1]
    marks[:] = rny * columns
    np.copyto(marks, region, where=calm_ < sleep_steps)
    flat = restless.reshape(-1)
    flat[:] = False
    flat[marks] = True
    restless = restless[:rny]
    if len(boxes):
        corners = np.empty((2 * len(boxes), 2))
        spans = _regions(boxes.reshape(-1, 2), origin, inv_region, last, columns, corners).tolist()
        for a, b in zip(spans[0::2], spans[1::2]):
            restless[a // columns:b // columns + 1, a % columns:b % columns + 1] = True
    _spread(restless, awake_region)
    _spread(awake_region, active_region)
    now = awake_region.reshape(-1)[region]
    if whole:  # all the water wakes with any of it (sleeping water would be a wall to a grid's solve)
        stirred = bool(now.any())
        now[:] = stirred
        awake_region[...] = stirred
        active_region[...] = stirred
    falling = awake[:n] > now
    if falling.any():
        velocity[:n][falling] = 0.0
        previous[:n][falling] = position[:n][falling]
    awake[:n] = now
    np.take(active_region.reshape(-1), region, out=active[:n])
    return int(np.count_nonzero(now))


class Sleep:
    """The sleeping regions of one Simulation (see the module docstring), over a grid of cells
    ``cell`` m wide whose corner is ``origin``, ``cells`` (columns, rows) of them. ``rows(capacity)``
    lends a float (capacity, 2) buffer (double or single precision) that is free between the steps:
    the bookkeeping's scratch."""

    def __init__(self, origin, cell: float, cells, rows, sleep_speed: float, dt: float, kernel_radius: float,
                 whole: bool = False):
        self.limit2 = float(sleep_speed) ** 2
        self.sleep_steps = max(int(math.ceil(SLEEP_SECONDS / dt)), 1)
        self.margin = 2.0 * kernel_radius  # around what stirs the water
        self.origin = (float(origin[0]), float(origin[1]))
        self.inv_region = 1.0 / (cell * REGION_CELLS)
        self.rnx = max(int(math.ceil(cells[0] / REGION_CELLS)), 1)  # regions are square
        self.rny = max(int(math.ceil(cells[1] / REGION_CELLS)), 1)
        self.rows = rows
        self.whole = whole
        self.last = (self.rnx - 1, self.rny - 1)
        self.restless = np.zeros((self.rny + 1, self.rnx), dtype=np.bool_)  # (a spare row: see settle)
        self.awake_region = np.zeros((self.rny, self.rnx), dtype=np.bool_)
        self.active_region = np.zeros((self.rny, self.rnx), dtype=np.bool_)
        self.awake_count = -1  # not counted yet: the first step runs
        self.asleep_steps = 0  # particle-steps spent asleep (for the summary)

    def update(self, particles, boxes) -> int:
        """After a step: recount, mark what ``boxes`` (lo_x, lo_y, hi_x, hi_y) stir, and assign
        every particle's state for the next step. Returns how many particles are awake."""
        n = particles.count
        m = self.margin
        stirred = np.array([(lo_x - m, lo_y - m, hi_x + m, hi_y + m) for lo_x, lo_y, hi_x, hi_y in boxes],
                           dtype=np.float64).reshape(-1, 4)
        self.awake_count = settle(
            particles.position, particles.previous, particles.velocity, particles.calm, particles.awake,
            particles.active, n, self.limit2, self.sleep_steps, self.origin, self.inv_region, self.last, stirred,
            self.restless, self.awake_region, self.active_region, self.rows(particles.capacity), self.whole,
        )
        self.asleep_steps += n - self.awake_count
        return self.awake_count
