"""One frame of a Simulation: the world, its zones, its colliders and bodies, and the liquid.

Static colliders are turned into triangles once (a cached ``arcade.shape_list``); moving bodies
are drawn from their pymunk transforms every frame; the fluid goes through LiquidRenderer.
Everything is drawn in world metres through an ``arcade.Camera2D`` that matches the Camera.
"""

from __future__ import annotations

import arcade
import numpy as np
import pymunk
from arcade.shape_list import ShapeElementList, create_triangles_filled_with_colors

from game.render.camera import Camera
from game.render.liquid import palette_for, shared_liquid_renderer
from game.render.shapes import fan_triangles, outline_triangles, shape_outline

BACKGROUND = (20, 22, 26, 255)  # the window outside the world
WORLD = (44, 46, 50, 255)
STATIC_FILL = (112, 104, 94, 255)
STATIC_EDGE = (70, 64, 58, 255)
DYNAMIC_FILL = (196, 136, 72, 255)
DYNAMIC_EDGE = (120, 76, 34, 255)
HELD_FILL = (236, 184, 96, 255)
KINEMATIC_FILL = (150, 152, 166, 255)
KINEMATIC_EDGE = (88, 90, 104, 255)
GOAL_EDGE = (96, 200, 120, 255)
GOAL_FILL = (70, 170, 100, 46)
GOAL_LEVEL = (90, 200, 120, 110)
GOAL_MET = (140, 235, 150, 150)
DRAIN_EDGE = (200, 70, 60, 255)
DRAIN_FILL = (170, 50, 40, 70)
GRIP = (255, 240, 200, 255)
LABEL_BACK = (14, 15, 18, 190)
LABEL_FONT = ("DejaVu Sans", "Arial", "calibri")
EDGE_PX = 1.5  # outline width in window pixels
MIN_WALL_PX = 2.0  # a zero-radius segment is drawn this thick


def percent(fraction: float) -> str:
    """A share as the HUD shows it: one decimal below 10 %.

    >>> percent(0.025), percent(0.4)
    ('2.5%', '40%')
    """
    value = 100.0 * fraction
    return f"{value:.1f}%" if abs(value) < 10.0 else f"{value:.0f}%"


def arcade_camera(camera: Camera, pixel_ratio: float = 1.0, render_target=None) -> arcade.Camera2D:
    """An arcade camera that draws world metres where ``camera`` puts them."""
    left, right, bottom, top = camera.visible_world()
    w, h = camera.window_size
    return arcade.Camera2D(
        viewport=arcade.LBWH(0, 0, round(w * pixel_ratio), round(h * pixel_ratio)),
        position=(0.0, 0.0),
        projection=arcade.LRBT(left, right, bottom, top),
        render_target=render_target,
    )


def _triangles_shape(triangles: np.ndarray, color) -> arcade.shape_list.Shape:
    points = [(float(x), float(y)) for x, y in triangles]
    return create_triangles_filled_with_colors(points, [color] * len(points))


class SceneRenderer:
    """Draws ``sim`` (a game.sim.Simulation) through a Camera into the active framebuffer."""

    def __init__(self, ctx, sim):
        self.ctx = ctx
        self.liquid = shared_liquid_renderer(ctx)
        self.reset(sim)

    def reset(self, sim) -> None:
        """Draw another Simulation (a restarted level) with the same GPU resources."""
        self.sim = sim
        self.palette = palette_for(sim.level.fluid.preset)
        self._static: ShapeElementList | None = None
        self._static_scale = None
        goals = [z for z in sim.level.zones if z.kind == "goal"]
        self._goal_index = {id(z): k for k, z in enumerate(goals)}
        self._labels = [arcade.Text("", 0, 0, GOAL_EDGE, 10, font_name=LABEL_FONT, anchor_y="bottom")
                        for _ in goals]

    # -- passes ---------------------------------------------------------------------------
    def draw(self, camera: Camera, look: str = "liquid", pixel_ratio: float = 1.0, render_target=None) -> None:
        """The whole frame but the HUD: world, zones, colliders, bodies, liquid, the grip.

        The target is cleared first (to the world's colour; only the margins around the world are
        then filled again: a software renderer pays for every full-window fill).
        """
        view = arcade_camera(camera, pixel_ratio, render_target)
        view.use()
        self.ctx.active_framebuffer.clear(color=WORLD)
        px = 1.0 / camera.scale  # one window pixel in metres
        w, h = self.sim.level.world.size
        left, right, bottom, top = camera.visible_world()
        for x0, x1, y0, y1 in ((left, 0.0, bottom, top), (w, right, bottom, top), (0.0, w, bottom, 0.0),
                               (0.0, w, h, top)):
            if x1 > x0 and y1 > y0:
                arcade.draw_lrbt_rectangle_filled(x0, x1, y0, y1, BACKGROUND)
        self._draw_zones(px)
        self._static_list(camera.scale).draw()
        self._draw_bodies(px, fill=True)
        p = self.sim.particles
        self.liquid.upload(p.position[: p.count], p.velocity[: p.count])
        self.liquid.draw(camera, self.sim.spacing, self.palette, look, pixel_ratio)
        view.use()  # the liquid passes changed framebuffer, viewport and blending
        self._draw_bodies(px, fill=False)
        self._draw_grip(px)

    def _static_list(self, scale: float) -> ShapeElementList:
        if self._static is None or self._static_scale != scale:
            px = 1.0 / scale
            shapes = ShapeElementList()
            fills, edges = [], []
            for shape, _group in self.sim.world.static_shapes:
                outline = shape_outline(shape, MIN_WALL_PX * 0.5 * px)
                fills.append(fan_triangles(outline))
                edges.append(outline_triangles(outline, EDGE_PX * px))
            if fills:
                shapes.append(_triangles_shape(np.concatenate(fills), STATIC_FILL))
                shapes.append(_triangles_shape(np.concatenate(edges), STATIC_EDGE))
            self._static = shapes
            self._static_scale = scale
        return self._static

    def _draw_zones(self, px: float) -> None:
        report = self.sim.goal_report()
        for zone in self.sim.level.zones:
            (x0, y0), (x1, y1) = zone.min, zone.max
            if zone.kind == "drain":
                arcade.draw_lrbt_rectangle_filled(x0, x1, y0, y1, DRAIN_FILL)
                self._hatch(x0, y0, x1, y1, px)
                arcade.draw_lrbt_rectangle_outline(x0, x1, y0, y1, DRAIN_EDGE, EDGE_PX * px)
                continue
            goal = report[self._goal_index[id(zone)]]
            share = min(goal["fraction"] / goal["target"], 1.0) if goal["target"] > 0 else 1.0
            arcade.draw_lrbt_rectangle_filled(x0, x1, y0, y1, GOAL_FILL)
            if share > 0:
                color = GOAL_MET if goal["met"] else GOAL_LEVEL
                arcade.draw_lrbt_rectangle_filled(x0, x1, y0, y0 + share * (y1 - y0), color)
            arcade.draw_lrbt_rectangle_outline(x0, x1, y0, y1, GOAL_EDGE, 2.0 * EDGE_PX * px)

    @staticmethod
    def _hatch(x0, y0, x1, y1, px) -> None:
        step = 10.0 * px
        lines = []
        k = 0.0
        while k < (x1 - x0) + (y1 - y0):
            # a 45-degree line x - x0 + (y - y0) = k, clipped to the rectangle
            ax, ay = x0 + min(k, x1 - x0), y0 + max(0.0, k - (x1 - x0))
            bx, by = x0 + max(0.0, k - (y1 - y0)), y0 + min(k, y1 - y0)
            lines += [(ax, ay), (bx, by)]
            k += step
        if lines:
            arcade.draw_lines(lines, DRAIN_EDGE, EDGE_PX * px)

    def _draw_bodies(self, px: float, fill: bool) -> None:
        world = self.sim.world
        held = world.held
        for entry in world.bodies:
            kinematic = entry.body.body_type == entry.body.KINEMATIC
            if fill:
                color = KINEMATIC_FILL if kinematic else (HELD_FILL if entry is held else DYNAMIC_FILL)
            else:
                color = KINEMATIC_EDGE if kinematic else DYNAMIC_EDGE
            for shape in entry.shapes:
                outline = shape_outline(shape, MIN_WALL_PX * 0.5 * px)
                if fill:
                    arcade.draw_polygon_filled(outline.tolist(), color)
                else:
                    arcade.draw_polygon_outline(outline.tolist(), color, 2.0 * EDGE_PX * px)
                    if isinstance(shape, pymunk.Circle):  # a spoke shows the spin
                        b = shape.body
                        center = b.local_to_world(shape.offset)
                        rim = b.local_to_world((shape.offset[0] + shape.radius, shape.offset[1]))
                        arcade.draw_line(center.x, center.y, rim.x, rim.y, color, 2.0 * EDGE_PX * px)

    def _draw_grip(self, px: float) -> None:
        world = self.sim.world
        if world.grip is None or world.held is None:
            return
        body = world.held.body
        anchor = body.local_to_world(world.grip.anchor_b)
        target = world.mouse.position
        arcade.draw_line(anchor.x, anchor.y, target.x, target.y, GRIP, 2.0 * px)
        arcade.draw_circle_filled(anchor.x, anchor.y, 4.0 * px, GRIP, num_segments=16)
        arcade.draw_circle_outline(target.x, target.y, 6.0 * px, GRIP, 1.5 * px, num_segments=20)

    def draw_labels(self, camera: Camera) -> None:
        """Each goal's fill level as text above its zone; call with a pixel camera in use."""
        goals = [z for z in self.sim.level.zones if z.kind == "goal"]
        for zone, goal, label in zip(goals, self.sim.goal_report(), self._labels):
            text = f"{goal['id']} {percent(goal['fraction'])} / {percent(goal['target'])}"
            if label.text != text:
                label.text = text
            x, y = camera.world_to_screen((zone.min[0], zone.max[1]))
            label.position = (x + 6, y + 4)
            label.color = GOAL_MET if goal["met"] else GOAL_EDGE
            # a dark backing keeps the label readable over water
            arcade.draw_lrbt_rectangle_filled(x + 2, x + 10 + label.content_width, y + 1,
                                              y + 6 + label.content_height, LABEL_BACK)
            label.draw()
