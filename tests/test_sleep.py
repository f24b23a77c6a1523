"""Sleeping regions: settled water stops moving (and costing), and wakes when something reaches it."""

from __future__ import annotations

import numpy as np
import pytest

from game.level import parse_level
from game.sim import Simulation

# the level format's default solver (a particle solver: the regions are its neighbour grid's) and the
# grid solver (the regions are its own cells', and all its water sleeps at once)
SOLVERS = ("clavet", "flip")


def _pool(params=None, stream_start=None, solver="clavet"):
    level = {
        "format": "splashbox.level/1",
        "world": {"size": [1.2, 0.6], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.03, "solver": solver, **({"params": params} if params else {})},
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


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_still_pool_falls_asleep_and_stays_exactly_where_it_settled(solver):
    sim = Simulation(_pool(solver=solver))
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


@pytest.mark.parametrize("solver", SOLVERS)
def test_water_poured_onto_a_sleeping_pool_wakes_it_and_the_wave_crosses_it(solver):
    sim = Simulation(_pool(stream_start=8.0, solver=solver))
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


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_level_may_turn_sleeping_off(solver):
    sim = Simulation(_pool(params={"sleep_speed": 0.0}, solver=solver))
    sim.run(3.0)
    assert sim.sleep is None and sim.asleep_count() == 0 and sim.summary()["asleep"] == 0


def test_a_stirred_grid_pool_comes_to_rest_and_all_of_it_sleeps_at_once():
    sim = Simulation(_pool(solver="flip"))
    sim.step()
    p = sim.particles
    n = p.count
    p.velocity[:n, 0] = 0.3 * np.cos(np.pi * p.position[:n, 0] / 1.2)  # the pool's first sloshing mode
    seen = set()
    while sim.time < 30.0 and sim.asleep_count() < n:
        sim.step()
        seen.add(sim.asleep_count())
    assert sim.asleep_count() == n, f"still awake after {sim.time:.1f} s"
    assert seen == {0, n}, "a grid solver's water sleeps all at once or not at all"
    assert sim.time > 2.0  # it sloshed first: the bench's calm pool is a settled one, not a stopped one
    order = p.by_id()
    before = p.position[order].copy()
    sim.run(1.0)
    assert np.array_equal(p.position[p.by_id()], before) and sim.kinetic_energy() == 0.0


def _settle_by_the_rules(position, previous, velocity, calm, awake, active, n, limit2, steps, origin, inv, rnx, rny,
                         boxes, whole=False, single=False):
    """The sleeping regions' bookkeeping of game/fluid/sleep.py written out particle by particle
    (``single``: its region coordinates in single precision, as with a single precision scratch)."""
    def region(x, y):
        if single:
            fx = np.float32(np.float32(x - origin[0]) * np.float32(inv))
            fy = np.float32(np.float32(y - origin[1]) * np.float32(inv))
        else:
            fx, fy = (x - origin[0]) * inv, (y - origin[1]) * inv
        rx = min(max(int(np.floor(fx)), 0), rnx - 1)
        ry = min(max(int(np.floor(fy)), 0), rny - 1)
        return ry, rx

    restless = np.zeros((rny, rnx), dtype=bool)
    for i in range(n):
        v2 = velocity[i, 0] ** 2 + velocity[i, 1] ** 2
        if not v2 <= limit2:  # NaN counts as fast
            calm[i] = 0
        elif calm[i] < steps:
            calm[i] += 1
        if calm[i] < steps:
            restless[region(*position[i])] = True
    for lo_x, lo_y, hi_x, hi_y in boxes:
        (ay, ax), (by, bx) = region(lo_x, lo_y), region(hi_x, hi_y)
        restless[ay:by + 1, ax:bx + 1] = True

    def spread(source):
        return np.array([[source[max(y - 1, 0):y + 2, max(x - 1, 0):x + 2].any() for x in range(rnx)]
                         for y in range(rny)])

    awake_region = spread(restless)
    active_region = spread(awake_region)
    if whole:
        stirred = any(awake_region[region(*position[i])] for i in range(n))
        awake_region[...] = active_region[...] = stirred
    for i in range(n):
        r = region(*position[i])
        if awake[i] and not awake_region[r]:
            velocity[i] = 0.0
            previous[i] = position[i]
        awake[i] = awake_region[r]
        active[i] = active_region[r]
    return int(sum(awake[:n]))


@pytest.mark.parametrize("whole, single", [(False, False), (True, True), (True, False)])
def test_the_sleeping_bookkeeping_follows_its_rules_particle_by_particle(whole, single):
    from game.fluid.sleep import settle

    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(0, 400))
        capacity = n + 3  # the arrays are longer than the water, as the particles' are
        rnx, rny = int(rng.integers(1, 12)), int(rng.integers(1, 9))
        inv = float(rng.uniform(2.0, 10.0))
        origin = rng.normal(0.0, 1.0, 2)
        position = origin + rng.uniform(-0.3, 1.3, (capacity, 2)) * [rnx / inv, rny / inv]
        # mostly calm water, so that the restless regions are few and their spread shows
        velocity = rng.normal(0.0, 0.01, (capacity, 2))
        velocity[rng.random(capacity) < 0.01] = 0.1
        velocity[rng.random(capacity) < 0.01] = np.nan  # counts as fast
        previous = position + rng.normal(0.0, 0.01, (capacity, 2))
        calm = np.where(rng.random(capacity) < 0.95, 60, rng.integers(0, 62, capacity)).astype(np.int32)
        awake = rng.random(capacity) < 0.7
        active = rng.random(capacity) < 0.8
        lo = origin + rng.uniform(-0.5, 1.0, (int(rng.integers(0, 4)), 2)) * [rnx / inv, rny / inv]
        boxes = np.hstack([lo, lo + rng.uniform(0.0, 0.6, lo.shape)])
        ours = [a.copy() for a in (position, previous, velocity, calm, awake, active)]
        theirs = [a.copy() for a in ours]
        grids = [np.zeros((rny + 1, rnx), dtype=bool), np.zeros((rny, rnx), dtype=bool),
                 np.zeros((rny, rnx), dtype=bool)]
        # scratch: whatever it held is overwritten
        work = np.full((capacity, 2), np.nan, dtype=np.float32 if single else np.float64)
        count = settle(*ours, n, 0.03 ** 2, 60, origin, inv, (rnx - 1, rny - 1), boxes, *grids, work, whole)
        expected = _settle_by_the_rules(*theirs, n, 0.03 ** 2, 60, origin, inv, rnx, rny, boxes, whole, single)
        assert count == expected, trial
        for name, a, b in zip(("position", "previous", "velocity", "calm", "awake", "active"), ours, theirs):
            assert np.array_equal(a, b, equal_nan=True), (trial, name)
