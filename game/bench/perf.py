"""``splashbox bench perf``: what a frame of 1/60 s simulated costs, by phase, against particle
count; what each skip saves; memory per particle; start-up on a cold and a warm cache.

Every timing comes with the density error of the same run, since speed bought by letting the
water compress does not count. Phases are timed by wrapping the Simulation's parts from outside
(the step itself carries no timers):

- grid: the neighbour grid's counting sort;
- contacts: the wall and body contacts of every particle;
- solver: the density relaxation and the viscosity;
- sweep: the swept clamp against every collider;
- coupling: the fluid's impulses summed for each body;
- bodies: pymunk's step, kinematic motion and the bodies' transforms;
- zones: drains, goals;
- other: prediction, velocities, emitters, the NaN guard, Python overhead (total minus the rest).
"""

from __future__ import annotations

import ctypes
import gc
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager

import numba as nb
import numpy as np

from game.bench.plot import Chart, stacked_bars
from game.bench.report import Progress, machine, markdown_table, suite_folder, write_json, write_text
from game.fluid.kernels import FAST

FRAME = 1.0 / 60.0
PHASES = ("grid", "contacts", "solver", "sweep", "coupling", "bodies", "zones", "other")
SPACING = 0.02


# the dam break's scaling is timed with every solver: clavet (the format's default and the honey
# level's), pbf (the water levels') and flip (the grid projection, docs/solvers.md)
TIMED_SOLVERS = ("clavet", "pbf", "flip")
# how long the dam break is timed and the memory probe runs it, in collapse times sqrt(a / g) of its
# column (a its width): by then the front has run the tank's length, thrown the boxes about and
# splashed up the far wall (0.95 s at 10k). Its first frames alone (the column starting to fall,
# the boxes still dry, one substep a step for flip) read flip at 10k 6.5 ms a frame
FLOW_TIMES = 2.5
STARTUP_LEVEL = "01-vessels.json"  # the first level of the campaign (pbf)
GRID_STARTUP_LEVEL = "09-flood.json"  # the level on the grid solver (flip), in the full run


def dam_break(count: int, bodies: int = 3, obstacles: int = 0, spacing: float = SPACING,
              solver: str | None = None) -> dict:
    """A column a x 2a of about ``count`` particles at the left of a tank 4a x 2.5a, with
    ``bodies`` floating boxes (density 500) and ``obstacles`` small static circles on the floor;
    ``solver`` as a level names it (None: the level format's default, clavet)."""
    a = spacing * math.sqrt(count / 2.0)
    cols = max(int(round(a / spacing)), 1)
    a = cols * spacing
    width, height = 4.0 * a, 2.5 * a
    colliders = []
    for k in range(bodies):
        size = 0.12 * a
        colliders.append({"kind": "box", "center": [a * (1.6 + 0.8 * k), 0.3 * a], "size": [size, size],
                          "body": "dynamic", "density": 500.0, "id": f"box{k}"})
    for k in range(obstacles):
        x = a * 1.2 + (width - a * 1.3) * (k + 0.5) / max(obstacles, 1)
        colliders.append({"kind": "circle", "center": [x, 0.03 * a + 0.02], "radius": 0.012})
    fluid = {"preset": "water", "spacing": spacing}
    if solver is not None:
        fluid["solver"] = solver
    return {
        "format": "splashbox.level/1",
        "world": {"size": [width, height], "bounds": "closed"},
        "fluid": fluid,
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [a, 2.0 * a]}],
        "colliders": colliders,
    }


def still_pool(count: int, spacing: float = SPACING, solver: str | None = None) -> dict:
    """A pool about ``count`` particles big, 4 times as wide as deep (with the level format's
    default solver, or ``solver``)."""
    depth_rows = max(int(round(math.sqrt(count / 4.0))), 1)
    depth = depth_rows * spacing
    width = 4.0 * depth
    return {
        "format": "splashbox.level/1",
        "world": {"size": [width, 1.5 * depth], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": spacing, **({"solver": solver} if solver else {})},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [width, depth]}],
    }


class PhaseTimer:
    """Wall time of each phase of a Simulation's steps, measured by wrapping its parts."""

    def __init__(self, sim):
        import game.sim as simmod

        self.sim = sim
        self.totals = dict.fromkeys(PHASES, 0.0)
        self.calls = dict.fromkeys(PHASES, 0)
        self._module = simmod
        self._saved = {}

    def _wrap(self, phase, fn):
        totals = self.totals
        calls = self.calls

        def timed(*args, **kwargs):
            calls[phase] += 1
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                totals[phase] += time.perf_counter() - start

        return timed

    @contextmanager
    def active(self):
        sim, mod = self.sim, self._module
        patches = [(mod, "body_impulses", "coupling")]
        for owner, name, phase in patches:
            self._saved[(id(owner), name)] = (owner, name, getattr(owner, name))
            setattr(owner, name, self._wrap(phase, getattr(owner, name)))
        # the contact search and the sweep run through the thread split: time the whole split
        split = mod.split
        kernels = {mod.find_contacts: self._wrap("contacts", split), mod.sweep_particles: self._wrap("sweep", split)}

        def timed_split(kernel, *args):
            return kernels.get(kernel, split)(kernel, *args)

        self._saved[(id(mod), "split")] = (mod, "split", split)
        mod.split = timed_split
        instance = [(sim.fluid, "relax", "solver"), (sim.fluid, "viscosity", "solver"),
                    (sim, "_step_bodies", "bodies"), (sim, "_zones", "zones")]
        if sim.grid is not None:  # a grid solver sorts no neighbours
            instance.append((sim.grid, "sort", "grid"))
        if sim.spreads:  # flip's push apart (its clamp is the sweep's)
            instance.append((sim.fluid, "spread", "solver"))
        for owner, name, phase in instance:
            setattr(owner, name, self._wrap(phase, getattr(owner, name)))
        try:
            yield self
        finally:
            for owner, name, original in self._saved.values():
                setattr(owner, name, original)
            for owner, name, _ in instance:
                delattr(owner, name)  # back to the class's method

    def split(self, total: float) -> dict[str, float]:
        out = dict(self.totals)
        out["other"] = max(total - sum(v for k, v in self.totals.items() if k != "other"), 0.0)
        return out


def collapse_time(level) -> float:
    """sqrt(a / g) of a dam break's column (a parsed level of :func:`dam_break`; a its width)."""
    return math.sqrt(level.world.size[0] / 4.0 / math.hypot(*level.world.gravity))


def time_frames(level_dict: dict, frames: int | None = None, warm_frames: int = 1, name: str = "scene",
                flow: float | None = None) -> dict:
    """Run ``warm_frames`` untimed, then ``frames`` frames of 1/60 s with the phases timed; with
    ``flow`` instead, as many frames as ``flow`` collapse times of a dam break take."""
    from game.level import parse_level
    from game.sim import Simulation

    level = parse_level(level_dict, name)
    sim = Simulation(level)
    if flow is not None:
        frames = max(int(math.ceil(flow * collapse_time(level) / FRAME)), 1)
    steps_per_frame = max(int(round(FRAME / sim.dt)), 1)
    for _ in range(warm_frames * steps_per_frame):
        sim.step()
    return time_sim(sim, frames)


def time_sim(sim, frames: int) -> dict:
    """Time ``frames`` frames of 1/60 s of ``sim`` from where it is, phase by phase."""
    steps_per_frame = max(int(round(FRAME / sim.dt)), 1)
    asleep = 0
    timer = PhaseTimer(sim)
    peak = 0.0
    substeps_before = sim.substeps_run
    with timer.active():
        start = time.perf_counter()
        for _ in range(frames * steps_per_frame):
            sim.step()
            peak = max(peak, sim.fluid.max_density_error)
            asleep += sim.asleep_count()
        total = time.perf_counter() - start
    phases = timer.split(total)
    n = sim.particles.count
    steps = frames * steps_per_frame
    substeps = sim.substeps_run - substeps_before
    return {
        "particles": n, "frames": frames, "bodies": len(sim.world.bodies),
        "ms_per_frame": total * 1000.0 / frames,
        "us_per_particle_step": total * 1e6 / max(steps * n, 1),
        "us_per_particle_substep": total * 1e6 / max(substeps * n, 1),
        "phases_ms_per_frame": {k: v * 1000.0 / frames for k, v in phases.items()},
        "density_error": peak, "mean_density_error": float(sim.fluid.mean_density_error),
        "substeps": sim.substeps_used, "substeps_run": substeps, "substeps_per_step": substeps / max(steps, 1),
        "nan": sim.summary()["nan"],
        "calls": dict(timer.calls),
        "asleep_share": asleep / max(steps * n, 1),
    }


def sleeping_pool(count: int, frames: int, settle_limit: float = 30.0, solver: str | None = None) -> dict:
    """The same pool timed twice: settled until all of it sleeps, then stirred into a slosh (every
    particle given a velocity of the pool's first sloshing mode, 0.3 m/s at the walls). With the
    level format's default solver, or ``solver``."""
    from game.level import parse_level
    from game.sim import Simulation

    sim = Simulation(parse_level(still_pool(count, solver=solver), "pool"))
    if sim.sleep is None:
        raise RuntimeError("the water preset does not sleep (sleep_speed = 0)")
    while sim.time < settle_limit and (sim.step_count == 0 or sim.asleep_count() < sim.particles.count):
        sim.run(0.25)
    settled_after = sim.time
    calm = time_sim(sim, frames)
    p = sim.particles
    n = p.count
    width = sim.level.world.size[0]
    p.velocity[:n, 0] = 0.3 * np.cos(np.pi * p.position[:n, 0] / width)
    p.velocity[:n, 1] = 0.0
    sim.wake()
    sloshing = time_sim(sim, frames)
    return {"solver": sim.fluid.name, "calm": calm, "sloshing": sloshing, "settled_after_seconds": settled_after,
            "ratio": calm["ms_per_frame"] / sloshing["ms_per_frame"]}


def _rss_bytes() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def _release_free_memory() -> None:
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to hand back this way
        pass


def memory_probe(count: int, solver: str | None = None, flow_times: float = FLOW_TIMES) -> dict:
    """Resident memory a scene of ``count`` particles adds (run in a fresh process by the suite):
    after its first 4 steps and after ``flow_times`` of the column's collapse time sqrt(a / g)
    (a its width), by when the front has run the tank's length and the boxes have been thrown
    about (at 10k, 2.5 of them are 0.95 s). Steps the first read does not see take memory too (a
    film under a box lying on the floor held 110 bytes a particle more until it was fixed), so the
    second read is the number that counts."""
    from game.level import parse_level
    from game.sim import Simulation, warm_up

    level = parse_level(dam_break(count, bodies=3, solver=solver), "memory")
    # its own solver's kernels, as a process that plays the scene loads them (one that compiles
    # them instead keeps what the compile left: Clavet read 350 bytes a particle at 10k against 281)
    compiled = warm_up([level.fluid.solver])
    # the warm-up's scenes leave freed memory resident; handed back first, every page the scene
    # touches counts (without this, a scene that happened to reuse them read anywhere from 40 to 320)
    _release_free_memory()
    before = _rss_bytes()
    sim = Simulation(level)
    for _ in range(4):
        sim.step()
    first = _rss_bytes() - before
    steps = int(math.ceil(flow_times * collapse_time(level) / sim.dt))
    for _ in range(max(steps - 4, 0)):
        sim.step()
    after = _rss_bytes() - before
    n = sim.particles.count
    return {"particles": n, "rss_growth_bytes": after, "bytes_per_particle": after / max(n, 1),
            "first_steps_bytes_per_particle": first / max(n, 1), "simulated_seconds": sim.time,
            "compiled_kernels": compiled}


def _python(code: str, env: dict | None = None, timeout: float = 900.0) -> dict:
    full = dict(os.environ)
    full.update(env or {})
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    full["PYTHONPATH"] = root + os.pathsep + full.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"bench subprocess failed: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


STARTUP = """
import json, time
start = time.perf_counter()
from game.level import load_level
from game.sim import Simulation, _compiled_count, warm_up
level = load_level({level!r})
compiled = warm_up([level.fluid.solver])
before = _compiled_count()
sim = Simulation(level)
for _ in range(2):
    sim.step()
seconds = time.perf_counter() - start
while sim.time < 1.0:  # the level's first second, untimed: whatever the warm-up left would compile now
    sim.step()
print(json.dumps({{"seconds": seconds, "compiled": compiled, "later": _compiled_count() - before}}))
"""


def _cold_then_warm(code: str, env: dict | None = None, timeout: float = 900.0) -> tuple[dict, dict]:
    """``code`` in a fresh process on an empty numba cache of its own, then again on what it left."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**(env or {}), "NUMBA_CACHE_DIR": cache}
        return _python(code, env, timeout), _python(code, env, timeout)


def startup(level_path: str) -> dict:
    """Seconds from a fresh process to the first frame simulated, with an empty and a filled cache,
    and how many kernels the level's first second compiled after the warm-up on the empty one
    (none should: the warm-up is to leave nothing for the frames)."""
    cold, warm = _cold_then_warm(STARTUP.format(level=level_path))
    return {"cold_seconds": cold["seconds"], "cold_compiled": cold["compiled"], "warm_seconds": warm["seconds"],
            "warm_compiled": warm["compiled"], "cold_compiled_later": cold["later"]}


WINDOW_STARTUP = """
import json, os, sys, threading, time
start = time.perf_counter()
import game.sim
step = game.sim.Simulation.step
def first_step(self, *args, **kwargs):
    out = step(self, *args, **kwargs)
    if threading.current_thread() is threading.main_thread():  # the level's, not the warm-up's
        print(json.dumps({{"seconds": time.perf_counter() - start}}), flush=True)
        os._exit(0)
    return out
game.sim.Simulation.step = first_step
from game.cli import main
sys.exit(main(["play", {level!r}]))
"""
XVFB_SCREEN = "1280x800x24"


@contextmanager
def _display():
    """A display for the game's window: ``DISPLAY`` as it is, else a virtual X server of its own
    (Xvfb, when installed: OpenGL drawn on the CPU, as on a machine without a graphics card);
    yields ``(environment additions, what it is)``, or ``(None, why there is none)``."""
    if os.environ.get("DISPLAY"):
        yield {}, f"the display {os.environ['DISPLAY']}"
        return
    import shutil

    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        yield None, "no display (DISPLAY unset) and no Xvfb to make one"
        return
    number = next(n for n in range(90, 200) if not os.path.exists(f"/tmp/.X11-unix/X{n}")
                  and not os.path.exists(f"/tmp/.X{n}-lock"))
    socket = f"/tmp/.X11-unix/X{number}"
    server = subprocess.Popen([xvfb, f":{number}", "-screen", "0", XVFB_SCREEN, "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10.0
        while not os.path.exists(socket) and server.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        if server.poll() is not None or not os.path.exists(socket):
            yield None, f"Xvfb did not start a display :{number}"
            return
        yield {"DISPLAY": f":{number}"}, f"Xvfb ({XVFB_SCREEN})"
    finally:
        server.terminate()
        try:
            server.wait(5)
        except subprocess.TimeoutExpired:
            server.kill()


def window_startup(level_path: str) -> dict:
    """Seconds from a fresh ``splashbox play LEVEL`` to the level's first step, as a player starts
    it (the compile in the background while the window opens and shows the wait), with an empty and
    a filled cache; ``measured`` False, with the reason, when there is no display to open it on."""
    with _display() as (env, where):
        if env is None:
            return {"measured": False, "reason": where}
        try:
            cold, warm = _cold_then_warm(WINDOW_STARTUP.format(level=level_path), env, timeout=600.0)
        except (RuntimeError, ValueError, IndexError, subprocess.TimeoutExpired) as err:
            return {"measured": False, "reason": f"the window did not start: {err}"}
    return {"measured": True, "display": where, "cold_seconds": cold["seconds"], "warm_seconds": warm["seconds"]}


def scaling_rows(counts, flow: float, rounds: int, progress, solvers=TIMED_SOLVERS, probes=None) -> list[dict]:
    """The dam break at every count with every solver, timed over its first ``flow`` collapse
    times (every frame from the first on) in ``rounds`` rounds over all of
    them (so a change in the machine's load falls on every row alike); each row is its median
    round, with every round's ms per frame beside it. An untimed frame of the smallest scene with
    each solver first loads whatever the warm-up did not (the bodies' kernels, the other solver),
    which would otherwise be charged to the first row. With ``probes`` (a list), the machine's
    speed is probed after each round and appended to it as ``(ns, "after round k")``: a host that
    slowed down between the rounds shows there."""
    for solver in solvers:
        time_frames(dam_break(min(counts), solver=solver), 1, name="load")
    plan = [(solver, n) for solver in solvers for n in counts]
    runs: dict[tuple[str, int], list[dict]] = {key: [] for key in plan}
    for k in range(rounds):
        for solver, n in plan:
            r = time_frames(dam_break(n, solver=solver), name=f"dam-{n}", flow=flow)
            runs[solver, n].append(r)
            progress.step(f"{solver}, {r['particles']} particles: {r['ms_per_frame']:.1f} ms/frame"
                          + (f" (round {k + 1} of {rounds})" if rounds > 1 else ""))
        if probes is not None:
            probes.append((speed_probe(), f"after round {k + 1}"))
    return [{"scene": "dam break, 3 bodies", "solver": solver, **median_round(runs[solver, n])}
            for solver, n in plan]


def median_round(runs: list[dict], key: str = "ms_per_frame") -> dict:
    """The run of median ``key`` (the lower of the middle two for an even count), with every run's
    ``key``, in the order they ran, as ``rounds_<key>``."""
    ordered = sorted(runs, key=lambda r: r[key])
    return {**ordered[(len(ordered) - 1) // 2], f"rounds_{key}": [r[key] for r in runs]}


def startup_round(levels, quick: bool, progress) -> dict:
    """One round of the start-up probes: the first level headless, in a full run the grid solver's
    level headless (its kernels are its own: a level names its solver), the first level in the
    game's window, and in a full run the grid solver's level in the window too."""
    level = str(levels / STARTUP_LEVEL)
    out = {"startup": startup(level)}
    progress.step("start-up")
    if not quick:
        out["grid_level"] = {"level": GRID_STARTUP_LEVEL, **startup(str(levels / GRID_STARTUP_LEVEL))}
        progress.step("start-up of the grid solver's level")
    out["window"] = window_startup(level)
    progress.step("start-up in the game's window")
    if not quick:
        out["grid_window"] = {"level": GRID_STARTUP_LEVEL, **window_startup(str(levels / GRID_STARTUP_LEVEL))}
        progress.step("start-up of the grid solver's level in the game's window")
    return out


def median_startups(rounds: list[dict]) -> tuple[dict, dict]:
    """The start-up rounds' medians by their cold start, each with every round's cold and warm
    seconds (``rounds_cold_seconds``, ``rounds_warm_seconds``): the headless one (the grid solver's
    level in it as ``grid_level``) and the window's (one not measured stands for them all; the grid
    solver's level in it as ``grid_level`` when every round measured it)."""
    def median(runs):
        return {**median_round(runs, "cold_seconds"), "rounds_warm_seconds": [r["warm_seconds"] for r in runs]}

    start = median([r["startup"] for r in rounds])
    if all("grid_level" in r for r in rounds):
        start["grid_level"] = median([r["grid_level"] for r in rounds])
    windows = [r["window"] for r in rounds]
    missed = [w for w in windows if not w.get("measured")]
    if missed:
        return start, missed[0]
    window = median(windows)
    grid_windows = [r.get("grid_window") for r in rounds]
    if all(g is not None and g.get("measured") for g in grid_windows):
        window["grid_level"] = median(grid_windows)
    return start, window


def time_skips(count: int, flow: float, rounds: int, progress) -> dict:
    """The dam break of ``count`` particles with and without bodies, and with 4 walls against 200
    static colliders, each scene's median of ``rounds`` rounds over the four (its every round's ms
    per frame beside it): the ratios compare phases of a few ms, which one disturbed run moves."""
    scenes = {
        "bodies": dam_break(count, bodies=3), "no_bodies": dam_break(count, bodies=0),
        "walls_only": dam_break(count, bodies=0, obstacles=0),
        "obstacles_200": dam_break(count, bodies=0, obstacles=200),
    }
    runs: dict[str, list[dict]] = {key: [] for key in scenes}
    for _ in range(rounds):
        for key, level in scenes.items():
            runs[key].append(time_frames(level, name=key, flow=flow))
    progress.step("bodies and static colliders")
    return {key: median_round(runs[key]) for key in scenes}


@nb.njit(cache=True, no_cfunc_wrapper=True, fastmath=FAST)
def _probe_loop(xs, ys, rows, width, inv_h):
    """The neighbour passes' arithmetic (distance, kernel weight, direction sum) over fixed
    candidate rows: what the machine's speed does to them, whatever the code around them."""
    total = 0.0
    for i in range(xs.shape[0]):
        lo = (i // width) * width
        for row in range(rows):
            base = (lo + row * width) % xs.shape[0]
            for j in range(base, base + width):
                rx = xs[j] - xs[i]
                ry = ys[j] - ys[i]
                r = np.sqrt(rx * rx + ry * ry)
                w = max(1.0 - r * inv_h, 0.0)
                total += w * w + w / max(r, 1e-9) * (rx + ry)
    return total


def speed_probe(repeats: int = 15) -> float:
    """Nanoseconds per candidate of :func:`_probe_loop` on one thread (the fastest of ``repeats``
    runs over 4,096 particles and 3 rows of 19 candidates each). The same code measures more on a
    slower machine or in a slower minute of a shared one: runs are comparable through it."""
    rng = np.random.default_rng(7)
    xs = rng.random(4096) * 0.1
    ys = rng.random(4096) * 0.1
    _probe_loop(xs, ys, 3, 19, 20.0)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        _probe_loop(xs, ys, 3, 19, 20.0)
        best = min(best, time.perf_counter() - start)
    return best * 1e9 / (4096 * 3 * 19)


def run(quick: bool = False, out: str = "bench-results", counts=None, frames=None, memory_counts=None,
        pool=None, rounds=None, solvers=TIMED_SOLVERS, flow=FLOW_TIMES) -> dict:
    folder = suite_folder(out, "perf")
    counts = counts or ((5_000, 10_000, 20_000, 40_000) if quick else (5_000, 10_000, 20_000, 40_000, 100_000))
    frames = frames or (4 if quick else 12)  # the sleeping pools' (the dam break is timed over its flow)
    rounds = rounds or (1 if quick else 3)
    # 100k runs 1.7 s of the dam break a solver (50-80 s each): the full run only
    memory_counts = memory_counts or ((10_000,) if quick else (10_000, 100_000))
    # the start-up probes: a round at the end, and in a full run one before the timings and one
    # between them (each probe a minute of its own: the host's speed moves a start-up by half)
    start_rounds = 1 if quick else 3
    plan = (len(counts) * len(solvers) * rounds + 2 + len(memory_counts) * len(solvers)
            + start_rounds * (2 if quick else 4))
    progress = Progress(plan, "perf")
    from pathlib import Path

    from game.sim import warm_up

    levels = Path(__file__).resolve().parent.parent.parent / "levels"
    starts = [] if quick else [startup_round(levels, quick, progress)]
    warm_up()
    probes = [(speed_probe(), "at the start")]
    scaling = scaling_rows(counts, flow, rounds, progress, solvers, probes)
    n = counts[min(1, len(counts) - 1)]
    skips = time_skips(n, flow, rounds, progress)
    skips["sleeping"] = sleeping_pool(pool or (2_000 if quick else 5_000), frames)
    skips["sleeping_flip"] = sleeping_pool(pool or (2_000 if quick else 5_000), frames, solver="flip")
    progress.step("a settled pool asleep against it sloshing")
    if not quick:
        starts.append(startup_round(levels, quick, progress))
    memory = []
    for solver in solvers:
        for m in memory_counts:
            probe = _python(f"import json; from game.bench.perf import memory_probe; "
                            f"print(json.dumps(memory_probe({m}, {solver!r})))")
            memory.append({"solver": solver, **probe})
            progress.step(f"memory at {m}, {solver}")
    starts.append(startup_round(levels, quick, progress))
    start, window = median_startups(starts)
    probes.append((speed_probe(), "at the end"))
    data = {"machine": {**machine(), "speed_probe_ns": [p for p, _ in probes],
                        "speed_probe_when": [w for _, w in probes]}, "quick": quick, "flow": flow, "scaling": scaling,
            "skips": skips, "memory": memory, "startup": start, "window_startup": window}
    write_json(os.path.join(folder, "results.json"), data)
    write_report(folder, data)
    summary = {"cold_start_seconds": start["cold_seconds"], "warm_start_seconds": start["warm_seconds"],
               "window_cold_start_seconds": window.get("cold_seconds"),
               "grid_window_cold_start_seconds": window.get("grid_level", {}).get("cold_seconds")}
    for solver in solvers:
        rows = [r for r in scaling if r["solver"] == solver]
        summary[solver] = {
            "ms_per_frame_10k": next((r["ms_per_frame"] for r in rows if abs(r["particles"] - 10_000) < 500), None),
            "us_per_particle_step": min(r["us_per_particle_step"] for r in rows),
            "scaling_ratio": rows[-1]["us_per_particle_step"] / rows[0]["us_per_particle_step"],
            # the larger columns flow faster (their speeds grow with the square root of their size)
            # and take more substeps a step: a substep is the code's own unit of work
            "scaling_ratio_per_substep": rows[-1]["us_per_particle_substep"] / rows[0]["us_per_particle_substep"],
        }
    return {"summary": summary, "exit": 0}


def _probe_line(probes, when=None) -> str:
    """The report's line of speed probes, each with when it was taken (``when``; a run written
    before the probes between rounds has only the first and the last)."""
    if not probes:
        return "No speed probe was taken."
    if when is None or len(when) != len(probes):
        when = ["at the start", "at the end"] if len(probes) == 2 else [f"probe {k + 1}" for k in range(len(probes))]
    return ("Speed probe (the neighbour passes' arithmetic on one thread, ns per candidate; the same code "
            "measures more on a slower machine or in a slower minute of a shared one): "
            + ", ".join(f"{p:.2f} {w}" for p, w in zip(probes, when)) + ".")


def startup_lines(st: dict, window: dict | None) -> list[str]:
    """The report's start-up section: headless (the first level, and in a full run the grid
    solver's level) and in the game's window."""
    def rounds(r, key):
        values = r.get(f"rounds_{key}", [])
        return f" (median of {len(values)} rounds: {', '.join(f'{v:.1f}' for v in values)})" if len(values) > 1 else ""

    lines = [f"## Start-up (fresh process to the first frame of {STARTUP_LEVEL.removesuffix('.json')})", "",
             f"- cold numba cache: {st['cold_seconds']:.1f} s{rounds(st, 'cold_seconds')} ({st['cold_compiled']} "
             f"kernels compiled; {st['cold_compiled_later']} more in the level's first second)",
             f"- warm cache: {st['warm_seconds']:.1f} s ({st['warm_compiled']} compiled)"]
    grid = st.get("grid_level")
    if grid:
        lines.append(f"- {grid['level'].removesuffix('.json')} (the grid solver): cold {grid['cold_seconds']:.1f} s"
                     f"{rounds(grid, 'cold_seconds')} ({grid['cold_compiled']} kernels compiled; "
                     f"{grid['cold_compiled_later']} more in its first second), warm {grid['warm_seconds']:.1f} s")
    if window is not None and window.get("measured"):
        lines.append(f"- the game's window (`splashbox play`, to the level's first step, on {window['display']}): "
                     f"cold {window['cold_seconds']:.1f} s{rounds(window, 'cold_seconds')}, warm "
                     f"{window['warm_seconds']:.1f} s")
        grid = window.get("grid_level")
        if grid:
            lines.append(f"- {grid['level'].removesuffix('.json')} (the grid solver) in the game's window: cold "
                         f"{grid['cold_seconds']:.1f} s{rounds(grid, 'cold_seconds')}, "
                         f"warm {grid['warm_seconds']:.1f} s")
    elif window is not None:
        lines.append(f"- the game's window: not measured ({window['reason']})")
    return lines + [""]


def write_report(folder: str, data: dict) -> None:
    scaling = data["scaling"]
    rows = [{**r, **{f"ph_{k}": v for k, v in r["phases_ms_per_frame"].items()}} for r in scaling]
    cols = [("solver", "solver", ""), ("particles", "particles", "d"), ("ms_per_frame", "ms / frame", ".1f"),
            ("us_per_particle_step", "µs / particle-step", ".2f"),
            ("us_per_particle_substep", "µs / particle-substep", ".2f"), ("density_error", "peak density error", ".3f"),
            ("substeps_per_step", "substeps a step", ".2f"), ("substeps", "most", "d")] + [
                (f"ph_{k}", k, ".1f") for k in PHASES]
    lines = ["# Performance", "", f"{'Quick' if data['quick'] else 'Full'} run on {data['machine']['platform']}, "
             f"{data['machine']['cpus']} CPUs, {data['machine']['kernel_threads']} kernel threads. "
             "A frame is 1/60 s simulated (all substeps, coupling included); phases in ms per frame. A "
             "particle-step is one step of 1/120 s with all its substeps (emission, zones and sleep "
             "included), a particle-substep the same time shared by the substeps the step ran.", "",
             _probe_line(data["machine"].get("speed_probe_ns"), data["machine"].get("speed_probe_when")), "",
             "## Dam break with 3 floating bodies", "", markdown_table(rows, cols)]
    if scaling:
        flow = data.get("flow", FLOW_TIMES)
        lines += [f"Each run times every frame of the column's first {flow:g} collapse times sqrt(a / g) (a its "
                  "width): the front runs the tank's length, throws the boxes about and splashes up the far wall. "
                  "Frames timed: " + ", ".join(f"{r['frames']} at {r['particles']:,}" for r in scaling
                                               if r["solver"] == scaling[0]["solver"]) + ".", ""]
    rounds = len(scaling[0].get("rounds_ms_per_frame", [])) if scaling else 0
    if rounds > 1:
        lines += [f"Each row is the median of {rounds} rounds over all the rows; every round's ms per frame: "
                  + "; ".join(f"{r['solver']} {r['particles']}: "
                              + ", ".join(f"{v:.1f}" for v in r["rounds_ms_per_frame"]) for r in scaling) + ".", ""]
    s = data["skips"]
    skip_rows = [
        {"what": "a level without bodies: coupling work", "with": s["bodies"]["phases_ms_per_frame"]["coupling"]
         + s["bodies"]["phases_ms_per_frame"]["bodies"], "without": s["no_bodies"]["phases_ms_per_frame"]["coupling"]
         + s["no_bodies"]["phases_ms_per_frame"]["bodies"]},
        {"what": "sweep with 200 static colliders against 4 walls",
         "with": s["obstacles_200"]["phases_ms_per_frame"]["sweep"],
         "without": s["walls_only"]["phases_ms_per_frame"]["sweep"]},
    ]
    pools = [s[key] for key in ("sleeping", "sleeping_flip") if s.get(key)]
    for pool in pools:
        solver = f", {pool['solver']}" if "solver" in pool else ""
        skip_rows.append({"what": f"a settled pool of {pool['calm']['particles']} particles asleep, against it "
                                  f"sloshing (frame cost{solver})", "with": pool["calm"]["ms_per_frame"],
                          "without": pool["sloshing"]["ms_per_frame"]})
    for r in skip_rows:
        r["ratio"] = r["with"] / r["without"] if r["without"] > 0 else math.inf
    median_note = f" Each scene of the first two rows is its median of {rounds} rounds." if rounds > 1 else ""
    asleep_note = (" The pools fell asleep " + " and ".join(f"{pool['settled_after_seconds']:.1f} s"
                                                           for pool in pools) + " after they were filled."
                   if pools else "")
    lines += ["## Skips", "", markdown_table(skip_rows, [("what", "what", ""), ("with", "ms / frame with", ".2f"),
                                                          ("without", "ms / frame without", ".2f"),
                                                          ("ratio", "ratio", ".2f")]),
              "Each ratio is the first column over the second: coupling and pymunk work with bodies and "
              "without (a level without bodies must do none); the sweep with 200 small static circles over "
              "the sweep with the walls alone; a pool once it has settled and fallen asleep over the same "
              "pool stirred into a slosh." + median_note + asleep_note, ""]
    memory_cols = [("solver", "solver", ""), ("particles", "particles", "d"),
                   ("simulated_seconds", "simulated (s)", ".2f"),
                   ("rss_growth_bytes", "resident growth (bytes)", "d"),
                   ("bytes_per_particle", "bytes / particle", ".0f"),
                   ("first_steps_bytes_per_particle", "after 4 steps", ".0f")]
    lines += ["## Memory", "", markdown_table(data["memory"], memory_cols),
              "Resident memory the dam break adds in a fresh process once its own solver's kernels are loaded "
              f"and freed memory handed back, after {FLOW_TIMES:g} collapse times sqrt(a / g) of the "
              "column (the bytes a particle), and after its first 4 steps.", ""]
    compiling = [r for r in data["memory"] if r.get("compiled_kernels")]
    if compiling:
        lines += ["Not comparable: the warm-up compiled kernels in the probes of "
                  + ", ".join(f"{r['solver']} at {r['particles']:,}" for r in compiling)
                  + " (an empty or stale numba cache), and what a compile leaves is counted with the scene.", ""]
    lines += startup_lines(data["startup"], data.get("window_startup"))
    chart = Chart("ms per frame against particles", "particles", "ms per frame (1/60 s simulated)", logx=True,
                  logy=True)
    by_solver = {}
    for r in scaling:
        by_solver.setdefault(r["solver"], []).append(r)
    for solver, rows_ in by_solver.items():
        chart.line(f"{solver}, dam break, 3 bodies", [r["particles"] for r in rows_],
                   [r["ms_per_frame"] for r in rows_])
    counts = [r["particles"] for r in scaling]
    chart.line("real time (16.7 ms)", [min(counts), max(counts)], [16.7, 16.7])
    chart.save(os.path.join(folder, "ms-per-frame.png"))
    chart = Chart("cost per particle-step", "particles", "microseconds per particle-step", logx=True)
    for solver, rows_ in by_solver.items():
        chart.line(f"{solver}, dam break, 3 bodies", [r["particles"] for r in rows_],
                   [r["us_per_particle_step"] for r in rows_])
    chart.save(os.path.join(folder, "us-per-particle-step.png"))
    stacked_bars(os.path.join(folder, "phases.png"), "phases of a frame", "ms per frame",
                 [f"{r['solver']} {r['particles'] / 1000:.0f}k" for r in scaling],
                 {k: [r["phases_ms_per_frame"][k] for r in scaling] for k in PHASES})
    lines += ["![ms per frame](ms-per-frame.png)", "", "![cost](us-per-particle-step.png)", "",
              "![phases](phases.png)", ""]
    write_text(os.path.join(folder, "results.md"), "\n".join(lines))
