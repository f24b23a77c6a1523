"""Rigid bodies in the water: buoyancy emerges from pressure, moving colliders keep water out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from game.level import parse_level
from game.sim import Simulation


def submerged_area_fraction(body, half, surface):
    """Share of a square body's area below the water line y = surface (any orientation)."""
    c, s = math.cos(body.angle), math.sin(body.angle)
    n = 60
    u = (np.arange(n) + 0.5) / n * 2 * half - half
    gx, gy = np.meshgrid(u, u)
    y = body.position.y + s * gx + c * gy
    return float(np.mean(y < surface))


# the level format's default solver, and the grid solver, whose coupling is its pressure solve
DEFAULT_AND_GRID = [None, "flip"]


def fluid(spacing, solver=None):
    """A level's fluid: the water preset at ``spacing`` with ``solver`` (None: the format's default)."""
    return {"spacing": spacing, **({"preset": "water", "solver": solver} if solver else {})}


def pool_with_box(density, seconds=6.0, solver=None):
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [1.4, 0.9]},
        "fluid": fluid(0.02, solver),
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.4, 0.45]}],
        "colliders": [{"kind": "box", "center": [0.7, 0.6], "size": [0.24, 0.24], "body": "dynamic",
                       "density": density, "id": "box"}],
    }, "archimedes")
    sim = Simulation(level)
    sim.run(seconds)
    return sim


@pytest.mark.parametrize("solver", DEFAULT_AND_GRID)
def test_boxes_float_with_the_submerged_share_archimedes_gives(solver):
    """Boxes of density 250, 500 and 750 in one pool (0.7 m apart, the water line read midway
    between them), each share averaged over the last 2 s of 6: where it floats, not the phase of
    its bob (a 500 box's share wanders by about 0.03 over a bob)."""
    densities = (250.0, 500.0, 750.0)
    xs = (0.35, 1.05, 1.75)
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [2.1, 0.9]},
        "fluid": fluid(0.02, solver),
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [2.1, 0.45]}],
        "colliders": [{"kind": "box", "center": [x, 0.6], "size": [0.24, 0.24], "body": "dynamic",
                       "density": d, "id": f"box{int(d)}"} for x, d in zip(xs, densities)],
    }, "archimedes")
    sim = Simulation(level)
    sim.run(4.0)
    bodies = [entry.body for entry in sim.world.bodies]
    shares = []
    for _ in range(8):
        sim.run(0.25)
        pos = sim.particles.position[: sim.particles.count]
        between = np.min(np.abs(pos[:, 0, None] - np.array(xs)[None, :]), axis=1) > 0.25
        line = float(np.sort(pos[between, 1])[-20:].mean() + 0.5 * sim.spacing)
        shares.append([submerged_area_fraction(b, 0.12, line) for b in bodies])
    fractions = np.mean(shares, axis=0)
    # the grid solver's 500 box rides 0.055 high here with its pressure solved to 1e-7 (both its
    # preconditioners agree to 0.002), and as shipped (3e-6: 0.445); docs/known-issues.md
    bound = 0.05 if solver is None else 0.06
    for d, fraction, body in zip(densities, fractions, bodies):
        assert abs(fraction - d / 1000.0) < bound, (d, fractions)
        # still bobbing at most this fast: the grid solver's boxes settle less (its known issues)
        assert abs(body.velocity.y) < (0.1 if solver is None else 0.2), (d, body.velocity.y)
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0


@pytest.mark.parametrize("density", [2000.0, 8000.0])
def test_a_box_denser_than_water_sinks_to_the_floor_without_trapping_water(density):
    sim = pool_with_box(density, seconds=3.0)
    body = sim.world.bodies[0].body
    assert body.position.y < 0.13  # resting on the floor (half its height is 0.12)
    # the water squeezed between the box and the floor left the gap sideways
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0


def stream_into_tank(solver, stream, box_center, density, stop=None):
    """A 1 m x 0.6 m tank that a stream pours into downwards (250 particles a second, 1 m/s) from
    ``stream``, with a 0.1 m box of ``density`` at ``box_center``."""
    jet = {"kind": "stream", "position": list(stream), "direction": [0, -1], "speed": 1.0, "width": 0.08,
           "rate": 250}
    if stop is not None:
        jet["stop"] = stop
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [1.0, 0.6]},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": solver},
        "emitters": [jet],
        "colliders": [{"kind": "box", "center": list(box_center), "size": [0.1, 0.1], "body": "dynamic",
                       "density": density}],
    }, "stream into a tank")


@pytest.mark.parametrize("solver", ["clavet", "pbf"])
def test_a_box_a_stream_pushes_into_a_corner_rests_against_the_walls_not_in_them(solver):
    """Water a stream pours into a tank drives a floating box against the far wall, where it must
    rest against the wall, not in it: with pymunk's default push-out it sank 1.3 cm into the floor
    and 1.6 cm into the wall; now 1-2 mm, pymunk's slop allowing 1."""
    sim = Simulation(stream_into_tank(solver, (0.3, 0.45), (0.42, 0.3), 500.0))
    entry = sim.world.bodies[0]
    deepest = 0.0
    for step in range(360):
        sim.step()
        if step >= 240:  # the last second, the box against the walls
            points = [entry.body.local_to_world(v) for shape in entry.shapes for v in shape.get_vertices()]
            deepest = max(deepest, -min(p.y for p in points), -min(p.x for p in points),
                          max(p.x for p in points) - 1.0)
    x, y = entry.body.position
    assert x > 0.9, ("the stream no longer drives the box against the wall", x, y)
    assert deepest < 0.004, deepest


@pytest.mark.parametrize("density", [500.0, 2000.0])
def test_a_box_standing_on_dry_floor_floats_up_when_the_water_comes_unless_it_is_heavier(density):
    """A box resting on the floor of an empty tank that a stream then fills to three times its
    height: water seeps under it (game/physics/film.py), so a box half as dense as water rises to
    the surface; one twice as dense stays on the floor. Without the film the light one stayed down."""
    sim = Simulation(stream_into_tank("pbf", (0.15, 0.5), (0.6, 0.05), density, stop=3.0))
    sim.run(7.0)
    y = sim.world.bodies[0].body.position.y
    if density < 1000.0:
        assert y > 0.2, y  # at the surface (the water is 0.3 m deep)
    else:
        assert y < 0.06, y  # still on the floor (its half height is 0.05)
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0


@pytest.mark.parametrize("solver", DEFAULT_AND_GRID)
def test_a_kinematic_paddle_keeps_the_water_out_of_itself(solver):
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [1.6, 0.8]},
        "fluid": fluid(0.025, solver),
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.6, 0.35]}],
        "colliders": [{"kind": "box", "center": [0.8, 0.2], "size": [0.05, 0.3], "body": "kinematic",
                       "motion": {"kind": "oscillate", "axis": [1.0, 0.0], "amplitude": 0.4,
                                  "period": 2 * math.pi * 0.4 / 2.0}}],
    }, "paddle")
    sim = Simulation(level)
    worst = 0
    for _ in range(10):
        sim.run(1.0)
        worst = max(worst, sim.escaped())
    s = sim.summary()
    assert worst == 0 and s["escaped"] == 0 and s["nan"] == 0
    assert s["particles"] == s["emitted"]
    assert s["kinetic_energy"] > 0.01  # the paddle really stirs the water


@pytest.mark.parametrize("solver", DEFAULT_AND_GRID)
def test_a_crate_dragged_under_water_and_released_rises_back(solver):
    sim = pool_with_box(500.0, seconds=2.0, solver=solver)
    body = sim.world.bodies[0].body
    floating = body.position.y
    sim.grab((body.position.x, body.position.y))
    target_y = 0.15
    for k in range(1, 121):  # one second pulling the grip down to near the floor
        y = floating + (target_y - floating) * min(1.0, k / 90)
        sim.move((0.7, y))
        sim.step()
    held = body.position.y
    assert held < floating - 0.15, (floating, held)
    sim.release()
    sim.run(3.0)
    assert body.position.y > floating - 0.05, (floating, held, body.position.y)
    assert sim.summary()["nan"] == 0


def jet_on_a_free_body(solver=None):
    """A 3 m/s jet for 0.4 s at a free box, in no gravity and an open world."""
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [4.0, 4.0], "gravity": [0.0, 0.0], "bounds": "open"},
        "fluid": fluid(0.02, solver),
        "emitters": [{"kind": "stream", "position": [0.5, 2.0], "direction": [1.0, 0.0], "speed": 3.0,
                      "width": 0.1, "rate": 600, "start": 0.0, "stop": 0.4}],
        "colliders": [{"kind": "box", "center": [1.3, 2.02], "size": [0.2, 0.2], "body": "dynamic",
                       "density": 500.0}],
    }, "momentum")


@pytest.mark.parametrize("solver", DEFAULT_AND_GRID)
def test_a_jet_on_a_free_body_conserves_momentum(solver):
    """The jet's momentum ends in the water and the body (no gravity, an open world, nothing has
    left it yet). With flip the body gets the grid's pressure only; before water could part from a
    wall (flip's ``separation``) the suction at the body's face held the jet back and 17 % was lost
    into the clamp; now it misses by 2.6 % (1.5 % along the jet, 2.2 % across it; 3.4 % before its
    particles took their PIC share ahead), the default solver by 0.2 %."""
    sim = Simulation(jet_on_a_free_body(solver))
    body = sim.world.bodies[0].body
    sim.run(0.9)
    assert sim.drained == 0  # nothing has left the world yet: all momentum is still counted
    p = sim.particles
    fluid = sim.particle_mass * p.velocity[: p.count].sum(axis=0)
    solid = body.mass * np.array([body.velocity.x, body.velocity.y])
    emitted = sim.particle_mass * sim.emitted * np.array([3.0, 0.0])
    total = fluid + solid
    assert solid[0] > 0.1 * emitted[0]  # the jet really pushed the body
    limit = 0.05 if solver == "flip" else 0.03
    assert np.linalg.norm(total - emitted) < limit * np.linalg.norm(emitted), (total, emitted, solid)


def drag_toward(sim, body, target, speed, seconds):
    """Move the grip toward ``target`` at ``speed`` m/s from where the body is, step by step;
    the held body's angular velocity after every step."""
    spins = []
    for _ in range(int(round(seconds / sim.dt))):
        x, y = body.position
        dx, dy = target[0] - x, target[1] - y
        d = math.hypot(dx, dy)
        reach = min(d, speed * sim.dt)
        sim.move((x + dx / d * reach, y + dy / d * reach) if d > 1e-9 else target)
        sim.step()
        spins.append(body.angular_velocity)
    return spins


def rattles(spins, fast=4.0):
    """How often an angular velocity turned from one way to the other, both faster than ``fast``
    rad/s, from one step to the next: a rattle (coming to rest, or rocking slowly, is not one)."""
    return sum(1 for a, b in zip(spins, spins[1:]) if a * b < 0 and min(abs(a), abs(b)) > fast)


@pytest.mark.parametrize("target", [(1.5, 0.1), (1.45, 0.25)])
def test_a_held_crate_pressed_into_a_wall_s_foot_does_not_shake(target):
    """The crate of 04-crate stood on end against the sill, grabbed at its centre and dragged
    into the corner of the sill and the floor (the pointer inside the sill) through the water
    squeezed there: it may tip over, but must not rattle (its spin reversing from step to step
    at tens of rad/s flung the squeezed water out at over 50 m/s)."""
    from game.level import load_level

    # with the Clavet solver the level was first played with, where the rattle was found
    sim = Simulation(load_level("levels/04-crate.json"), solver="clavet")
    body = sim.world.by_id["crate"].body
    body.angle = 1.47
    body.position = (1.352, 0.27)
    sim.run(10 * sim.dt)
    sim.grab((body.position.x, body.position.y))
    spins = drag_toward(sim, body, target, 2.0, 2.0)
    # the rattle turned it -7 then +7 rad/s and reached 21-27 rad/s; tipping over turns it at up to
    # 9-12 rad/s and its landing rocks it at 2-4
    reversals = rattles(spins)
    assert reversals == 0 and max(abs(w) for w in spins) < 20.0, (reversals, max(abs(w) for w in spins))
    s = sim.summary()
    assert s["escaped"] == 0 and s["nan"] == 0


def floating_crate():
    """A crate in an empty world without gravity."""
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [4.0, 2.0], "gravity": [0.0, 0.0]},
        "colliders": [{"kind": "box", "center": [1.0, 1.0], "size": [0.4, 0.2], "body": "dynamic",
                       "density": 500.0, "id": "crate"}],
    }, "grip")
    sim = Simulation(level)
    return sim, sim.world.bodies[0].body


def test_the_grip_follows_a_moving_pointer_without_lag_and_never_teleports():
    """Held by a corner and dragged at 2 m/s, the held point keeps within a centimetre of the
    pointer once it has caught up; a pointer thrown 1 m away moves the body only as far as the
    grip's bounded force can in one step."""
    sim, body = floating_crate()
    sim.grab((1.19, 1.09))
    sim.step()
    for k in range(1, 61):
        sim.move((1.19 + 2.0 * sim.dt * k, 1.09))
        sim.step()
        held = body.local_to_world(sim.world.grip.anchor_b)
        if k > 30:
            assert math.hypot(held.x - (1.19 + 2.0 * sim.dt * k), held.y - 1.09) < 0.01, (k, held)
    sim, body = floating_crate()
    sim.grab((1.0, 1.0))
    sim.step()
    sim.move((2.0, 1.0))
    sim.step()
    # 500 N per kg at most: half of a t^2 over 1/120 s is 1.7 cm
    assert 0.005 < body.position.x - 1.0 < 0.018, body.position


def test_a_plank_held_by_its_end_swings_smoothly_even_at_one_substep():
    """The grip's spring is applied once per substep: a long step must not make it overshoot (at
    one substep of 1/120 s a plank held by its end, whose end is a quarter of its mass, jittered
    between -25 and +25 rad/s from one step to the next before the spring softened to fit)."""
    for substeps in (1, 4):
        level = parse_level({
            "format": "splashbox.level/1",
            "world": {"size": [4.0, 2.0]},
            "fluid": {"params": {"substeps": substeps}},
            "colliders": [{"kind": "box", "center": [1.0, 1.0], "size": [0.6, 0.04], "body": "dynamic",
                           "density": 500.0, "id": "plank"}],
        }, "plank")
        sim = Simulation(level)
        body = sim.world.bodies[0].body
        sim.grab((1.29, 1.0))
        spins = []
        for k in range(240):
            sim.move((1.29 + 0.3 * math.sin(k * 0.05), 1.0 + 0.2 * math.sin(k * 0.07)))
            sim.step()
            spins.append(body.angular_velocity)
        reversals = rattles(spins)
        assert reversals == 0 and max(abs(w) for w in spins) < 20.0, (substeps, reversals, max(map(abs, spins)))
