"""Sleeping regions: water that has come to rest stops costing anything.

The world is cut into square regions of ``REGION_CELLS`` x ``REGION_CELLS`` neighbour-grid cells.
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
"""

from __future__ import annotations

import math

import numpy as np

REGION_CELLS = 4  # neighbour-grid cells per region side (a region is 4 kernel radii wide)
SLEEP_SECONDS = 0.5  # how long a particle must stay slower than sleep_speed before it may sleep


def _regions(points, n, origin, inv_region, last, columns):
    """The flat region index of the first ``n`` points (rows x, y of ``points``), clamped to the
    grid; ``origin`` and ``last`` (its corner and its last column and row) are repeated for as many
    points, so that every operation runs over contiguous numbers. A non-finite coordinate lands in
    the first column or row, as ``int(floor(nan))`` does in a kernel on this CPU."""
    q = points[:n].reshape(-1) - origin[:2 * n]
    q *= inv_region
    np.floor(q, out=q)
    with np.errstate(invalid="ignore"):
        k = q.astype(np.int64)
    np.maximum(k, 0, out=k)
    np.minimum(k, last[:2 * n], out=k)
    region = k[1::2] * columns
    region += k[0::2]
    return region


def _spread(source, out):
    """``out`` (both 2-D): every region within one region (the 3 x 3 around it) of a marked one of ``source``."""
    rows = source.copy()
    rows[:, 1:] |= source[:, :-1]
    rows[:, :-1] |= source[:, 1:]
    out[...] = rows
    out[1:] |= rows[:-1]
    out[:-1] |= rows[1:]


def settle(position, previous, velocity, calm, awake, active, count, limit2, sleep_steps, origin, inv_region, last,
           boxes, restless, awake_region, active_region):
    """One step's bookkeeping, in array operations (it runs once a step, and a kernel's first
    compile would cost the start-up more than this costs the frames):

    1. every particle's calm count, and the regions holding one not yet calm marked restless;
    2. every region a box of ``boxes`` (rows lo_x, lo_y, hi_x, hi_y) overlaps marked restless;
    3. the restless regions spread by one region into the awake ones, those by one more into the
       active ones;
    4. every particle given its region's state; one falling asleep comes to rest.

    The regions are 2-D arrays (rows, columns); ``origin`` and ``last`` hold the grid's corner and its
    last column and row once per particle (see :func:`_regions`). Returns how many particles are
    awake."""
    n = count
    columns = restless.shape[1]
    v2 = np.square(velocity[:n].reshape(-1))
    calm_ = calm[:n]
    calm_ += calm_ < sleep_steps
    calm_ *= v2[0::2] + v2[1::2] <= limit2  # NaN counts as fast: back to 0
    region = _regions(position, n, origin, inv_region, last, columns)
    flat = restless.reshape(-1)
    flat[:] = np.bincount(region, weights=calm_ < sleep_steps, minlength=flat.size) > 0
    if len(boxes):
        lo = _regions(boxes[:, :2], len(boxes), origin, inv_region, last, columns).tolist()
        hi = _regions(boxes[:, 2:], len(boxes), origin, inv_region, last, columns).tolist()
        for a, b in zip(lo, hi):
            restless[a // columns:b // columns + 1, a % columns:b % columns + 1] = True
    _spread(restless, awake_region)
    _spread(awake_region, active_region)
    now = awake_region.reshape(-1)[region]
    falling = awake[:n] > now
    if falling.any():
        velocity[:n][falling] = 0.0
        previous[:n][falling] = position[:n][falling]
    awake[:n] = now
    active[:n] = active_region.reshape(-1)[region]
    return int(np.count_nonzero(now))


class Sleep:
    """The sleeping regions of one Simulation (see the module docstring)."""

    def __init__(self, grid, sleep_speed: float, dt: float, kernel_radius: float):
        self.limit2 = float(sleep_speed) ** 2
        self.sleep_steps = max(int(math.ceil(SLEEP_SECONDS / dt)), 1)
        self.margin = 2.0 * kernel_radius  # around what stirs the water
        self.origin = grid.origin
        self.inv_region = grid.inv_cell / REGION_CELLS
        self.rnx = max(int(math.ceil(grid.nx / (grid.columns * REGION_CELLS))), 1)  # regions are square
        self.rny = max(int(math.ceil(grid.ny / REGION_CELLS)), 1)
        self.capacity = -1  # how many particles the repeated corners below are for (none yet)
        self.restless = np.zeros((self.rny, self.rnx), dtype=np.bool_)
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
        wanted = max(n, len(stirred))
        if wanted > self.capacity:  # the grid's corner and last region repeated for every point
            self.capacity = max(wanted, 2 * self.capacity)
            self.corners = np.tile(np.asarray(self.origin, dtype=np.float64), self.capacity)
            self.lasts = np.tile(np.array([self.rnx - 1, self.rny - 1], dtype=np.int64), self.capacity)
        self.awake_count = settle(
            particles.position, particles.previous, particles.velocity, particles.calm, particles.awake,
            particles.active, n, self.limit2, self.sleep_steps, self.corners, self.inv_region, self.lasts, stirred,
            self.restless, self.awake_region, self.active_region,
        )
        self.asleep_steps += n - self.awake_count
        return self.awake_count
