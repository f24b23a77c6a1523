"""The numba sweep agrees with pymunk's own segment queries."""

from __future__ import annotations

import math

import numpy as np
import pymunk

from game.physics.colliders import ColliderSet
from game.physics.sweep import NO_HIT, earliest_hit


def random_space(rng):
    space = pymunk.Space()
    shapes = []
    for _ in range(12):
        kind = rng.integers(3)
        cx, cy = rng.uniform(0.5, 3.5, size=2)
        if kind == 0:
            shape = pymunk.Circle(space.static_body, float(rng.uniform(0.05, 0.3)), (float(cx), float(cy)))
        elif kind == 1:
            ang = rng.uniform(0, math.pi)
            half = rng.uniform(0.1, 0.6)
            a = (cx - half * math.cos(ang), cy - half * math.sin(ang))
            b = (cx + half * math.cos(ang), cy + half * math.sin(ang))
            shape = pymunk.Segment(space.static_body, a, b, float(rng.uniform(0.0, 0.05)))
        else:
            count = rng.integers(3, 7)
            angles = np.sort(rng.uniform(0, 2 * math.pi, size=count))
            radius = rng.uniform(0.1, 0.4)
            pts = [(float(cx + radius * math.cos(t)), float(cy + radius * math.sin(t))) for t in angles]
            shape = pymunk.Poly(space.static_body, pts)
        space.add(shape)
        shapes.append((shape, -1, len(shapes)))
    return space, shapes


def test_numba_sweep_hits_where_pymunk_does():
    rng = np.random.default_rng(7)
    checked = hits = disagreements = 0
    for _ in range(20):
        space, shapes = random_space(rng)
        cs = ColliderSet(shapes, (-1.0, -1.0), (5.0, 5.0), 0.25)
        none = np.zeros(0, dtype=np.int64)
        transforms = np.zeros((1, 3))
        for _ in range(300):
            start = rng.uniform(0.0, 4.0, size=2)
            end = start + rng.normal(0.0, 0.8, size=2)
            grow = float(rng.choice([0.0, 0.006, 0.02]))
            # only moves that start clear of every shape (pymunk reports overlaps at alpha 0)
            if any(s.point_query(tuple(start)).distance <= grow + 1e-9 for s, _, _ in shapes):
                continue
            ref = space.segment_query_first(tuple(start), tuple(end), grow, pymunk.ShapeFilter())
            t, cx, cy, nx, ny, k = earliest_hit(
                start[0], start[1], end[0], end[1], True, grow, cs.kind, cs.radius, cs.a, cs.b, cs.vertices,
                cs.vertex_start, cs.vertex_count, cs.outer, cs.body, cs.cell_start, cs.cell_shapes, cs.origin[0],
                cs.origin[1], 1.0 / cs.cell_size, cs.nx, cs.ny, none, transforms, transforms,
            )
            checked += 1
            if ref is not None and k >= 0 and abs(t - ref.alpha) < 1e-6:
                hits += 1
                # the same contact normal and the same contact point (centre of the swept disc)
                assert abs(nx - ref.normal.x) < 1e-5 and abs(ny - ref.normal.y) < 1e-5
                centre = start + ref.alpha * (end - start)
                assert abs(cx - centre[0]) < 1e-6 and abs(cy - centre[1]) < 1e-6
                continue
            if ref is None and k < 0:
                assert t == NO_HIT
                continue
            # they differ: pymunk's queries are known to miss some grazing hits on rounded
            # segment ends; then ours must be geometrically right: the disc touches the shape
            # at our contact, and is clear of every shape along the path before it
            disagreements += 1
            assert k >= 0, (start, end, grow, ref.alpha)
            touching = min(sh.point_query((cx, cy)).distance for sh, _, _ in shapes)
            assert abs(touching - grow) < 1e-6, (touching, grow)
            for f in np.linspace(0.0, t, 50)[:-1]:
                p = start + f * (end - start)
                assert min(sh.point_query(tuple(p)).distance for sh, _, _ in shapes) > grow - 1e-9
    assert checked > 4000 and hits > 1000
    assert disagreements < 0.02 * checked


def test_a_move_the_sweep_skips_is_one_its_searches_find_nothing_for():
    """``nothing_near`` repeats the first pass's cell range, box tests and body margins: wherever
    it lets a move skip the clamp, the first pass and the push-out find no collider either."""
    from game.level import load_level
    from game.physics.sweep import deepest_overlap, nothing_near
    from game.sim import Simulation

    sim = Simulation(load_level("levels/04-crate.json"))
    crate = sim.world.bodies[0].body
    sim.grab((crate.position.x, crate.position.y))
    for k in range(30):  # drag the crate fast through the water: its previous and current poses differ
        sim.move((crate.position.x + 0.03, crate.position.y - 0.005 * (k % 3)))
        sim.step()
    c = sim.colliders
    prev, cur = sim.body_previous, sim.body_current
    rng = np.random.default_rng(11)
    width, height = sim.level.world.size
    skipped = searched = banded = 0
    for _ in range(4000):
        sx, sy = rng.uniform(-0.05, width + 0.05), rng.uniform(-0.05, height + 0.05)
        ex, ey = sx + rng.uniform(-0.06, 0.06), sy + rng.uniform(-0.06, 0.06)
        grid = (c.static_box, c.cell_start, c.cell_shapes, c.origin[0], c.origin[1], 1.0 / c.cell_size, c.nx, c.ny)
        if not nothing_near(sx, sy, ex, ey, sim.particle_radius, *grid, c.body, c.moving, prev, cur):
            searched += 1
            continue
        skipped += 1
        cx = int(np.clip(np.floor((ex - c.origin[0]) / c.cell_size), 0, c.nx - 1))
        cy = int(np.clip(np.floor((ey - c.origin[1]) / c.cell_size), 0, c.ny - 1))
        banded += int(c.cell_start[cy * c.nx + cx + 1] > c.cell_start[cy * c.nx + cx])
        shapes = (c.kind, c.radius, c.a, c.b, c.vertices, c.vertex_start, c.vertex_count, c.outer)
        t, *_, k = earliest_hit(sx, sy, ex, ey, True, sim.particle_radius, *shapes, c.body, c.cell_start,
                                c.cell_shapes, c.origin[0], c.origin[1], 1.0 / c.cell_size, c.nx, c.ny, c.moving,
                                prev, cur)
        assert k < 0 and t == NO_HIT, (sx, sy, ex, ey)
        d, _, _, k = deepest_overlap(ex, ey, sim.particle_radius, *shapes, c.body, c.cell_start, c.cell_shapes,
                                     c.origin[0], c.origin[1], 1.0 / c.cell_size, c.nx, c.ny, c.moving, cur)
        assert k < 0, (ex, ey, d)
    assert skipped > 500 and searched > 500  # both kinds of move were tried
    # and moves that skip in cells the raster lists a shape for (near it, but not within reach)
    assert banded > 100, banded
