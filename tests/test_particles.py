"""Particle arrays: what a scene does not use stays empty, and the rest travel together."""

from __future__ import annotations

import numpy as np

from game.fluid.particles import Particles


def test_unused_arrays_stay_empty_while_the_others_grow_shrink_and_permute():
    full, lean = Particles(8), Particles(8, ("pressure", "calm"))
    rng = np.random.default_rng(3)
    points, speeds = rng.uniform(0.0, 1.0, (40, 2)), rng.uniform(-1.0, 1.0, (40, 2))
    for p in (full, lean):
        p.add(points[:5], speeds[:5])
        p.add(points[5:], speeds[5:])  # grows the arrays (doubling) past the first capacity
        p.keep(np.arange(p.count) % 3 != 0)
        p.permute(np.argsort(p.position[:p.count, 0], kind="stable"))
    assert lean.capacity == full.capacity >= 40 and lean.count == full.count == 26
    assert len(lean.pressure) == 0 and len(lean.calm) == 0
    assert len(full.pressure) == full.capacity and len(full.calm) == full.capacity
    for name in ("position", "previous", "velocity", "ids", "awake", "active"):
        assert np.array_equal(getattr(lean, name)[:lean.count], getattr(full, name)[:full.count]), name
    # each particle kept its own state through the compaction and the permutation
    ids = lean.ids[:lean.count]
    assert np.array_equal(lean.position[:lean.count], points[ids])
    assert np.array_equal(lean.velocity[:lean.count], speeds[ids])
