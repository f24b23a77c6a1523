"""``splashbox bench accuracy``: every solver against experiment and physical law, and run time
against error (REFERENCE_DATA.md).

Each case is a level under levels/bench/ plus a measurement (game.bench.measure) that reduces its
run to one error number. The sweep runs each case over solver x dt x spacing (x iterations for
PBF) and records wall time and error, so that the Pareto front of time against error shows which
settings are worth having.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from game.bench import measure
from game.bench.plot import Chart
from game.bench.report import Progress, machine, markdown_table, pareto, suite_folder, write_json, write_text

LEVELS = Path(__file__).resolve().parent.parent.parent / "levels" / "bench"


@dataclass(frozen=True)
class Case:
    name: str
    level: str
    what: str  # what the error number is
    limit: float  # the goal for it
    seconds: float
    quick_seconds: float


CASES = (
    Case("dambreak", "dambreak.json", "mean relative error of the front Z(T), T <= 3 (Martin & Moyce)", 0.15,
         0.35, 0.35),
    Case("hydrostatic", "hydrostatic.json", "largest relative density deviation after settling", 0.02, 2.0, 1.5),
    Case("vessels", "vessels.json", "surface height difference (spacings)", 2.0, 4.0, 3.0),
    Case("torricelli", "torricelli.json", "relative error of the jet speed against sqrt(2 g h)", 0.10, 0.6, 0.5),
    Case("floating", "floating.json", "largest error of a submerged fraction", 0.05, 4.0, 2.0),
    Case("volume", "volume.json", "relative drift of the settled surface, a third of the run to its end", 0.02, 30.0,
         15.0),
)
# The full sweep's durations are shorter than the levels' for three cases (hydrostatic 4 s, vessels
# 8 s, floating 6 s) so that its 27 settings x 6 cases finish in about an hour on a shared 2-core
# machine; those cases have settled by then (docs/accuracy.md). The volume case runs its 30 s: its
# drift is measured from a third of the run, and after 10 s the pool is still sloshing at 3.3 s.
# The quick sweep runs it for 15 s (its reference then starts at 4 s; at 4 s in all it fell in the collapse).


def _level(case: Case, solver: str, spacing: float, iterations: int | None):
    from game.fluid.presets import parameter_table
    from game.level import load_level

    level = load_level(LEVELS / case.level)
    fluid = replace(level.fluid, solver=solver, spacing=spacing)
    params = dict(fluid.params_dict()) if fluid.solver == level.fluid.solver else {}
    if iterations is not None:
        params["iterations"] = float(iterations)
    # the cases measure the solver: water that has settled must not stop being measured by sleeping
    if "sleep_speed" in parameter_table(solver):
        params["sleep_speed"] = 0.0
    fluid = replace(fluid, params=tuple(sorted(params.items())))
    return replace(level, fluid=fluid)


def run_case(case: Case, solver: str, dt: float, spacing: float, iterations: int | None = None,
             seconds: float | None = None) -> dict:
    """Run one case at one setting; returns its measurements, its error and its wall time."""
    from game.sim import Simulation

    level = _level(case, solver, spacing, iterations)
    sim = Simulation(level, solver=solver, dt=dt, spacing=spacing)
    seconds = seconds or case.seconds
    steps = int(round(seconds / sim.dt))
    probe = PROBES[case.name](sim)
    start = time.perf_counter()
    for _ in range(steps):
        sim.step()
        probe.after_step(sim)
    wall = time.perf_counter() - start
    result = probe.finish(sim)
    summary = sim.summary()
    error = result.pop("error")
    if summary["nan"] or summary["escaped"]:
        error = math.inf  # a run that loses water has no accuracy to speak of
    return {
        "case": case.name, "solver": solver, "dt": dt, "spacing": spacing,
        "iterations": int(sim.params.get("iterations", 0)), "substeps": int(sim.params.get("substeps", 1)),
        "seconds": seconds, "particles": summary["particles"], "steps": steps, "wall_seconds": wall,
        "us_per_particle_step": wall * 1e6 / max(steps * summary["particles"], 1),
        "error": error, "nan": summary["nan"], "escaped": summary["escaped"],
        "peak_density_error": summary["peak_density_error"], **result,
    }


# -- probes: what each case watches while it runs ------------------------------------------------


class DamBreak:
    def __init__(self, sim):
        self.a = 0.25
        self.times = [0.0]
        self.fronts = [self.a]

    def after_step(self, sim):
        p = sim.particles
        self.times.append(sim.time)
        self.fronts.append(measure.surge_front(p.position[: p.count], sim.spacing))

    def finish(self, sim):
        error, T, Z = measure.front_error(self.times, self.fronts, self.a)
        return {"error": error, "T": T.tolist(), "Z": Z.tolist()}


class Hydrostatic:
    def __init__(self, sim):
        self.width = sim.level.world.size[0]
        self.errors = []

    def after_step(self, sim):
        self.errors.append(sim.fluid.max_density_error)

    def finish(self, sim):
        p = sim.particles
        pos = p.position[: p.count]
        h0 = measure.uncompressed_height(p.count, sim.spacing, self.width)
        surface = measure.surface_height(pos, sim.spacing)
        tail = self.errors[-max(len(self.errors) // 4, 1):]
        return {"error": float(np.max(tail)), "mean_density_error": float(sim.fluid.mean_density_error),
                "surface_error": surface / h0 - 1.0}


class Vessels:
    def __init__(self, sim):
        pass

    def after_step(self, sim):
        pass

    def finish(self, sim):
        p = sim.particles
        pos = p.position[: p.count]
        left = measure.surface_height(pos, sim.spacing, 0.0, 0.57)
        right = measure.surface_height(pos, sim.spacing, 0.63, 1.2)
        return {"error": abs(left - right) / sim.spacing, "left": left, "right": right}


class Torricelli:
    """Horizontal jet speed in the contracted jet just outside the opening against sqrt(2 g h), h
    from the surface now (REFERENCE_DATA.md, case 4).

    The opening (``HEIGHT`` 0.16 m, 8 spacings at 0.02 m) is cut in a plate ``WALL - TANK`` =
    0.02 m thin, so it is sharp-edged: the jet contracts outside it (to about 0.6 of the opening
    for a 2-D slot, within about one opening height) and only there does its pressure fall to the
    air's, so that Bernoulli gives v = sqrt(2 g h). The window spans a quarter to one opening
    height downstream of the plate, and the full height of the opening (the jet falls less than a
    centimetre in it). The horizontal component is the efflux speed; gravity adds vertical speed
    outside, which is not efflux.
    """

    OPENING = 0.24  # centre of the opening (m)
    HEIGHT = 0.16  # height of the opening (m)
    TANK = 1.0  # the tank's inner width: the plate starts here
    WALL = 1.02  # the plate's outer face
    START = 0.25  # s: the jet needs a moment to form

    def __init__(self, sim):
        self.ratios = []

    def after_step(self, sim):
        if sim.time < self.START:
            return
        p = sim.particles
        pos = p.position[: p.count]
        a = self.HEIGHT
        speed = measure.jet_speed(pos, p.velocity[: p.count], self.WALL + 0.25 * a, self.WALL + a,
                                  self.OPENING - 0.5 * a - 0.02, self.OPENING + 0.5 * a, horizontal=True)
        head = measure.surface_height(pos, sim.spacing, 0.0, self.TANK) - self.OPENING
        if math.isfinite(speed) and head > 0:
            self.ratios.append(speed / measure.torricelli_speed(head))

    def finish(self, sim):
        if not self.ratios:
            return {"error": math.inf, "speed_ratio": math.nan}
        ratio = float(np.mean(self.ratios))
        return {"error": abs(ratio - 1.0), "speed_ratio": ratio}


SAMPLE_EVERY = 0.1  # s: how often the floating and volume probes read their state


def sample_due(times: list[float], now: float) -> bool:
    """Whether a probe that sampled at ``times`` samples again at ``now`` (every SAMPLE_EVERY)."""
    return not times or now >= times[-1] + SAMPLE_EVERY - 1e-9


class Floating:
    """Each box's submerged fraction, sampled every 0.1 s and averaged over the last third of the
    run (at most its last 2 s): where a box floats, not the phase of its bob (a 500 box's share
    wanders by about 0.03 over a bob)."""

    WINDOW = 2.0

    def __init__(self, sim):
        self.times: list[float] = []
        self.samples: list[list[float]] = []

    def _fractions(self, sim) -> list[float]:
        p = sim.particles
        pos = p.position[: p.count]
        bodies = sim.world.bodies
        line = measure.water_line_away_from(pos, sim.spacing, [b.body.position.x for b in bodies], 0.25)
        return [measure.submerged_fraction((e.body.position.x, e.body.position.y), e.body.angle, 0.1, line)
                for e in bodies]

    def after_step(self, sim):
        if sample_due(self.times, sim.time):
            self.times.append(sim.time)
            self.samples.append(self._fractions(sim))

    def finish(self, sim):
        t = np.asarray(self.times)
        window = min(self.WINDOW, t[-1] / 3.0) if len(t) else 0.0
        tail = np.asarray(self.samples)[t >= t[-1] - window] if len(t) else np.zeros((0, 0))
        out = {}
        worst = 0.0
        for q, entry in enumerate(sim.world.bodies):
            fraction = float(np.mean(tail[:, q])) if len(tail) else math.nan
            expected = entry.collider.density / 1000.0
            out[f"fraction_{entry.id}"] = fraction
            worst = max(worst, abs(fraction - expected)) if math.isfinite(fraction) else math.inf
        return {"error": worst, **out}


class Volume:
    """The settled surface, sampled every 0.1 s: its drift from a third of the run to the end is
    the error (the goal: volume drift over 30 s); how far it stands below the height the particles
    fill at rest density is reported beside it (``compression``, the free surface's rows packing
    closer than a spacing: a property of the settled state, see docs/accuracy.md)."""

    def __init__(self, sim):
        self.width = sim.level.world.size[0]
        self.times: list[float] = []
        self.surfaces: list[float] = []

    def _surface(self, sim) -> float:
        p = sim.particles
        top = max(int(self.width / sim.spacing) // 2, 1)
        return measure.surface_height(p.position[: p.count], sim.spacing, top=top)

    def after_step(self, sim):
        if sample_due(self.times, sim.time):
            self.times.append(sim.time)
            self.surfaces.append(self._surface(sim))

    def finish(self, sim):
        h0 = measure.uncompressed_height(sim.particles.count, sim.spacing, self.width)
        surface = self._surface(sim)
        return {"error": measure.volume_drift(self.times, self.surfaces), "surface": surface, "uncompressed": h0,
                "compression": 1.0 - surface / h0}


PROBES = {"dambreak": DamBreak, "hydrostatic": Hydrostatic, "vessels": Vessels, "torricelli": Torricelli,
          "floating": Floating, "volume": Volume}


# -- the sweep ---------------------------------------------------------------------------------------


def settings(quick: bool) -> list[tuple[str, float, float, int | None]]:
    """(solver, dt, spacing, iterations) of the sweep. The quick sweep varies dt at the level's
    spacing and spacing at the default dt, on the coarse side."""
    from game.sim import SOLVERS

    dts = (1 / 60, 1 / 120, 1 / 240)
    # the full sweep's finest spacing is the levels' own (0.02 m): 0.014 m would double its run time
    spacings = (0.04, 0.03) if quick else (0.04, 0.03, 0.02)
    out = []
    for solver in SOLVERS:
        # the full sweep: PBF at its preset's 2 iterations and at 8
        iteration_counts = (None,) if solver != "pbf" else ((None,) if quick else (2, 8))
        for iterations in iteration_counts:
            for dt in dts:
                for spacing in spacings:
                    if quick and not (spacing == spacings[-1] or dt == 1 / 120):
                        continue
                    out.append((solver, dt, spacing, iterations))
    return out


def run(quick: bool = False, out: str = "bench-results", cases=CASES) -> dict:
    from game.sim import warm_up

    folder = suite_folder(out, "accuracy")
    plan = [(case, s) for case in cases for s in settings(quick)]
    warm_up()  # compile before the clock runs: the first runs' wall times would otherwise be numba's
    progress = Progress(len(plan), "accuracy")
    runs = []
    for case, (solver, dt, spacing, iterations) in plan:
        seconds = case.quick_seconds if quick else case.seconds
        result = run_case(case, solver, dt, spacing, iterations, seconds)
        runs.append(result)
        progress.step(f"{case.name} {solver} dt=1/{round(1 / dt)} dx={spacing} err={result['error']:.3g}")
    write_report(folder, runs, quick)
    best = best_by_case(runs)
    return {"summary": {name: {"error": r["error"], "solver": r["solver"], "dt": r["dt"], "spacing": r["spacing"]}
                        for name, r in best.items()}, "runs": runs, "exit": 0}


def best_by_case(runs: list[dict]) -> dict[str, dict]:
    best = {}
    for r in runs:
        if r["case"] not in best or r["error"] < best[r["case"]]["error"]:
            best[r["case"]] = r
    return best


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def write_report(folder: str, runs: list[dict], quick: bool) -> None:
    plain = [{k: v for k, v in r.items() if k not in ("T", "Z")} for r in runs]
    for r in plain:
        r["error"] = _finite(r["error"])
    write_json(os.path.join(folder, "results.json"), {"machine": machine(), "quick": quick, "runs": plain,
                                                     "fronts": [{k: r[k] for k in ("solver", "dt", "spacing",
                                                                                      "iterations", "T", "Z")}
                                                                for r in runs if r["case"] == "dambreak"]})
    by_case: dict[str, list[dict]] = {}
    for r in runs:
        by_case.setdefault(r["case"], []).append(r)
    lines = ["# Accuracy: run time against error", "",
             f"{'Quick' if quick else 'Full'} sweep; error = the case's number (see docs/accuracy.md); "
             "`front` marks settings on the Pareto front of wall time against error; inf = the run lost water.", ""]
    limits = {c.name: c for c in CASES}
    for name, rows in by_case.items():
        front = pareto([(r["wall_seconds"], r["error"]) for r in rows])
        table = []
        for r, on in zip(rows, front):
            table.append({**r, "dt": f"1/{round(1 / r['dt'])}", "front": "front" if on else "",
                          "ok": "yes" if r["error"] <= limits[name].limit else "no"})
        lines += [f"## {name}: {limits[name].what} (goal <= {limits[name].limit})", ""]
        lines.append(markdown_table(table, [("solver", "solver", ""), ("dt", "dt", ""), ("spacing", "spacing", "g"),
                                            ("iterations", "iter", "d"), ("particles", "particles", "d"),
                                            ("wall_seconds", "wall s", ".2f"), ("error", "error", ".4f"),
                                            ("ok", "meets goal", ""), ("front", "Pareto", "")]))
        chart = Chart(f"{name}: wall time against error", "wall time (s)", "error", logx=True, logy=True)
        for solver in sorted({r["solver"] for r in rows}):
            mine = [(r, on) for r, on in zip(rows, front) if r["solver"] == solver]
            chart.points(solver, [r["wall_seconds"] for r, _ in mine], [max(r["error"], 1e-6) for r, _ in mine])
        on_front = [r for r, on in zip(rows, front) if on]
        chart.points("Pareto front", [r["wall_seconds"] for r in on_front], [max(r["error"], 1e-6) for r in on_front],
                     ring=True)
        chart.save(os.path.join(folder, f"pareto-{name}.png"))
        lines += [f"![{name}](pareto-{name}.png)", ""]
    fronts = [r for r in runs if r["case"] == "dambreak"]
    if fronts:
        chart = Chart("dam break: front Z = z/a against T = t sqrt(2g/a)", "T", "Z")
        for r in fronts:
            if r["dt"] == 1 / 120:
                chart.line(f"{r['solver']} dx={r['spacing']}", r["T"], r["Z"])
        chart.points("Martin & Moyce a=1.125in", *measure.MARTIN_MOYCE_SMALL.T)
        chart.points("Martin & Moyce a=2.25in", *measure.MARTIN_MOYCE_LARGE[:6].T, ring=True)
        chart.points("Koshizuka & Oka", *measure.KOSHIZUKA_OKA.T, ring=True)
        chart.save(os.path.join(folder, "dambreak-front.png"))
        lines += ["## Dam-break front", "", "![front](dambreak-front.png)", ""]
    write_text(os.path.join(folder, "results.md"), "\n".join(lines))
