"""Open and closed worlds, and a level that looks the same at any resolution."""

from __future__ import annotations

import numpy as np

from game.level import parse_level
from game.sim import Simulation


def dam(spacing, bounds="closed", width=3.0):
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [width, 0.6], "bounds": bounds},
        "fluid": {"spacing": spacing},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.3, 0.45]}],
    }, "dam")


def front(sim):
    return float(np.max(sim.particles.position[: sim.particles.count, 0]))


def test_an_open_world_drains_what_leaves_it():
    sim = Simulation(dam(0.03, bounds="open", width=0.6))
    sim.run(1.5)
    s = sim.summary()
    emitted = 10 * 15  # the block's lattice
    assert s["drained"] > 0.2 * emitted
    assert s["particles"] + s["drained"] == s["emitted"] == emitted
    pos = sim.particles.position[: sim.particles.count]
    assert np.all(pos[:, 0] <= 0.6) and np.all(pos[:, 1] >= 0.0)
    assert s["escaped"] == 0


def test_the_dam_break_front_is_the_same_at_two_resolutions():
    coarse = Simulation(dam(0.03))
    fine = Simulation(dam(0.02))
    coarse.run(0.5)
    fine.run(0.5)
    assert fine.particles.count > 2 * coarse.particles.count
    assert abs(front(fine) - front(coarse)) < 0.1 * front(coarse), (front(fine), front(coarse))
