"""The water stays where the walls put it."""

from __future__ import annotations

import numpy as np

from game.level import parse_level
from game.sim import Simulation


def tank_level(**fluid):
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [0.8, 0.6], "bounds": "closed"},
        "fluid": {"spacing": 0.03, **fluid},
        "emitters": [{"kind": "stream", "position": [0.2, 0.5], "direction": [1.0, -1.0], "speed": 2.0,
                      "width": 0.09, "rate": 100, "start": 0.0, "stop": 3.0}],
        "colliders": [{"kind": "segment", "a": [0.45, 0.0], "b": [0.8, 0.2], "radius": 0.01}],
    }, "tank")


def test_water_poured_into_a_closed_tank_stays_and_settles():
    sim = Simulation(tank_level())
    sim.run(3.0)
    poured = sim.particles.count
    assert poured == sim.emitted >= 290
    energies = []
    for _ in range(17):
        sim.run(1.0)
        energies.append(sim.kinetic_energy())
    s = sim.summary()
    assert s["escaped"] == 0
    assert s["nan"] == 0
    assert s["particles"] == poured
    # settled: the fluid's kinetic energy has fallen to a trickle (J/kg: ~ (2 cm/s)^2 / 2)
    assert energies[-1] < 2e-4, energies
    assert energies[-1] < 0.05 * max(energies[:3]), energies
    # and all of it is inside the world rectangle
    pos = sim.particles.position[: sim.particles.count]
    assert np.all((pos >= 0) & (pos <= [0.8, 0.6]))


def test_honey_is_slower_and_stickier_than_water():
    def front_after(preset):
        level = parse_level({
            "format": "splashbox.level/1",
            "world": {"size": [3.0, 0.6]},
            "fluid": {"spacing": 0.03, "preset": preset},
            "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.3, 0.45]}],
        }, "dam")
        sim = Simulation(level)
        sim.run(0.5)
        return float(np.max(sim.particles.position[: sim.particles.count, 0]))

    water, honey = front_after("water"), front_after("honey")
    assert water > 0.7
    assert honey < 0.8 * water
