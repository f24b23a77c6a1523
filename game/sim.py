"""The Simulation: a level's pymunk world, its fluid and its zones, advanced in fixed steps.

One step of ``dt`` (ARCHITECTURE.md, "One fixed step"):

1. inputs (grab / move / release); emitters;
2. substeps (the preset's count, more when the CFL limit asks), each: the impulses the fluid
   gave each body in the last substep (and the films under faces lying on static surfaces,
   game/physics/film.py), kinematic motion, ``space.step``, the moving bodies'
   transforms before and after it; then the fluid: predict, neighbour grid, wall contacts,
   relaxation, swept clamp (in each moving body's frame), velocities, viscosity, and each
   body's share of the fluid's momentum, summed in particle order (with a grid solver, flip:
   predict, its projection, in which the bodies take their impulses, swept clamp, velocities);
3. zones: drains remove particles, goals count them.

A level without dynamic or kinematic bodies never steps pymunk and does no coupling work.

>>> from game.level import parse_level
>>> level = parse_level({"format": "splashbox.level/1", "world": {"size": [0.4, 0.4]},
...     "fluid": {"spacing": 0.04}, "emitters": [{"kind": "block", "min": [0, 0], "max": [0.2, 0.2]}]})
>>> sim = Simulation(level)
>>> sim.run(0.1)
>>> s = sim.summary(); (s["particles"], s["escaped"], s["nan"], s["steps"])
(25, 0, 0, 12)
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass

import numba as nb
import numpy as np

import game.jit  # noqa: F401  (numba's compile, faster: before any kernel compiles)
from game.fluid.boundary import MAX_CONTACTS, Contacts
from game.fluid.clavet import ClavetSolver, relaxation_passes
from game.fluid.flip import FlipSolver
from game.fluid.flip import solve_pressure as pressure_solve
from game.fluid.grid import Grid
from game.fluid.particles import Particles
from game.fluid.pbf import PBFSolver, projection_passes
from game.fluid.presets import parameter_table, resolve_params
from game.fluid.sleep import Sleep
from game.level import DEFAULT_SECONDS, Level, block_lattice, emitter_count
from game.physics.colliders import ColliderSet
from game.physics.film import film_forces
from game.physics.sweep import body_reach, deepest_overlap, find_contacts, sweep_particles, transforms_array
from game.physics.world import WALL_THICKNESS, World
from game.threads import blocks, split, threads
from game.threads import start as start_threads

DEFAULT_DT = 1.0 / 120.0
MARGIN_RADII = 2.0  # kernel radii the grids reach beyond the world on every side (_domain)
WATER_DENSITY = 1000.0  # kg/m^2 (2-D)
PARTICLE_RADIUS = 0.3  # of the spacing: the disc the sweep keeps off the walls
SKIN = 1e-5  # m left between a clamped particle and the surface
MAX_CFL_SUBSTEPS = 64
MIN_DT = 1e-5  # s: the shortest fixed step a Simulation takes (1/dt scales every velocity)
MAX_DT = 0.1  # s: the longest
FAR_MARGIN = 1.0e6  # m beyond the world: a particle or body farther out has run away (removed, counted)

SOLVERS = {"clavet": ClavetSolver, "pbf": PBFSolver, "flip": FlipSolver}


@dataclass(frozen=True)
class Input:
    """A player input for the next step: ``grab`` / ``move`` a point (world m), or ``release``."""

    type: str
    point: tuple[float, float] | None = None


# -- per-particle passes ---------------------------------------------------------------------


@nb.njit(cache=True, no_cfunc_wrapper=True)
def predict(position, previous, velocity, count, gx, gy, dt, awake):
    """Gravity and prediction (step 4): v += g dt, x_prev = x, x += v dt (a sleeping particle
    stays where it is, at rest)."""
    for i in range(count):
        if not awake[i]:
            previous[i, 0] = position[i, 0]
            previous[i, 1] = position[i, 1]
            continue
        velocity[i, 0] += gx * dt
        velocity[i, 1] += gy * dt
        previous[i, 0] = position[i, 0]
        previous[i, 1] = position[i, 1]
        position[i, 0] += velocity[i, 0] * dt
        position[i, 1] += velocity[i, 1] * dt


@nb.njit(cache=True, no_cfunc_wrapper=True)
def update_velocity(position, previous, velocity, count, dt):
    """v = (x - x_prev) / dt (step 8)."""
    inv = 1.0 / dt
    for i in range(count):
        velocity[i, 0] = (position[i, 0] - previous[i, 0]) * inv
        velocity[i, 1] = (position[i, 1] - previous[i, 1]) * inv


def fastest(velocity, count):
    """Largest particle speed (a NaN speed is passed over). (This and the small passes below run
    once a step or less, in numpy: each kernel costs the first start a compile of its own.)"""
    best = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        for lo, hi in blocks(count):
            v = velocity[lo:hi]
            best = max(best, float(np.fmax.reduce(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1], initial=0.0)))
    return math.sqrt(best)


def finite_mask(position, velocity, count, keep):
    """keep[i] = position and velocity finite; returns how many are not."""
    ok = np.isfinite(position[:count]).all(axis=1) & np.isfinite(velocity[:count]).all(axis=1)
    keep[:count] = ok
    return int(count - np.count_nonzero(ok))


@nb.njit(cache=True, no_cfunc_wrapper=True)
def screen(position, previous, velocity, count, lo_x, lo_y, hi_x, hi_y, keep):
    """Find the particles that must go: a position or velocity that is not finite, or a position
    outside the rectangle (the far box around the world). ``keep[i]`` is True on entry for the
    particles still to be checked; it turns False for each one found, and that particle is put
    back at its previous position at rest, so the kernels still to run this substep see a harmless
    particle (never a NaN or a coordinate that overflows a cell index). Returns (non-finite, far).
    """
    bad = 0
    far = 0
    for i in range(count):
        if not keep[i]:
            continue
        x = position[i, 0]
        y = position[i, 1]
        finite = (np.isfinite(x) and np.isfinite(y)
                  and np.isfinite(velocity[i, 0]) and np.isfinite(velocity[i, 1]))
        if finite and lo_x <= x <= hi_x and lo_y <= y <= hi_y:
            continue
        keep[i] = False
        if finite:
            far += 1
        else:
            bad += 1
        px = previous[i, 0]
        py = previous[i, 1]
        if not (np.isfinite(px) and np.isfinite(py) and lo_x <= px <= hi_x and lo_y <= py <= hi_y):
            px = lo_x
            py = lo_y
            previous[i, 0] = px
            previous[i, 1] = py
        position[i, 0] = px
        position[i, 1] = py
        velocity[i, 0] = 0.0
        velocity[i, 1] = 0.0
    return bad, far


def _inside(position, count, lo_x, lo_y, hi_x, hi_y):
    x = position[:count, 0]
    y = position[:count, 1]
    return (lo_x <= x) & (x <= hi_x) & (lo_y <= y) & (y <= hi_y)


def outside_mask(position, count, lo_x, lo_y, hi_x, hi_y, keep):
    """keep[i] &= particle inside the rectangle (a NaN coordinate counts as inside); returns how
    many that were kept are outside."""
    x = position[:count, 0]
    y = position[:count, 1]
    out = (x < lo_x) | (x > hi_x) | (y < lo_y) | (y > hi_y)
    gone = int(np.count_nonzero(out & keep[:count]))
    keep[:count] &= ~out
    return gone


def inside_rect_remove(position, count, lo_x, lo_y, hi_x, hi_y, keep):
    """Mark the kept particles inside the rectangle for removal (a drain); returns how many."""
    hit = _inside(position, count, lo_x, lo_y, hi_x, hi_y) & keep[:count]
    keep[:count] &= ~hit
    return int(np.count_nonzero(hit))


def count_in_rect(position, count, lo_x, lo_y, hi_x, hi_y):
    return int(np.count_nonzero(_inside(position, count, lo_x, lo_y, hi_x, hi_y)))


@nb.njit(cache=True, no_cfunc_wrapper=True)
def body_impulses(count, particle_mass, dt, contact_span, contact_owner, contact_push, contact_point,
                  shape_body, hit_body, hit_move, position, body_center, impulse, keep):
    """Sum, in particle order, what the fluid gave each moving body this substep (step 9).

    A wall push that moved a particle by d gave it momentum m d / dt: the body gets the
    opposite, at the surface point the push's normal starts from (so a push on a circle, along
    its radius, gives no torque); ``impulse[q, 0:3]`` accumulates it (Jx, Jy, torque). A clamp
    that took a move m off a particle took m * move / dt of its momentum: the body gets it, in
    ``impulse[q, 3:6]``, with the inertia of the water it came from in ``impulse[q, 6:8]`` (the
    particles' mass, and their mass times the squared lever of the impulse about the body's
    centre), which sets how much of it the body can take (``Simulation._apply_body_impulses``).
    The clamp's impulse acts where the sweep left the particle (its ``position``).
    """
    scale = particle_mass / dt
    for i in range(count):
        for slot in range(contact_span[i, 0], contact_span[i, 1]):
            q = shape_body[contact_owner[slot]]
            if q < 0:
                continue
            jx = -scale * contact_push[slot, 0]
            jy = -scale * contact_push[slot, 1]
            rx = contact_point[slot, 0] - body_center[q, 0]
            ry = contact_point[slot, 1] - body_center[q, 1]
            if not (np.isfinite(jx) and np.isfinite(jy) and np.isfinite(rx) and np.isfinite(ry)):
                continue
            impulse[q, 0] += jx
            impulse[q, 1] += jy
            impulse[q, 2] += rx * jy - ry * jx
        q = hit_body[i]
        if q >= 0:
            jx = scale * hit_move[i, 0]
            jy = scale * hit_move[i, 1]
            rx = position[i, 0] - body_center[q, 0]
            ry = position[i, 1] - body_center[q, 1]
            if not (np.isfinite(jx) and np.isfinite(jy) and np.isfinite(rx) and np.isfinite(ry)):
                continue
            torque = rx * jy - ry * jx
            impulse[q, 3] += jx
            impulse[q, 4] += jy
            impulse[q, 5] += torque
            impulse[q, 6] += particle_mass
            j2 = jx * jx + jy * jy
            if j2 > 0.0:
                impulse[q, 7] += particle_mass * torque * torque / j2


@nb.njit(cache=True, no_cfunc_wrapper=True)
def inside_solids(position, count, depth, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                  cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving, body_current):
    """How many particles lie deeper than ``depth`` inside a collider."""
    n = 0
    for i in range(count):
        d, _, _, k = deepest_overlap(position[i, 0], position[i, 1], -depth, kind, radius, a, b, vertices,
                                     vertex_start, vertex_count, outer, body, cell_start, cell_shapes, origin_x,
                                     origin_y, inv_cell, gnx, gny, moving, body_current)
        if k >= 0:
            n += 1
    return n


class Simulation:
    """A level in motion. Headless: no arcade, no OpenGL.

    ``solver``, ``dt`` and ``spacing`` override the level's settings.
    """

    def __init__(self, level: Level, *, solver: str | None = None, dt: float | None = None,
                 spacing: float | None = None):
        self.level = level
        fluid = level.fluid
        self.solver_name = solver or fluid.solver
        if self.solver_name not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver_name!r}")
        self.spacing = float(spacing or fluid.spacing)
        table = parameter_table(self.solver_name)
        overrides = {k: v for k, v in fluid.params_dict().items() if k in table}
        self.params = resolve_params(self.solver_name, fluid.preset, overrides)
        self.dt = float(dt or DEFAULT_DT)
        if not MIN_DT <= self.dt <= MAX_DT:
            raise ValueError(f"dt must be in [{MIN_DT:g}, {MAX_DT:g}] s, got {self.dt!r}")
        self.fluid = SOLVERS[self.solver_name](self.spacing, self.params)
        h = self.fluid.kernel_radius
        self.kernel_radius = h
        self.particle_radius = PARTICLE_RADIUS * self.spacing
        self.particle_mass = WATER_DENSITY * self.spacing**2
        self.gravity = tuple(level.world.gravity)

        self.world = World(level)
        width, height = level.world.size
        margin = MARGIN_RADII * h
        # the far boxes: a particle or body that leaves its box has run away (removed and counted).
        # A particle beyond the outer faces of a closed world's walls can never come back.
        reach = WALL_THICKNESS + margin if level.world.bounds == "closed" else FAR_MARGIN
        self.far_box = (-reach, -reach, width + reach, height + reach)
        self.body_far_box = (-FAR_MARGIN, -FAR_MARGIN, width + FAR_MARGIN, height + FAR_MARGIN)
        lower, upper, raster_cell = _domain(level.world.size, h)
        # a grid solver (flip) has no particle pairs: no neighbour grid (its cells' starts took 13
        # resident bytes a particle in the 10k dam break)
        self.on_grid = getattr(self.fluid, "uses_colliders", False)
        self.fluid_sets_velocity = getattr(self.fluid, "sets_velocity", False)  # v after the clamp (viscosity)
        self.spreads = getattr(self.fluid, "gap", 0.0) > 0.0  # a push apart after the substep (spread)
        self.grid = None if self.on_grid else Grid(lower, upper, h)
        shapes = [(shape, -1, group) for shape, group in self.world.static_shapes]
        for q, body in enumerate(self.world.bodies):
            group = level.colliders.index(body.collider)
            shapes += [(shape, q, group) for shape in body.shapes]
        self.colliders = ColliderSet(shapes, lower, upper, raster_cell)
        if self.on_grid:  # no wall contacts either: the colliders are the grid's closed faces
            self.fluid.attach(self.colliders, lower, upper, self.gravity)
        self.has_bodies = bool(self.world.bodies)
        sleep_speed = float(self.params.get("sleep_speed", 0.0))
        self.sleep = None
        if sleep_speed > 0.0 and self.on_grid:  # the sleeping regions are made of the solver's cells
            f = self.fluid
            self.sleep = Sleep(f.origin, f.kernel_radius, (f.nx, f.ny), f.rows, sleep_speed, self.dt, h, whole=True)
        elif sleep_speed > 0.0:  # or of the neighbour grid's (its columns are a cell's sub-columns)
            g = self.grid
            self.sleep = Sleep(g.origin, g.cell_size, (-(-g.nx // g.columns), g.ny), g.rows, sleep_speed, self.dt, h)
        self.drain_boxes = [(z.min[0], z.min[1], z.max[0], z.max[1]) for z in level.zones if z.kind == "drain"]

        expected = sum(emitter_count(e, self.spacing, self.duration) for e in level.emitters)
        unused: tuple[str, ...] = ()
        if self.on_grid:  # a grid solver carries no pressure between steps (nor calm counts, if it never sleeps)
            unused = ("pressure",) if self.sleep is not None else ("pressure", "calm")
        self.particles = Particles(max(expected, 64), unused)
        self.contacts = Contacts(self._contact_capacity())
        self._work(self.particles.capacity)
        self._reach: list[float] = []
        self.body_previous = transforms_array([b.body for b in self.world.bodies])
        self.body_current = self.body_previous.copy()
        self.impulse = np.zeros((max(len(self.world.bodies), 1), 8))  # see body_impulses
        # 1 / mass, 1 / mass, 1 / moment of each dynamic body (0: kinematic), for a grid solver's coupling
        self.body_inverse = np.zeros((max(len(self.world.bodies), 1), 3))
        for q, entry in enumerate(self.world.bodies):
            if entry.body.body_type == entry.body.DYNAMIC:
                self.body_inverse[q] = (1.0 / entry.body.mass, 1.0 / entry.body.mass, 1.0 / entry.body.moment)
        self._film: dict[int, tuple[float, float, float]] = {}  # the films' forces of this step, by body

        self.step_count = 0
        self.time = 0.0
        self.emitted = 0
        self.drained = 0
        self.nonfinite = 0
        self.runaway = 0  # particles removed outside the far box (escaped in a closed world, drained in an open one)
        self.lost_bodies: list[str] = []  # ids of bodies taken out of the world: non-finite or outside the far box
        self.substeps_used = 0
        self.substeps_run = 0  # every substep taken so far (the solver's own steps)
        self.cfl_limited_steps = 0
        self.cfl_capped_steps = 0  # steps where even MAX_CFL_SUBSTEPS did not meet the CFL limit
        self.won = False
        self.won_step: int | None = None
        self._inputs: list[Input] = []
        self.recorder = None  # a game.replay.Recorder: every pushed input is recorded at its step
        self.missed_grabs: list[tuple[int, tuple[float, float]]] = []  # (step, point) with no body
        self._stream_rows = [0.0 for _ in level.emitters]
        self._blocks_done = False
        self.goal_ids = level.goal_ids()
        self.goals = [z for z in level.zones if z.kind == "goal"]
        self.drains = [z for z in level.zones if z.kind == "drain"]
        self.goal_counts = [0 for _ in self.goals]
        self.peak_density_error = 0.0

    # -- set-up helpers ---------------------------------------------------------------------
    @property
    def duration(self) -> float:
        return float(self.level.duration or DEFAULT_SECONDS)

    def _work(self, capacity: int) -> None:
        self.keep = np.ones(capacity, dtype=np.bool_)
        # the clamp's record of the bodies it stopped particles on, for the coupling: none without
        # bodies or with a grid solver (its pressure couples them). A particle solver lends its
        # relaxation's columns: the clamp writes them after the relaxation, the coupling reads them
        # before the next one
        records = capacity if self.has_bodies and not self.on_grid else 0
        self.hit_body = np.full(records, -1, dtype=np.int32)
        spare = getattr(self.fluid, "spare_rows", None)
        self.hit_move = spare(records) if spare is not None and records else np.zeros((records, 2))

    def _contact_capacity(self) -> int:
        """The wall contacts' slots: one per particle, none for a grid solver (it has no pairs with
        the walls: the walls are its grid's closed faces)."""
        return 1 if self.on_grid else self.particles.capacity

    def _ensure_capacity(self) -> None:
        if len(self.keep) < self.particles.capacity:
            self.contacts = Contacts(self._contact_capacity(), self.contacts.slots)
            self._work(self.particles.capacity)

    # -- inputs -------------------------------------------------------------------------------
    def push_input(self, event: Input) -> None:
        """Queue an input; it takes effect at the start of the next step (``step_count``)."""
        self._inputs.append(event)
        if self.recorder is not None:
            self.recorder.record(self.step_count, event)

    def grab(self, point) -> None:
        self.push_input(Input("grab", (float(point[0]), float(point[1]))))

    def move(self, point) -> None:
        self.push_input(Input("move", (float(point[0]), float(point[1]))))

    def release(self) -> None:
        self.push_input(Input("release"))

    def _apply_inputs(self) -> None:
        for event in self._inputs:
            if event.type == "grab":
                if not self.world.grab(event.point):
                    self.missed_grabs.append((self.step_count, event.point))
            elif event.type == "move":
                self.world.move_grip(event.point, self.dt)
            elif event.type == "release":
                self.world.release()
        self._inputs.clear()

    # -- emitters -----------------------------------------------------------------------------
    def _emit(self, dt: float) -> None:
        s = self.spacing
        batches_p = []
        batches_v = []
        stream_p = []  # where each stream particle is placed, from where on the emitter it left
        stream_v = []
        stream_from = []
        if not self._blocks_done:
            for e in self.level.emitters:
                if e.kind != "block":
                    continue
                pts = _block_positions(e, s)
                batches_p.append(pts)
                batches_v.append(np.zeros_like(pts))
            self._blocks_done = True
        t0 = self.time
        for k, e in enumerate(self.level.emitters):
            if e.kind != "stream":
                continue
            stop = e.stop if e.stop is not None else math.inf
            active = max(0.0, min(t0 + dt, stop) - max(t0, e.start))
            if active <= 0.0:
                continue
            across = max(1, int(math.floor(e.width / s + 1e-9)))
            if e.speed > 0.0:
                # rows closer than a spacing would start the stream compressed: a stream too
                # dense for its width widens until it carries its rate at rest density
                across = max(across, int(math.ceil(e.rate * s / e.speed - 1e-9)))
            spread = max(e.width, across * s)
            self._stream_rows[k] += e.rate / across * active
            rows = int(math.floor(self._stream_rows[k]))
            if rows <= 0:
                continue
            self._stream_rows[k] -= rows
            dx, dy = e.direction
            norm = math.hypot(dx, dy)
            dx, dy = dx / norm, dy / norm
            offsets = (np.arange(across) - 0.5 * (across - 1)) * (spread / across)
            # rows emitted during this step have travelled for part of it already
            ages = (np.arange(rows)[::-1] + 0.5) * (active / rows)
            origin = np.stack([e.position[0] - dy * offsets, e.position[1] + dx * offsets], axis=1)
            for age in ages:
                travel = e.speed * age
                px = e.position[0] + dx * travel - dy * offsets
                py = e.position[1] + dy * travel + dx * offsets
                stream_p.append(np.stack([px, py], axis=1))
                stream_v.append(np.tile([dx * e.speed, dy * e.speed], (across, 1)))
                stream_from.append(origin)
        if stream_p:
            batches_p.append(self._sweep_emitted(np.concatenate(stream_from), np.concatenate(stream_p)))
            batches_v.append(np.concatenate(stream_v))
        if batches_p:
            pts = np.concatenate(batches_p)
            vel = np.concatenate(batches_v)
            self.particles.add(pts, vel)
            self.emitted += len(pts)
            self._ensure_capacity()

    def _sweep_emitted(self, start: np.ndarray, placed: np.ndarray) -> np.ndarray:
        """Where stream particles placed along their path (``placed``, up to speed x dt from the
        emitter) really get: each one's path from its point on the emitter (``start``) is swept
        against the colliders like a particle's move, so a stream never places water beyond a wall
        nearer than a step's travel (the particle keeps its speed; the next substep clamps it)."""
        position = np.ascontiguousarray(placed, dtype=np.float64)
        previous = np.ascontiguousarray(start, dtype=np.float64)
        n = len(position)
        current = self.body_current
        self._sweep(position, previous, n, current, current, np.full(n, -1, dtype=np.int32), np.zeros((n, 2)))
        return position

    def _sweep(self, position, previous, n, body_previous, body_current, hit_body, hit_move) -> None:
        """The swept clamp of the moves ``previous -> position`` of ``n`` particles (step 7)."""
        c = self.colliders
        split(
            sweep_particles, n, position, previous, self.particle_radius, SKIN, self.params["friction"],
            c.kind, c.radius, c.a, c.b, c.vertices, c.vertex_start, c.vertex_count, c.outer, c.body, c.friction,
            c.elasticity, c.cell_start, c.cell_shapes, c.static_box, c.origin[0], c.origin[1], 1.0 / c.cell_size,
            c.nx, c.ny, c.moving, body_previous, body_current, hit_body, hit_move,
        )

    # -- the step -----------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one fixed step of ``dt``."""
        dt = self.dt
        self._apply_inputs()
        before = self.particles.count
        self._emit(dt)
        if self.sleep is not None and self.particles.count > before:
            self.sleep.awake_count += self.particles.count - before  # new water is awake
        substeps = self._substeps()
        self.substeps_run += substeps
        sub_dt = dt / substeps
        if self.has_bodies:  # the water films under bodies lying on static surfaces, once a step
            p = self.particles
            self._film = film_forces(self.world.space, self.world.bodies, p.position[:p.count], self.spacing,
                                     self.particle_radius, self.gravity, WATER_DENSITY)
        for k in range(substeps):
            if self.has_bodies:
                self._step_bodies(self.time + k * sub_dt, sub_dt)
            self._fluid_substep(sub_dt)
        if self.has_bodies:
            self.world.settle_grip()
        self._zones()
        if self.sleep is not None:
            self.sleep.update(self.particles, self._stirred_boxes())
        self.step_count += 1
        self.time = self.step_count * dt

    def _stirred_boxes(self) -> list[tuple[float, float, float, float]]:
        """Boxes where something moves the water, kept awake: every body that is not static, drains."""
        boxes = list(self.drain_boxes)
        for entry in self.world.bodies:
            if entry.id in self.lost_bodies:
                continue
            for shape in entry.shapes:
                bb = shape.cache_bb()
                boxes.append((bb.left, bb.bottom, bb.right, bb.top))
        return boxes

    def _step_bodies(self, t: float, dt: float) -> None:
        """The rigid side of one fluid substep: the fluid's impulses of the last substep, kinematic
        motion, ``space.step``, and the transforms before and after it for the body-frame sweep.

        The bodies step with the fluid's substeps, not once per step, so the fluid feels a body's
        reaction within a substep and the body-frame sweep sees its real transforms.
        """
        world = self.world
        for q, (fx, fy, torque) in self._film.items():
            self.impulse[q, 0:3] += (fx * dt, fy * dt, torque * dt)
        self._apply_body_impulses()
        bodies = [b.body for b in world.bodies]
        if len(self._reach) != len(bodies):
            self._reach = [body_reach(b) for b in bodies]  # shapes are fixed: once per body
        self.body_previous = transforms_array(bodies, self._reach)
        world.drive_kinematic(t, dt)
        world.pull_grip(dt)
        world.space.step(dt)
        self._guard_bodies()
        self.body_current = transforms_array(bodies, self._reach)

    def _guard_bodies(self) -> None:
        """Take out of the world every body whose state is no longer finite or that has left the
        far box (flung away by a huge impulse): it would poison the particles near it and pymunk.
        It is counted (``bodies_lost``), left at its last sound pose at rest, and no longer
        collides with anything."""
        lo_x, lo_y, hi_x, hi_y = self.body_far_box
        for q, entry in enumerate(self.world.bodies):
            b = entry.body
            x, y = b.position
            state = (x, y, b.angle, b.velocity.x, b.velocity.y, b.angular_velocity)
            if all(math.isfinite(v) for v in state) and lo_x <= x <= hi_x and lo_y <= y <= hi_y:
                continue
            if entry.id in self.lost_bodies:
                continue
            self._lose_body(q)

    def _lose_body(self, q: int) -> None:
        world = self.world
        entry = world.bodies[q]
        if world.held is entry:
            world.release()
        body = entry.body
        if body.space is not None:
            world.space.remove(body, *entry.shapes)
        x, y, angle = (float(v) for v in self.body_previous[q, :3])
        if not all(math.isfinite(v) for v in (x, y, angle)):
            x, y, angle = self.body_far_box[0], self.body_far_box[1], 0.0
        body.position = (x, y)
        body.angle = angle
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        c = self.colliders
        c.moving = c.moving[c.body[c.moving] != q]
        self.lost_bodies.append(entry.id)

    def _substeps(self) -> int:
        """How many substeps this step takes: the preset's count, more when the CFL limit asks
        (at most ``MAX_CFL_SUBSTEPS``), and never a substep longer than the preset's own at the
        default step (``DEFAULT_DT / substeps``, 1/480 s for water).

        The relaxation removes a fixed share of the density error per pass whatever the substep,
        but gravity compresses the water by g dt^2 per substep: at 1/10 s in 7 substeps that is
        0.13 spacings, 48 times what it is at the default, and a tank 20 particles deep never came
        to rest (its kinetic energy grew). Cut into the default's substeps, a long step is the same
        computation as the short steps it spans.
        """
        base = int(self.params["substeps"])
        longest = DEFAULT_DT / base
        spans = max(base, int(math.ceil(self.dt / longest - 1e-9)))
        n = self.particles.count
        if n == 0:
            return spans
        vmax = fastest(self.particles.velocity, n) + math.hypot(*self.gravity) * self.dt
        limit = self.params["cfl"] * self.kernel_radius
        ratio = vmax * self.dt / limit if limit > 0 else 0.0
        # a speed that is huge, infinite or NaN asks for the most substeps there are
        needed = int(math.ceil(ratio)) if ratio <= MAX_CFL_SUBSTEPS else MAX_CFL_SUBSTEPS + 1
        if needed > base:
            self.cfl_limited_steps += 1
        if needed > max(MAX_CFL_SUBSTEPS, spans):
            self.cfl_capped_steps += 1
        count = max(spans, min(needed, MAX_CFL_SUBSTEPS))
        self.substeps_used = max(self.substeps_used, count)
        return count

    def _fluid_substep(self, dt: float) -> None:
        p = self.particles
        n = p.count
        if n == 0 or (self.sleep is not None and self.sleep.awake_count == 0):
            return  # all the water sleeps: nothing would move
        previous, current = self.body_previous, self.body_current
        predict(p.position, p.previous, p.velocity, n, self.gravity[0], self.gravity[1], dt, p.awake)
        # a particle the prediction made non-finite or flung out of the far box goes before the grid
        keep = self.keep
        keep[:n] = True
        if self._screen(keep, n):
            p.keep(keep)
            n = p.count
            if n == 0:
                return
        if self.on_grid:
            self.fluid.relax(p, self.grid, self.contacts, dt, p.awake, p.active, body_previous=previous,
                             body_current=current, body_inverse=self.body_inverse,
                             impulse=self.impulse if self.has_bodies else None, density=WATER_DENSITY)
        else:
            self.grid.sort(p)
            self._contacts(n, current)
            self.fluid.relax(p, self.grid, self.contacts, dt, p.awake, p.active)
        self.peak_density_error = max(self.peak_density_error, self.fluid.max_density_error)
        # one the relaxation made non-finite stays in place, at rest, until the end of the substep
        # (the grid and the contacts are indexed by slot), and is removed then
        keep[:n] = True
        doomed = self._screen(keep, n)
        self._sweep(p.position, p.previous, n, previous, current, self.hit_body, self.hit_move)
        if not self.fluid_sets_velocity:
            update_velocity(p.position, p.previous, p.velocity, n, dt)
        self.fluid.viscosity(p, self.grid, dt, p.awake)
        if self.spreads:  # (flip) particles that met pushed apart, the push clamped as a move is
            p.previous[:n] = p.position[:n]
            self.fluid.spread(p)
            self._sweep(p.position, p.previous, n, current, current, self.hit_body, self.hit_move)
        if self.has_bodies and not self.on_grid:  # a grid solver's pressure gave the bodies their share
            self._couple(n, dt, current, keep)
        # a particle that became non-finite is removed before it can poison the grid
        if self._screen(keep, n) + doomed:
            p.keep(keep)

    def _contacts(self, n: int, current: np.ndarray) -> None:
        """Every particle's nearest surfaces within the kernel radius (step 5)."""
        c = self.colliders
        contacts = self.contacts
        while True:
            contacts.overflow[0] = 0
            split(
                find_contacts, n, n, self.particles.position, self.kernel_radius, c.kind, c.radius, c.a, c.b,
                c.vertices, c.vertex_start, c.vertex_count, c.outer, c.body, c.group, c.cell_start, c.cell_shapes,
                c.origin[0], c.origin[1], 1.0 / c.cell_size, c.nx, c.ny, c.moving, current, MAX_CONTACTS,
                contacts.span, contacts.distance, contacts.normal, contacts.owner, contacts.point, contacts.overflow,
            )
            if not contacts.overflow[0] or not contacts.grow():
                return

    def _couple(self, n: int, dt: float, current: np.ndarray, keep: np.ndarray) -> None:
        """What the fluid gave each moving body this substep, summed into ``impulse`` (step 9)."""
        contacts = self.contacts
        body_impulses(
            n, self.particle_mass, dt, contacts.span, contacts.owner, contacts.push, contacts.point,
            self.colliders.body, self.hit_body, self.hit_move, self.particles.position, current, self.impulse, keep,
        )

    def _screen(self, keep: np.ndarray, n: int) -> int:
        """Run ``screen`` over the first ``n`` particles and count what it found; returns how many."""
        p = self.particles
        bad, far = screen(p.position, p.previous, p.velocity, n, *self.far_box, keep)
        self.nonfinite += bad
        if far and self.level.world.bounds == "open":
            self.drained += far
        else:
            self.runaway += far
        return bad + far

    def _apply_body_impulses(self) -> None:
        """Give each dynamic body what the fluid gave it in the last substep.

        The walls' push (pressure: buoyancy, a jet's thrust) arrives whole. A clamp is a collision:
        it gave each particle it stopped the velocity of the body's surface, as if the body were
        infinitely heavy, and the body pays for it. Against water as heavy as itself (a cork, or a
        plank spinning about its centre, whose corners weigh a third of it) the body would pay more
        than it has, reverse, and pay again, more, the next substep: the explicit coupling would
        explode. So the body takes what an inelastic collision with that water gives it: the share
        m / (m + m_water) of the clamps' impulse (I / (I + I_water) of their torque). A body much
        heavier than the water it stops takes nearly all of it.
        """
        for q, entry in enumerate(self.world.bodies):
            body = entry.body
            if body.body_type != body.DYNAMIC or body.space is None:  # a lost body takes no impulse
                continue
            px, py, push_torque, cx, cy, clamp_torque, water_mass, water_moment = self.impulse[q]
            share = body.mass / (body.mass + water_mass)
            turn = body.moment / (body.moment + water_moment)
            jx = px + share * cx
            jy = py + share * cy
            torque = push_torque + turn * clamp_torque
            body.velocity = (body.velocity.x + jx / body.mass, body.velocity.y + jy / body.mass)
            body.angular_velocity += torque / body.moment
        self.impulse[:] = 0.0

    def _zones(self) -> None:
        p = self.particles
        n = p.count
        keep = self.keep
        keep[:n] = True
        removed = 0
        for z in self.drains:
            removed += inside_rect_remove(p.position, n, z.min[0], z.min[1], z.max[0], z.max[1], keep)
        if self.level.world.bounds == "open":
            w, h = self.level.world.size
            removed += outside_mask(p.position, n, 0.0, 0.0, w, h, keep)
        if removed:
            p.keep(keep)
            self.drained += removed
        n = p.count
        for g, z in enumerate(self.goals):
            self.goal_counts[g] = count_in_rect(p.position, n, z.min[0], z.min[1], z.max[0], z.max[1])
        if self.goals and not self.won and all(self._goal_met(g) for g in range(len(self.goals))):
            self.won = True
            self.won_step = self.step_count + 1

    def _goal_fraction(self, g: int) -> float:
        return self.goal_counts[g] / self.emitted if self.emitted else 0.0

    def _goal_met(self, g: int) -> bool:
        return self._goal_fraction(g) >= self.goals[g].target

    # -- running and reporting ----------------------------------------------------------------
    def run(self, seconds: float, on_step=None) -> None:
        """Step until ``seconds`` of simulated time have passed (from now)."""
        steps = int(round(seconds / self.dt))
        for _ in range(steps):
            self.step()
            if on_step is not None:
                on_step(self)

    def escaped(self) -> int:
        """Particles outside a closed world or deeper than half their radius inside a solid, and those
        of a closed world removed for running out of the far box."""
        p = self.particles
        n = p.count
        runaway = self.runaway if self.level.world.bounds == "closed" else 0
        c = self.colliders
        out = 0
        if self.level.world.bounds == "closed":
            w, h = self.level.world.size
            keep = np.ones(n, dtype=np.bool_)
            out = outside_mask(p.position, n, 0.0, 0.0, w, h, keep)
        inside = inside_solids(
            p.position, n, 0.5 * self.particle_radius, c.kind, c.radius, c.a, c.b, c.vertices, c.vertex_start,
            c.vertex_count, c.outer, c.body, c.cell_start, c.cell_shapes, c.origin[0], c.origin[1],
            1.0 / c.cell_size, c.nx, c.ny, c.moving, self.body_current,
        )
        return out + inside + runaway

    def kinetic_energy(self) -> float:
        """Kinetic energy of the fluid per unit mass (J/kg), in a fixed order."""
        n = self.particles.count
        if n == 0:
            return 0.0
        v = self.particles.velocity[:n]
        return float(0.5 * np.sum(v * v) / n)

    def body_states(self) -> list[dict]:
        out = []
        for entry in self.world.bodies:
            b = entry.body
            out.append({
                "id": entry.id,
                "position": [float(b.position.x), float(b.position.y)],
                "angle": float(b.angle),
                "velocity": [float(b.velocity.x), float(b.velocity.y)],
                "angular_velocity": float(b.angular_velocity),
            })
        return out

    def goal_report(self) -> list[dict]:
        return [
            {"id": gid, "fraction": self._goal_fraction(g), "target": float(z.target), "met": self._goal_met(g)}
            for g, (gid, z) in enumerate(zip(self.goal_ids, self.goals))
        ]

    def state_hash(self) -> str:
        """Hex sha256 of the particle state (by id) and the bodies' state: the determinism check."""
        p = self.particles
        n = p.count
        order = p.by_id()
        digest = hashlib.sha256()
        digest.update(np.int64(self.step_count).tobytes())
        digest.update(np.ascontiguousarray(p.ids[:n][order]).tobytes())
        digest.update(np.ascontiguousarray(p.position[:n][order]).tobytes())
        digest.update(np.ascontiguousarray(p.velocity[:n][order]).tobytes())
        for entry in self.world.bodies:
            b = entry.body
            digest.update(np.array([b.position.x, b.position.y, b.angle, b.velocity.x, b.velocity.y,
                                    b.angular_velocity], dtype=np.float64).tobytes())
        return digest.hexdigest()

    def summary(self) -> dict:
        """The ``--json`` summary of CONTRACT.md section 1 (timing keys are added by the caller)."""
        p = self.particles
        n = p.count
        bad = finite_mask(p.position, p.velocity, n, self.keep) if n else 0
        return {
            "level": self.level.path,
            "solver": self.solver_name,
            "particles": n,
            "emitted": self.emitted,
            "drained": self.drained,
            "escaped": self.escaped(),
            "nan": self.nonfinite + bad,
            "steps": self.step_count,
            "sim_seconds": self.step_count * self.dt,
            "dt": self.dt,
            "spacing": self.spacing,
            "goals": self.goal_report(),
            "won": self.won,
            "won_step": self.won_step,
            "state_hash": self.state_hash(),
            "bodies": [{k: s[k] for k in ("id", "position", "angle", "velocity")} for s in self.body_states()],
            "kinetic_energy": self.kinetic_energy(),
            "peak_density_error": self.peak_density_error,
            "max_substeps": self.substeps_used,
            "cfl_limited_steps": self.cfl_limited_steps,
            "cfl_capped_steps": self.cfl_capped_steps,
            "runaway": self.runaway,
            "bodies_lost": list(self.lost_bodies),
            "asleep": self.asleep_count(),
        }

    def wake(self) -> None:
        """Wake all the water (it sleeps again once it has been calm for a while)."""
        p = self.particles
        n = p.count
        p.awake[:n] = True
        p.active[:n] = True
        p.calm[:n] = 0
        if self.sleep is not None:
            self.sleep.awake_count = n

    def asleep_count(self) -> int:
        """Particles asleep now (sleeping regions; 0 when the fluid never sleeps)."""
        if self.sleep is None or self.sleep.awake_count < 0:
            return 0
        n = self.particles.count
        return int(n - np.count_nonzero(self.particles.awake[:n]))

    def meta(self) -> str:
        """JSON of the dump's ``meta`` entry."""
        return json.dumps({
            "level": self.level.path, "solver": self.solver_name, "dt": self.dt, "spacing": self.spacing,
            "kernel_radius": self.kernel_radius, "particle_mass": self.particle_mass,
            "rest_density": WATER_DENSITY, "params": self.params,
        })


def _dispatchers():
    """Every numba kernel of the package (for the compile report)."""
    import game.fluid.boundary
    import game.fluid.clavet
    import game.fluid.flip
    import game.fluid.grid
    import game.fluid.kernels
    import game.fluid.pbf
    import game.fluid.sleep
    import game.physics.sweep
    import game.sim

    modules = (game.fluid.boundary, game.fluid.clavet, game.fluid.flip, game.fluid.grid, game.fluid.kernels,
               game.fluid.pbf, game.fluid.sleep, game.physics.sweep, game.sim)
    seen = []
    for module in modules:
        for value in vars(module).values():
            if isinstance(value, nb.core.registry.CPUDispatcher) and value not in seen:
                seen.append(value)
    return seen


FIRST_COMPILE = "7-15 s for one solver on 2 cores"  # what the first start's compile takes (docs/performance.md)
COMPILING = f"compiling the simulation kernels (only the first time on this machine, {FIRST_COMPILE})..."


def warm_up(solvers=None, notice=None, *, elsewhere: bool = False) -> int:
    """Compile (or load from numba's cache) the kernels of ``solvers`` (default: all) on a tiny
    scene; returns how many kernel signatures had to be compiled, by this process and its helpers
    (0 when the cache served them all).

    ``notice(message)`` is called, from another thread, once numba has been compiling for half a
    second (the cache did not serve a kernel: the first start on a machine takes tens of seconds),
    and once more with the time it took when the warm-up is done. Loading from the cache, however
    slow, says nothing.

    ``elsewhere``: an empty cache is filled by helper processes only, this one then loading what
    they left (a window's thread calls it so: numba's compile, Python code, would otherwise share
    the interpreter with the window's drawing, which then stalls for up to a second at a time)."""
    import threading

    start = time.perf_counter()
    before = _compiled_count()
    told = threading.Event()
    done = threading.Event()

    def watch():
        while not done.wait(0.1):
            if told.is_set():
                return
            if time.perf_counter() - start >= 0.5 and _compiled_count() > before:
                told.set()
                notice(COMPILING)
                return

    watcher = threading.Thread(target=watch, daemon=True) if notice else None
    if watcher:
        watcher.start()
    helped = 0
    start_threads()
    try:
        cold = _cache_is_cold()
        # the helper's half of a grid solver is its pressure solve, not the clamp: with the clamp in
        # the cache already (another solver's levels compiled it) the halves still pay
        halves = cold or any(_on_grid(s) and _cache_is_cold([s]) for s in solvers or SOLVERS)
        if elsewhere and (cold or _cache_is_cold(solvers or SOLVERS)):
            # both parts in helper processes (one process with one thread: the whole compile in one),
            # or everything in one when neither half is worth a process of its own
            parts = ("sweep", "rest") if halves and threads() > 1 else ("all",)
            helpers = [_start_helper(solvers, part) for part in parts]
            if notice and any(h is not None for h in helpers) and not told.is_set():
                told.set()
                notice(COMPILING)
            helped = sum(_helper_result(h) for h in helpers if h is not None)
        elif halves and threads() > 1:
            helper = _start_helper(solvers)
            if helper is not None:
                # two processes share the first compile: the helper its half (_compile: the swept
                # clamp's or the grid solver's pressure solve), which it leaves in the cache for
                # this one to load, this one the rest
                _compile(solvers, "rest")
                helped = _helper_result(helper)
        _compile(solvers)
    finally:
        done.set()
        if watcher:
            watcher.join()
    compiled = _compiled_count() - before + helped
    if notice and told.is_set():
        notice(f"compiled {compiled} kernels in {time.perf_counter() - start:.0f} s (cached for the next start)")
    return compiled


def _on_grid(solver: str) -> bool:
    """Whether the solver named ``solver`` works on a grid (its colliders are the grid's faces)."""
    return getattr(SOLVERS[solver], "uses_colliders", False)


def _cache_is_cold(solvers=None) -> bool:
    """True when numba's cache holds no current entry for the swept clamp (a first start, or the
    sources changed): most kernels then have to be compiled. With ``solvers``, also when one of
    them lacks its relaxation sequence (that solver's own kernels were never compiled here)."""
    own = {"clavet": relaxation_passes, "pbf": projection_passes, "flip": pressure_solve}
    kernels = [sweep_particles] + [own[s] for s in solvers or () if s in own]
    try:
        return any(not kernel._cache._cache_file._load_index() for kernel in kernels)
    except Exception:  # a numba without this cache layout: compile in one process
        return False


HELPER = """
import json
from game.sim import _compile, _compiled_count
_compile({solvers!r}, {part!r})
print(json.dumps({{"compiled": _compiled_count()}}))
"""


def _start_helper(solvers, part: str = "sweep"):
    """Another process compiling a ``part`` of :func:`_compile` into numba's cache (by default
    ``sweep``: the swept clamp's, the coupling's and the contact search's kernels)."""
    import os
    import subprocess
    import sys

    if getattr(sys, "frozen", False):
        return None  # a bundled game: its executable is the game, not a Python to run code with
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        code = HELPER.format(solvers=list(solvers or SOLVERS), part=part)
        return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
    except OSError:
        return None


def _helper_result(helper) -> int:
    """How many kernels the helper compiled (0 if it failed: this process then compiles them)."""
    out, _ = helper.communicate()
    if helper.returncode != 0:
        return 0
    try:
        return int(json.loads(out.strip().splitlines()[-1])["compiled"])
    except (ValueError, KeyError, IndexError):
        return 0


def _compiled_count() -> int:
    """Kernel signatures compiled (not loaded from the cache) in this process so far."""
    return sum(sum(d.stats.cache_misses.values()) for d in _dispatchers())


def _warm_up_level(polygons: bool, closed: bool):
    """The tiny scene :func:`_compile` runs the kernels on: water, a stream, static shapes, a
    dynamic and a kinematic body, a drain and a goal. With ``polygons`` the bodies are boxes and a
    static polygon is among the shapes; without, the bodies are round."""
    from game.level import parse_level

    body = {"kind": "box", "size": [0.06, 0.06]} if polygons else {"kind": "circle", "radius": 0.03}
    blade = {"kind": "box", "size": [0.04, 0.02]} if polygons else {"kind": "circle", "radius": 0.02}
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [0.6, 0.4], "bounds": "closed" if closed else "open"},
        "fluid": {"spacing": 0.04},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.24, 0.2]},
                     {"kind": "stream", "position": [0.3, 0.3], "direction": [1, 0], "speed": 1.0,
                      "width": 0.04, "rate": 50}],
        "colliders": [
            {"kind": "segment", "a": [0.3, 0.0], "b": [0.4, 0.1], "radius": 0.01},
            *([{"kind": "polygon", "points": [[0.45, 0.0], [0.55, 0.0], [0.5, 0.05]]}] if polygons else []),
            {"kind": "circle", "center": [0.5, 0.3], "radius": 0.03},
            {**body, "center": [0.15, 0.3], "body": "dynamic", "density": 500},
            {**blade, "center": [0.3, 0.3], "body": "kinematic", "motion": {"kind": "rotate", "speed": 1.0}},
        ],
        "zones": [{"kind": "drain", "min": [0.55, 0.0], "max": [0.6, 0.05]},
                  {"kind": "goal", "min": [0.0, 0.0], "max": [0.3, 0.2], "target": 0.5}],
    }, "<warm-up>")


def _domain(size, kernel_radius: float):
    """The box the neighbour grid, the colliders' raster and a grid solver's cells cover (the world
    grown by ``MARGIN_RADII`` kernel radii on every side) and the raster's cell size:
    ``(lower, upper, raster_cell)``."""
    margin = MARGIN_RADII * kernel_radius
    lower, upper = (-margin, -margin), (size[0] + margin, size[1] + margin)
    return lower, upper, max(kernel_radius, 0.05)


def _block_positions(emitter, spacing: float) -> np.ndarray:
    """The (n, 2) positions a block emitter fills at start-up (:func:`game.level.block_lattice`)."""
    nx, ny, x0, y0 = block_lattice(emitter, spacing)
    gx, gy = np.meshgrid(x0 + spacing * np.arange(nx), y0 + spacing * np.arange(ny))
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def _grid_half(solver: str) -> None:
    """A grid solver's half of the first compile (:func:`_compile`'s ``sweep``): a block of water on
    a grid without colliders, its transfer to the grid first (the other process comes to it late,
    and loads it), then the pressure solve. No static shape closes a face, so none of the clamp's
    distance functions compile here (the other process compiles them for the clamp and the faces
    anyway: 4-5 s that both had paid). The push apart of particles that meet and the extrapolation
    of the field come after the transfer (compile that the other process reaches after them: the
    halves even out). The solids' velocity is the other process's (with it here, this half ended
    0.4-1.3 s after the other's), and so is the transfer back to the particles (with it here, once
    the grid's passes worked on the water's band, this half ended 0.5-0.9 s after the other's)."""
    level = _warm_up_level(polygons=False, closed=False)
    fluid = SOLVERS[solver](level.fluid.spacing, resolve_params(solver, level.fluid.preset, {}))
    lower, upper, raster_cell = _domain(level.world.size, fluid.kernel_radius)
    fluid.attach(ColliderSet([], lower, upper, raster_cell), lower, upper, tuple(level.world.gravity), static=False)
    positions = _block_positions(level.emitters[0], level.fluid.spacing)
    particles = Particles(len(positions), ("pressure", "calm"))
    particles.add(positions, np.zeros_like(positions))
    fluid.to_grid(particles)
    fluid.rows(particles.capacity)  # (the room the push apart bins the particles in, which to_particles makes)
    if fluid.gap > 0.0:  # the push apart, which the other process comes to after the clamp
        fluid.spread(particles)
    fluid.extend(0, fluid.u, fluid.v)
    fluid.solve(DEFAULT_DT, fluid.no_bodies[:, :3], fluid.no_bodies, fluid.no_bodies, WATER_DENSITY)


def _compile(solvers, part: str = "all") -> None:
    """Run the kernels of ``solvers`` on a tiny scene: ``all`` of them, the helper process's half
    (``sweep``) or this one's (``rest``). The halves are cut by the compile time they measured, the
    helper's being the shorter by the time it takes to start:

    - a particle solver's ``sweep`` is the swept clamp and the contact search (the scene is built,
      its particles swept and their contacts found once), which share their distance functions;
      its ``rest`` the steps (the coupling among them) and the summary;
    - a grid solver's ``sweep`` is its transfers to the grid and back and its pressure solve, on a
      grid without colliders (:func:`_grid_half`), its ``rest`` everything else, the clamp among it.

    Polygons bring a kernel of their own, their edges' burial (run as the scene is built), which
    calls the distance functions of the clamp. A particle solver's ``sweep`` scene has none (round
    bodies, an open world: a closed world's walls are polygons; an empty vertex array has the type
    of a full one, so every other kernel's signature is the same), and its ``rest`` builds a scene
    with polygons last, by when the other process has left those functions in the cache (both
    processes had compiled them, 1.3 s each). A grid solver's ``rest`` builds them: it compiles the
    distance functions for the clamp anyway, and since the multigrid its ``sweep`` (the pressure
    solve) is the longer half (CPU time on an empty cache, a slow hour: 17.6 and 18.5 s against 21.4
    and 19.3 with the polygons in the ``sweep``, which compiled those functions a second time)."""
    grid_solvers = {s for s in solvers or SOLVERS if _on_grid(s)}
    for solver in solvers or SOLVERS:
        if part == "sweep" and solver in grid_solvers:
            _grid_half(solver)
            continue
        polygons = part == "all" or (part == "rest" and solver in grid_solvers)
        sim = Simulation(_warm_up_level(polygons, closed=part == "all"), solver=solver)
        if part == "sweep":
            # (the step's two small kernels that the other process comes to late, update_velocity and
            # density_errors, compiled here too until the clamp grew the slide along a wall: its
            # half is now the longer without them)
            p = sim.particles
            sim._sweep(p.position, p.previous, p.count, sim.body_previous, sim.body_current, sim.hit_body,
                       sim.hit_move)
            sim._contacts(p.count, sim.body_current)
            continue
        if part == "rest" and sim.on_grid:
            sim.fluid.solve = lambda *args: None
        elif part == "rest":  # (the coupling runs here: on the rest's empty contacts, with the same types)
            sim._sweep = sim._contacts = lambda *args: None
        sim.escaped = lambda: 0  # (no frame needs it: only the summary of a headless run, which compiles it)
        sim.run(2 * sim.dt)
        sim.summary()
    particle_solvers = [s for s in solvers or SOLVERS if s not in grid_solvers]
    if part == "rest" and particle_solvers and not grid_solvers:
        Simulation(_warm_up_level(polygons=True, closed=False), solver=particle_solvers[0])
