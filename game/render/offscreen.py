"""Pictures without a window: a Simulation's current frame drawn into an offscreen framebuffer.

``splashbox render`` and the tests use this; it draws with the same SceneRenderer as the game.
With ``ARCADE_HEADLESS=1`` set before arcade is imported, arcade makes an EGL context with no
display (Mesa's llvmpipe renders on the CPU where there is no GPU).
"""

from __future__ import annotations

import io

import arcade
from PIL import Image

from game.render.camera import MARGIN_PX, Camera
from game.render.scene import SceneRenderer


def ensure_window() -> arcade.Window:
    """The current arcade window, or a small hidden one that only provides the OpenGL context."""
    try:
        return arcade.get_window()
    except RuntimeError:
        return arcade.Window(64, 64, "Splashbox", visible=False)


def render_image(sim, size: tuple[int, int], look: str = "liquid", labels: bool = True) -> Image.Image:
    """The frame of ``sim`` at ``size`` pixels, as an RGB image (top row first)."""
    window = ensure_window()
    ctx = window.ctx
    width, height = size
    target = ctx.framebuffer(color_attachments=[ctx.texture((width, height), components=4)])
    try:
        camera = Camera(sim.level.world.size, (width, height), top=MARGIN_PX)
        scene = SceneRenderer(ctx, sim)
        scene.draw(camera, look=look, render_target=target)
        if labels:
            arcade.Camera2D(render_target=target).use()
            scene.draw_labels(camera)
        ctx.finish()
        pixels = target.read(components=4)
    finally:
        ctx.screen.use()
    image = Image.frombytes("RGBA", (width, height), pixels).transpose(Image.Transpose.FLIP_TOP_BOTTOM)
    return image.convert("RGB")


def png_bytes(image: Image.Image) -> bytes:
    out = io.BytesIO()
    image.save(out, format="PNG", optimize=True)
    return out.getvalue()
