"""The velocity passes (viscosity impulses and XSPH in one gather): a uniform flow is left alone,
approaching water is slowed without losing momentum, receding water is not, XSPH pulls an odd
velocity toward its neighbours', and sleeping water is only smoothed."""

from __future__ import annotations

import numpy as np

from game.fluid.clavet import velocity_smoothing
from game.fluid.grid import Grid
from game.fluid.particles import Particles
from game.fluid.pbf import PBFSolver
from game.fluid.presets import resolve_params

SPACING = 0.02


def block(velocity, n=10):
    """A square block of particles at rest spacing, far from the grid's edges, with ``velocity(p)``."""
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2) * SPACING + 0.3
    particles = Particles(len(g))
    particles.add(g, np.array([velocity(p) for p in g], dtype=float))
    return particles


def smoothed(particles, xsph=0.0, beta=0.5, sigma=0.0, awake=None, dt=1.0 / 480.0):
    """The new velocities of ``particles`` (sorted into the grid first) after one velocity pass."""
    solver = PBFSolver(SPACING, resolve_params("pbf", "water", {}))
    h = solver.kernel_radius
    grid = Grid((0.0, 0.0), (1.0, 1.0), h)
    grid.sort(particles)
    n = particles.count
    awake = np.ones(n, dtype=np.bool_) if awake is None else awake[particles.ids[:n]]
    p, v = particles.position[:n], particles.velocity[:n]
    out = np.zeros((n, 2))
    velocity_smoothing(0, n, p[:, 0].copy(), p[:, 1].copy(), v[:, 0].copy(), v[:, 1].copy(), grid.particle_cell,
                       grid.cell_start, grid.nx, grid.ny, h, dt, sigma / (h * h), beta / h, solver.pair_limit, xsph,
                       out, awake)
    return particles, out


def test_a_uniform_flow_is_left_alone():
    particles, out = smoothed(block(lambda p: (0.7, -0.3)), xsph=0.5)
    assert np.allclose(out, particles.velocity[:particles.count], atol=1e-12)


def test_approaching_water_is_slowed_and_keeps_its_momentum():
    # the left half moves right, the right half left: every pair across the middle approaches
    particles, out = smoothed(block(lambda p: (1.0 if p[0] < 0.39 else -1.0, 0.0)))
    before = particles.velocity[:particles.count]
    assert np.abs(out[:, 0]).sum() < np.abs(before[:, 0]).sum() - 1.0  # the collision is damped
    assert abs(out[:, 0].sum() - before[:, 0].sum()) < 1e-9  # pairwise impulses, equal and opposite
    assert abs(out[:, 1].sum()) < 1e-9


def test_receding_water_is_not_slowed():
    particles, out = smoothed(block(lambda p: (-1.0 if p[0] < 0.39 else 1.0, 0.0)))
    assert np.array_equal(out, particles.velocity[:particles.count])


def test_xsph_pulls_an_odd_velocity_toward_its_neighbours():
    odd = np.array([0.3 + 5 * SPACING, 0.3 + 5 * SPACING])

    def velocity(p):
        return (2.0, 0.0) if np.allclose(p, odd) else (0.0, 0.0)

    particles, out = smoothed(block(velocity), xsph=0.1, beta=0.0)
    k = int(np.flatnonzero(np.all(np.isclose(particles.position[:particles.count], odd), axis=1))[0])
    assert 1.7 < out[k, 0] < 2.0 and abs(out[k, 1]) < 1e-12
    others = np.delete(out[:, 0], k)
    assert others.max() > 0.0 and others.min() >= 0.0  # its neighbours are pulled along a little
    particles, plain = smoothed(block(velocity), xsph=0.0, beta=0.0)
    assert np.array_equal(plain, particles.velocity[:particles.count])


def test_sleeping_water_gets_no_impulses_but_is_smoothed():
    def velocity(p):
        return (1.0 if p[0] < 0.39 else -1.0, 0.0)

    asleep = np.zeros(100, dtype=np.bool_)
    particles, out = smoothed(block(velocity), awake=asleep)
    assert np.array_equal(out, particles.velocity[:particles.count])
    particles, out = smoothed(block(velocity), xsph=0.1, awake=asleep, beta=0.0)
    awake_particles, awake_out = smoothed(block(velocity), xsph=0.1, beta=0.0)
    assert np.allclose(out, awake_out) and not np.array_equal(out, particles.velocity[:particles.count])
