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


def test_water_poured_onto_a_sleeping_pool_wakes_it_and_the_wave_crosses_it():
    sim = Simulation(_pool(stream_start=6.0))
    _settle(sim, limit=6.0)
    p = sim.particles
    n0 = p.count
    assert sim.asleep_count() == n0, "the pool should sleep before the stream starts"
    order = p.by_id()
    far_ids = p.ids[order][p.position[order, 0] > 0.9]
    far_before = p.position[order][p.position[order, 0] > 0.9].copy()
    sim.run(8.0 - sim.time)
    p = sim.particles
    assert p.count > n0
    by_id = {int(i): k for k, i in enumerate(p.ids[:p.count])}
    far_after = np.array([p.position[by_id[int(i)]] for i in far_ids])
    # water at the far end, 0.75 m from where the stream lands, moved up as the pool filled
    assert (far_after[:, 1] - far_before[:, 1]).mean() > 0.01
    assert sim.summary()["escaped"] == 0 and sim.summary()["nan"] == 0


def test_a_level_may_turn_sleeping_off():
    sim = Simulation(_pool(params={"sleep_speed": 0.0}))
    sim.run(3.0)
    assert sim.sleep is None and sim.asleep_count() == 0 and sim.summary()["asleep"] == 0
