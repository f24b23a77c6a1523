"""Double density relaxation: Clavet, Beaudoin & Poulin, "Particle-based viscoelastic fluid
simulation", SCA 2005 (the thesis' method), in a gather (Jacobi) form.

Per step, after gravity and prediction (``x += v dt``):

1. density ``rho_i = sum (1 - q)^2`` and near density ``rho_near_i = sum (1 - q)^3``
   over neighbours closer than the kernel radius h, q = r / h (paper, eq. 1 and 4), walls
   adding their half-plane share (:mod:`game.fluid.boundary`);
2. pressure ``P_i`` from the density error, near pressure ``P_near_i`` from excess near
   density (eq. 2 and 5);
3. every particle moves by the displacements its pairs give it (eq. 6, algorithm 2): the
   paper's scatter ``x_j += D/2, x_i -= D/2`` is gathered, so particle i adds
   ``-dt^2/2 [(P_i + P_j)(1 - q) + (P_near_i + P_near_j)(1 - q)^2] r_ij`` for every j: each
   particle writes only its own slot, the kernels run in parallel and the result does not
   depend on the thread count.

After the collision sweep and ``v = (x - x_prev) / dt`` come the pairwise viscosity impulses
(algorithm 5, sigma linear, beta quadratic), gathered the same way.

Two choices go beyond the paper, both because a game level's water column is tens of
particles deep. The stiffness is not a constant but set per particle so that a pass removes a
fraction ``relaxation`` of the density error (the diagonal of the relaxation's response, as
in implicit SPH); a constant k either compresses deep water or explodes at the surface. And
the pressure is carried from step to step (``pressure_memory``): the water's weight is then
held by the pressure already built up rather than by new compression every step, so a deep
tank stays within a fraction of a percent of rest density. ``pressure_memory = 0`` and one
iteration is the published method. Pressure is clamped at zero (no tension, free surface).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from game.fluid.boundary import (
    DENSITY,
    NEAR_DENSITY,
    NEAR_PUSH,
    PUSH,
    lattice_density,
    wall_lookup,
    wall_table,
)
from game.fluid.kernels import (
    COINCIDENT,
    CORRECTION_SPEED,
    FAST,
    INDEX,
    capped_move,
    density_errors,
    pair_direction,
    row_range,
)
from game.threads import cooperate, rendezvous


@nb.njit(cache=True, no_cfunc_wrapper=True)
def update_pressure(i, rho, rho_near, response, dt2, rest_density, rest_near_density, relaxation, near_stiffness,
                    pressure, pressure_step, near_pressure):
    """Pressure (eq. 2, clamped at zero) and near pressure (eq. 5, on excess near density only) of
    particle ``i`` from its density ``rho``, near density and response.

    ``pressure[i]`` holds the pressure this pass starts from (before the first pass of a step,
    the carried pressure) and receives the corrected total. Its displacement was applied already
    (by the warm start, or by the passes before), so ``pressure_step[i]`` gets only the change,
    what this pass must still move. Called by :func:`compute_densities` as soon as a particle's
    sums are done, so its near density and response need no arrays of their own."""
    stiffness = relaxation / max(dt2 * response, 1e-12)
    error = rho / rest_density - 1.0
    total = pressure[i] + stiffness * error * rest_density
    if total < 0.0:
        total = 0.0
    pressure_step[i] = total - pressure[i]
    pressure[i] = total
    excess = rho_near - rest_near_density
    near_pressure[i] = near_stiffness * stiffness * excess if excess > 0.0 else 0.0


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, fastmath=FAST)
def compute_densities(start, stop, xs, ys, particle_cell, cell_start, nx, ny, kernel_radius,
                      contact_span, contact_distance, contact_normal, table,
                      density, active, rest_density, dt2, rest_near_density, relaxation, near_stiffness,
                      pressure, pressure_step, near_pressure):
    """Density, near density and the relaxation's diagonal response of every active particle
    (eq. 1, 4), and from them its pressures (:func:`update_pressure`); a sleeping one far from
    awake water is given the rest density and moves no neighbour.

    The neighbour loop has no branch: a candidate beyond the kernel radius weighs zero, and the
    particle itself (and a neighbour at the same point, whose direction is undefined) adds
    nothing to the direction sum; its own weight of one is taken off the sums. The loop then
    compiles to vector instructions (twice as fast as the loop that skips candidates)."""
    h = kernel_radius
    inv_h = 1.0 / h
    for i in range(INDEX(start), INDEX(stop)):
        if not active[i]:
            density[i] = rest_density
            pressure_step[i] = 0.0
            near_pressure[i] = 0.0
            continue
        xi = xs[i]
        yi = ys[i]
        rho = -1.0  # the particle itself adds (1 - 0)^2 = 1
        rho_near = -1.0
        sx = 0.0
        sy = 0.0
        cell = particle_cell[i]
        for dy in range(-1, 2):
            lo, hi = row_range(cell_start, nx, ny, cell, dy)
            for j in range(lo, hi):
                rx = xs[j] - xi
                ry = ys[j] - yi
                r = math.sqrt(rx * rx + ry * ry)
                w = max(1.0 - r * inv_h, 0.0)
                ww = w * w
                rho += ww
                rho_near += ww * w
                # w u = w r_vec / r; zero for the particle itself (r_vec = 0)
                scale = w / max(r, COINCIDENT)
                sx += scale * rx
                sy += scale * ry
        for slot in range(contact_span[i, 0], contact_span[i, 1]):
            d = contact_distance[slot]
            rho += wall_lookup(table, d, h, DENSITY)
            rho_near += wall_lookup(table, d, h, NEAR_DENSITY)
            push = wall_lookup(table, d, h, PUSH)
            # ghosts lie behind the wall: their (1 - q) r sum points into the solid
            sx -= push * contact_normal[slot, 0]
            sy -= push * contact_normal[slot, 1]
        density[i] = rho
        # d rho_i / d P_i = -(dt^2 / h)(rho_i + |S_i|^2); dt^2 is applied in update_pressure
        response = (rho + sx * sx + sy * sy) / h
        update_pressure(i, rho, rho_near, response, dt2, rest_density, rest_near_density, relaxation, near_stiffness,
                        pressure, pressure_step, near_pressure)


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def wall_push(table, distance, kernel_radius, half_dt2, pressure, near_pressure):
    """Push a wall gives a particle (along its normal): the pair term with the ghosts' own
    pressure taken as zero. Ghosts that mirrored the particle's pressure (twice the push) made a
    stiff wall spring that rang against the swept clamp: a still pool then jittered at about
    0.2 m/s (kinetic energy 0.03 J/kg), 100 times what it does with this push."""
    return half_dt2 * (pressure * wall_lookup(table, distance, kernel_radius, PUSH)
                       + near_pressure * wall_lookup(table, distance, kernel_radius, NEAR_PUSH))


@nb.njit(cache=True, no_cfunc_wrapper=True)
def coincident_pairs(xs, ys, ids, i, particle_cell, cell_start, nx, ny, kernel_radius, half_dt2,
                     pressure_step, near_pressure):
    """The pair displacement of particle ``i`` when a neighbour sits at its very point: as in
    :func:`relax_positions`, with such pairs separated along a deterministic direction. Rare
    (emitters, squeezes), so it may branch."""
    dx = 0.0
    dy_ = 0.0
    pi = pressure_step[i]
    ni = near_pressure[i]
    cell = particle_cell[i]
    for dy in range(-1, 2):
        lo, hi = row_range(cell_start, nx, ny, cell, dy)
        for j in range(lo, hi):
            inside, w, ux, uy = pair_direction(xs, ys, ids, i, j, kernel_radius)
            if not inside:
                continue
            magnitude = half_dt2 * ((pi + pressure_step[j]) * w + (ni + near_pressure[j]) * w * w)
            dx -= magnitude * ux
            dy_ -= magnitude * uy
    return dx, dy_


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, fastmath=FAST)
def relax_positions(start, stop, xs, ys, ids, particle_cell, cell_start, nx, ny, kernel_radius, dt,
                    pressure_step, near_pressure, contact_span, contact_distance, contact_normal,
                    table, displacement, contact_push, awake, max_move, budget):
    """The gathered displacement of every particle (eq. 6): pairs, then walls.

    A pass moves no particle further than ``max_move`` nor than what is left of its ``budget``
    for the substep (:func:`~game.fluid.kernels.capped_move`): a squeezed cluster then relaxes
    over a few passes instead of blowing apart in one. The pair loop has no branch (see
    :func:`compute_densities`); it counts the neighbours at the particle's very point, and a
    particle that has one is summed again by :func:`coincident_pairs`.
    """
    h = kernel_radius
    inv_h = 1.0 / h
    close2 = COINCIDENT * COINCIDENT
    half_dt2 = 0.5 * dt * dt
    for i in range(INDEX(start), INDEX(stop)):
        dx = 0.0
        dy_ = 0.0
        if awake[i]:
            xi = xs[i]
            yi = ys[i]
            pi = pressure_step[i]
            ni = near_pressure[i]
            close = 0  # candidates at this very point, the particle itself included
            cell = particle_cell[i]
            for dy in range(-1, 2):
                lo, hi = row_range(cell_start, nx, ny, cell, dy)
                for j in range(lo, hi):
                    rx = xs[j] - xi
                    ry = ys[j] - yi
                    r2 = rx * rx + ry * ry
                    r = math.sqrt(r2)
                    w = max(1.0 - r * inv_h, 0.0)
                    magnitude = half_dt2 * ((pi + pressure_step[j]) * w + (ni + near_pressure[j]) * w * w)
                    scale = magnitude / max(r, COINCIDENT)
                    dx -= scale * rx
                    dy_ -= scale * ry
                    close += 1 if r2 < close2 else 0
            if close > 1:
                dx, dy_ = coincident_pairs(xs, ys, ids, i, particle_cell, cell_start, nx, ny, h, half_dt2,
                                           pressure_step, near_pressure)
            for slot in range(contact_span[i, 0], contact_span[i, 1]):
                magnitude = wall_push(table, contact_distance[slot], h, half_dt2, pi, ni)
                dx += magnitude * contact_normal[slot, 0]
                dy_ += magnitude * contact_normal[slot, 1]
        dx, dy_, scale = capped_move(dx, dy_, max_move, budget, i)
        if awake[i]:
            # what each wall gave this pass, scaled like the move it is part of
            for slot in range(contact_span[i, 0], contact_span[i, 1]):
                magnitude = scale * wall_push(table, contact_distance[slot], h, half_dt2,
                                              pressure_step[i], near_pressure[i])
                contact_push[slot, 0] += magnitude * contact_normal[slot, 0]
                contact_push[slot, 1] += magnitude * contact_normal[slot, 1]
        displacement[i, 0] = dx
        displacement[i, 1] = dy_


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def apply_moves(start, stop, position, displacement, contact_span, contact_distance, contact_normal, xs, ys):
    """Move every particle of the range by its displacement; its contacts follow by their normal
    (linearised) and its coordinate columns are refreshed."""
    for i in range(start, stop):
        dx = displacement[i, 0]
        dy = displacement[i, 1]
        position[i, 0] += dx
        position[i, 1] += dy
        xs[i] = position[i, 0]
        ys[i] = position[i, 1]
        for slot in range(contact_span[i, 0], contact_span[i, 1]):
            contact_distance[slot] += dx * contact_normal[slot, 0] + dy * contact_normal[slot, 1]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def columns(start, stop, pairs, first, second):
    """``first, second = pairs[start:stop, 0], pairs[start:stop, 1]``: the neighbour loops read
    coordinates from contiguous columns."""
    for i in range(start, stop):
        first[i] = pairs[i, 0]
        second[i] = pairs[i, 1]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def start_substep(start, stop, position, xs, ys, budget, allowance, contact_span, contact_push):
    """A relaxation's first touch of its range: coordinate columns, each particle's move budget
    for the substep, no wall push yet."""
    columns(start, stop, position, xs, ys)
    for i in range(start, stop):
        budget[i] = allowance
        for slot in range(contact_span[i, 0], contact_span[i, 1]):
            contact_push[slot, 0] = 0.0
            contact_push[slot, 1] = 0.0


# inlined into velocity_passes, its one caller (one compile instead of two), whose fastmath it then
# takes: the rest of that sequence only copies numbers, which reassociation cannot change
@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def velocity_smoothing(start, stop, xs, ys, vxs, vys, particle_cell, cell_start, nx, ny, kernel_radius, dt, sigma,
                       beta, pair_limit, xsph, new_velocity, awake):
    """The velocity passes in one gather over the velocities the step left: the pairwise
    viscosity impulses (algorithm 5; each particle sums its half of every approaching pair, awake
    particles only) plus XSPH smoothing (Monaghan 1989: ``v_i += c sum_j w_ij (v_j - v_i) /
    sum_j w_ij`` with w = (1 - q)^2, ``c = xsph``), both read from the same velocities.

    Branch-free like :func:`compute_densities`: a receding pair, a candidate beyond the radius and
    the particle itself weigh zero in the impulses (a pair at the very same point has no direction
    and gives nothing); the particle's own XSPH weight of one is taken off the sum. XSPH's
    normalisation keeps it stable for any c in [0, 1], at the price of exact momentum conservation
    (each particle divides by its own weight sum)."""
    h = kernel_radius
    inv_h = 1.0 / h
    smooth = xsph > 0.0
    for i in range(INDEX(start), INDEX(stop)):
        vx = vxs[i]
        vy = vys[i]
        awake_i = awake[i]
        if not (awake_i or smooth):
            new_velocity[i, 0] = vx
            new_velocity[i, 1] = vy
            continue
        pair_dt = dt if awake_i else 0.0  # a sleeping particle is only smoothed
        xi = xs[i]
        yi = ys[i]
        ax = 0.0
        ay = 0.0
        sx = 0.0
        sy = 0.0
        total = -1.0  # the particle itself weighs (1 - 0)^2 = 1
        cell = particle_cell[i]
        for dy in range(-1, 2):
            lo, hi = row_range(cell_start, nx, ny, cell, dy)
            for j in range(lo, hi):
                rx = xs[j] - xi
                ry = ys[j] - yi
                r = math.sqrt(rx * rx + ry * ry)
                inv_r = 1.0 / max(r, COINCIDENT)
                w = max(1.0 - r * inv_h, 0.0)
                ux = vx - vxs[j]
                uy = vy - vys[j]
                # inward radial velocity of the pair (positive: approaching)
                u = max((ux * rx + uy * ry) * inv_r, 0.0)
                factor = min(pair_dt * w * (sigma + beta * u), pair_limit)
                impulse = 0.5 * factor * u * inv_r
                ax -= impulse * rx
                ay -= impulse * ry
                if smooth:  # loop-invariant: without XSPH the pass costs what the impulses alone did
                    w *= w
                    sx -= w * ux
                    sy -= w * uy
                    total += w
        vx += ax
        vy += ay
        if smooth and total > 0.0:
            vx += xsph * sx / total
            vy += xsph * sy / total
        new_velocity[i, 0] = vx
        new_velocity[i, 1] = vy


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, fastmath=FAST)
def velocity_passes(start, stop, thread, parts, sync, position, velocity, xs, ys, vxs, vys, particle_cell,
                    cell_start, nx, ny, kernel_radius, dt, sigma, beta, pair_limit, xsph, new_velocity, awake):
    """:func:`velocity_smoothing` as one :func:`~game.threads.cooperate` call: the coordinate and
    velocity columns, the pass, the new velocities written back (shared by both solvers; ``vxs``,
    ``vys`` and ``new_velocity`` are work columns)."""
    columns(start, stop, position, xs, ys)
    columns(start, stop, velocity, vxs, vys)
    if rendezvous(sync, thread, parts):
        return
    velocity_smoothing(start, stop, xs, ys, vxs, vys, particle_cell, cell_start, nx, ny, kernel_radius, dt, sigma,
                       beta, pair_limit, xsph, new_velocity, awake)
    if rendezvous(sync, thread, parts):
        return
    for i in range(start, stop):
        velocity[i, 0] = new_velocity[i, 0]
        velocity[i, 1] = new_velocity[i, 1]


def smooth_velocities(particles, grid, solver, dt: float, awake) -> None:
    """Run :func:`velocity_passes` with ``solver``'s coefficients and work columns (``xs``, ``ys``,
    ``vxs``, ``vys``, ``new_velocity``): the velocity passes of both solvers."""
    if not (solver.has_viscosity or solver.xsph > 0.0):
        return
    cooperate(
        velocity_passes, particles.count, particles.position, particles.velocity, solver.xs, solver.ys, solver.vxs,
        solver.vys, grid.particle_cell, grid.cell_start, grid.nx, grid.ny, solver.kernel_radius, dt,
        solver.sigma, solver.beta, solver.pair_limit, solver.xsph, solver.new_velocity, awake,
    )


@nb.njit(cache=True, no_cfunc_wrapper=True)
def mean_compression(density, count, rest_density):
    """Mean of max(rho / rho0 - 1, 0): the compression the relaxation must remove (fixed order)."""
    total = 0.0
    for i in range(count):
        e = density[i] / rest_density - 1.0
        if e > 0.0:
            total += e
    return total / count if count else 0.0


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True)
def relaxation_passes(start, stop, thread, parts, sync, count, position, xs, ys, ids, particle_cell, cell_start, nx,
                      ny, kernel_radius, dt, contact_span, contact_distance, contact_normal, table, density, active,
                      awake, rest_density, rest_near_density, relaxation, near_stiffness, memory, iterations,
                      min_iterations, tolerance, carried, total, pressure_step, near_pressure, displacement,
                      contact_push, max_move, budget, done):
    """A substep's relaxation (:meth:`ClavetSolver.relax`) as one :func:`~game.threads.cooperate`
    call: the warm start by the carried pressure (``memory`` > 0), then up to ``iterations``
    passes of densities and displacements, each thread over its range, meeting between passes.
    ``done[0]`` receives the number of passes made."""
    start_substep(start, stop, position, xs, ys, budget, CORRECTION_SPEED * dt, contact_span, contact_push)
    for i in range(start, stop):
        # without memory the step starts from no pressure (the published method)
        total[i] = carried[i] if memory > 0.0 else 0.0
        near_pressure[i] = 0.0
    if rendezvous(sync, thread, parts):
        return
    passes = 0
    # round -1 is the warm start: first move by the pressure carried from the last steps, so the
    # passes after it correct only what that pressure leaves (the residual), not the whole weight;
    # one call site per pass kernel (each is compiled into this function once)
    for iteration in range(-1 if memory > 0.0 else 0, iterations):
        moved = carried
        if iteration >= 0:
            compute_densities(start, stop, xs, ys, particle_cell, cell_start, nx, ny, kernel_radius, contact_span,
                              contact_distance, contact_normal, table, density, active, rest_density, dt * dt,
                              rest_near_density, relaxation, near_stiffness, total, pressure_step, near_pressure)
            if rendezvous(sync, thread, parts):
                return
            passes = iteration + 1
            # every thread sums the same densities in the same order: they all stop alike
            if tolerance > 0.0 and passes >= min_iterations:
                if mean_compression(density, count, rest_density) < tolerance:
                    break
            moved = pressure_step
        relax_positions(start, stop, xs, ys, ids, particle_cell, cell_start, nx, ny, kernel_radius, dt, moved,
                        near_pressure, contact_span, contact_distance, contact_normal, table, displacement,
                        contact_push, awake, max_move, budget)
        if rendezvous(sync, thread, parts):
            return
        apply_moves(start, stop, position, displacement, contact_span, contact_distance, contact_normal, xs, ys)
        if rendezvous(sync, thread, parts):
            return
    # the carried pressure follows the solved one slowly (an integral term: a deep column
    # ends up held by pressure, not by compression; too fast a follower rings)
    if memory > 0.0:
        for i in range(start, stop):
            carried[i] += memory * (total[i] - carried[i])
    if thread == 0:
        done[0] = passes


class RelaxationColumns:
    """A relaxation's work columns in one buffer: the coordinates (``xs``, ``ys``, which the
    velocity passes fill again), each particle's move budget and its density. The last two are set
    afresh by every relaxation and read by nothing after it (the errors are summed at its end), so
    between one relaxation and the next their rows are lent to the step (``spare_rows``: the
    clamp's record of what it took off each move, which the coupling reads): 16 bytes a particle
    fewer."""

    def _columns(self, capacity: int) -> None:
        self._column_buffer = np.zeros(4 * capacity)
        self.xs, self.ys, self.budget, self.density = self._column_buffer.reshape(4, capacity)

    def spare_rows(self, capacity: int) -> np.ndarray:
        """A (capacity, 2) float buffer whose contents the next relaxation overwrites."""
        self._reserve(capacity)
        return self._column_buffer[2 * self.capacity:2 * self.capacity + 2 * capacity].reshape(capacity, 2)


class ClavetSolver(RelaxationColumns):
    """Clavet double density relaxation for particles of the given spacing.

    ``params`` are the resolved values of :data:`game.fluid.presets.SOLVER_PARAMETERS["clavet"]`.
    """

    name = "clavet"

    def __init__(self, spacing: float, params: dict[str, float]):
        self.spacing = float(spacing)
        self.params = dict(params)
        self.kernel_radius = params["kernel_scale"] * spacing
        lattice_rho, lattice_near = lattice_density(self.kernel_radius, spacing)
        self.rest_density = lattice_rho * params["rest_density"]
        self.rest_near_density = lattice_near * params["rest_density"]
        self.table = wall_table(self.kernel_radius, spacing)
        h = self.kernel_radius
        # sigma is a kinematic viscosity (m^2/s): the pair coefficient scales as 1 / h^2;
        # beta is dimensionless: the quadratic coefficient scales as 1 / h
        self.sigma = params["sigma"] / (h * h)
        self.beta = params["beta"] / h
        # a pair may cancel at most its share of the relative velocity (Jacobi stability)
        self.pair_limit = 1.0 / max(lattice_rho, 1.0)
        self.iterations = int(params["iterations"])
        self.min_iterations = int(params.get("min_iterations", 1))
        self.tolerance = float(params.get("tolerance", 0.0))
        self.last_iterations = 0
        self.has_viscosity = params["sigma"] > 0.0 or params["beta"] > 0.0
        self.xsph = float(params.get("xsph", 0.0))
        self.capacity = 0
        self.max_density_error = 0.0
        self.mean_density_error = 0.0

    def _reserve(self, capacity: int) -> None:
        if capacity <= self.capacity:
            return
        self.capacity = capacity
        self.total_pressure = np.zeros(capacity)
        self.pressure_step = np.zeros(capacity)
        self.near_pressure = np.zeros(capacity)
        self._columns(capacity)  # xs, ys, densities and how far the passes may still move a particle
        # the velocity columns of the viscosity pass reuse two arrays the relaxation fills afresh
        self.vxs = self.pressure_step
        self.vys = self.near_pressure
        self._passes = np.zeros(1, dtype=np.int64)

    def relax(self, particles, neighbours, contacts, dt: float, awake: np.ndarray, active=None) -> None:
        """Move particles toward rest density (step 6). ``neighbours`` is the sorted :class:`~game.fluid.grid.Grid`;
        only ``awake`` particles move, the densities and pressures of ``active`` ones are computed
        (default: the awake ones)."""
        if active is None:
            active = awake
        n = particles.count
        self._reserve(particles.capacity)
        # the relaxation's displacements and the velocity passes' results take turns in the grid's scratch
        self.displacement = self.new_velocity = neighbours.rows(particles.capacity)
        g = neighbours
        self.max_move = 0.25 * self.kernel_radius
        cooperate(
            relaxation_passes, n, n, particles.position, self.xs, self.ys, particles.ids, g.particle_cell,
            g.cell_start, g.nx, g.ny, self.kernel_radius, dt, contacts.span, contacts.distance, contacts.normal,
            self.table, self.density, active, awake, self.rest_density, self.rest_near_density,
            self.params["relaxation"], self.params["near_stiffness"], self.params["pressure_memory"], self.iterations,
            self.min_iterations, self.tolerance, particles.pressure, self.total_pressure, self.pressure_step,
            self.near_pressure, self.displacement, contacts.push, self.max_move, self.budget, self._passes,
        )
        self.last_iterations = int(self._passes[0])
        if n and active[:n].any():
            self.max_density_error, self.mean_density_error = density_errors(self.density, n, self.rest_density,
                                                                             active)

    def viscosity(self, particles, neighbours, dt: float, awake: np.ndarray) -> None:
        """Pairwise viscosity impulses and XSPH on the velocities (after ``v = (x - x_prev) / dt``)."""
        self._reserve(particles.capacity)
        # the relaxation's displacements and the velocity passes' results take turns in the grid's scratch
        self.displacement = self.new_velocity = neighbours.rows(particles.capacity)
        smooth_velocities(particles, neighbours, self, dt, awake)
