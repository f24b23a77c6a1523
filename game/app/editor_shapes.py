"""What the editor draws, as triangles in world metres (numpy only, no OpenGL): the items of a
level, the grid, handles and the shapes the tools are drawing.

Every function returns a list of ``(triangles, colour)``: ``triangles`` a (3k, 2) array of vertices,
three per triangle. The editor packs whole lists into one vertex buffer, so a level with hundreds
of colliders is one draw call.

>>> from game.level import Collider
>>> parts = item_triangles(Collider("box", center=(1.0, 1.0), size=(0.5, 0.2)), px=0.01)
>>> [len(t) for t, _ in parts]  # the fill (2 triangles) and the outline (2 per edge)
[6, 24]
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from game.app.editor_model import box_corners, stream_tip, stream_unit
from game.level import BlockEmitter, Collider, Oscillate, StreamEmitter, Zone
from game.render.scene import (
    DRAIN_EDGE,
    DRAIN_FILL,
    DYNAMIC_EDGE,
    DYNAMIC_FILL,
    GOAL_EDGE,
    GOAL_FILL,
    KINEMATIC_EDGE,
    KINEMATIC_FILL,
    MIN_WALL_PX,
    STATIC_EDGE,
    STATIC_FILL,
)
from game.render.shapes import fan_triangles, outline_triangles, ring, stadium

EDGE_PX = 1.5
WATER_FILL = (70, 140, 230, 90)
WATER_EDGE = (110, 170, 245, 255)
STREAM_FILL = (90, 160, 240, 120)
STREAM_EDGE = (140, 195, 250, 255)
GRID_MINOR = (255, 255, 255, 14)
GRID_MAJOR = (255, 255, 255, 34)
WORLD_EDGE = (180, 184, 192, 255)
SELECTED = (255, 214, 90, 255)
PROBLEM = (240, 70, 60, 255)
HANDLE = (255, 244, 214, 255)
HANDLE_EDGE = (40, 36, 30, 255)
PREVIEW = (255, 214, 90, 200)
MOTION = (200, 204, 230, 160)
FILLS = {"static": (STATIC_FILL, STATIC_EDGE), "dynamic": (DYNAMIC_FILL, DYNAMIC_EDGE),
         "kinematic": (KINEMATIC_FILL, KINEMATIC_EDGE)}

Parts = list[tuple[np.ndarray, tuple]]


def rect_triangles(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def line_triangles(points: Sequence, width: float) -> np.ndarray:
    """An open polyline of ``width`` as quads (two triangles per piece)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return np.zeros((0, 2))
    a, b = pts[:-1], pts[1:]
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / length[:, None] * (0.5 * width)
    return np.stack([a - n, b - n, b + n, a - n, b + n, a + n], axis=1).reshape(-1, 2)


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def triangulate(points: Sequence) -> np.ndarray:
    """Triangles filling a simple polygon (concave too), by clipping ears; a polygon that is not
    simple (it crosses itself while being edited) is filled as a fan instead.

    >>> len(triangulate([(0, 0), (2, 0), (2, 2), (1, 1), (0, 2)]))  # a concave pentagon
    9
    """
    pts = [(float(x), float(y)) for x, y in points]
    n = len(pts)
    if n < 3:
        return np.zeros((0, 2))
    area = sum(pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1] for i in range(n))
    order = list(range(n)) if area >= 0 else list(range(n - 1, -1, -1))
    out: list[tuple[float, float]] = []
    while len(order) > 3:
        m = len(order)
        for k in range(m):
            i0, i1, i2 = order[k - 1], order[k], order[(k + 1) % m]
            a, b, c = pts[i0], pts[i1], pts[i2]
            if _cross(a, b, c) <= 1e-15:
                continue
            blocked = False
            for j in order:
                if j in (i0, i1, i2):
                    continue
                p = pts[j]
                if _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0:
                    blocked = True
                    break
            if not blocked:
                out += [a, b, c]
                del order[k]
                break
        else:
            return fan_triangles(np.asarray(pts))
    out += [pts[i] for i in order]
    return np.asarray(out, dtype=np.float64)


def arc_segments(radius: float, px: float, lowest: int = 12, highest: int = 72) -> int:
    """How many pieces a circle of ``radius`` needs to look round: one per ~5 window pixels of
    its rim (a small circle far away is a few dozen triangles, not hundreds)."""
    return int(min(max(2.0 * math.pi * radius / (5.0 * px), lowest), highest))


def collider_outline(c: Collider, px: float) -> np.ndarray:
    """The outline of a collider (K, 2), a segment's thickened to at least a couple of pixels."""
    if c.kind == "segment":
        radius = max(c.radius or 0.0, MIN_WALL_PX * 0.5 * px)
        return stadium(c.a, c.b, radius, max(arc_segments(radius, px, 4, 48) // 2, 2))
    if c.kind == "circle":
        return ring(c.center, c.radius, arc_segments(c.radius, px))
    if c.kind == "box":
        return np.asarray(box_corners(c), dtype=np.float64)
    return np.asarray(c.points, dtype=np.float64)


def item_outline(item, px: float) -> np.ndarray:
    """The closed outline of any item (K, 2)."""
    if isinstance(item, Collider):
        return collider_outline(item, px)
    if isinstance(item, StreamEmitter):
        tip = stream_tip(item)
        return stadium(item.position, tip, 0.5 * item.width)
    (x0, y0), (x1, y1) = item.min, item.max
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def hatch_triangles(x0: float, y0: float, x1: float, y1: float, px: float) -> np.ndarray:
    """A drain's 45-degree hatching, clipped to its rectangle."""
    step = 10.0 * px
    lines = []
    k = step
    w, h = x1 - x0, y1 - y0
    while k < w + h:
        a = (x0 + min(k, w), y0 + max(0.0, k - w))
        b = (x0 + max(0.0, k - h), y0 + min(k, h))
        lines.append(line_triangles([a, b], EDGE_PX * px))
        k += step
        if len(lines) > 2000:
            break
    return np.concatenate(lines) if lines else np.zeros((0, 2))


def stream_triangles(item: StreamEmitter, px: float) -> Parts:
    """A stream: a band as wide as the stream along its arrow, the nozzle across it, an arrow head."""
    p = np.asarray(item.position, dtype=np.float64)
    tip = np.asarray(stream_tip(item), dtype=np.float64)
    u = np.asarray(stream_unit(item))
    n = np.array([-u[1], u[0]])
    half = 0.5 * item.width
    head = max(10.0 * px, 0.6 * half)
    body = line_triangles([p, tip - u * head * 0.5], max(item.width, 2.0 * px))
    nozzle = line_triangles([p - n * half, p + n * half], 3.0 * EDGE_PX * px)
    arrow = np.array([tip, tip - u * head * 1.5 + n * head, tip - u * head * 1.5 - n * head])
    return [(body, STREAM_FILL), (nozzle, STREAM_EDGE), (arrow, STREAM_EDGE)]


def item_triangles(item, px: float) -> Parts:
    """The fill and outline of one item; ``px`` is one window pixel in metres."""
    edge = EDGE_PX * px
    if isinstance(item, Collider):
        fill, line = FILLS.get(item.body, FILLS["static"])
        outline = collider_outline(item, px)
        body = triangulate(outline) if item.kind == "polygon" else fan_triangles(outline)
        parts = [(body, fill), (outline_triangles(outline, edge), line)]
        if item.kind == "circle" and item.body != "static":  # a spoke shows the angle
            x, y = item.center
            parts.append((line_triangles([(x, y), (x + item.radius, y)], edge), line))
        return parts
    if isinstance(item, StreamEmitter):
        return stream_triangles(item, px)
    (x0, y0), (x1, y1) = item.min, item.max
    rect = rect_triangles(x0, y0, x1, y1)
    outline = item_outline(item, px)
    if isinstance(item, BlockEmitter):
        return [(rect, WATER_FILL), (outline_triangles(outline, edge), WATER_EDGE)]
    if isinstance(item, Zone) and item.kind == "drain":
        return [(rect, DRAIN_FILL), (hatch_triangles(x0, y0, x1, y1, px), DRAIN_EDGE),
                (outline_triangles(outline, edge), DRAIN_EDGE)]
    return [(rect, GOAL_FILL), (outline_triangles(outline, 2.0 * edge), GOAL_EDGE)]


def highlight_triangles(item, px: float, color=SELECTED) -> Parts:
    """A thick outline around an item (the selection, or the item a problem is about)."""
    return [(outline_triangles(item_outline(item, px), 3.0 * px), color)]


def motion_triangles(item, px: float) -> Parts:
    """The path of an oscillating kinematic body: a line from one end of its swing to the other."""
    if not isinstance(item, Collider) or not isinstance(item.motion, Oscillate):
        return []
    from game.app.editor_model import anchor_of, polygon_centroid

    center = polygon_centroid(item.points) if item.kind == "polygon" else anchor_of(item)
    ax, ay = item.motion.axis
    length = math.hypot(ax, ay)
    if length == 0:
        return []
    dx, dy = ax / length * item.motion.amplitude, ay / length * item.motion.amplitude
    a, b = (center[0] - dx, center[1] - dy), (center[0] + dx, center[1] + dy)
    return [(line_triangles([a, b], 2.0 * px), MOTION),
            (fan_triangles(ring(a, 3.0 * px, 12)), MOTION), (fan_triangles(ring(b, 3.0 * px, 12)), MOTION)]


def handle_triangles(points: Sequence, px: float, size_px: float = 5.0) -> Parts:
    """Small squares at the handle points."""
    if not len(points):
        return []
    s, e = size_px * px, (size_px - 1.5) * px
    outer = np.concatenate([rect_triangles(x - s, y - s, x + s, y + s) for x, y in points])
    inner = np.concatenate([rect_triangles(x - e, y - e, x + e, y + e) for x, y in points])
    return [(outer, HANDLE_EDGE), (inner, HANDLE)]


def grid_triangles(view: tuple[float, float, float, float], world_size, step: float, px: float) -> Parts:
    """Grid lines over the visible part of the world: every ``step`` m when they are at least 8
    pixels apart (else every 5 or 25 steps), and a brighter line every metre."""
    left, right, bottom, top = view
    w, h = world_size
    x0, x1, y0, y1 = max(left, 0.0), min(right, w), max(bottom, 0.0), min(top, h)
    if x1 <= x0 or y1 <= y0:
        return []
    spacing = step
    while spacing / px < 8.0:
        spacing *= 5.0
    minor, major = [], []
    for axis_lo, axis_hi, lo, hi, vertical in ((x0, x1, y0, y1, True), (y0, y1, x0, x1, False)):
        k = math.ceil(axis_lo / spacing - 1e-9)
        while k * spacing <= axis_hi + 1e-9:
            v = k * spacing
            a, b = ((v, lo), (v, hi)) if vertical else ((lo, v), (hi, v))
            metre = abs(v - round(v)) < 1e-9
            (major if metre else minor).append(line_triangles([a, b], px))
            k += 1
            if len(minor) + len(major) > 4000:
                break
    parts: Parts = []
    if minor:
        parts.append((np.concatenate(minor), GRID_MINOR))
    if major:
        parts.append((np.concatenate(major), GRID_MAJOR))
    return parts


def pack(parts: Parts) -> tuple[np.ndarray, np.ndarray]:
    """All the parts as one vertex array (N, 2) and one colour array (N, 4)."""
    parts = [(t, c) for t, c in parts if len(t)]
    if not parts:
        return np.zeros((0, 2), dtype=np.float32), np.zeros((0, 4), dtype=np.float32)
    vertices = np.concatenate([t for t, _ in parts]).astype(np.float32)
    counts = [len(t) for t, _ in parts]
    colors = np.repeat(np.asarray([tuple(c) + (255,) * (4 - len(c)) for _, c in parts], dtype=np.float32),
                       counts, axis=0)
    return vertices, colors
