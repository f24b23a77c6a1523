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
def settle(position, previous, velocity, calm, awake, active, count, limit2, sleep_steps, origin_x, origin_y,
           inv_region, rnx, rny, boxes, restless, awake_region, active_region):
    """One step's bookkeeping, in one kernel (a kernel's compile has a fixed cost of its own):

    1. every particle's calm count, and the regions holding one not yet calm marked restless;
    2. every region a box of ``boxes`` (rows lo_x, lo_y, hi_x, hi_y) overlaps marked restless;
    3. the restless regions spread by one region into the awake ones, those by one more into the
       active ones;
    4. every particle given its region's state; one falling asleep comes to rest.

    Returns how many particles are awake."""
    for r in range(rnx * rny):
        restless[r] = False
    for i in range(count):
        v2 = velocity[i, 0] * velocity[i, 0] + velocity[i, 1] * velocity[i, 1]
        if not v2 <= limit2:  # NaN counts as fast
            calm[i] = 0
        elif calm[i] < sleep_steps:
            calm[i] += 1
        if calm[i] < sleep_steps:
            rx = min(max(int(math.floor((position[i, 0] - origin_x) * inv_region)), 0), rnx - 1)
            ry = min(max(int(math.floor((position[i, 1] - origin_y) * inv_region)), 0), rny - 1)
            restless[ry * rnx + rx] = True
    for b in range(boxes.shape[0]):
        ax = min(max(int(math.floor((boxes[b, 0] - origin_x) * inv_region)), 0), rnx - 1)
        ay = min(max(int(math.floor((boxes[b, 1] - origin_y) * inv_region)), 0), rny - 1)
        bx = min(max(int(math.floor((boxes[b, 2] - origin_x) * inv_region)), 0), rnx - 1)
        by = min(max(int(math.floor((boxes[b, 3] - origin_y) * inv_region)), 0), rny - 1)
        for ry in range(ay, by + 1):
            for rx in range(ax, bx + 1):
                restless[ry * rnx + rx] = True
    for ring in range(2):
        source = restless if ring == 0 else awake_region
        out = awake_region if ring == 0 else active_region
        for ry in range(rny):
            for rx in range(rnx):
                hit = False
                for sy in range(max(ry - 1, 0), min(ry + 2, rny)):
                    for sx in range(max(rx - 1, 0), min(rx + 2, rnx)):
                        if source[sy * rnx + sx]:
                            hit = True
                out[ry * rnx + rx] = hit
    total = 0
    for i in range(count):
        rx = min(max(int(math.floor((position[i, 0] - origin_x) * inv_region)), 0), rnx - 1)
        ry = min(max(int(math.floor((position[i, 1] - origin_y) * inv_region)), 0), rny - 1)
        r = ry * rnx + rx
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
        m = self.margin
        stirred = np.array([(lo_x - m, lo_y - m, hi_x + m, hi_y + m) for lo_x, lo_y, hi_x, hi_y in boxes],
                           dtype=np.float64).reshape(-1, 4)
        self.awake_count = settle(
            particles.position, particles.previous, particles.velocity, particles.calm, particles.awake,
            particles.active, n, self.limit2, self.sleep_steps, self.origin[0], self.origin[1], self.inv_region,
            self.rnx, self.rny, stirred, self.restless, self.awake_region, self.active_region,
        )
        self.asleep_steps += n - self.awake_count
        return self.awake_count
