"""Particle state as a struct of arrays.

Every per-particle quantity is one numpy array indexed by slot; slots ``[0, count)`` are
alive, in the order the neighbour grid last sorted them (by cell, then by id). Ids are
stable for a particle's life, so anything that must not depend on the array order (the
state hash, dumps) sorts by id.

>>> p = Particles(capacity=4)
>>> p.add(np.array([[0.0, 0.0], [1.0, 0.5]]), np.zeros((2, 2)))
>>> p.count, list(p.ids[:p.count])
(2, [0, 1])
"""

from __future__ import annotations

import numpy as np

# Arrays that travel with a particle when slots are permuted or compacted. Work arrays that
# are recomputed every step (density, displacement, contacts) are not listed: they need no
# moving. ``pressure`` is carried because the solvers warm-start from it.
CARRIED = ("position", "previous", "velocity", "pressure", "ids", "calm", "awake", "active")


class Particles:
    """Preallocated particle arrays; grows by doubling when emitters need more room."""

    def __init__(self, capacity: int = 1024, unused: tuple[str, ...] = ()):
        """``unused`` names carried arrays the scene never reads (a grid solver's water has no
        carried pressure and does not sleep: ``("pressure", "calm")``); they stay empty."""
        self.count = 0
        self.next_id = 0
        self.capacity = 0
        self.unused = frozenset(unused)
        self.carried = tuple(name for name in CARRIED if name not in self.unused)
        self._allocate(max(int(capacity), 16))

    def _allocate(self, capacity: int) -> None:
        old = {name: getattr(self, name) for name in self.carried} if self.capacity else None
        self.position = np.zeros((capacity, 2))
        self.previous = np.zeros((capacity, 2))
        self.velocity = np.zeros((capacity, 2))
        self.pressure = np.zeros(0 if "pressure" in self.unused else capacity)
        self.ids = np.zeros(capacity, dtype=np.int64)
        # steps this particle has been slower than the sleep threshold (sleeping regions)
        self.calm = np.zeros(0 if "calm" in self.unused else capacity, dtype=np.int32)
        # sleeping regions (game/fluid/sleep.py): an awake particle moves; an active one (awake, or
        # asleep next to awake ones) has its density and pressure computed for its neighbours
        self.awake = np.ones(capacity, dtype=np.bool_)
        self.active = np.ones(capacity, dtype=np.bool_)
        if old is not None:
            n = self.count
            for name, array in old.items():
                getattr(self, name)[:n] = array[:n]
        self.capacity = capacity

    def reserve(self, total: int) -> None:
        """Make room for ``total`` alive particles."""
        if total > self.capacity:
            capacity = self.capacity
            while capacity < total:
                capacity *= 2
            self._allocate(capacity)

    def add(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Append particles with fresh ids (in the order given)."""
        k = len(positions)
        if k == 0:
            return
        self.reserve(self.count + k)
        s = slice(self.count, self.count + k)
        self.position[s] = positions
        self.previous[s] = positions
        self.velocity[s] = velocities
        self.pressure[s] = 0.0
        self.calm[s] = 0
        self.awake[s] = True
        self.active[s] = True
        self.ids[s] = np.arange(self.next_id, self.next_id + k)
        self.next_id += k
        self.count += k

    def keep(self, mask: np.ndarray) -> int:
        """Remove the alive particles where ``mask`` is False, keeping the order; returns how many went."""
        n = self.count
        mask = np.asarray(mask[:n], dtype=bool)
        kept = int(mask.sum())
        if kept == n:
            return 0
        for name in self.carried:
            array = getattr(self, name)
            array[:kept] = array[:n][mask]
        self.count = kept
        return n - kept

    def permute(self, order: np.ndarray) -> None:
        """Reorder the alive slots so that new slot ``k`` holds old slot ``order[k]``."""
        n = self.count
        for name in self.carried:
            array = getattr(self, name)
            array[:n] = array[:n][order]

    def by_id(self) -> np.ndarray:
        """Slot indices of the alive particles sorted by id (order-independent views)."""
        return np.argsort(self.ids[: self.count], kind="stable")
