"""``splashbox bench stress``: hostile scenes that try to make the simulation explode, leak or crash.

Every scene is a level built here in code (validated by ``game.level.parse_level``, like a file),
sometimes with player inputs (grab, move, release at step numbers) and with a place where water
can never be (beyond a thin wall, past the apex of a corner). A run reports:

- ``nan``: particles that became non-finite (the simulation removes and counts them);
- ``escaped``: the largest number, after any step, of particles outside the closed world or inside
  a solid (``Simulation.escaped``), plus ``leaked``: the most found at once where the scene's
  walls forbid;
- ``peak_density_error``: the largest relative compression the solver saw (``ρ/ρ0 - 1``);
- ``max_speed``: the largest particle speed seen at any step, against the scene's ``speed_bound``
  (three times the fastest thing the scene drives, jet, paddle or drag, plus the free-fall speed
  over the world's height; where a held body is pressed against a wall, at least the speed water
  leaves a closing gap one spacing wide): faster means energy came from nowhere;
- ``energy_drift`` (the still tanks): the fluid's kinetic energy, averaged over the last quarter
  of the measuring window, against its average over the first quarter, minus one; a still tank
  must not gain energy (unless it stays under ``AT_REST``, 0.1 mm/s: still);
- ``bodies_lost`` / ``bodies_out``: bodies the simulation took out (non-finite or flung away) and
  the most bodies whose centre was outside the closed world after a step;
- ``first_failure_time``: the simulated time of the first step that broke one of the rules below;
- ``max_substeps``, ``cfl_limited_steps``, ``cfl_capped_steps``: how the CFL limit substepped.

A run passes when nan, escaped, bodies lost and out are 0, the speed is within its bound and (the
still tank) the energy did not grow. ``run`` writes results.json, results.md and PNG charts.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from game.bench.plot import Chart
from game.bench.report import Progress, machine, markdown_table, suite_folder, write_json, write_text
from game.cli import finite_or_none

LEVELS = Path(__file__).resolve().parent.parent.parent / "levels"
G = 9.81
WALL_RADIUS = 0.002  # m: the thin walls the jets hit
JET_SPEEDS = (5.0, 20.0, 50.0)  # m/s
JET_ANGLES = (0, 20, 40, 60, 80)
JET_DT = 1 / 120  # degrees between the jet and the wall's normal
QUICK_JET_ANGLES = (0, 40, 80)
FULL_DTS = (1 / 480, 1 / 240, 1 / 120, 1 / 60, 1 / 30, 1 / 20, 1 / 10)
QUICK_DTS = (1 / 480, 1 / 120, 1 / 30)
PADDLE_SPEED = 5.0  # m/s, the paddle's peak
DRAG_SPEED = 5.0  # m/s through the pile
SOAK_SEED = 8


@dataclass(frozen=True)
class Forbidden:
    """A half-plane where no particle can ever be: ``nx * x + ny * y > c``."""

    nx: float
    ny: float
    c: float

    def count(self, position: np.ndarray) -> int:
        return int(np.count_nonzero(position[:, 0] * self.nx + position[:, 1] * self.ny > self.c))


@dataclass(frozen=True)
class Scene:
    name: str
    group: str  # dt, tank, jet, corner, heavy, light, paddle, drag, squeeze, spawn, soak
    what: str
    level: dict
    seconds: float
    dt: float = 1 / 120
    speed: float = 0.0  # fastest speed the scene drives anything at (m/s)
    forbidden: Forbidden | None = None
    inputs: tuple = ()  # ("grab", t, point) / ("path", [(t, x, y), ...]) / ("release", t) / ("soak", seed)
    settle: float = 0.0  # still tank: seconds before the energy window opens
    level_file: str | None = None  # a campaign level instead of ``level``
    bounded: bool = True  # whether max_speed has a bound (not for scenes that start compressed)
    # the longest face of a held body the scene may press against a wall (m; 0: none): the water
    # in the closing gap leaves it faster than the body closes it (see speed_bound)
    squeeze_face: float = 0.0
    params: dict = field(default_factory=dict)


def _level(world, spacing, emitters, colliders=(), *, bounds="closed", name=""):
    return {
        "format": "splashbox.level/1", "name": name,
        "world": {"size": list(world), "bounds": bounds},
        "fluid": {"preset": "water", "spacing": spacing},
        "emitters": list(emitters), "colliders": list(colliders),
    }


def _block(x0, y0, x1, y1):
    return {"kind": "block", "min": [x0, y0], "max": [x1, y1]}


def _fmt_dt(dt: float) -> str:
    return f"1/{round(1 / dt)}"


# -- the scenes --------------------------------------------------------------------------------


def dt_scenes(quick: bool) -> list[Scene]:
    """The dam break (a = 0.25 m column, 2a high) at every step size from 1/480 s to the largest accepted."""
    spacing, seconds = (0.02, 1.5) if quick else (0.01, 3.0)
    out = []
    for dt in QUICK_DTS if quick else FULL_DTS:
        level = _level((2.0, 0.8), spacing, [_block(0.0, 0.0, 0.25, 0.5)], name="dam break")
        out.append(Scene(f"dambreak dt={_fmt_dt(dt)}", "dt", "dam break, 2 x 0.8 m tank", level, seconds, dt))
    return out


def tank_scenes(quick: bool) -> list[Scene]:
    """A closed still tank (0.3 m of water, 20 particles deep): after settling for 2 s, its kinetic
    energy must not grow over 4 s, at every step size. The full suite runs a 1 m wide tank at every
    step; the quick one a 0.5 m wide tank at the largest step (a step is cut into substeps no longer
    than the default step's, so the smaller steps compute the same thing), and a small shallow tank
    at the default step."""
    def tank(dt, world, spacing, depth, settle, window):
        level = _level(world, spacing, [_block(0.0, 0.0, world[0], depth)], name="still tank")
        level["fluid"]["params"] = {"sleep_speed": 0.0}  # the solver's own stillness, not sleep's
        return Scene(f"still tank dt={_fmt_dt(dt)}" + (" (small)" if spacing > 0.015 else ""), "tank",
                     f"water at rest in a closed {world[0]:g} x {world[1]:g} m tank, {depth:g} m deep", level,
                     settle + window, dt, settle=settle)

    if quick:
        deep = [tank(1 / 10, (0.5, 0.6), 0.015, 0.3, 2.0, 4.0)]
    else:
        deep = [tank(dt, (1.0, 0.6), 0.015, 0.3, 2.0, 4.0) for dt in FULL_DTS]
    return ([tank(1 / 120, (0.6, 0.4), 0.02, 0.2, 1.0, 1.0)] if quick else []) + deep


def jet_scenes(quick: bool) -> list[Scene]:
    """Jets at 5, 20 and 50 m/s into a 2 mm thin vertical wall, at angles from its normal."""
    spacing, burst, seconds = (0.02, 0.1, 0.3) if quick else (0.01, 0.2, 0.6)
    wall_x, hit_y = 0.6, 0.55
    out = []
    for speed in JET_SPEEDS:
        for angle in QUICK_JET_ANGLES if quick else JET_ANGLES:
            a = math.radians(angle)
            dx, dy = math.cos(a), -math.sin(a)  # downward, so the jet ends on the floor side
            # a stream places the particles it emits in a step along its path, unswept (see the
            # "emit" scene): every column of the jet starts farther from the wall than the fastest
            # jet travels in a step
            reach = 1.1 * max(JET_SPEEDS) * JET_DT + 0.02 * math.tan(a) + 0.03
            start = (wall_x - reach * dx, hit_y - reach * dy)
            level = _level((1.0, 1.2), spacing, [
                {"kind": "stream", "position": [round(start[0], 6), round(start[1], 6)],
                 "direction": [round(dx, 9), round(dy, 9)], "speed": speed, "width": 0.04,
                 "rate": round(speed * 0.04 / spacing**2, 3), "start": 0.0, "stop": burst},
            ], [
                {"kind": "segment", "a": [wall_x, -0.05], "b": [wall_x, 1.25], "radius": WALL_RADIUS},
            ], name="jet into a thin wall")
            out.append(Scene(f"jet {speed:g} m/s at {angle} deg", "jet",
                             f"jet into a {WALL_RADIUS * 1000:g} mm wall, {angle} deg from its normal",
                             level, seconds, JET_DT, speed=speed, forbidden=Forbidden(1.0, 0.0, wall_x),
                             params={"jet_speed": speed, "angle": angle}))
    return out


def emit_scenes(quick: bool) -> list[Scene]:
    """A 50 m/s stream whose emitter stands 0.3 m before a wall, closer than the jet travels in a
    step (0.42 m at 1/120 s)."""
    spacing = 0.02 if quick else 0.01
    speed, wall_x = 50.0, 0.6
    level = _level((1.0, 1.2), spacing, [
        {"kind": "stream", "position": [wall_x - 0.3, 0.55], "direction": [1.0, 0.0], "speed": speed, "width": 0.04,
         "rate": round(speed * 0.04 / spacing**2, 3), "start": 0.0, "stop": 0.1},
    ], [{"kind": "segment", "a": [wall_x, -0.05], "b": [wall_x, 1.25], "radius": WALL_RADIUS}],
        name="stream emitted close to a wall")
    return [Scene("jet 50 m/s emitted 0.3 m from a wall", "emit", "a stream closer to a wall than speed x dt",
                  level, 0.3, JET_DT, speed=speed, forbidden=Forbidden(1.0, 0.0, wall_x))]


def corner_scenes(quick: bool) -> list[Scene]:
    """Jets into the sharp inner corner (a 32 degree notch) of a concave static polygon that spans
    the tank's height: nothing may get past the notch's apex."""
    spacing, burst, seconds = (0.02, 0.1, 0.3) if quick else (0.01, 0.2, 0.6)
    apex = (0.85, 0.5)  # the jet's emitter stands 0.35 m before the notch, farther than a step's travel
    polygon = [[0.5, -0.05], [0.95, -0.05], [0.95, 1.05], [0.5, 1.05], [0.5, 0.6], list(apex), [0.5, 0.4]]
    out = []
    for speed in JET_SPEEDS:
        level = _level((1.0, 1.0), spacing, [
            {"kind": "stream", "position": [0.15, 0.5], "direction": [1.0, 0.0], "speed": speed,
             "width": 0.04, "rate": round(speed * 0.04 / spacing**2, 3), "start": 0.0, "stop": burst},
        ], [{"kind": "polygon", "points": polygon}], name="jet into a concave corner")
        out.append(Scene(f"corner jet {speed:g} m/s", "corner", "jet into a 32 deg inner corner of a concave polygon",
                         level, seconds, speed=speed, forbidden=Forbidden(1.0, 0.0, apex[0]),
                         params={"jet_speed": speed}))
    return out


def body_scenes(quick: bool) -> list[Scene]:
    spacing, scale = (0.02, 1.0) if quick else (0.01, 2.0)
    tank = (0.8, 0.8)
    water = _block(0.0, 0.0, 0.8, 0.3)
    heavy = _level(tank, spacing, [water], [
        {"kind": "box", "center": [0.4, 0.65], "size": [0.1, 0.1], "body": "dynamic", "density": 8000.0, "id": "lead"},
    ], name="heavy body")
    light = _level(tank, spacing, [water], [
        {"kind": "box", "center": [0.4, 0.36], "size": [0.1, 0.1], "body": "dynamic", "density": 50.0, "id": "cork"},
    ], name="light body held under")
    amplitude = 0.15
    paddle = _level((0.8, 0.6), spacing, [water], [
        {"kind": "box", "center": [0.4, 0.2], "size": [0.04, 0.3], "body": "kinematic",
         "motion": {"kind": "oscillate", "axis": [1.0, 0.0], "amplitude": amplitude,
                    "period": 2 * math.pi * amplitude / PADDLE_SPEED}},
    ], name="kinematic paddle")
    hold = 1.0 * scale
    return [
        Scene("heavy body (8000) dropped", "heavy", "a box of density 8000 dropped onto water", heavy, 1.5 * scale,
              speed=math.sqrt(2 * G * 0.8)),
        Scene("light body (50) held under", "light", "a box of density 50 dragged to the floor, held, let go",
              light, hold + 0.5 * scale, speed=1.0,
              inputs=(("grab", 0.2, (0.4, 0.36)), ("path", [(0.2, 0.4, 0.36), (0.5, 0.4, 0.08), (hold, 0.4, 0.08)]),
                      ("release", hold))),
        Scene("paddle 5 m/s", "paddle", "a kinematic paddle oscillating at 5 m/s peak", paddle, 1.0 * scale,
              speed=PADDLE_SPEED),
    ]


def drag_scenes(quick: bool) -> list[Scene]:
    """A box dragged at 5 m/s through a crowded pile (50,000 particles in the full suite)."""
    if quick:
        world, spacing, depth, size = (1.0, 0.6), 0.02, 0.3, 0.08
    else:
        world, spacing, depth, size = (2.5, 0.8), 0.005, 0.5, 0.1
    w = world[0]
    top = depth + 0.6 * size + 0.02
    low = 0.6 * size + 0.01
    level = _level(world, spacing, [_block(0.0, 0.0, w, depth)], [
        {"kind": "box", "center": [0.15, top], "size": [size, size], "body": "dynamic", "density": 1500.0,
         "id": "drag"},
    ], name="drag through a pile")
    path = [(0.05, 0.15, top), (0.25, 0.15, low)]
    t = 0.25
    x = 0.15
    for target in (w - 0.15, 0.15, w - 0.15):
        t += abs(target - x) / DRAG_SPEED
        path.append((t, target, low))
        x = target
    t += 0.1
    path.append((t, x, top))
    particles = round(w / spacing) * round(depth / spacing)
    return [Scene(f"drag through {particles} particles", "drag", f"a box dragged at {DRAG_SPEED:g} m/s through a pile",
                  level, t + 0.3, speed=DRAG_SPEED,
                  inputs=(("grab", 0.05, (0.15, top)), ("path", path), ("release", t)))]


def squeeze_scenes(quick: bool) -> list[Scene]:
    """The held crate of levels/04-crate.json pressed, through the water, into the foot of the sill
    (the corner of the floor and a static box standing on it) and worked there: the water in the
    closing gap must leave it, not be trapped in the box or in a pocket and flung from it."""
    speed = 3.0
    start = (0.7, 0.47)
    corner = (1.36, 0.14)  # past the sill's face and below the floor: the grip keeps pressing
    grab = 0.05  # before the crate has left the point it starts at
    t = grab + math.hypot(corner[0] - start[0], corner[1] - start[1]) / speed
    path = [(grab, *start), (t, *corner)]
    for k in range(4 if quick else 12):
        t += 0.25
        path.append((t, corner[0] - (0.06 if k % 2 == 0 else 0.0), corner[1] + (0.04 if k % 2 == 0 else 0.0)))
    t += 0.25
    what = "the crate of 04-crate dragged into the foot of the sill and worked there"
    return [Scene("crate pressed into a wall's foot", "squeeze", what, {}, t + 0.5, speed=speed, squeeze_face=0.5,
                  inputs=(("grab", grab, start), ("path", path), ("release", t)), level_file="04-crate.json")]


def spawn_scenes(quick: bool) -> list[Scene]:
    """Particles created inside colliders, overlapping, or several at the same point."""
    spacing, world = 0.02, (0.6, 0.6)
    inside_static = _level(world, spacing, [_block(0.0, 0.0, 0.6, 0.3)],
                           [{"kind": "box", "center": [0.3, 0.15], "size": [0.16, 0.16]}], name="spawned in a wall")
    inside_body = _level(world, spacing, [_block(0.0, 0.0, 0.6, 0.3)],
                         [{"kind": "box", "center": [0.3, 0.15], "size": [0.16, 0.16], "body": "dynamic",
                           "density": 500.0}], name="spawned in a body")
    overlapping = _level(world, spacing, [_block(0.0, 0.0, 0.4, 0.3), _block(0.2, 0.0, 0.6, 0.3)],
                         name="overlapping blocks")
    same_point = _level(world, spacing, [_block(0.1, 0.0, 0.5, 0.2)] * 4 + [
        {"kind": "stream", "position": [0.3, 0.45], "direction": [0.0, -1.0], "speed": 0.0, "width": 0.04,
         "rate": 200.0, "start": 0.0, "stop": 0.5}], name="particles at the same point")
    seconds = 1.0 if quick else 3.0
    # these scenes start compressed (the energy of that compression is released as speed): their
    # speed is reported, not bounded
    return [
        Scene("spawned inside a static box", "spawn", "a block emitter filling a static box", inside_static, seconds,
              bounded=False),
        Scene("spawned inside a body", "spawn", "a block emitter filling a dynamic box", inside_body, seconds,
              bounded=False),
        Scene("overlapping blocks", "spawn", "two block emitters overlapping (twice the density)", overlapping, seconds,
              bounded=False),
        Scene("four at each point", "spawn", "four identical blocks and a stream of speed 0", same_point, seconds,
              bounded=False),
    ]


def soak_scenes(quick: bool) -> list[Scene]:
    """Random grabs and drags on a campaign level: 10 minutes of simulated time in the full suite."""
    seconds = 5.0 if quick else 600.0
    return [Scene(f"soak {seconds:g} s on 04-crate", "soak", "random grabs and drags on levels/04-crate.json", {},
                  seconds, speed=4.0, inputs=(("soak", SOAK_SEED),), level_file="04-crate.json", squeeze_face=0.5)]


def scenes(quick: bool) -> list[Scene]:
    return (dt_scenes(quick) + tank_scenes(quick) + jet_scenes(quick) + corner_scenes(quick) + emit_scenes(quick)
            + body_scenes(quick) + drag_scenes(quick) + squeeze_scenes(quick) + spawn_scenes(quick)
            + soak_scenes(quick))


# -- inputs ----------------------------------------------------------------------------------


class Script:
    """Pushes a scene's grab, move and release inputs before the steps they belong to."""

    def __init__(self, scene: Scene, sim):
        self.actions = {}
        self.path = None
        dt = sim.dt
        for item in scene.inputs:
            if item[0] == "grab":
                self.actions.setdefault(round(item[1] / dt), []).append(("grab", item[2]))
            elif item[0] == "release":
                self.actions.setdefault(round(item[1] / dt), []).append(("release", None))
            elif item[0] == "path":
                self.path = item[1]
        self.holding = False

    def before_step(self, sim) -> None:
        for kind, point in self.actions.get(sim.step_count, ()):
            if kind == "grab":
                sim.grab(point)
                self.holding = True
            else:
                sim.release()
                self.holding = False
        if self.holding and self.path:
            sim.move(_along(self.path, sim.time + sim.dt))


def _along(path, t):
    """The point of a piecewise linear path [(t, x, y), ...] at time t (held at its ends)."""
    if t <= path[0][0]:
        return path[0][1:]
    for (t0, x0, y0), (t1, x1, y1) in zip(path, path[1:]):
        if t <= t1:
            u = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
            return (x0 + u * (x1 - x0), y0 + u * (y1 - y0))
    return path[-1][1:]


class Soak:
    """Random play: wait, grab a body where it is, drag it at 0.5 to 4 m/s through a few random
    points of the world, let go; again, for the whole run (a seeded generator: the same every time)."""

    def __init__(self, scene: Scene, sim):
        self.rng = np.random.default_rng(scene.inputs[0][1])
        self.size = sim.level.world.size
        self.wait_until = 0.5
        self.legs: list[tuple[float, float, float]] = []  # (arrival time, x, y)
        self.held = False
        self.start = None
        self.grabs = 0

    def before_step(self, sim) -> None:
        t = sim.time
        if not self.held:
            if t < self.wait_until or not sim.world.bodies:
                return
            body = sim.world.bodies[int(self.rng.integers(len(sim.world.bodies)))].body
            point = (float(body.position.x), float(body.position.y))
            sim.grab(point)
            self.grabs += 1
            self.held = True
            self.start = (t, *point)
            w, h = self.size
            arrive, x, y = t, *point
            for _ in range(int(self.rng.integers(1, 4))):
                nx = float(self.rng.uniform(0.1 * w, 0.9 * w))
                ny = float(self.rng.uniform(0.05 * h, 0.8 * h))
                speed = float(self.rng.uniform(0.5, 4.0))
                arrive += max(math.hypot(nx - x, ny - y) / speed, sim.dt)
                self.legs.append((arrive, nx, ny))
                x, y = nx, ny
            return
        if t >= self.legs[-1][0]:
            sim.release()
            self.held = False
            self.legs = []
            self.wait_until = t + float(self.rng.uniform(0.2, 1.5))
            return
        sim.move(_along([self.start] + self.legs, t + sim.dt))


# -- running a scene ---------------------------------------------------------------------------


def build(scene: Scene):
    from game.level import load_level, parse_level
    from game.sim import Simulation

    if scene.level_file:
        level = load_level(LEVELS / scene.level_file)
    else:
        level = parse_level(scene.level, f"stress/{scene.name}")
    return Simulation(level, dt=scene.dt)


def speed_bound(scene: Scene, height: float, spacing: float | None = None) -> float | None:
    """Three times the fastest thing the scene drives plus the free-fall speed over the world's
    height; for a scene that presses a held body against a wall (``squeeze_face``), at least the
    speed at which incompressible water leaves a gap that the body's face (length L) closes at the
    drive speed u, when the gap is one spacing s wide and the water leaves by both ends:
    u L / (2 s). (A crate slammed at 4 m/s into the sill of 04-crate throws the water of the gap
    out at 30-39 m/s, against 26.6 for the first term and 50 for the second.)"""
    if not scene.bounded:
        return None
    bound = 3.0 * (scene.speed + math.sqrt(2.0 * G * height))
    if scene.squeeze_face > 0.0 and spacing:
        bound = max(bound, scene.speed * scene.squeeze_face / (2.0 * spacing))
    return bound


# J/kg: a still tank whose water moves slower than 0.1 mm/s on average is at rest, whatever its
# energy's round-off does (a tank that never leaves its lattice measured 3e-7 m/s at most, and its
# energy "grew" by 3 % of 1e-14)
AT_REST = 0.5 * 1e-4**2


def run_scene(scene: Scene) -> dict:
    """Run one scene; returns its measurements and whether it passed (``ok``, ``failures``)."""
    from game.sim import fastest

    sim = build(scene)
    driver = Soak(scene, sim) if scene.inputs and scene.inputs[0][0] == "soak" else Script(scene, sim)
    steps = int(round(scene.seconds / sim.dt))
    width, height = sim.level.world.size
    closed = sim.level.world.bounds == "closed"
    bound = speed_bound(scene, height, sim.spacing)
    worst_escaped = 0
    worst_leaked = 0
    bodies_out = 0
    max_speed = 0.0
    first_failure = None  # simulated time of the first step that broke a rule
    energy_times, energies = [], []
    sim.escaped()  # the escape count's kernel (no frame needs it, the warm-up leaves it) loads before the clock
    start = time.perf_counter()
    for _ in range(steps):
        driver.before_step(sim)
        sim.step()
        p = sim.particles
        n = p.count
        speed = float(fastest(p.velocity, n)) if n else 0.0
        max_speed = max(max_speed, speed)
        # counted after every step: a particle may pass a wall, or sit inside a solid, for one step
        escaped = sim.escaped()
        worst_escaped = max(worst_escaped, escaped)
        leaked = scene.forbidden.count(p.position[:n]) if scene.forbidden is not None and n else 0
        worst_leaked = max(worst_leaked, leaked)
        out = sum(not (0.0 <= b.body.position.x <= width and 0.0 <= b.body.position.y <= height)
                  for b in sim.world.bodies) if closed else 0
        bodies_out = max(bodies_out, out)
        if first_failure is None and (escaped or leaked or out or sim.nonfinite or sim.lost_bodies
                                      or (bound is not None and speed > bound)):
            first_failure = sim.time
        if scene.settle and sim.time > scene.settle + 1e-9:
            energy_times.append(sim.time)
            energies.append(sim.kinetic_energy())
    wall = time.perf_counter() - start
    summary = sim.summary()
    result = {
        "scene": scene.name, "group": scene.group, "what": scene.what, "dt": sim.dt, "spacing": sim.spacing,
        "seconds": scene.seconds, "steps": sim.step_count, "particles": summary["particles"],
        "emitted": summary["emitted"], "wall_seconds": wall, "nan": summary["nan"],
        "escaped": worst_escaped + worst_leaked, "leaked": worst_leaked, "escaped_at_end": summary["escaped"],
        "peak_density_error": float(summary["peak_density_error"]), "max_speed": max_speed, "speed_bound": bound,
        "max_substeps": summary["max_substeps"], "cfl_limited_steps": summary["cfl_limited_steps"],
        "cfl_capped_steps": summary["cfl_capped_steps"], "bodies_lost": len(summary["bodies_lost"]),
        "bodies_out": bodies_out, "runaway": summary["runaway"], "energy_drift": None,
        "first_failure_time": first_failure, **scene.params,
    }
    if isinstance(driver, Soak):
        result["grabs"] = driver.grabs
        result["missed_grabs"] = len(sim.missed_grabs)
    if energies:
        quarter = max(len(energies) // 4, 1)
        first = float(np.mean(energies[:quarter]))
        last = float(np.mean(energies[-quarter:]))
        result["energy_first"] = first
        result["energy_last"] = last
        result["energy_drift"] = last / first - 1.0 if first > 0 else (0.0 if last == 0 else math.inf)
        result["energy_curve"] = [energy_times[::max(len(energies) // 200, 1)],
                                  energies[::max(len(energies) // 200, 1)]]
    failures = []
    if result["nan"]:
        failures.append(f"{result['nan']} NaN")
    if result["escaped"]:
        through = f" ({worst_leaked} through the wall)" if worst_leaked else ""
        failures.append(f"{result['escaped']} escaped{through}")
    if result["bodies_lost"]:
        failures.append(f"{result['bodies_lost']} bodies lost")
    if bodies_out:
        failures.append(f"{bodies_out} bodies out of the world")
    if bound is not None and not max_speed <= bound:
        failures.append(f"speed {max_speed:.3g} m/s above {bound:.3g}")
    at_rest = result.get("energy_last", math.inf) <= AT_REST  # round-off grows as it likes
    if result["energy_drift"] is not None and not result["energy_drift"] <= 0.0 and not at_rest:
        failures.append(f"still-tank energy grew by {100 * result['energy_drift']:.1f} %")
    if failures and first_failure is not None:
        failures.append(f"first at t = {first_failure:.3f} s")
    result["ok"] = not failures
    result["failures"] = "; ".join(failures)
    return result


# -- the suite -------------------------------------------------------------------------------


def limits(runs: list[dict]) -> dict:
    """The largest step at which the dam break and the still tank pass (and every smaller one
    tested), and the fastest jet that every thin wall (every angle) and the corner hold."""
    out = {}
    dts = sorted({r["dt"] for r in runs if r["group"] in ("dt", "tank")})
    safe = [dt for dt in dts if all(r["ok"] for r in runs if r["group"] in ("dt", "tank") and r["dt"] == dt)]
    # the largest dt below which every tested dt passed
    largest = None
    for dt in dts:
        if dt not in safe:
            break
        largest = dt
    out["largest_safe_dt"] = largest
    for group, key in (("jet", "fastest_safe_jet"), ("corner", "fastest_safe_corner_jet")):
        speeds = sorted({r["jet_speed"] for r in runs if r["group"] == group})
        fastest = None
        for speed in speeds:
            if not all(r["ok"] for r in runs if r["group"] == group and r["jet_speed"] == speed):
                break
            fastest = speed
        out[key] = fastest
    return out


def run(quick: bool = False, out: str = "bench-results", only=None) -> dict:
    """Run the suite (``only``: scene names or groups to keep); writes DIR/stress/results.*"""
    from game.sim import warm_up

    folder = suite_folder(out, "stress")
    plan = [s for s in scenes(quick) if only is None or s.name in only or s.group in only]
    warm_up()
    progress = Progress(len(plan), "stress")
    runs = []
    for scene in plan:
        result = run_scene(scene)
        runs.append(result)
        progress.step(f"{scene.name}: {'ok' if result['ok'] else 'FAIL ' + result['failures']}")
    found = limits(runs)
    failed = [r["scene"] for r in runs if not r["ok"]]
    summary = finite_or_none({
        "quick": quick, "scenes": len(runs), "passed": len(runs) - len(failed), "failed": failed,
        "nan": sum(r["nan"] for r in runs), "escaped": sum(r["escaped"] for r in runs),
        "max_substeps": max((r["max_substeps"] for r in runs), default=0),
        "cfl_limited_steps": sum(r["cfl_limited_steps"] for r in runs),
        "cfl_capped_steps": sum(r["cfl_capped_steps"] for r in runs), **found,
    })
    write_report(folder, runs, summary, quick)
    return {"summary": summary, "runs": finite_or_none(runs), "exit": 1 if failed else 0}


COLUMNS = [
    ("scene", "scene", ""), ("dt", "dt", ""), ("spacing", "dx (m)", "g"), ("particles", "particles", "d"),
    ("nan", "NaN", "d"), ("escaped", "escaped", "d"), ("peak_density_error", "peak ρ/ρ0-1", ".2f"),
    ("max_speed", "max speed (m/s)", ".2f"), ("speed_bound", "bound", ".0f"), ("energy_drift", "KE drift", "+.3f"),
    ("max_substeps", "max sub", "d"),
    ("cfl_limited_steps", "CFL steps", "d"), ("cfl_capped_steps", "capped", "d"), ("wall_seconds", "wall s", ".1f"),
    ("result", "result", ""),
]


def table(runs: list[dict]) -> str:
    rows = [{**r, "dt": _fmt_dt(r["dt"]), "result": "ok" if r["ok"] else f"FAIL: {r['failures']}"} for r in runs]
    return markdown_table(rows, COLUMNS)


def write_report(folder: str, runs: list[dict], summary: dict, quick: bool) -> None:
    plain = [{k: v for k, v in r.items() if k != "energy_curve"} for r in runs]
    write_json(os.path.join(folder, "results.json"),
               finite_or_none({"machine": machine(), "quick": quick, "summary": summary, "runs": plain,
                        "energy": {r["scene"]: r["energy_curve"] for r in runs if "energy_curve" in r}}))
    safe_dt = summary.get("largest_safe_dt")
    safe_jet = summary.get("fastest_safe_jet")
    safe_corner = summary.get("fastest_safe_corner_jet")
    lines = [
        "# Stress: hostile scenes", "",
        f"{'Quick' if quick else 'Full'} suite: {summary['passed']} of {summary['scenes']} scenes pass. "
        "escaped = outside the closed world, inside a solid, or past a wall (the most after any one "
        "step); KE drift = the still tank's kinetic energy, last quarter of the window against the first; "
        "CFL steps = steps the CFL limit substepped beyond the preset's count; capped = steps where "
        "even the most substeps did not meet it.", "",
        f"Largest step at which the dam break and the still tank pass: "
        f"{_fmt_dt(safe_dt) + ' s' if safe_dt else 'none'}; fastest jet a 2 mm wall holds at every angle: "
        f"{f'{safe_jet:g} m/s' if safe_jet else 'none'}; fastest jet the concave corner holds: "
        f"{f'{safe_corner:g} m/s' if safe_corner else 'none (it leaks at the slowest tested)'}.", "",
        table(runs),
    ]
    charts = []
    sweep = [r for r in runs if r["group"] == "dt"]
    if sweep:
        chart = Chart("dam break: largest speed and peak compression against dt", "dt (s)", "value", logx=True,
                      logy=True)
        chart.line("max speed (m/s)", [r["dt"] for r in sweep], [r["max_speed"] for r in sweep])
        chart.line("peak density error", [r["dt"] for r in sweep], [max(r["peak_density_error"], 1e-6) for r in sweep])
        chart.line("max substeps", [r["dt"] for r in sweep], [r["max_substeps"] for r in sweep])
        chart.save(os.path.join(folder, "dt-sweep.png"))
        charts.append("dt-sweep.png")
    tanks = [r for r in runs if "energy_curve" in r]
    if tanks:
        chart = Chart("still tank: kinetic energy after settling", "t (s)", "KE (J/kg)", logy=True)
        for r in tanks:
            ts, es = r["energy_curve"]
            chart.line(f"dt={_fmt_dt(r['dt'])}", ts, [max(e, 1e-12) for e in es])
        chart.save(os.path.join(folder, "still-tank-energy.png"))
        charts.append("still-tank-energy.png")
    jets = [r for r in runs if r["group"] == "jet"]
    if jets:
        chart = Chart("jets into a 2 mm wall: particles past the wall", "angle from the normal (deg)", "leaked")
        for speed in JET_SPEEDS:
            mine = [r for r in jets if r["jet_speed"] == speed]
            chart.points(f"{speed:g} m/s", [r["angle"] for r in mine], [r["leaked"] for r in mine])
        chart.save(os.path.join(folder, "jets.png"))
        charts.append("jets.png")
    for name in charts:
        lines += [f"![{name}]({name})", ""]
    write_text(os.path.join(folder, "results.md"), "\n".join(lines))
