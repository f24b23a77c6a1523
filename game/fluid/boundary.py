"""What a wall near a particle adds to its density and to its pressure push.

A collider is treated, near a particle, as the half plane behind its surface filled with
fluid at rest ("ghost" particles at the spacing's number density): the ghosts add to the
particle's density and near density, so water neither sticks to a wall (missing neighbours
would pull it in) nor piles up against it, and the particle's pressure pushes it off them,
which is how a wall, or a floating body, carries water pressure.

The sums over the half plane depend only on the distance d from the particle to the wall,
so they are tabulated once per kernel radius and spacing and read by linear interpolation.
The table is calibrated so that a particle of a square lattice, half a spacing from a wall,
sees exactly the rest density of the full lattice.
"""

from __future__ import annotations

import numba as nb
import numpy as np

TABLE_SIZE = 65

# columns of the table
DENSITY, NEAR_DENSITY, PUSH, NEAR_PUSH = range(4)


def lattice_density(kernel_radius: float, spacing: float, *, lower_rows_only: bool = False) -> tuple[float, float]:
    """Density and near density (sums of (1-q)^2 and (1-q)^3, self excluded) of a square lattice.

    With ``lower_rows_only`` only the particle's own row and the rows on one side count,
    as for the first row of a block resting on a floor.
    """
    m = int(np.ceil(kernel_radius / spacing)) + 1
    k = np.arange(-m, m + 1)
    gx, gy = np.meshgrid(k * spacing, k * spacing)
    keep = np.ones_like(gx, dtype=bool)
    if lower_rows_only:
        keep &= gy >= 0
    r = np.hypot(gx, gy)
    keep &= (r < kernel_radius) & (r > 0)
    w = 1.0 - r[keep] / kernel_radius
    return float(np.sum(w**2)), float(np.sum(w**3))


def wall_table(kernel_radius: float, spacing: float, samples: int = 400) -> np.ndarray:
    """Half-plane sums for d in [0, h]: shape (TABLE_SIZE, 4), columns DENSITY .. NEAR_PUSH.

    PUSH is the sum of (1-q) cos(angle to the wall normal), NEAR_PUSH the same with (1-q)^2:
    the factors of pressure and near pressure in the push the wall gives.
    """
    h = kernel_radius
    rho0, _ = lattice_density(h, spacing)
    rho_half, _ = lattice_density(h, spacing, lower_rows_only=True)
    # midpoint quadrature of the region below the wall line inside the kernel disc
    cell = 2.0 * h / samples
    u = (np.arange(samples) + 0.5) * cell - h
    gx, gy = np.meshgrid(u, u)
    r = np.hypot(gx, gy)
    inside = r < h
    weight = cell * cell / spacing**2
    q = np.where(inside, 1.0 - r / h, 0.0)
    cosine = np.where(r > 0, -gy / np.maximum(r, 1e-300), 0.0)
    table = np.zeros((TABLE_SIZE, 4))
    for row, d in enumerate(np.linspace(0.0, h, TABLE_SIZE)):
        ghost = inside & (gy < -d)
        table[row, DENSITY] = weight * np.sum(q[ghost] ** 2)
        table[row, NEAR_DENSITY] = weight * np.sum(q[ghost] ** 3)
        table[row, PUSH] = weight * np.sum(q[ghost] * cosine[ghost])
        table[row, NEAR_PUSH] = weight * np.sum(q[ghost] ** 2 * cosine[ghost])
    # calibrate: a lattice particle at d = spacing / 2 sees the full lattice's density
    at_half = np.interp(0.5 * spacing, np.linspace(0.0, h, TABLE_SIZE), table[:, DENSITY])
    if at_half > 0:
        table *= (rho0 - rho_half) / at_half
    table[-1, :] = 0.0
    return table


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def wall_lookup(table, distance, kernel_radius, column):
    """Linear interpolation of one table column at ``distance`` (clamped to [0, h])."""
    if distance >= kernel_radius:
        return 0.0
    if distance < 0.0:
        distance = 0.0
    x = distance / kernel_radius * (table.shape[0] - 1)
    k = int(x)
    if k >= table.shape[0] - 1:
        return table[table.shape[0] - 1, column]
    f = x - k
    return table[k, column] * (1.0 - f) + table[k + 1, column] * f


MAX_CONTACTS = 3


class Contacts:
    """Wall contacts within one kernel radius, filled by the physics side.

    Particle ``i``'s contacts are the slots ``span[i, 0]`` to ``span[i, 1]`` (at most
    ``MAX_CONTACTS``), each with the distance from the particle to the solid's surface, the surface
    normal pointing out of the solid, the surface point the normal starts from (where a push acts
    on a body), and the owner (the shape's index, see :mod:`game.physics.colliders`). ``push`` is
    what the solver writes back: the displacement each contact gave the particle this step, from
    which the coupling derives the impulse on a moving body.

    Most particles touch no wall, so the slots are a shared store, not ``MAX_CONTACTS`` per
    particle: each thread of the search fills its share of the store in particle order, and a
    search that runs out of room says so (``overflow``); the store then grows and the search runs
    again (``grow``). A particle's contacts, and so every result, do not depend on where its slots are.
    """

    def __init__(self, capacity: int, slots: int = 0):
        self.capacity = 0
        self.slots = 0
        self.overflow = np.zeros(1, dtype=np.int32)
        self.reserve(capacity, slots)

    def reserve(self, capacity: int, slots: int = 0) -> None:
        """Room for ``capacity`` particles and at least ``slots`` contacts (by default half a slot a particle)."""
        if capacity > self.capacity:
            self.capacity = capacity
            self.span = np.zeros((capacity, 2), dtype=np.int32)
        slots = max(slots, capacity // 2, 4 * MAX_CONTACTS)
        if slots <= self.slots:
            return
        self.slots = slots
        # single precision: a contact is within one kernel radius, so 7 digits resolve it to well
        # under a micrometre, and the store is half the size
        self.distance = np.zeros(slots, dtype=np.float32)
        self.normal = np.zeros((slots, 2), dtype=np.float32)
        self.owner = np.zeros(slots, dtype=np.int32)
        self.point = np.zeros((slots, 2), dtype=np.float32)
        self.push = np.zeros((slots, 2), dtype=np.float32)

    def grow(self) -> bool:
        """Twice the slots, up to ``MAX_CONTACTS`` for each particle and 64 more (after a search that
        overflowed; with that many, no thread's range of at least 1/192 of the particles can run
        out). False if the store is that large already."""
        before = self.slots
        self.reserve(self.capacity, min(2 * self.slots, MAX_CONTACTS * (self.capacity + 64)))
        return self.slots > before

    def count(self, n: int) -> np.ndarray:
        """How many contacts each of the first ``n`` particles has."""
        return self.span[:n, 1] - self.span[:n, 0]
