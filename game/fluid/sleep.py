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

import numba as nb
import numpy as np

REGION_CELLS = 4  # neighbour-grid cells per region side (a region is 4 kernel radii wide)
SLEEP_SECONDS = 0.5  # how long a particle must stay slower than sleep_speed before it may sleep


@nb.njit(cache=True)
def _region(px, py, origin_x, origin_y, inv_region, rnx, rny):
    rx = int(math.floor((px - origin_x) * inv_region))
    ry = int(math.floor((py - origin_y) * inv_region))
    rx = min(max(rx, 0), rnx - 1)
    ry = min(max(ry, 0), rny - 1)
    return ry * rnx + rx


@nb.njit(cache=True)
def count_calm(position, velocity, calm, count, limit2, sleep_steps, origin_x, origin_y, inv_region,
               rnx, rny, restless):
    """Update every particle's calm count and mark the regions holding one that is not yet calm."""
    for r in range(rnx * rny):
        restless[r] = False
    for i in range(count):
        v2 = velocity[i, 0] * velocity[i, 0] + velocity[i, 1] * velocity[i, 1]
        if not v2 <= limit2:  # NaN counts as fast
            calm[i] = 0
        elif calm[i] < sleep_steps:
            calm[i] += 1
        if calm[i] < sleep_steps:
            restless[_region(position[i, 0], position[i, 1], origin_x, origin_y, inv_region, rnx, rny)] = True


@nb.njit(cache=True)
def mark_box(restless, lo_x, lo_y, hi_x, hi_y, origin_x, origin_y, inv_region, rnx, rny):
    """Mark every region a box overlaps as restless."""
    a = _region(lo_x, lo_y, origin_x, origin_y, inv_region, rnx, rny)
    b = _region(hi_x, hi_y, origin_x, origin_y, inv_region, rnx, rny)
    for ry in range(a // rnx, b // rnx + 1):
        for rx in range(a % rnx, b % rnx + 1):
            restless[ry * rnx + rx] = True


@nb.njit(cache=True)
def _dilate(source, rnx, rny, out):
    for ry in range(rny):
        for rx in range(rnx):
            hit = False
            for sy in range(max(ry - 1, 0), min(ry + 2, rny)):
                for sx in range(max(rx - 1, 0), min(rx + 2, rnx)):
                    if source[sy * rnx + sx]:
                        hit = True
            out[ry * rnx + rx] = hit


@nb.njit(cache=True)
def assign(position, previous, velocity, count, origin_x, origin_y, inv_region, rnx, rny, restless,
           awake_region, active_region, awake, active):
    """Spread the restless regions into the awake and active rings and give every particle its
    region's state; a particle falling asleep comes to rest. Returns how many are awake."""
    _dilate(restless, rnx, rny, awake_region)
    _dilate(awake_region, rnx, rny, active_region)
    total = 0
    for i in range(count):
        r = _region(position[i, 0], position[i, 1], origin_x, origin_y, inv_region, rnx, rny)
        now = awake_region[r]
        if awake[i] and not now:
            velocity[i, 0] = 0.0
            velocity[i, 1] = 0.0
            previous[i, 0] = position[i, 0]
            previous[i, 1] = position[i, 1]
        awake[i] = now
        active[i] = active_region[r]
        if now:
            total += 1
    return total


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
        size = self.rnx * self.rny
        self.restless = np.zeros(size, dtype=np.bool_)
        self.awake_region = np.zeros(size, dtype=np.bool_)
        self.active_region = np.zeros(size, dtype=np.bool_)
        self.awake_count = -1  # not counted yet: the first step runs
        self.asleep_steps = 0  # particle-steps spent asleep (for the summary)

    def update(self, particles, boxes) -> int:
        """After a step: recount, mark what ``boxes`` (lo_x, lo_y, hi_x, hi_y) stir, and assign
        every particle's state for the next step. Returns how many particles are awake."""
        n = particles.count
        ox, oy = self.origin
        count_calm(particles.position, particles.velocity, particles.calm, n, self.limit2, self.sleep_steps,
                   ox, oy, self.inv_region, self.rnx, self.rny, self.restless)
        m = self.margin
        for lo_x, lo_y, hi_x, hi_y in boxes:
            mark_box(self.restless, lo_x - m, lo_y - m, hi_x + m, hi_y + m, ox, oy, self.inv_region,
                     self.rnx, self.rny)
        self.awake_count = assign(
            particles.position, particles.previous, particles.velocity, n, ox, oy, self.inv_region,
            self.rnx, self.rny, self.restless, self.awake_region, self.active_region, particles.awake,
            particles.active,
        )
        self.asleep_steps += n - self.awake_count
        return self.awake_count
