"""Position based fluids: the projection itself, and water that stays, settles, holds its density,
runs the same on one thread as on two, and floats a box."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import run_json

from game.fluid.boundary import Contacts
from game.fluid.grid import Grid
from game.fluid.particles import Particles
from game.fluid.pbf import PBFSolver, displacement_pass
from game.fluid.presets import resolve_params
from game.level import parse_level
from game.sim import Simulation


def level(data: dict, name: str = "pbf"):
    return parse_level({"format": "splashbox.level/1", **data}, name)


def patch(spacing=0.02, n=16, squeeze=0.9, noise=0.05, seed=1):
    """A square patch of particles compressed toward its centre, with a little noise, far from any wall."""
    g = np.stack(np.meshgrid(np.arange(n) * spacing, np.arange(n) * spacing), -1).reshape(-1, 2)
    centre = 0.5 * (n - 1) * spacing
    rng = np.random.default_rng(seed)
    pos = 0.3 + centre + (g - centre) * squeeze + rng.normal(0.0, noise * spacing, g.shape)
    particles = Particles(len(pos))
    particles.add(pos, np.zeros_like(pos))
    return particles


def solver_and_grid(spacing=0.02, **overrides):
    solver = PBFSolver(spacing, resolve_params("pbf", "water", overrides))
    grid = Grid((0.0, 0.0), (1.0, 1.0), solver.kernel_radius)
    return solver, grid


# -- the projection on its own -----------------------------------------------------------------

def test_the_position_correction_conserves_momentum():
    """Pair terms are antisymmetric: a compressed patch away from walls moves with zero net shift."""
    particles = patch()
    solver, grid = solver_and_grid()
    grid.sort(particles)
    n = particles.count
    contacts = Contacts(n)
    awake = np.ones(n, dtype=np.bool_)
    solver._reserve(n)
    moves = grid.rows(n)
    step = np.random.default_rng(2).uniform(-0.05, 0.0, n)
    xs = np.ascontiguousarray(particles.position[:n, 0])
    ys = np.ascontiguousarray(particles.position[:n, 1])
    displacement_pass(
        0, n, xs, ys, particles.ids, grid.particle_cell, grid.cell_start, grid.nx, grid.ny,
        solver.kernel_radius, solver.scale, step, 0.0, 4, solver.inv_w_dq, contacts.span, contacts.distance,
        contacts.normal, solver.table, moves, contacts.push, awake, 1.0, np.full(n, 1.0),
    )
    moves = moves[:n]
    assert np.max(np.abs(moves)) > 1e-5  # it did move particles
    assert np.all(np.abs(moves.sum(axis=0)) < 1e-12 * n)


@pytest.mark.parametrize("solver_name", ["clavet", "pbf"])
def test_a_substeps_passes_together_move_a_squeezed_particle_at_most_the_correction_speed(solver_name):
    """A patch squeezed to a third of its area, relaxed in a short substep with many passes: no
    particle leaves faster than CORRECTION_SPEED, however many passes push it (one limit per pass
    had let a squeeze add it once per pass, and once more per substep the CFL limit added)."""
    from game.fluid import clavet, pbf

    module = {"clavet": clavet, "pbf": pbf}[solver_name]
    solver_class = {"clavet": clavet.ClavetSolver, "pbf": PBFSolver}[solver_name]
    particles = patch(squeeze=0.55, noise=0.0)
    solver = solver_class(0.02, resolve_params(solver_name, "water", {"iterations": 12.0}))
    grid = Grid((0.0, 0.0), (1.0, 1.0), solver.kernel_radius)
    grid.sort(particles)
    n = particles.count
    contacts = Contacts(n)
    awake = np.ones(n, dtype=np.bool_)
    dt = 1.0 / 4000.0
    start = particles.position[:n].copy()
    solver.relax(particles, grid, contacts, dt, awake)
    moved = np.hypot(*(particles.position[:n] - start).T)
    assert moved.max() > 0.5 * module.CORRECTION_SPEED * dt  # the squeeze does push at the limit
    assert moved.max() <= module.CORRECTION_SPEED * dt * (1.0 + 1e-9)


@pytest.mark.parametrize("chebyshev", [0.0, 0.9])
def test_iterations_take_a_compressed_patch_to_rest_density(chebyshev):
    particles = patch(squeeze=0.92)
    solver, grid = solver_and_grid(iterations=1, chebyshev=chebyshev)
    n = particles.count
    contacts = Contacts(n)
    awake = np.ones(n, dtype=np.bool_)
    grid.sort(particles)
    solver.relax(particles, grid, contacts, 1.0 / 480.0, awake)
    first = solver.max_density_error  # measured before the first correction
    solver.iterations = 20
    for _ in range(10):
        grid.sort(particles)
        solver.relax(particles, grid, contacts, 1.0 / 480.0, awake)
    assert first > 0.1  # squeezed to 0.92 of its spacing: about 18 % over rest density
    assert solver.max_density_error < 0.01, (first, solver.max_density_error)


def test_coincident_particles_separate_the_same_way_every_time():
    def run():
        particles = patch(n=6, squeeze=1.0, noise=0.0)
        pos = particles.position
        pos[7] = pos[8]  # two particles on one point
        solver, grid = solver_and_grid(iterations=4)
        contacts = Contacts(particles.count)
        grid.sort(particles)
        solver.relax(particles, grid, contacts, 1.0 / 480.0, np.ones(particles.count, dtype=np.bool_))
        order = particles.by_id()
        return particles.position[: particles.count][order]

    first, second = run(), run()
    assert np.all(np.isfinite(first))
    assert np.linalg.norm(first[7] - first[8]) > 1e-4
    assert np.array_equal(first, second)


# -- whole levels --------------------------------------------------------------------------

def test_a_level_can_select_pbf():
    sim = Simulation(level({"world": {"size": [0.4, 0.4]}, "fluid": {"spacing": 0.04, "solver": "pbf"},
                            "emitters": [{"kind": "block", "min": [0, 0], "max": [0.2, 0.2]}]}))
    assert isinstance(sim.fluid, PBFSolver)
    sim.run(0.1)
    assert sim.summary()["solver"] == "pbf"


def test_a_sloshing_tank_stays_settles_and_holds_its_density():
    """Water released from one side of a closed tank: none leaves, it comes to rest, and the deep
    part is within the density bound measured for the water preset (docs/solvers.md)."""
    sim = Simulation(level({
        "world": {"size": [0.6, 0.7], "bounds": "closed"},
        "fluid": {"spacing": 0.02, "solver": "pbf"},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.3, 0.5]}],
    }))
    energies = []
    for _ in range(8):
        sim.run(0.5)
        energies.append(sim.kinetic_energy())
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0
    assert energies[-1] < 0.02 * max(energies), energies
    # settled: the water now lies over the whole floor, 0.25 m deep; its densest particle is at
    # most 1 % above rest density (about 0.5 % measured) and the mean deviation small
    peak = 0.0
    for _ in range(30):
        sim.step()
        peak = max(peak, sim.fluid.max_density_error)
    assert peak < 0.01, peak
    assert sim.fluid.mean_density_error < 0.02
    pos = sim.particles.position[: sim.particles.count]
    assert np.all((pos >= 0.0) & (pos <= [0.6, 0.7]))


def test_a_dam_break_with_vorticity_and_artificial_pressure_runs_finite():
    sim = Simulation(level({
        "world": {"size": [1.2, 0.6], "bounds": "closed"},
        "fluid": {"spacing": 0.025, "solver": "pbf", "params": {"vorticity": 0.3, "scorr_k": 0.002}},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.3, 0.4]}],
        "colliders": [{"kind": "segment", "a": [0.7, 0.0], "b": [1.2, 0.25], "radius": 0.01}],
    }))
    sim.run(1.0)
    s = sim.summary()
    assert s["nan"] == 0 and s["escaped"] == 0
    front = float(np.max(sim.particles.position[: sim.particles.count, 0]))
    assert front > 0.6  # the column collapsed and ran along the floor
    assert math.isfinite(s["kinetic_energy"]) and s["kinetic_energy"] < 5.0


def test_one_and_two_threads_give_the_same_state(write_level):
    path = write_level({
        "world": {"size": [0.8, 0.5], "bounds": "closed"},
        "fluid": {"spacing": 0.03, "solver": "pbf", "params": {"vorticity": 0.2, "scorr_k": 0.002}},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.8, 0.15]},
                     {"kind": "stream", "position": [0.7, 0.4], "direction": [-1, -1], "speed": 1.0,
                      "width": 0.06, "rate": 60, "stop": 0.5}],
        "colliders": [{"kind": "box", "center": [0.3, 0.25], "size": [0.12, 0.12], "body": "dynamic",
                       "density": 500}],
    })
    one = run_json(path, "--solver", "pbf", "--seconds", "0.6", env={"NUMBA_NUM_THREADS": "1"})
    two = run_json(path, "--solver", "pbf", "--seconds", "0.6", env={"NUMBA_NUM_THREADS": "2"})
    assert one["solver"] == two["solver"] == "pbf"
    assert one["particles"] == two["particles"] > 150
    assert one["state_hash"] == two["state_hash"]
    assert one["nan"] == 0 and one["escaped"] == 0


def submerged_fraction(body, half, surface):
    """Share of a square body's area below the water line y = surface (any orientation)."""
    c, s = math.cos(body.angle), math.sin(body.angle)
    u = (np.arange(60) + 0.5) / 60 * 2 * half - half
    gx, gy = np.meshgrid(u, u)
    return float(np.mean(body.position.y + s * gx + c * gy < surface))


def test_a_box_half_as_dense_as_water_floats_half_submerged():
    sim = Simulation(level({
        "world": {"size": [1.2, 0.8], "bounds": "closed"},
        "fluid": {"spacing": 0.02, "solver": "pbf"},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.2, 0.3]}],
        "colliders": [{"kind": "box", "center": [0.6, 0.45], "size": [0.2, 0.2], "body": "dynamic",
                       "density": 500.0}],
    }))
    sim.run(4.0)
    body = sim.world.bodies[0].body
    pos = sim.particles.position[: sim.particles.count]
    far = np.abs(pos[:, 0] - 0.6) > 0.3
    surface = float(np.sort(pos[far, 1])[-20:].mean() + 0.5 * sim.spacing)
    fraction = submerged_fraction(body, 0.1, surface)
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0
    assert body.position.y > 0.2  # floating, not resting on the floor (half its height is 0.1)
    assert abs(fraction - 0.5) < 0.06, fraction
    assert abs(body.velocity.y) < 0.1


def test_the_grid_rows_hold_every_neighbour_within_the_kernel_radius():
    """The narrow cells' rows (kernels.row_range) reach every particle within h of a particle,
    wherever it lies in its cell, at the grid's edges too."""
    from game.fluid.kernels import row_range

    rng = np.random.default_rng(5)
    h = 0.05
    pos = rng.uniform(0.0, 0.4, (600, 2))
    particles = Particles(len(pos))
    particles.add(pos, np.zeros_like(pos))
    grid = Grid((0.0, 0.0), (0.4, 0.4), h)
    grid.sort(particles)
    n = particles.count
    p = particles.position[:n]
    for i in range(n):
        found = set()
        for dy in (-1, 0, 1):
            lo, hi = row_range(grid.cell_start, grid.nx, grid.ny, grid.particle_cell[i], dy)
            found.update(range(int(lo), int(hi)))
        near = np.flatnonzero(np.hypot(*(p - p[i]).T) < h)
        assert set(near.tolist()) <= found, i
        assert len(found) < 0.6 * n  # a neighbourhood, not the whole grid
