"""The grid solver (FLIP / PIC with a pressure projection): the water keeps its volume, bodies
sink or rise, sealed water stays put, and the bits do not depend on the threads. (Floating,
a paddle, a dragged crate, a jet on a free body and a thin wall are tested with every solver in
test_bodies.py and test_thin_wall.py.)"""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from game.bench import measure
from game.bench.perf import dam_break
from game.fluid import flip
from game.level import LevelError, parse_level
from game.sim import Simulation
from game.threads import set_threads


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


def test_a_drop_released_beside_a_wall_falls():
    """Four particles in the air beside a wall: their cells, less than half full at the free
    surface, are air, and they fall with their own velocity. They hung at their height for good
    when their faces took the velocity carried out from the wall's closed faces (zero), which
    undid their fall every substep."""
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [1.0, 0.8]},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": "flip"},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.0, 0.1]},
                     {"kind": "block", "min": [0.955, 0.5], "max": [0.995, 0.54]}],
    }, "drop")
    sim = Simulation(level)
    sim.run(1.5)
    pos = sim.particles.position[:sim.particles.count]
    assert float(pos[:, 1].max()) < 0.2, np.sort(pos[:, 1])[-4:]


def test_a_plank_released_tilted_comes_to_lie_flat_and_stays():
    """A plank 0.4 x 0.1 m of density 500, released 0.2 rad off flat on a still pool, lies flat
    and stays so (within 0.01-0.04 rad from its fourth second). With whole faces the water's
    pressure gave it no restoring torque within about 0.07 rad (it acted at the faces, wherever
    the plank's surface lay), and it rocked through 0.1-0.2 rad for as long as it floated."""
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [3.0, 0.9]},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": "flip"},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [3.0, 0.45]}],
        "colliders": [{"kind": "box", "center": [1.5, 0.455], "size": [0.4, 0.1], "angle": 0.2, "body": "dynamic",
                       "density": 500.0, "id": "plank"}],
    }, "plank")
    sim = Simulation(level)
    body = sim.world.bodies[0].body
    sim.run(3.0)
    tilts = []
    for _ in range(10):
        sim.run(0.5)
        tilts.append(body.angle + 0.2)  # the level's angle is in the plank's shape: flat is -0.2 here
    assert max(abs(t) for t in tilts) < 0.06, tilts


def test_a_heavy_box_sinks_and_a_light_one_on_the_floor_rises():
    heavy = {"kind": "box", "center": [0.3, 0.6], "size": [0.12, 0.12], "body": "dynamic", "density": 3000.0}
    light = {"kind": "box", "center": [0.7, 0.061], "size": [0.12, 0.12], "body": "dynamic", "density": 300.0}
    sim = Simulation(pool(1.0, 0.4, [heavy, light]))
    sim.run(3.0)
    sunk, risen = (entry.body for entry in sim.world.bodies)
    assert sunk.position.y < 0.07  # on the floor (half its height is 0.06)
    assert risen.position.y > 0.3  # at the surface, 0.4 m up


def test_the_same_level_gives_the_same_state_hash_on_one_thread_or_two():
    box = {"kind": "box", "center": [0.5, 0.6], "size": [0.12, 0.12], "body": "dynamic", "density": 500.0}
    hashes = []
    previous = set_threads(1)
    try:
        for count in (1, 2, 2):
            set_threads(count)
            sim = Simulation(pool(1.0, 0.3, [box]))  # 750 particles: split between the threads
            sim.run(1.0)
            hashes.append(sim.state_hash())
    finally:
        set_threads(previous)
    assert hashes[0] == hashes[1] == hashes[2]


def test_a_level_names_the_grid_solver_and_only_its_parameters():
    assert pool().fluid.solver == "flip"
    with pytest.raises(LevelError, match="fluid.params.xsph"):
        pool(xsph=0.1)
    with pytest.raises(LevelError, match="fluid.params.cfl"):
        pool(cfl=5.0)


def test_water_leaving_a_sharp_edged_opening_is_not_held_back_by_suction():
    """Water does not pull: the solve opens the cells it left under tension to the air and solves
    again. Without that (``separation`` 0) the jet out of the Torricelli tank had a suction of
    about 7 cells of water at the opening's upper lip; with it, no water cell is left below zero
    and the jet leaves faster."""
    from dataclasses import replace

    from game.bench.accuracy import CASES, LEVELS, Torricelli
    from game.level import load_level

    case = next(c for c in CASES if c.name == "torricelli")
    outcome = {}
    for separation in (0, 2):
        level = load_level(LEVELS / case.level)
        level = replace(level, fluid=replace(level.fluid, solver="flip", params=(("separation", separation),)))
        sim = Simulation(level)
        probe = Torricelli(sim)
        lowest = 0.0
        for _ in range(int(round(case.seconds / sim.dt))):
            sim.step()
            probe.after_step(sim)
            lowest = min(lowest, float(sim.fluid.pressure_field().min()) / (9.81 * sim.dt))  # in cells of water
        outcome[separation] = (lowest, probe.finish(sim)["speed_ratio"])
    assert outcome[0][0] < -2.0, outcome  # the scene does pull without it
    assert outcome[2][0] == 0.0, outcome
    assert outcome[2][1] > outcome[0][1] + 0.02, outcome


def test_water_sealed_in_a_static_shell_stays_put():
    """A pocket of water no air cell and no body bounds has no pressure reference: its solve must
    not diverge (it did, to pressures of 1e15, flinging every particle out)."""
    shell = [{"kind": "box", "center": [0.5, 0.1], "size": [0.32, 0.02]},
             {"kind": "box", "center": [0.5, 0.42], "size": [0.32, 0.02]},
             {"kind": "box", "center": [0.35, 0.26], "size": [0.02, 0.34]},
             {"kind": "box", "center": [0.65, 0.26], "size": [0.02, 0.34]}]
    level = parse_level({
        "format": "splashbox.level/1", "world": {"size": [1.0, 0.6], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": "flip"},
        "emitters": [{"kind": "block", "min": [0.37, 0.12], "max": [0.63, 0.40]}], "colliders": shell,
    }, "sealed")
    sim = Simulation(level)
    sim.run(0.5)
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0 and s["particles"] == s["emitted"]
    assert sim.fluid.last_residual < 1e-3
    pos = sim.particles.position[: sim.particles.count]
    assert np.all((pos[:, 0] > 0.36) & (pos[:, 0] < 0.64) & (pos[:, 1] > 0.11) & (pos[:, 1] < 0.41))


def test_losing_every_body_leaves_no_face_closed_behind():
    boxes = [{"kind": "box", "center": [x, 0.5], "size": [0.12, 0.12], "body": "dynamic", "density": 500.0}
             for x in (0.3, 0.7)]
    sim = Simulation(pool(1.0, 0.3, boxes))
    static = _closed(Simulation(pool(1.0, 0.3, boxes)).fluid)  # before its first step: the walls' alone
    sim.run(0.2)
    assert (sim.fluid.u_owner >= 0).any()
    sim._lose_body(0)
    sim._lose_body(1)
    sim.step()
    assert not (sim.fluid.u_owner >= 0).any() and not (sim.fluid.v_owner >= 0).any()
    assert all(np.array_equal(a, b) for a, b in zip(_closed(sim.fluid), static))


def _closed(f):
    return f.solid.copy(), f.owner.copy(), f.u_closed.copy(), f.u_owner.copy(), f.v_closed.copy(), f.v_owner.copy()


def test_the_bodies_boxes_put_back_exactly_the_walls_cells_and_faces():
    """The bodies' closed cells and faces are undone box by box, from what each box held before
    (not from a copy of the whole grid). Two boxes side by side, their boxes overlapping, a wall
    through them: undone last box first, every cell and face is the walls' own again."""
    boxes = [{"kind": "box", "center": [x, 0.35], "size": [0.12, 0.12], "body": "dynamic", "density": 500.0}
             for x in (0.42, 0.55)]
    wall = {"kind": "box", "center": [0.5, 0.3], "size": [0.6, 0.02]}
    sim = Simulation(pool(1.0, 0.3, boxes + [wall]))
    static = _closed(Simulation(pool(1.0, 0.3, boxes + [wall])).fluid)
    for _ in range(12):
        sim.step()
        f = sim.fluid
        a, c = (box for box, _ in f.patches)
        assert a[0] < c[1] and c[0] < a[1] and a[2] < c[3] and c[2] < a[3]  # the boxes overlap
        now = _closed(f)
        assert any(not np.array_equal(x, y) for x, y in zip(now, static))  # the bodies closed something
        for box, saved in reversed(f.patches):
            i0, i1, j0, j1 = box
            for array, before, (di, dj) in zip(now, saved, ((0, 0), (0, 0), (1, 0), (1, 0), (0, 1), (0, 1))):
                array[i0:i1 + di, j0:j1 + dj] = before
        assert all(np.array_equal(x, y) for x, y in zip(now, static))


def test_random_drags_of_the_crate_keep_the_water_bounded():
    """The soak's random grabs and drags on 04-crate (docs/stability.md) with the grid solver, its
    first 12 s: 11 s in, the crate dragged into the basin's wall shut water in against it with no
    air face, that water's pressure had no reference, and its solve diverged (water at 1e16 m/s)."""
    from dataclasses import replace

    from game.bench import stress
    from game.fluid.presets import PRESETS
    from game.level import load_level
    from game.sim import fastest

    scene = stress.soak_scenes(False)[0]
    level = load_level(stress.LEVELS / scene.level_file)
    level = replace(level, fluid=replace(level.fluid, solver="flip", params=()))
    assert "flip" in PRESETS[level.fluid.preset]
    sim = Simulation(level)
    driver = stress.Soak(scene, sim)
    fastest_seen = 0.0
    for _ in range(int(12.0 / sim.dt)):
        driver.before_step(sim)
        sim.step()
        fastest_seen = max(fastest_seen, float(fastest(sim.particles.velocity, sim.particles.count)))
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0 and not s["bodies_lost"], s
    assert fastest_seen < 50.0  # the stress suite's bound for this scene


def test_the_pressure_solve_takes_about_as_many_iterations_however_wide_the_pool():
    """The multigrid preconditioner: a pool sixteen times as large (450 against 7,200 particles)
    solves its pressure in about as many iterations (MIC(0) took about twice as many, and a
    preconditioner reduced to its smoothing sweeps would grow with the width as well)."""
    def iterations(width, depth):
        sim = Simulation(pool(width=width, depth=depth))
        counts = []
        for _ in range(30):
            sim.step()
            counts.append(sim.fluid.last_iterations / max(sim.fluid.last_solves, 1))
        return float(np.mean(counts[10:])), sim.particles.count

    small, n_small = iterations(0.6, 0.3)
    large, n_large = iterations(2.4, 1.2)
    assert n_large > 15 * n_small
    assert large < 1.5 * small + 2, (small, large)
    assert large < 14, large


@nb.njit(cache=True)
def _precondition_once(m, r, z, system, levels):
    """One application of flip's V-cycle to ``r`` (its levels built first); returns their count."""
    ci, cj, left, right, down, up, wr, wu, diag, agg = system
    start, cmap, lci, lcj, lleft, lright, ldown, lup, lagg, lwr, lwu, ldiag, lb, lx = levels
    count = flip._hierarchy(m, ci, cj, left, right, down, up, wr, wu, diag, agg, start, cmap, lci, lcj, lleft, lright,
                            ldown, lup, lagg, lwr, lwu, ldiag)
    flip._precondition(m, r, z, left, right, down, up, wr, wu, diag, agg, count, start, lleft, lright, ldown, lup,
                       lagg, lwr, lwu, ldiag, lb, lx)
    return count


def test_the_multigrid_preconditioner_is_symmetric_and_positive():
    """Conjugate gradients need B = B^T > 0: the V-cycle's sweeps must mirror each other and its
    coarse correction stay under twice the Galerkin one. Checked on the dam break's own system."""
    sim = Simulation(parse_level(dam_break(4000, bodies=3, solver="flip"), "dam"))
    sim.run(0.3)
    f = sim.fluid
    ci, cj, left, right, down, up, group, queue, agg, diag, rhs, x, res, z, d, az = f.system
    wr, wu = f.weights
    m = int(np.count_nonzero(f.index >= 0))
    system = (ci, cj, left, right, down, up, wr, wu, diag, agg)
    rng = np.random.default_rng(5)
    live = diag[:m] > 0.0
    a, b = (np.where(live, rng.standard_normal(m), 0.0) for _ in range(2))
    za, zb = np.zeros(m), np.zeros(m)
    levels = _precondition_once(m, a, za, system, f.levels)
    _precondition_once(m, b, zb, system, f.levels)
    assert m > 500 and levels >= 4  # a real hierarchy, not the coarsest sweeps alone
    assert abs(za @ b - zb @ a) < 1e-10 * abs(za @ a)
    assert za @ a > 0.0 and zb @ b > 0.0


def test_the_jet_leaves_the_torricelli_tank_at_the_speed_its_head_gives():
    """The accuracy case's jet (REFERENCE_DATA.md, case 4) at the levels' setting: its particles
    take their PIC share ahead where they accelerate into the opening (``ahead_speed``); taken
    where their moves started, the jet left at 0.84 of sqrt(2 g h), past the case's 10 %."""
    from game.bench.accuracy import CASES, run_case

    case = next(c for c in CASES if c.name == "torricelli")
    result = run_case(case, "flip", 1 / 120, 0.02)
    assert result["nan"] == 0 and result["escaped"] == 0
    assert result["error"] < case.limit, result["speed_ratio"]


def spread_once(positions, ids):
    """One push apart (FlipSolver.spread, the water preset's ``min_gap``) of particles at
    ``positions`` with ``ids``, on a grid without colliders: their positions afterwards, in the
    order given."""
    from game.fluid.particles import Particles
    from game.fluid.presets import resolve_params
    from game.physics.colliders import ColliderSet

    solver = flip.FlipSolver(0.02, resolve_params("flip", "water"))
    lower, upper = (0.0, 0.0), (1.0, 1.0)
    solver.attach(ColliderSet([], lower, upper, 0.05), lower, upper, static=False)
    particles = Particles(len(positions))
    particles.add(np.asarray(positions, dtype=float), np.zeros((len(positions), 2)))
    particles.ids[:len(positions)] = ids
    solver._reserve(particles.capacity)
    particles.previous[:len(positions)] = particles.position[:len(positions)]
    solver.spread(particles)
    return particles.position[:len(positions)].copy()


def test_particles_at_one_point_are_pushed_apart_the_same_way_whatever_their_slots():
    """Three particles at one point and one a millimetre beside them part (nothing else would:
    they sample the same field), each by at most a quarter of a spacing, and each ends where it
    would from any order of the slots; one two spacings away is not moved."""
    spacing = 0.02
    points = [(0.5, 0.5), (0.5, 0.5), (0.5, 0.5), (0.501, 0.5), (0.5, 0.5 + 2 * spacing)]
    ids = [7, 3, 11, 5, 2]
    moved = spread_once(points, ids)
    first = moved[:4]
    gaps = [np.hypot(*(first[i] - first[j])) for i in range(4) for j in range(i + 1, 4)]
    assert min(gaps) > 0.1 * spacing, gaps
    assert np.hypot(*(moved - np.asarray(points)).T).max() <= 0.25 * spacing + 1e-12
    assert np.array_equal(moved[4], points[4])
    order = [3, 0, 4, 2, 1]
    again = spread_once([points[k] for k in order], [ids[k] for k in order])
    assert np.array_equal(again, moved[order])


def test_particles_squeezed_between_boxes_and_walls_part_again():
    """The bench's dam break on flip, 5,000 particles, its three boxes thrown about and against
    the far wall, for 5 collapse times: before the push apart (``min_gap``), particles squeezed
    there met at one point and, sampling the same field, never parted again: 277 of them within
    0.1 mm of another by then, in groups of up to about 100. Pushed apart, a pair that meets may
    meet again while a box keeps squeezing it (docs/known-issues.md), but no group stays."""
    from game.bench.perf import collapse_time

    level = parse_level(dam_break(5000, solver="flip"), "dam break")
    sim = Simulation(level)
    sim.run(5.0 * collapse_time(level))
    q = np.round(sim.particles.position[:sim.particles.count] / 1e-4).astype(np.int64)
    _, counts = np.unique(q[:, 0] * 10_000_000 + q[:, 1], return_counts=True)
    assert counts.max() <= 2 and int(counts[counts > 1].sum()) <= 0.001 * sim.particles.count, np.sort(counts)[-5:]


def test_the_field_extended_near_the_water_only_moves_the_water_as_over_the_whole_grid(monkeypatch):
    """The grid's passes work on the rows near the water (flip.water_band), not the whole grid: a
    dam break with its boxes ends in the same state as with the passes over every row, and the
    band covers well under the grid."""
    level = parse_level(dam_break(3000, solver="flip"), "flip dam break")
    banded, whole = Simulation(level), Simulation(level)
    band_of = flip.water_band

    def every_row(band, nx, ny, window):  # the band of a grid with a particle in every cell: all of it
        band[10, :nx] = 0
        band[11, :nx] = ny
        band_of(band, nx, ny, window)

    covered = 0.0
    for _ in range(90):
        banded.step()
        f = banded.fluid
        covered = max(covered, float((f.band[1] - f.band[0]).sum()) / (f.nx * f.ny))
        with monkeypatch.context() as m:
            m.setattr(flip, "water_band", every_row)
            whole.step()
    assert banded.state_hash() == whole.state_hash()
    assert 0.0 < covered < 0.6


def test_the_water_band_covers_the_rows_near_every_particle_on_grids_of_any_width():
    """flip.water_band against its definition, worked out cell by cell: the cells within
    BAND_REACH rows and columns of a cell that holds a particle, each face between two band cells
    or beside one, and the outer band one cell further (grids narrower than the reach too)."""
    rng = np.random.default_rng(7)
    reach = flip.BAND_REACH
    for nx, ny in ((2, 3), (5, 40), (13, 9), (40, 60)):
        for fill in (0.0, 0.01, 0.3):
            cell = (rng.random((nx, ny)) < fill).astype(np.int8)
            band = np.zeros((12, nx + 1), np.int64)
            for i in range(nx):  # what to_grid notes
                rows = np.flatnonzero(cell[i])
                band[10, i], band[11, i] = (rows[0], rows[-1] + 1) if rows.size else (ny, 0)
            flip.water_band(band, nx, ny, np.zeros((4, nx + 1), np.int64))
            for out in (0, 1):
                r = reach + out
                near = np.zeros((nx, ny), bool)
                for i, j in zip(*np.nonzero(cell)):
                    near[max(i - r, 0):i + r + 1, max(j - r, 0):j + r + 1] = True
                rows = [np.flatnonzero(near[i]) for i in range(nx)]
                lo = [int(x[0]) if x.size else 0 for x in rows]
                hi = [int(x[-1]) + 1 if x.size else 0 for x in rows]
                u_faces = (4, 5) if out == 0 else (8, 9)
                for i in range(nx):
                    if out == 0:  # the cells, and the v faces between them
                        assert (band[0, i], band[1, i]) == (lo[i], hi[i])
                        assert (band[2, i], band[3, i]) == (max(lo[i], 1), max(min(hi[i] + 1, ny), lo[i], 1))
                    else:  # every v face of the cells
                        assert (band[6, i], band[7, i]) == (lo[i], min(hi[i] + 1, ny + 1))
                for i in range(nx + 1):  # u faces: both columns' rows
                    a, b = max(i - 1, 0), min(i, nx - 1)
                    assert (band[u_faces[0], i], band[u_faces[1], i]) == (min(lo[a], lo[b]), max(hi[a], hi[b]))
