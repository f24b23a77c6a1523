"""The fluid drawn as a liquid: screen-space metaballs from soft particle splats.

Once per frame the particle positions and speeds go to the GPU in one ``buffer.write`` (numpy
does the packing, no per-particle Python). Then, for the ``liquid`` look:

1. splat: each particle is a point sprite with a gaussian falloff, ``w = exp(-4 r^2)`` for
   ``r`` in [0, 1] of the splat radius, added (blend ONE, ONE) into a half-float offscreen field:
   ``R += w`` (how much fluid covers the pixel), ``G += w * speed``;
2. surface: a pass over the particles' bounding box reads the field and keeps the pixels where the coverage exceeds a
   threshold (a metaball iso-surface), anti-aliased over one pixel with ``fwidth``; the colour runs
   from the preset's surface colour to its deep colour with the coverage (thin films are light,
   the bulk is deep) and toward its foam colour with the mean speed ``G / R``.

The ``circles`` look is the thesis' one: every particle a disc whose opacity fades from its centre,
drawn straight onto the target with ordinary alpha blending.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from arcade.gl import BufferDescription
from pyglet.gl import GL_PROGRAM_POINT_SIZE

SPLAT_RADIUS = 1.6  # splat radius, in particle spacings: neighbours overlap into one surface
THRESHOLD = 0.45  # coverage of the surface; an isolated particle peaks at 1
CIRCLE_RADIUS = 0.7  # thesis look: disc radius in spacings
FIELD_SCALE = 0.5  # the field's resolution relative to the target: a quarter of the splat work, and
# its bilinear filtering keeps the surface smooth at full resolution
MIN_POINT_PX = 3.0
FLOATS_PER_PARTICLE = 3  # x, y, speed


@dataclass(frozen=True)
class Palette:
    """Colours of a fluid preset (0..1 RGB) and the speed (m/s) at which it is all foam."""

    surface: tuple[float, float, float]
    deep: tuple[float, float, float]
    foam: tuple[float, float, float]
    foam_speed: float
    opacity: float = 0.9


PALETTES = {
    "water": Palette((0.36, 0.68, 0.95), (0.07, 0.30, 0.70), (0.85, 0.95, 1.0), 2.5),
    "honey": Palette((0.98, 0.74, 0.25), (0.70, 0.36, 0.03), (1.0, 0.92, 0.62), 1.0, 0.95),
}


def palette_for(preset: str) -> Palette:
    """The palette of a preset; unknown presets are drawn as water."""
    return PALETTES.get(preset, PALETTES["water"])


SPLAT_VERTEX = """
#version 330
uniform vec2 u_scale;       // world (m) to clip space: clip = pos * u_scale + u_offset
uniform vec2 u_offset;
uniform float u_point_size; // splat diameter in pixels of the target
in vec2 in_pos;
in float in_speed;
out float v_speed;
void main() {
    gl_Position = vec4(in_pos * u_scale + u_offset, 0.0, 1.0);
    gl_PointSize = u_point_size;
    v_speed = in_speed;
}
"""

SPLAT_FRAGMENT = """
#version 330
in float v_speed;
out vec4 f_field;
void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    float r2 = dot(d, d);
    if (r2 > 1.0) discard;
    float w = exp(-4.0 * r2);
    f_field = vec4(w, w * v_speed, 0.0, 0.0);
}
"""

SURFACE_VERTEX = """
#version 330
in vec2 in_vert;
void main() {
    gl_Position = vec4(in_vert, 0.0, 1.0);
}
"""

SURFACE_FRAGMENT = """
#version 330
uniform sampler2D u_field;
uniform vec4 u_viewport;    // x, y, width, height of the target viewport (pixels)
uniform float u_threshold;
uniform vec3 u_surface;
uniform vec3 u_deep;
uniform vec3 u_foam;
uniform float u_foam_speed;
uniform float u_opacity;
out vec4 f_color;
void main() {
    vec2 uv = (gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw;
    vec2 field = texture(u_field, uv).rg;
    float coverage = field.r;
    float edge = max(fwidth(coverage), 1e-3);
    float inside = smoothstep(u_threshold - edge, u_threshold + edge, coverage);
    if (inside <= 0.0) discard;
    float speed = field.g / max(coverage, 1e-4);
    float depth = clamp((coverage - u_threshold) / (3.0 * u_threshold), 0.0, 1.0);
    vec3 color = mix(u_surface, u_deep, depth);
    color = mix(color, u_foam, 0.8 * clamp(speed / u_foam_speed, 0.0, 1.0));
    // a light rim along the surface
    float rim = 1.0 - smoothstep(u_threshold, 1.5 * u_threshold, coverage);
    color = mix(color, u_foam, 0.35 * rim);
    f_color = vec4(color, inside * u_opacity);
}
"""

CIRCLE_FRAGMENT = """
#version 330
uniform vec3 u_surface;
uniform vec3 u_foam;
uniform float u_foam_speed;
in float v_speed;
out vec4 f_color;
void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    float r = length(d);
    if (r > 1.0) discard;
    vec3 color = mix(u_surface, u_foam, 0.8 * clamp(v_speed / u_foam_speed, 0.0, 1.0));
    f_color = vec4(color, 1.0 - r);
}
"""


def pack_particles(position: np.ndarray, velocity: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Interleave ``x, y, speed`` as float32 rows, the vertex layout of the splat buffer.

    >>> pack_particles(np.array([[1.0, 2.0]]), np.array([[3.0, 4.0]]))
    array([[1., 2., 5.]], dtype=float32)
    """
    n = len(position)
    if out is None or len(out) < n:
        out = np.empty((n, FLOATS_PER_PARTICLE), dtype=np.float32)
    rows = out[:n]
    rows[:, 0:2] = position
    np.hypot(velocity[:, 0], velocity[:, 1], out=rows[:, 2], casting="same_kind")
    return rows


class LiquidRenderer:
    """Draws particle arrays as a liquid (or as fading circles) into the active framebuffer.

    ``ctx`` is the window's ``arcade.gl`` context. The renderer keeps one vertex buffer (grown
    by doubling) and one offscreen field texture, ``field_scale`` times the size of the target
    (remade on resize).
    """

    def __init__(self, ctx, capacity: int = 4096, field_scale: float = FIELD_SCALE):
        self.ctx = ctx
        self.field_scale = field_scale
        self.splat_program = ctx.program(vertex_shader=SPLAT_VERTEX, fragment_shader=SPLAT_FRAGMENT)
        self.circle_program = ctx.program(vertex_shader=SPLAT_VERTEX, fragment_shader=CIRCLE_FRAGMENT)
        self.surface_program = ctx.program(vertex_shader=SURFACE_VERTEX, fragment_shader=SURFACE_FRAGMENT)
        # the surface pass covers the particles' bounding box only, not the whole window
        self.cover_buffer = ctx.buffer(reserve=4 * 2 * 4, usage="stream")
        self.cover = ctx.geometry([BufferDescription(self.cover_buffer, "2f", ["in_vert"])],
                                  mode=ctx.TRIANGLE_STRIP)
        self.bounds = None  # (x0, y0, x1, y1) of this frame's particles, world m
        self.max_point_size = float(ctx.info.POINT_SIZE_RANGE[1])
        self.capacity = 0
        self.buffer = None
        self.geometry = None
        self._staging = np.empty((0, FLOATS_PER_PARTICLE), dtype=np.float32)
        self._reserve(capacity)
        self.field = None
        self.field_size = (0, 0)
        self.count = 0

    def _reserve(self, count: int) -> None:
        if count <= self.capacity:
            return
        capacity = max(count, 2 * self.capacity, 1024)
        self.buffer = self.ctx.buffer(reserve=capacity * FLOATS_PER_PARTICLE * 4, usage="stream")
        self.geometry = self.ctx.geometry(
            [BufferDescription(self.buffer, "2f 1f", ["in_pos", "in_speed"])], mode=self.ctx.POINTS)
        self._staging = np.empty((capacity, FLOATS_PER_PARTICLE), dtype=np.float32)
        self.capacity = capacity

    def upload(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Copy this frame's particles (world m, m/s) to the GPU in one write."""
        n = len(position)
        self._reserve(n)
        self.count = n
        if n:
            rows = pack_particles(position, velocity, self._staging)
            self.buffer.write(rows)
            lo = rows[:, 0:2].min(axis=0)
            hi = rows[:, 0:2].max(axis=0)
            self.bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def _field_for(self, size: tuple[int, int]):
        if self.field is None or self.field_size != size:
            ctx = self.ctx
            texture = ctx.texture(size, components=2, dtype="f2", filter=(ctx.LINEAR, ctx.LINEAR))
            self.field = ctx.framebuffer(color_attachments=[texture])
            self.field_size = size
        return self.field

    def draw(self, camera, spacing: float, palette: Palette, look: str = "liquid", pixel_ratio: float = 1.0) -> None:
        """Draw the uploaded particles through ``camera`` into the active framebuffer.

        The active framebuffer's viewport must cover the camera's window (``pixel_ratio`` is its
        pixels per window unit).
        """
        if self.count == 0:
            return
        ctx = self.ctx
        target = ctx.active_framebuffer
        viewport = ctx.viewport
        scale, offset = camera.clip_transform()
        px_per_m = camera.scale * pixel_ratio
        if look == "circles":
            diameter = 2.0 * CIRCLE_RADIUS * spacing * px_per_m
            program = self.circle_program
            self._set_transform(program, scale, offset, diameter)
            program["u_surface"] = palette.surface
            program["u_foam"] = palette.foam
            program["u_foam_speed"] = palette.foam_speed
            ctx.enable(ctx.BLEND, GL_PROGRAM_POINT_SIZE)
            ctx.blend_func = ctx.BLEND_DEFAULT
            self.geometry.render(program, mode=ctx.POINTS, vertices=self.count)
            return

        size = (max(1, round(viewport[2] * self.field_scale)), max(1, round(viewport[3] * self.field_scale)))
        field = self._field_for(size)
        field.use()
        field.clear(color=(0.0, 0.0, 0.0, 0.0))
        program = self.splat_program
        self._set_transform(program, scale, offset, 2.0 * SPLAT_RADIUS * spacing * px_per_m * size[0] / viewport[2])
        ctx.enable(ctx.BLEND, GL_PROGRAM_POINT_SIZE)
        ctx.blend_func = ctx.BLEND_ADDITIVE
        self.geometry.render(program, mode=ctx.POINTS, vertices=self.count)

        target.use()
        ctx.viewport = viewport
        ctx.blend_func = ctx.BLEND_DEFAULT
        surface = self.surface_program
        surface["u_viewport"] = tuple(float(v) for v in viewport)
        surface["u_threshold"] = THRESHOLD
        surface["u_surface"] = palette.surface
        surface["u_deep"] = palette.deep
        surface["u_foam"] = palette.foam
        surface["u_foam_speed"] = palette.foam_speed
        surface["u_opacity"] = palette.opacity
        field.color_attachments[0].use(0)
        surface["u_field"] = 0
        # the field is zero farther than a splat radius from every particle
        reach = max(SPLAT_RADIUS * spacing, MIN_POINT_PX / (self.field_scale * px_per_m))
        x0, y0, x1, y1 = self.bounds
        corners = np.array([[x0 - reach, y0 - reach], [x1 + reach, y0 - reach],
                            [x0 - reach, y1 + reach], [x1 + reach, y1 + reach]])
        clip = np.clip(corners * np.array(scale) + np.array(offset), -1.0, 1.0).astype(np.float32)
        self.cover_buffer.write(clip)
        self.cover.render(surface)

    def _set_transform(self, program, scale, offset, diameter: float) -> None:
        program["u_scale"] = scale
        program["u_offset"] = offset
        program["u_point_size"] = float(min(max(diameter, MIN_POINT_PX), self.max_point_size))


_SHARED: dict = {}  # context -> LiquidRenderer; one entry per window the process opens


def shared_liquid_renderer(ctx) -> LiquidRenderer:
    """One LiquidRenderer per OpenGL context: its shaders and buffers are made once, however many
    levels are opened in the window."""
    renderer = _SHARED.get(ctx)
    if renderer is None:
        renderer = _SHARED[ctx] = LiquidRenderer(ctx)
    return renderer
