"""A fast jet never tunnels through a thin wall (the swept clamp)."""

from __future__ import annotations

import numpy as np
import pytest
from test_bodies import DEFAULT_AND_GRID, fluid

from game.level import parse_level
from game.sim import Simulation


@pytest.mark.parametrize("solver", DEFAULT_AND_GRID)
def test_stream_at_10_m_s_never_passes_a_5_mm_sloped_segment(solver):
    # the wall runs from the floor to the ceiling: the far side is sealed, so any particle found
    # there went through
    a, b = np.array([1.0, 0.0]), np.array([1.36, 1.2])
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [2.0, 1.2], "bounds": "closed"},
        "fluid": fluid(0.02, solver),
        "emitters": [{"kind": "stream", "position": [0.1, 0.6], "direction": [1.0, 0.05], "speed": 10.0,
                      "width": 0.08, "rate": 1500, "start": 0.0, "stop": 1.0}],
        "colliders": [{"kind": "segment", "a": a.tolist(), "b": b.tolist(), "radius": 0.005}],
    }, "jet")
    sim = Simulation(level)
    normal = np.array([b[1] - a[1], -(b[0] - a[0])])
    normal /= np.linalg.norm(normal)  # points toward +x: the far side

    worst = -np.inf
    for _ in range(int(1.5 / sim.dt)):
        sim.step()
        pos = sim.particles.position[: sim.particles.count]
        if len(pos):
            worst = max(worst, float(np.max((pos - a) @ normal)))
    assert sim.emitted > 1000
    assert worst < 0.0, f"a particle reached {worst:.4f} m beyond the wall"
    assert sim.summary()["escaped"] == 0
