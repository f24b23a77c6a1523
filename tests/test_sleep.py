"""Sleeping regions: settled water stops moving (and costing), and wakes when something reaches it."""

from __future__ import annotations

import numpy as np

from game.level import parse_level
from game.sim import Simulation


def _pool(params=None, stream_start=None):
    level = {
        "format": "splashbox.level/1",
        "world": {"size": [1.2, 0.6], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.03, **({"params": params} if params else {})},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.2, 0.24]}],
        "zones": [{"kind": "goal", "id": "right", "min": [0.9, 0.0], "max": [1.2, 0.6], "target": 0.01}],
    }
    if stream_start is not None:
        level["emitters"].append({"kind": "stream", "position": [0.15, 0.5], "direction": [0, -1], "speed": 1.0,
                                  "width": 0.06, "rate": 200, "start": stream_start, "stop": stream_start + 0.5})
    return parse_level(level, "pool")


def _settle(sim, limit=15.0):
    sim.step()  # the block is emitted by the first step
    while sim.time < limit and sim.asleep_count() < sim.particles.count:
        sim.run(0.25)
    return sim.time


def test_a_still_pool_falls_asleep_and_stays_exactly_where_it_settled():
    sim = Simulation(_pool())
    settled = _settle(sim)
    n = sim.particles.count
    assert sim.asleep_count() == n, f"still {n - sim.asleep_count()} awake after {settled:.1f} s"
    order = sim.particles.by_id()
    before = sim.particles.position[order].copy()
    sim.run(1.0)
    assert sim.asleep_count() == n
    assert np.array_equal(sim.particles.position[sim.particles.by_id()], before)
    assert sim.kinetic_energy() == 0.0
    summary = sim.summary()
    assert summary["escaped"] == 0 and summary["nan"] == 0 and summary["asleep"] == n
    # the water is level and at its depth: 0.24 m filled, the settled surface within 2 spacings
    top = np.sort(sim.particles.position[:n, 1])[-int(0.9 * n / 8):]
    assert abs(top.mean() - 0.24) < 0.06


def _far_surface(sim):
    """Mean height of the five highest particles beyond x = 0.9 m (0.75 m from the stream)."""
    pos = sim.particles.position[:sim.particles.count]
    return float(np.sort(pos[pos[:, 0] > 0.9, 1])[-5:].mean())


def test_water_poured_onto_a_sleeping_pool_wakes_it_and_the_wave_crosses_it():
    sim = Simulation(_pool(stream_start=8.0))
    _settle(sim, limit=8.0)
    n0 = sim.particles.count
    assert sim.asleep_count() == n0, "the pool should sleep before the stream starts"
    resting = _far_surface(sim)
    highest = resting
    while sim.time < 10.0:
        sim.run(0.05)
        highest = max(highest, _far_surface(sim))
    assert sim.particles.count > n0
    # the wave from where the stream lands reached the far wall through the sleeping water
    assert highest > resting + 0.03, (resting, highest)
    assert sim.summary()["escaped"] == 0 and sim.summary()["nan"] == 0


def test_a_level_may_turn_sleeping_off():
    sim = Simulation(_pool(params={"sleep_speed": 0.0}))
    sim.run(3.0)
    assert sim.sleep is None and sim.asleep_count() == 0 and sim.summary()["asleep"] == 0
