"""Stability: every scene of the quick stress suite (``splashbox bench stress --quick``), and the
simulation's and the command line's own guards against values that would break them.

A quick scene must end with no NaN, nothing escaped (outside the closed world, inside a solid or
past a wall), no body lost or out of the world, its speed within bound, and in the still tank no
energy gained. Scenes that fail today are marked ``xfail(strict=True)`` with the reason: they are
bugs to fix, kept as reproductions (docs/stability.md lists them); a fix makes them pass and the
marker must then go.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from conftest import run_cli  # noqa: E402

from game.bench import stress  # noqa: E402
from game.level import parse_level  # noqa: E402
from game.sim import MAX_CFL_SUBSTEPS, Simulation  # noqa: E402
from game.threads import set_threads  # noqa: E402

QUICK = {scene.name: scene for scene in stress.scenes(quick=True)}

# scenes of the quick suite known to fail, with why (each an xfail that must fail: docs/stability.md);
# none now (the squeeze scene passes since water pressed against a wall slides out of the body)
KNOWN_FAILURES: dict[str, str] = {}


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """The scenes are small: on a busy machine the kernels' threads cost more than they give. The
    results are the same bits whatever the thread count (the kernels only gather)."""
    previous = set_threads(1)
    yield
    set_threads(previous)


def _params(names):
    return [pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[name]))
            if name in KNOWN_FAILURES else name for name in names]


def test_the_known_failures_are_scenes_of_the_quick_suite() -> None:
    assert set(KNOWN_FAILURES) <= set(QUICK)


@pytest.mark.parametrize("name", _params(QUICK))
def test_quick_scene(name: str) -> None:
    scene = QUICK[name]
    r = stress.run_scene(scene)
    assert r["steps"] == round(scene.seconds / scene.dt) and r["emitted"] > 0
    assert r["nan"] == 0, r
    assert r["escaped"] == 0, r
    assert r["bodies_lost"] == 0 and r["bodies_out"] == 0, r
    if r["speed_bound"] is not None:
        assert r["max_speed"] <= r["speed_bound"], r
    if scene.settle:
        assert r["energy_drift"] is not None, r
        assert r["energy_drift"] <= 0.0 or r["energy_last"] <= stress.AT_REST, r
    assert r["ok"], r["failures"]


def test_the_dt_sweep_substeps_large_steps_and_says_so() -> None:
    r = stress.run_scene(QUICK["dambreak dt=1/30"])
    assert r["max_substeps"] > 4 and r["cfl_limited_steps"] > 0, r


def test_water_past_a_wall_fails_a_scene() -> None:
    """The leak check can fail: a half-plane the dam break surely floods counts as past a wall."""
    scene = replace(QUICK["dambreak dt=1/120"], seconds=0.5, forbidden=stress.Forbidden(1.0, 0.0, 0.3))
    r = stress.run_scene(scene)
    assert r["leaked"] > 0 and r["escaped"] >= r["leaked"] and not r["ok"]
    assert "through the wall" in r["failures"]


def test_the_suite_writes_its_report(tmp_path: Path) -> None:
    only = {"still tank dt=1/120 (small)", "spawned inside a static box"}
    outcome = stress.run(quick=True, out=str(tmp_path), only=only)
    folder = tmp_path / "stress"
    data = json.loads((folder / "results.json").read_text())
    assert {r["scene"] for r in data["runs"]} == only and data["quick"] is True
    assert outcome["exit"] == 0 and outcome["summary"]["passed"] == 2 and outcome["summary"]["failed"] == []
    text = (folder / "results.md").read_text()
    assert "| still tank dt=1/120 (small) |" in text and "still-tank-energy.png" in text
    assert (folder / "still-tank-energy.png").stat().st_size > 1000
    json.dumps(outcome["summary"], allow_nan=False)


def test_a_failing_scene_makes_the_suite_exit_1(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    leaky = replace(QUICK["dambreak dt=1/120"], name="flooded", seconds=0.5, forbidden=stress.Forbidden(1.0, 0.0, 0.3))
    monkeypatch.setattr(stress, "scenes", lambda quick: [leaky])
    outcome = stress.run(quick=True, out=str(tmp_path))
    assert outcome["exit"] == 1 and outcome["summary"]["failed"] == ["flooded"]
    assert "FAIL" in (tmp_path / "stress" / "results.md").read_text()


# -- the simulation guards itself -------------------------------------------------------------------


SMALL = {"format": "splashbox.level/1", "world": {"size": [0.4, 0.4]}, "fluid": {"spacing": 0.04},
         "emitters": [{"kind": "block", "min": [0, 0], "max": [0.2, 0.2]}]}


def _with_gravity(gx: float, gy: float):
    level = parse_level(SMALL)
    return replace(level, world=replace(level.world, gravity=(gx, gy)))


GRAVITY_SCRIPT = """
import json, sys
sys.path.insert(0, {root!r})
from dataclasses import replace
from game.level import parse_level
from game.sim import Simulation
level = parse_level(json.loads({level!r}))
level = replace(level, world=replace(level.world, gravity=(float({gx!r}), float({gy!r}))))
sim = Simulation(level)
sim.run(0.05)
s = sim.summary()
print(json.dumps({{k: s[k] for k in ("particles", "emitted", "nan", "escaped", "runaway", "max_substeps",
                                      "cfl_capped_steps")}}))
"""


@pytest.mark.parametrize("gx, gy", [(0.0, -1e300), (1e300, -1e300), (float("nan"), 0.0), (0.0, float("inf"))])
def test_gravity_beyond_any_level_is_survived(gx: float, gy: float) -> None:
    """The level loader refuses |g| > 1000, but a Simulation built in code must not crash (this once
    overflowed the substep count, or crashed the process in the collider queries): every particle
    is removed and counted, as NaN or as run away (escaped)."""
    script = GRAVITY_SCRIPT.format(root=str(ROOT), level=json.dumps(SMALL), gx=str(gx), gy=str(gy))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          env=os.environ | {"NUMBA_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads(proc.stdout)
    assert s["particles"] == 0 and s["nan"] + s["escaped"] == s["emitted"] == 25, s
    assert s["max_substeps"] == MAX_CFL_SUBSTEPS and s["cfl_capped_steps"] >= 1, s


def test_a_particle_that_turns_non_finite_is_removed_and_counted() -> None:
    sim = Simulation(parse_level(SMALL))
    sim.run(0.02)
    p = sim.particles
    p.velocity[3] = (math.nan, 0.0)
    p.position[7] = (math.inf, 0.1)
    p.velocity[11] = (1e300, 0.0)  # finite, but flung out of the far box in one substep
    sim.step()
    s = sim.summary()
    assert s["particles"] == 22 and s["nan"] == 2 and s["runaway"] == 1 and s["escaped"] == 1, s
    assert np.isfinite(p.position[: p.count]).all() and np.isfinite(p.velocity[: p.count]).all()


BODY = SMALL | {"colliders": [{"kind": "box", "center": [0.3, 0.3], "size": [0.06, 0.06], "body": "dynamic",
                              "density": 500, "id": "crate"}]}


@pytest.mark.parametrize("what, value", [("position", 1e17), ("position", math.nan), ("velocity", math.inf),
                                         ("velocity", 1e17)])
def test_a_body_flung_away_is_taken_out_and_reported(what: str, value: float) -> None:
    from game.cli import json_line

    sim = Simulation(parse_level(BODY))
    sim.run(0.05)
    sim.grab((0.3, 0.3))
    sim.step()
    setattr(sim.world.bodies[0].body, what, (value, value))
    sim.run(0.05)
    s = sim.summary()
    assert s["bodies_lost"] == ["crate"] and sim.world.held is None
    assert s["nan"] == 0 and s["particles"] == 25, s
    body = s["bodies"][0]
    assert all(math.isfinite(v) for v in (*body["position"], body["angle"], *body["velocity"])), body
    json.loads(json_line(s))


def test_a_step_below_the_bounds_is_refused() -> None:
    with pytest.raises(ValueError, match="dt must be in"):
        Simulation(parse_level(SMALL), dt=1e-300)


def test_json_line_writes_null_for_what_is_not_finite() -> None:
    from game.cli import json_line

    text = json_line({"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": {"d": 2}, "e": "x"})
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": {"d": 2}, "e": "x"}


# -- the command line ---------------------------------------------------------------------------------


LEVEL = ROOT / "levels" / "01-vessels.json"


@pytest.mark.parametrize(
    "options, start",
    [
        (["--seconds", "0.01", "--dt", "1e-300"], "error: --dt: must be between 1e-05 and 0.1 s, got 1e-300"),
        (["--seconds", "1e308"], "error: --seconds: must be at most 86400 s (one day), got 1e+308"),
        (["--seconds", "101", "--dt", "1e-5"], "error: --seconds/--dt: 101 s in steps of 1e-05 s is 1.01e+07 steps"),
        (["--seconds", "86400"], "error: --seconds/--dt: 86400 s in steps of 0.00833333 s"),
    ],
)
def test_run_refuses_a_run_that_would_not_end(options: list[str], start: str) -> None:
    proc = run_cli("run", LEVEL, *options, timeout=120)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.splitlines() == [proc.stderr.strip()] and proc.stderr.startswith(start), proc.stderr


def test_a_closed_pipe_ends_run_quietly() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "game", "run", str(LEVEL), "--seconds", "0.02", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
                            env=os.environ | {"PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"})
    proc.stdout.close()  # the reader is gone before the summary is written
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 141 and stderr == "", stderr


def _corner_sim() -> Simulation:
    return stress.build(QUICK["corner jet 5 m/s"])


def test_the_cut_between_a_concave_polygons_pieces_is_no_surface() -> None:
    """The notched polygon is two convex pieces sharing the cut y = 0.5 from the notch's apex to
    its right side: inside the world, that edge, on both pieces, is the only one not on the
    outline. (Its faces in the world's walls are buried: no particle leaves through them.)"""
    sim = _corner_sim()
    c = sim.colliders
    width, height = sim.level.world.size
    cuts, buried, free = [], 0, 0
    for k in np.nonzero(c.group == c.group[0])[0]:
        s, n = c.vertex_start[k], c.vertex_count[k]
        for m in range(n):
            a, b = tuple(c.vertices[s + m]), tuple(c.vertices[s + (m + 1) % n])
            in_wall = all(x >= width - 1e-9 for x in (a[0], b[0])) or all(y <= 1e-9 for y in (a[1], b[1])) or \
                all(y >= height - 1e-9 for y in (a[1], b[1]))
            if in_wall:
                buried += not c.outer[s + m]
            elif not c.outer[s + m]:
                cuts.append((a, b))
            else:
                free += 1
    assert sorted(cuts) == [((0.85, 0.5), (0.95, 0.5)), ((0.95, 0.5), (0.85, 0.5))]
    assert buried == 2 and free == 6  # bottom and top lie in the floor and ceiling; sides and notch are free


def _sweep_still(sim, points):
    """Particles at ``points``, standing still, through the sim's sweep once: (position, previous)."""
    position = np.array(points, dtype=np.float64).reshape(-1, 2)
    previous = position.copy()
    n = len(position)
    t = sim.body_current
    sim._sweep(position, previous, n, t, t, np.full(n, -1, dtype=np.int32), np.zeros((n, 2)))
    return position, previous


def _inside_solids(sim, position, moving, depth=0.0) -> int:
    """How many of ``position`` lie deeper than ``depth`` inside a static collider or one of the
    ``moving`` shapes."""
    from game.sim import inside_solids

    c = sim.colliders
    return inside_solids(position, len(position), depth, c.kind, c.radius, c.a, c.b, c.vertices, c.vertex_start,
                         c.vertex_count, c.outer, c.body, c.cell_start, c.cell_shapes, c.origin[0], c.origin[1],
                         1.0 / c.cell_size, c.nx, c.ny, moving, sim.body_current)


def test_the_leak_count_sees_water_inside_every_kind_of_collider() -> None:
    """Points inside a box, a triangle, a notched polygon, a circle and a thick segment (static and
    on a body) are counted as inside exactly where pymunk's own point query puts them inside: the
    suite's "nothing escaped" would otherwise pass with water buried in a wall."""
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [2.0, 1.0], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.02},
        "colliders": [
            {"kind": "box", "center": [0.3, 0.3], "size": [0.3, 0.2]},
            {"kind": "polygon", "points": [[0.6, 0.1], [0.9, 0.1], [0.75, 0.4]]},
            {"kind": "polygon", "points": [[1.0, 0.5], [1.3, 0.5], [1.3, 0.8], [1.15, 0.6], [1.0, 0.8]]},
            {"kind": "circle", "center": [1.6, 0.3], "radius": 0.12},
            {"kind": "segment", "a": [0.2, 0.8], "b": [0.7, 0.65], "radius": 0.04},
            {"kind": "box", "center": [1.6, 0.75], "size": [0.2, 0.1], "body": "dynamic", "density": 500.0},
        ],
    }, "solids")
    sim = Simulation(level)
    rng = np.random.default_rng(3)
    points = rng.uniform((0.02, 0.02), (1.98, 0.98), (4000, 2))
    truth = []
    for x, y in points:
        d = min(shape.point_query((x, y)).distance for shape in sim.world.space.shapes)
        truth.append(d)
    truth = np.array(truth)
    clear = np.abs(truth) > 1e-6  # not on a surface, where rounding may decide
    inside = int(np.count_nonzero((truth < 0.0) & clear))
    assert inside > 400  # every kind of shape holds some of them
    assert _inside_solids(sim, np.ascontiguousarray(points[clear]), sim.colliders.moving) == inside


@pytest.mark.parametrize("point", [(0.9, 0.49), (0.9, 0.51), (0.9, 0.5), (0.7, 0.2)])
def test_a_particle_inside_a_concave_polygon_leaves_through_its_outline(point) -> None:
    """Put inside the solid next to the cut, a particle is pushed out of the polygon, not across the
    cut into the next piece (and back)."""
    sim = _corner_sim()
    position, previous = _sweep_still(sim, [point])
    assert _inside_solids(sim, position, sim.colliders.moving) == 0, position
    assert np.allclose(position, previous, rtol=0.0, atol=1e-12)  # a correction of position only: no speed


@pytest.mark.parametrize("point", [(1.55, 0.006), (1.503, 0.004), (1.597, 0.01)])
def test_a_particle_in_the_foot_of_a_box_on_the_floor_leaves_through_a_free_face(point) -> None:
    """The sill of 04-crate stands on the floor: its bottom face lies on the floor's top and is no
    surface. A particle pressed into the sill at its foot leaves through a side, not down through
    the bottom, out of which the floor pushed it straight back in (it stayed in the sill and ran
    along the floor at the speed the relaxation gave it)."""
    from game.level import load_level

    sim = Simulation(load_level(stress.LEVELS / "04-crate.json"))
    position, _ = _sweep_still(sim, [point])
    assert _inside_solids(sim, position, sim.colliders.moving[:0]) == 0, position
    x, y = position[0]
    assert (x < 1.5 or x > 1.6) and 0.0 < y < 0.36, position  # out of a side face, standing on the floor


def test_a_stream_never_places_water_beyond_a_wall_nearer_than_a_steps_travel() -> None:
    """At 50 m/s and 1/120 s a step's water spans 0.42 m; the wall stands 0.3 m from the emitter."""
    sim = stress.build(QUICK["jet 50 m/s emitted 0.3 m from a wall"])
    sim.step()
    p = sim.particles
    assert p.count > 0 and np.all(p.position[: p.count, 0] < 0.6)


def test_a_long_step_is_cut_into_the_default_steps_substeps() -> None:
    """At 1/10 s a step takes 48 substeps of 1/480 s, the water preset's at the default step."""
    sim = stress.build(QUICK["still tank dt=1/10"])
    sim.step()
    assert sim.summary()["max_substeps"] == 48


def test_water_pressed_by_a_body_against_a_wall_ends_outside_both() -> None:
    """Still particles all over the corner where a tilted crate is pressed into the foot of a sill
    (the squeeze scene's situation: the body's corner or face against a wall or the floor, where
    no two normals face each other), each put through one sweep: none is left inside the crate or
    the walls. The static geometry's last word used to leave such a particle inside the body,
    which freed it only at the next substep."""
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [2.0, 1.0], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.02},
        "colliders": [
            {"kind": "box", "center": [1.6, 0.1], "size": [0.2, 0.2]},
            {"kind": "box", "center": [1.42, 0.115], "size": [0.2, 0.2], "angle": 0.35, "body": "dynamic",
             "density": 500.0},
        ],
    }, "pressed")
    sim = Simulation(level)
    rng = np.random.default_rng(5)
    points = rng.uniform((1.2, 0.0), (1.5, 0.3), (3000, 2))
    position, _ = _sweep_still(sim, points)
    depth = 0.5 * sim.particle_radius
    assert _inside_solids(sim, points, sim.colliders.moving, depth) > 300  # many began inside the crate or the sill
    assert _inside_solids(sim, position, sim.colliders.moving, depth) == 0
