"""The grid solver (FLIP / PIC with a pressure projection): the water keeps its volume, stays out
of the walls, carries bodies as Archimedes says, and replays bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from test_bodies import submerged_area_fraction

from game.bench import measure
from game.level import LevelError, parse_level
from game.sim import Simulation


def pool(width=1.0, depth=0.45, colliders=(), **params):
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [width, 2.0 * depth], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": "flip", "params": params},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [width, depth]}],
        "colliders": list(colliders),
    }, "flip pool")


def test_a_still_pool_keeps_its_height_and_comes_to_rest():
    """A pool 0.45 m deep settles within 2 % of its uncompressed height and does not keep moving
    (a grid projection without its volume correction drifts: particles cluster and leave voids)."""
    sim = Simulation(pool())
    sim.run(3.0)
    p = sim.particles
    pos = p.position[:p.count]
    h0 = measure.uncompressed_height(p.count, sim.spacing, 1.0)
    surface = measure.surface_height(pos, sim.spacing)
    assert abs(surface / h0 - 1.0) < 0.02, (surface, h0)
    assert float(np.abs(p.velocity[:p.count]).max()) < 0.2
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0 and s["particles"] == sim.emitted


def test_boxes_float_with_the_submerged_share_archimedes_gives():
    """Boxes of density 250, 500 and 750 float with a quarter, half and three quarters of their
    area under the water line (the pressure on their faces, solved with the water)."""
    densities = (250.0, 500.0, 750.0)
    xs = (0.35, 1.05, 1.75)
    boxes = [{"kind": "box", "center": [x, 0.6], "size": [0.24, 0.24], "body": "dynamic", "density": d}
             for x, d in zip(xs, densities)]
    sim = Simulation(pool(2.1, 0.45, boxes))
    sim.run(4.0)
    bodies = [entry.body for entry in sim.world.bodies]
    shares = []
    for _ in range(8):
        sim.run(0.25)
        pos = sim.particles.position[: sim.particles.count]
        between = np.min(np.abs(pos[:, 0, None] - np.array(xs)[None, :]), axis=1) > 0.25
        line = float(np.sort(pos[between, 1])[-20:].mean() + 0.5 * sim.spacing)
        shares.append([submerged_area_fraction(b, 0.12, line) for b in bodies])
    fractions = np.mean(shares, axis=0)
    for d, fraction in zip(densities, fractions):
        assert abs(fraction - d / 1000.0) < 0.06, (d, fractions)
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0


def test_a_heavy_box_sinks_and_a_light_one_on_the_floor_rises():
    heavy = {"kind": "box", "center": [0.3, 0.6], "size": [0.12, 0.12], "body": "dynamic", "density": 3000.0}
    light = {"kind": "box", "center": [0.7, 0.061], "size": [0.12, 0.12], "body": "dynamic", "density": 300.0}
    sim = Simulation(pool(1.0, 0.4, [heavy, light]))
    sim.run(3.0)
    sunk, risen = (entry.body for entry in sim.world.bodies)
    assert sunk.position.y < 0.07  # on the floor (half its height is 0.06)
    assert risen.position.y > 0.3  # at the surface, 0.4 m up


def test_a_stream_at_10_m_s_never_passes_a_5_mm_sloped_segment():
    a, b = np.array([1.0, 0.0]), np.array([1.36, 1.2])
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [2.0, 1.2], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": "flip"},
        "emitters": [{"kind": "stream", "position": [0.1, 0.6], "direction": [1.0, 0.05], "speed": 10.0,
                      "width": 0.08, "rate": 1500, "start": 0.0, "stop": 1.0}],
        "colliders": [{"kind": "segment", "a": a.tolist(), "b": b.tolist(), "radius": 0.005}],
    }, "jet")
    sim = Simulation(level)
    normal = np.array([b[1] - a[1], -(b[0] - a[0])])
    normal /= np.linalg.norm(normal)
    worst = -np.inf
    for _ in range(int(1.5 / sim.dt)):
        sim.step()
        pos = sim.particles.position[: sim.particles.count]
        if len(pos):
            worst = max(worst, float(np.max((pos - a) @ normal)))
    assert sim.emitted > 1000
    assert worst < 0.0, f"a particle reached {worst:.4f} m beyond the wall"
    assert sim.summary()["escaped"] == 0


def test_the_same_level_gives_the_same_state_hash():
    box = {"kind": "box", "center": [0.5, 0.6], "size": [0.12, 0.12], "body": "dynamic", "density": 500.0}
    hashes = []
    for _ in range(2):
        sim = Simulation(pool(1.0, 0.3, [box]))
        sim.run(1.0)
        hashes.append(sim.state_hash())
    assert hashes[0] == hashes[1]


def test_a_level_names_the_grid_solver_and_only_its_parameters():
    assert pool().fluid.solver == "flip"
    with pytest.raises(LevelError, match="fluid.params.xsph"):
        pool(xsph=0.1)
    with pytest.raises(LevelError, match="fluid.params.cfl"):
        pool(cfl=5.0)
