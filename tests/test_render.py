"""Rendering, headless: the camera fits the world, the liquid lands where the particles are and
nowhere else, bodies are drawn where pymunk has them, and ``splashbox render`` writes a PNG."""

from __future__ import annotations

import os

os.environ["ARCADE_HEADLESS"] = "1"  # before arcade is imported: no display needed

import arcade  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import run_cli  # noqa: E402
from PIL import Image  # noqa: E402

from game.cli import main  # noqa: E402
from game.level import parse_level  # noqa: E402
from game.render.camera import MARGIN_PX, Camera  # noqa: E402
from game.render.liquid import pack_particles  # noqa: E402
from game.render.offscreen import render_image  # noqa: E402
from game.render.scene import DYNAMIC_FILL, STATIC_FILL, WORLD, arcade_camera  # noqa: E402
from game.sim import Simulation  # noqa: E402

SIZE = (400, 260)
SPACING = 0.04


@pytest.fixture(scope="module")
def window():
    win = arcade.Window(320, 240, "test", visible=False)
    yield win
    win.close()


def tank(preset="water", colliders=(), block=((0.1, 0.0), (0.5, 0.3))):
    return parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [1.2, 0.6]},
        "fluid": {"preset": preset, "spacing": SPACING},
        "emitters": [{"kind": "block", "min": list(block[0]), "max": list(block[1])}],
        "colliders": list(colliders),
    })


def pixels(image: Image.Image) -> np.ndarray:
    """The image as an int array indexed [y, x] with y up, as window coordinates are."""
    return np.asarray(image, dtype=np.int32)[::-1]


def watery(rgb: np.ndarray) -> np.ndarray:
    return (rgb[..., 2] - rgb[..., 0] > 60) & (rgb[..., 2] > rgb[..., 1])


def amber(rgb: np.ndarray) -> np.ndarray:
    return (rgb[..., 0] - rgb[..., 2] > 60) & (rgb[..., 0] > rgb[..., 1])


def particle_pixels(sim, camera):
    n = sim.particles.count
    return camera.project(sim.particles.position[:n])


def distance_to_particles(sim, camera, shape):
    """For every pixel centre, the distance (pixels) to the nearest particle."""
    h, w = shape
    ys, xs = np.mgrid[0:h, 0:w]
    centres = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], axis=1)
    pts = particle_pixels(sim, camera)
    best = np.full(len(centres), np.inf)
    for p in pts:  # the test may loop; the renderer may not
        best = np.minimum(best, np.hypot(centres[:, 0] - p[0], centres[:, 1] - p[1]))
    return best.reshape(h, w)


# -- the camera ---------------------------------------------------------------------------


@pytest.mark.parametrize("window_size", [(800, 600), (1920, 400), (300, 900), (641, 479)])
def test_the_camera_fits_the_whole_world_centred_and_undistorted(window_size):
    cam = Camera((4.0, 2.5), window_size)
    left, bottom, width, height = cam.world_rect()
    w, h = window_size
    assert left >= cam.margin - 1e-9 and bottom >= cam.margin - 1e-9
    assert left + width <= w - cam.margin + 1e-9 and bottom + height <= h - cam.margin - cam.top + 1e-9
    # one side touches its margins (the world is as large as it can be), the other is centred
    touches_x = abs(width - (w - 2 * cam.margin)) < 1e-6
    touches_y = abs(height - (h - 2 * cam.margin - cam.top)) < 1e-6
    assert touches_x or touches_y
    if touches_y:
        assert abs(left - (w - width - left)) < 1e-6
    assert abs(width / height - 4.0 / 2.5) < 1e-9
    for point in [(0.0, 0.0), (4.0, 2.5), (1.3, 0.7)]:
        back = cam.screen_to_world(cam.world_to_screen(point))
        assert np.allclose(back, point)


def test_the_arcade_camera_draws_world_points_where_the_camera_puts_them(window):
    ctx = window.ctx
    target = ctx.framebuffer(color_attachments=[ctx.texture(SIZE, components=4)])
    cam = Camera((1.2, 0.6), SIZE, top=MARGIN_PX)
    target.use()
    target.clear(color=(0, 0, 0, 255))
    arcade_camera(cam, render_target=target).use()
    arcade.draw_lrbt_rectangle_filled(0.30, 0.34, 0.20, 0.24, (255, 0, 0, 255))
    image = np.frombuffer(target.read(components=4), dtype=np.uint8).reshape(SIZE[1], SIZE[0], 4)
    ctx.screen.use()
    red = np.argwhere(image[..., 0] > 200)
    x, y = cam.world_to_screen((0.32, 0.22))
    assert len(red) > 0
    cy, cx = red.mean(axis=0)
    assert abs(cx + 0.5 - x) < 1.0 and abs(cy + 0.5 - y) < 1.0


# -- the liquid ---------------------------------------------------------------------------


def test_packing_puts_each_particles_speed_beside_its_position():
    position = np.array([[0.5, 0.25], [1.0, 2.0]])
    velocity = np.array([[3.0, -4.0], [0.0, 0.0]])
    rows = pack_particles(position, velocity)
    assert rows.dtype == np.float32 and rows.shape == (2, 3)
    assert np.allclose(rows, [[0.5, 0.25, 5.0], [1.0, 2.0, 0.0]])


@pytest.mark.parametrize("look, size", [("liquid", SIZE), ("circles", SIZE), ("liquid", (180, 420))])
def test_water_is_drawn_where_the_particles_are_and_nowhere_else(window, look, size):
    sim = Simulation(tank())
    sim.step()
    image = render_image(sim, size, look=look, labels=False)
    rgb = pixels(image)
    cam = Camera((1.2, 0.6), size, top=MARGIN_PX)
    px = particle_pixels(sim, cam)
    wet = watery(rgb)
    at_particles = wet[px[:, 1].astype(int), px[:, 0].astype(int)]
    assert at_particles.mean() > 0.97, at_particles.mean()
    distance = distance_to_particles(sim, cam, wet.shape)
    spacing_px = SPACING * cam.scale
    far = distance > 2.0 * spacing_px
    assert far.sum() > 0.5 * far.size  # the test looks at most of the picture
    assert not wet[far].any(), np.argwhere(wet & far)[:5]
    # the water is one surface, not dots: the gaps between neighbours are filled too
    if look == "liquid":
        inside = distance < 0.75 * spacing_px
        assert wet[inside].mean() > 0.99
    # away from the water, inside the world, the world's own colour
    left, bottom, width, height = cam.world_rect()
    ys, xs = np.mgrid[0 : rgb.shape[0], 0 : rgb.shape[1]]
    in_world = (xs > left + 2) & (xs < left + width - 2) & (ys > bottom + 2) & (ys < bottom + height - 2)
    dry = rgb[far & ~wet & in_world]
    assert np.median(np.abs(dry - np.array(WORLD[:3])).sum(axis=1)) < 20


def test_honey_is_amber_not_blue(window):
    sim = Simulation(tank(preset="honey"))
    sim.step()
    rgb = pixels(render_image(sim, SIZE, labels=False))
    cam = Camera((1.2, 0.6), SIZE, top=MARGIN_PX)
    px = particle_pixels(sim, cam).astype(int)
    assert amber(rgb[px[:, 1], px[:, 0]]).mean() > 0.97
    assert not watery(rgb).any()


def test_fast_water_is_lighter_than_still_water(window):
    sim = Simulation(tank())
    sim.step()
    cam = Camera((1.2, 0.6), SIZE, top=MARGIN_PX)
    px = particle_pixels(sim, cam).astype(int)
    still = pixels(render_image(sim, SIZE, labels=False))[px[:, 1], px[:, 0]].sum(axis=1).mean()
    sim.particles.velocity[: sim.particles.count] = (3.0, 0.0)  # the speed is all the renderer reads
    fast = pixels(render_image(sim, SIZE, labels=False))[px[:, 1], px[:, 0]].sum(axis=1).mean()
    assert fast > still + 60, (still, fast)


def test_a_body_is_drawn_at_its_pymunk_position(window):
    crate = {"kind": "box", "center": [0.9, 0.4], "size": [0.12, 0.12], "body": "dynamic", "density": 500.0}
    sim = Simulation(tank(colliders=[crate]))
    cam = Camera((1.2, 0.6), SIZE, top=MARGIN_PX)

    def body_colour_at(point):
        rgb = pixels(render_image(sim, SIZE, labels=False))
        x, y = cam.world_to_screen(point)
        return np.abs(rgb[int(y), int(x)] - np.array(DYNAMIC_FILL[:3])).sum() < 30

    assert body_colour_at((0.9, 0.4))
    sim.world.bodies[0].body.position = (0.75, 0.45)
    assert body_colour_at((0.75, 0.45))
    assert not body_colour_at((0.9 + 0.05, 0.4))  # the old place is empty now


def test_a_goal_zone_fills_up_with_its_share_of_the_target_and_a_drain_is_red(window):
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [1.2, 0.6]},
        "fluid": {"spacing": SPACING},
        # two equal blocks, one in the goal: the goal holds half the water, its target is all of it
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.4, 0.08]},
                     {"kind": "block", "min": [0.6, 0.0], "max": [1.0, 0.08]}],
        "zones": [{"kind": "goal", "id": "left", "min": [0.0, 0.0], "max": [0.4, 0.6], "target": 1.0},
                  {"kind": "drain", "min": [1.1, 0.4], "max": [1.2, 0.6]}],
    })
    sim = Simulation(level)
    sim.step()
    share = sim.goal_report()[0]["fraction"]
    assert 0.45 < share < 0.55
    rgb = pixels(render_image(sim, SIZE, labels=False))
    cam = Camera((1.2, 0.6), SIZE, top=MARGIN_PX)

    def at(point):
        x, y = cam.world_to_screen(point)
        return rgb[int(y), int(x)]

    below, above = at((0.2, 0.6 * share - 0.08)), at((0.2, 0.6 * share + 0.08))
    assert below[1] > above[1] + 30, (below, above)  # filled up to its share, greener below the line
    assert above[1] > WORLD[1] + 10  # the empty part of a goal is still tinted
    drain = at((1.15, 0.5))
    assert drain[0] > drain[1] + 30 and drain[0] > WORLD[0] + 20, drain


# -- the render command -------------------------------------------------------------------


def test_render_writes_a_png_of_the_level(tmp_path, write_level):
    level = write_level({
        "world": {"size": [1.2, 0.6]}, "fluid": {"spacing": SPACING},
        "emitters": [{"kind": "block", "min": [0.1, 0.0], "max": [0.5, 0.3]}],
        "zones": [{"kind": "goal", "id": "cup", "min": [0.8, 0.0], "max": [1.2, 0.3], "target": 0.2}],
    })
    out = tmp_path / "frame.png"
    proc = run_cli("render", level, "--seconds", "0.05", "-o", out, "--width", "320", "--height", "180")
    assert proc.returncode == 0, proc.stderr
    image = Image.open(out)
    assert image.format == "PNG" and image.size == (320, 180)
    rgb = np.asarray(image.convert("RGB"), dtype=np.int32)
    assert watery(rgb).sum() > 0.05 * rgb.shape[0] * rgb.shape[1]
    # a closed world: its walls frame it, in the colour of the static colliders
    assert np.abs(rgb[0, 0] - np.array(STATIC_FILL[:3])).sum() < 10
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically: no temporary file left


def test_render_bad_input_is_one_line_and_exit_2(tmp_path, write_level, capsys):
    level = write_level({"world": {"size": [1.0, 0.5]},
                         "emitters": [{"kind": "block", "min": [0, 0], "max": [0.2, 0.2]}]})
    cases = [
        (["render", str(tmp_path / "missing.json"), "-o", str(tmp_path / "a.png")], "missing.json"),
        (["render", str(level), "-o", str(tmp_path / "no" / "such" / "a.png")], "no such folder"),
        (["render", str(level), "-o", str(tmp_path / "a.jpg")], ".png"),
        (["render", str(level), "-o", str(tmp_path / "a.png"), "--look", "sketch"], "--look"),
        (["render", str(level), "-o", str(tmp_path / "a.png"), "--width", "100000"], "--width"),
        (["render", str(level), "-o", str(tmp_path / "a.png"), "--seconds", "-1"], "--seconds"),
    ]
    for argv, words in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], err
    assert not (tmp_path / "a.png").exists()


@pytest.mark.parametrize("name", ["game.render.camera", "game.render.shapes", "game.render.liquid",
                                  "game.render.scene", "game.app.clock", "game.app.campaign", "game.app.hud"])
def test_docstring_examples_hold(name):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(name))
    assert result.attempted > 0 and result.failed == 0
