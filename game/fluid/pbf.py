"""Position Based Fluids: Macklin & Mueller, "Position Based Fluids", SIGGRAPH 2013, in a
gather (Jacobi) form on the same pipeline as :mod:`game.fluid.clavet`.

Every particle carries one density constraint ``C_i = rho_i / rho_0 - 1`` with the kernel the
Clavet solver uses, ``W = (1 - q)^2``, q = r / h (its rest density is the spacing's square
lattice, so both solvers see the same water), walls adding their half-plane share of ghosts
(:mod:`game.fluid.boundary`). One iteration:

1. density and constraint gradient of every particle: ``grad_i C_i = (2 / (h rho_0)) S_i`` with
   ``S_i = sum_j (1 - q) u_ij`` (u_ij the unit vector from i to j) minus the walls' PUSH along
   their normals; ``grad_j C_i = -(2 / (h rho_0)) (1 - q) u_ij``;
2. the multiplier ``lambda_i = -C_i / (sum_k |grad_k C_i|^2 + epsilon)`` (paper, eq. 11), times a
   relaxation factor; it is accumulated over the step and clamped at zero (no tension: a surface
   particle short of neighbours does not pull them in, and a correction that overshot is taken
   back by a later iteration, never past zero);
3. every particle moves by ``(1 / rho_0) sum_j (dlambda_i + dlambda_j + s_corr) grad W_ij`` plus
   its own multiplier times the walls' gradient (eq. 12): each particle writes only its own slot
   (gathered, so the result does not depend on the thread count). The walls' share of that move
   is written to ``contacts.push`` for the coupling; ghosts carry no multiplier of their own.

The multipliers are kept in scaled form, ``L_i = lambda_i (2 / (h rho_0))^2``, which is
dimensionless; the move is then ``(h rho_0 / 2) sum_j (L_i + L_j) (1 - q) u_ij`` away from j.

Beyond the paper: the accumulated multipliers of a step are carried to the next one
(``warm_start``): the step first moves by the carried share, so the iterations correct only
what it leaves. A deep column is then held by the multipliers it built up rather than by new
compression every step. ``s_corr`` (artificial pressure, eq. 13) is optional (``scorr_k = 0``
turns it off), as is vorticity confinement (eq. 15-16, ``vorticity = 0``). After the velocity
update come the pairwise viscosity impulses of the Clavet solver (``sigma``, ``beta``) and XSPH
smoothing (eq. 17, ``xsph``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from game.fluid.boundary import DENSITY, PUSH, lattice_density, wall_lookup, wall_table
from game.fluid.clavet import RelaxationColumns, apply_moves, smooth_velocities, start_substep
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
from game.threads import cooperate, rendezvous, split

# lower bound of the multiplier's denominator, as a share of the rest density (see constraint_pass)
MIN_DENOMINATOR = 0.25


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, fastmath=FAST)
def constraint_pass(start, stop, xs, ys, particle_cell, cell_start, nx, ny, kernel_radius,
                    contact_span, contact_distance, contact_normal, table, rest_density, softness,
                    min_denominator, relaxation, weight, multiplier, step, density, awake, active):
    """Density, constraint and multiplier update of every particle (eq. 1, 11).

    ``multiplier`` holds the scaled multiplier accumulated so far this step and receives the
    new total (never above zero: no tension); ``step`` holds what the last iteration added and
    receives what this one adds, which the displacement pass applies. ``weight`` is the
    Chebyshev weight of this iteration (1: plain Jacobi): the step is then
    ``weight * jacobi + (weight - 1) * last step``.
    """
    h = kernel_radius
    inv_h = 1.0 / h
    inv_rest = 1.0 / rest_density
    for i in range(INDEX(start), INDEX(stop)):
        if not active[i]:  # asleep, far from awake water: no neighbour needs its density
            density[i] = rest_density
            step[i] = 0.0
            continue
        xi = xs[i]
        yi = ys[i]
        rho = -1.0  # the particle itself adds (1 - 0)^2 = 1 (branch-free loop, as in clavet)
        neighbour_sq = -1.0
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
                rho += w * w
                neighbour_sq += w * w
                along = w / max(r, COINCIDENT)  # zero for the particle itself
                sx += along * rx
                sy += along * ry
        for slot in range(contact_span[i, 0], contact_span[i, 1]):
            d = contact_distance[slot]
            rho += wall_lookup(table, d, h, DENSITY)
            push = wall_lookup(table, d, h, PUSH)
            # the ghosts lie behind the wall: their (1 - q) u sum points into the solid
            sx -= push * contact_normal[slot, 0]
            sy -= push * contact_normal[slot, 1]
        density[i] = rho
        if not awake[i]:
            step[i] = 0.0
            continue
        constraint = rho * inv_rest - 1.0
        # sum_k |grad_k C_i|^2 in units of (2 / (h rho_0))^2: own gradient plus each neighbour's.
        # It is kept above a quarter of the rest density: a particle squeezed between two facing
        # walls with hardly any fluid neighbours has a vanishing gradient (the walls' cancel) and
        # would otherwise get an unbounded multiplier, pushing both solids apart without end.
        # A particle of a resting surface or wall row sums over half a neighbourhood or more.
        denominator = max(sx * sx + sy * sy + neighbour_sq, min_denominator) + softness
        old = multiplier[i]
        total = old - relaxation * constraint / denominator if denominator > 0.0 else old
        if total > 0.0:
            total = 0.0
        increment = weight * (total - old) + (weight - 1.0) * step[i]
        if old + increment > 0.0:
            increment = -old
        step[i] = increment
        multiplier[i] = old + increment


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def artificial_pressure(w, scorr_k, scorr_n, inv_w_dq):
    """s_corr = -k (W(r) / W(dq))^n (eq. 13), in the scaled multiplier units."""
    ratio = w * w * inv_w_dq
    value = 1.0
    for _ in range(scorr_n):
        value *= ratio
    return -scorr_k * value


@nb.njit(cache=True, no_cfunc_wrapper=True, no_cpython_wrapper=True)
def coincident_correction(xs, ys, ids, i, particle_cell, cell_start, nx, ny, kernel_radius, scale, step,
                          scorr_k, scorr_n, inv_w_dq):
    """The pair correction of particle ``i`` when a neighbour sits at its very point, such pairs
    separated along a deterministic direction (rare, so it may branch)."""
    dx = 0.0
    dy_ = 0.0
    li = step[i]
    cell = particle_cell[i]
    for dy in range(-1, 2):
        lo, hi = row_range(cell_start, nx, ny, cell, dy)
        for j in range(lo, hi):
            inside, w, ux, uy = pair_direction(xs, ys, ids, i, j, kernel_radius)
            if not inside:
                continue
            coefficient = li + step[j]
            if scorr_k > 0.0:
                coefficient += artificial_pressure(w, scorr_k, scorr_n, inv_w_dq)
            magnitude = scale * coefficient * w
            dx += magnitude * ux
            dy_ += magnitude * uy
    return dx, dy_


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, fastmath=FAST)
def displacement_pass(start, stop, xs, ys, ids, particle_cell, cell_start, nx, ny, kernel_radius, scale,
                      step, scorr_k, scorr_n, inv_w_dq, contact_span, contact_distance, contact_normal,
                      table, displacement, contact_push, awake, max_move, budget):
    """The gathered position correction of every particle (eq. 12): pairs, then walls.

    ``scale`` is h rho_0 / 2 (scaled multipliers to metres). A correction longer than
    ``max_move`` or than what is left of the particle's ``budget`` for the substep is shortened to
    it (:func:`~game.fluid.kernels.capped_move`), and the walls' share written to ``contact_push`` with it.
    """
    h = kernel_radius
    inv_h = 1.0 / h
    close2 = COINCIDENT * COINCIDENT
    for i in range(INDEX(start), INDEX(stop)):
        dx = 0.0
        dy_ = 0.0
        li = step[i]
        if awake[i]:
            xi = xs[i]
            yi = ys[i]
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
                    coefficient = li + step[j]
                    if scorr_k > 0.0:
                        coefficient += artificial_pressure(w, scorr_k, scorr_n, inv_w_dq)
                    # a negative coefficient (compression) moves i away from j; zero for i itself
                    magnitude = scale * coefficient * w / max(r, COINCIDENT)
                    dx += magnitude * rx
                    dy_ += magnitude * ry
                    close += 1 if r2 < close2 else 0
            if close > 1:
                dx, dy_ = coincident_correction(xs, ys, ids, i, particle_cell, cell_start, nx, ny, h, scale, step,
                                                scorr_k, scorr_n, inv_w_dq)
            for slot in range(contact_span[i, 0], contact_span[i, 1]):
                magnitude = -scale * li * wall_lookup(table, contact_distance[slot], h, PUSH)
                dx += magnitude * contact_normal[slot, 0]
                dy_ += magnitude * contact_normal[slot, 1]
        dx, dy_, shorten = capped_move(dx, dy_, max_move, budget, i)
        if awake[i]:
            for slot in range(contact_span[i, 0], contact_span[i, 1]):
                magnitude = -shorten * scale * li * wall_lookup(table, contact_distance[slot], h, PUSH)
                contact_push[slot, 0] += magnitude * contact_normal[slot, 0]
                contact_push[slot, 1] += magnitude * contact_normal[slot, 1]
        displacement[i, 0] = dx
        displacement[i, 1] = dy_


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True)
def vorticity_field(start, stop, position, velocity, particle_cell, cell_start, nx, ny, kernel_radius, inv_rest,
                    vorticity):
    """2-D vorticity (the z component of curl v) of every particle, SPH estimate (eq. 15)."""
    h = kernel_radius
    h2 = h * h
    for i in range(INDEX(start), INDEX(stop)):
        xi = position[i, 0]
        yi = position[i, 1]
        curl = 0.0
        cell = particle_cell[i]
        for dy in range(-1, 2):
            lo, hi = row_range(cell_start, nx, ny, cell, dy)
            for j in range(lo, hi):
                if j == i:
                    continue
                rx = position[j, 0] - xi
                ry = position[j, 1] - yi
                r2 = rx * rx + ry * ry
                if r2 >= h2 or r2 < COINCIDENT * COINCIDENT:
                    continue
                r = math.sqrt(r2)
                # grad_j W_ij = -2 (1 - q) / h * u_ij: (v_j - v_i) x grad_j W_ij
                g = -2.0 * (1.0 - r / h) / (h * r)
                gx = g * rx
                gy = g * ry
                vx = velocity[j, 0] - velocity[i, 0]
                vy = velocity[j, 1] - velocity[i, 1]
                curl += vx * gy - vy * gx
        vorticity[i] = curl * inv_rest


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True)
def vorticity_confinement(start, stop, position, velocity, particle_cell, cell_start, nx, ny, kernel_radius,
                          vorticity, strength, dt, new_velocity, awake):
    """Vorticity confinement (eq. 16): accelerate along N x omega, N the unit gradient of |omega|.

    The acceleration is ``strength * h * |omega| * (N x omega)``, consistent in units for any
    spacing and step, so ``strength`` is dimensionless.
    """
    h = kernel_radius
    h2 = h * h
    for i in range(INDEX(start), INDEX(stop)):
        new_velocity[i, 0] = velocity[i, 0]
        new_velocity[i, 1] = velocity[i, 1]
        if not awake[i]:
            continue
        xi = position[i, 0]
        yi = position[i, 1]
        wi = abs(vorticity[i])
        ex = 0.0
        ey = 0.0
        cell = particle_cell[i]
        for dy in range(-1, 2):
            lo, hi = row_range(cell_start, nx, ny, cell, dy)
            for j in range(lo, hi):
                if j == i:
                    continue
                rx = position[j, 0] - xi
                ry = position[j, 1] - yi
                r2 = rx * rx + ry * ry
                if r2 >= h2 or r2 < COINCIDENT * COINCIDENT:
                    continue
                r = math.sqrt(r2)
                w = (1.0 - r / h) / r
                difference = abs(vorticity[j]) - wi
                ex += difference * w * rx
                ey += difference * w * ry
        length = math.sqrt(ex * ex + ey * ey)
        if length <= 1e-12:
            continue
        nx_ = ex / length
        ny_ = ey / length
        omega = vorticity[i]
        # N x (omega z) = omega (N_y, -N_x)
        a = strength * h * wi * omega
        new_velocity[i, 0] += dt * a * ny_
        new_velocity[i, 1] -= dt * a * nx_


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True)
def projection_passes(start, stop, thread, parts, sync, position, xs, ys, ids, particle_cell, cell_start, nx, ny,
                      kernel_radius, dt, contact_span, contact_distance, contact_normal, table, rest_density,
                      softness, min_denominator, relaxation, chebyshev, iterations, warm_start, scale, scorr_k,
                      scorr_n, inv_w_dq, carried, multiplier, step, density, awake, active, displacement,
                      contact_push, max_move, budget):
    """A substep's constraint projection (:meth:`PBFSolver.relax`) as one
    :func:`~game.threads.cooperate` call: the warm start by the carried multipliers, then
    ``iterations`` constraint and displacement passes, each thread over its range, meeting
    between passes."""
    start_substep(start, stop, position, xs, ys, budget, CORRECTION_SPEED * dt, contact_span, contact_push)
    for i in range(start, stop):
        multiplier[i] = warm_start * carried[i] if warm_start > 0.0 else 0.0
        step[i] = 0.0
    if rendezvous(sync, thread, parts):
        return
    weight = 1.0
    rho2 = chebyshev * chebyshev
    # round -1 is the warm start's move by the carried multipliers, each other one an iteration:
    # one call site per pass kernel (each is compiled into this function once)
    for iteration in range(-1 if warm_start > 0.0 else 0, iterations):
        moved = multiplier
        pressure = 0.0
        if iteration >= 0:
            # Chebyshev semi-iterative weights (Wang 2015): 1, 2 / (2 - rho^2), 4 / (4 - rho^2 w)
            if iteration == 1:
                weight = 2.0 / (2.0 - rho2)
            elif iteration > 1:
                weight = 4.0 / (4.0 - rho2 * weight)
            constraint_pass(start, stop, xs, ys, particle_cell, cell_start, nx, ny, kernel_radius, contact_span,
                            contact_distance, contact_normal, table, rest_density, softness, min_denominator,
                            relaxation, weight, multiplier, step, density, awake, active)
            if rendezvous(sync, thread, parts):
                return
            moved = step
            pressure = scorr_k
        displacement_pass(start, stop, xs, ys, ids, particle_cell, cell_start, nx, ny, kernel_radius, scale, moved,
                          pressure, scorr_n, inv_w_dq, contact_span, contact_distance, contact_normal, table,
                          displacement, contact_push, awake, max_move, budget)
        if rendezvous(sync, thread, parts):
            return
        apply_moves(start, stop, position, displacement, contact_span, contact_distance, contact_normal, xs, ys)
        if rendezvous(sync, thread, parts):
            return
    for i in range(start, stop):
        # a sleeping particle's multiplier went through the warm start only: it keeps the carried one
        if warm_start <= 0.0 or awake[i]:
            carried[i] = multiplier[i]


class PBFSolver(RelaxationColumns):
    """Position based fluids for particles of the given spacing.

    ``params`` are the resolved values of :data:`game.fluid.presets.SOLVER_PARAMETERS["pbf"]`.
    ``max_density_error`` (largest rho / rho_0 - 1) and ``mean_density_error`` (mean absolute)
    are measured every substep, on the densities of the last iteration.
    """

    name = "pbf"

    def __init__(self, spacing: float, params: dict[str, float]):
        self.spacing = float(spacing)
        self.params = dict(params)
        self.kernel_radius = params["kernel_scale"] * spacing
        h = self.kernel_radius
        lattice_rho, _ = lattice_density(h, spacing)
        self.rest_density = lattice_rho * params["rest_density"]
        self.table = wall_table(h, spacing)
        # scaled multipliers L = lambda (2 / (h rho_0))^2; the move is (1 / rho_0) lambda grad W
        self.scale = 0.5 * h * self.rest_density
        # epsilon of eq. 11 is cfm / h^2; in the scaled units the denominator is multiplied by
        # (h rho_0 / 2)^2, so it becomes cfm * rho_0^2 / 4
        self.softness = float(params["cfm"]) * self.rest_density**2 / 4.0
        self.iterations = int(params["iterations"])
        self.relaxation = float(params["relaxation"])
        self.warm_start = float(params.get("warm_start", 0.0))
        self.chebyshev = float(params.get("chebyshev", 0.0))
        self.scorr_k = float(params["scorr_k"])
        self.scorr_n = int(params["scorr_n"])
        w_dq = (1.0 - float(params["scorr_dq"])) ** 2
        self.inv_w_dq = 1.0 / w_dq if w_dq > 0.0 else 0.0
        self.vorticity_strength = float(params["vorticity"])
        self.xsph = float(params["xsph"])
        self.sigma = params["sigma"] / (h * h)
        self.beta = params["beta"] / h
        self.pair_limit = 1.0 / max(lattice_rho, 1.0)
        self.has_viscosity = params["sigma"] > 0.0 or params["beta"] > 0.0
        self.capacity = 0
        self.max_density_error = 0.0
        self.mean_density_error = 0.0
        self.last_iterations = 0

    def _reserve(self, capacity: int) -> None:
        if capacity <= self.capacity:
            return
        self.capacity = capacity
        self.multiplier = np.zeros(capacity)
        self.step = np.zeros(capacity)
        self._columns(capacity)  # xs, ys, densities and how far the iterations may still move a particle
        # the velocity columns of the viscosity pass reuse two arrays the projection sets afresh
        # (the multipliers are carried in ``particles.pressure`` between steps)
        self.vxs = self.step
        self.vys = self.multiplier
        self.vorticity = np.zeros(capacity if self.vorticity_strength > 0.0 else 0)  # (0: confinement off)

    def relax(self, particles, neighbours, contacts, dt: float, awake: np.ndarray, active=None) -> None:
        """Project the density constraints (step 6). ``neighbours`` is the sorted :class:`~game.fluid.grid.Grid`;
        only ``awake`` particles move and update their multipliers (a sleeping one holds the
        multiplier it fell asleep with), the densities of ``active`` ones are computed."""
        if active is None:
            active = awake
        n = particles.count
        self._reserve(particles.capacity)
        # the relaxation's displacements and the velocity passes' results take turns in the grid's scratch
        self.displacement = self.new_velocity = neighbours.rows(particles.capacity)
        g = neighbours
        self.max_move = 0.25 * self.kernel_radius
        cooperate(
            projection_passes, n, particles.position, self.xs, self.ys, particles.ids, g.particle_cell, g.cell_start,
            g.nx, g.ny, self.kernel_radius, dt, contacts.span, contacts.distance, contacts.normal, self.table,
            self.rest_density, self.softness, MIN_DENOMINATOR * self.rest_density, self.relaxation, self.chebyshev,
            self.iterations, self.warm_start, self.scale, self.scorr_k, self.scorr_n, self.inv_w_dq,
            particles.pressure, self.multiplier, self.step, self.density, awake, active, self.displacement,
            contacts.push, self.max_move, self.budget,
        )
        self.last_iterations = self.iterations
        if active[:n].any():
            self.max_density_error, self.mean_density_error = density_errors(self.density, n, self.rest_density,
                                                                             active)

    def viscosity(self, particles, neighbours, dt: float, awake: np.ndarray) -> None:
        """Vorticity confinement, pairwise viscosity and XSPH on the velocities (after ``v = (x - x_prev) / dt``)."""
        n = particles.count
        self._reserve(particles.capacity)
        # the relaxation's displacements and the velocity passes' results take turns in the grid's scratch
        self.displacement = self.new_velocity = neighbours.rows(particles.capacity)
        nb_ = neighbours
        cells = (nb_.particle_cell, nb_.cell_start, nb_.nx, nb_.ny, self.kernel_radius)
        if self.vorticity_strength > 0.0:
            split(vorticity_field, n, particles.position, particles.velocity, *cells, 1.0 / self.rest_density,
                  self.vorticity)
            split(
                vorticity_confinement, n, particles.position, particles.velocity, *cells, self.vorticity,
                self.vorticity_strength, dt, self.new_velocity, awake,
            )
            particles.velocity[:n] = self.new_velocity[:n]
        smooth_velocities(particles, nb_, self, dt, awake)
