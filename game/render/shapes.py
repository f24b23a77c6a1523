"""Pymunk shapes as world-space outlines and triangles, ready to draw (no OpenGL here).

Every shape becomes one convex outline: a polygon's vertices, a circle's ring, a segment's
stadium (the segment swept by its radius). Convex outlines fill with a triangle fan.

>>> import pymunk
>>> box = pymunk.Poly.create_box(pymunk.Body(body_type=pymunk.Body.STATIC), (2.0, 1.0))
>>> shape_outline(box).tolist()
[[1.0, -0.5], [1.0, 0.5], [-1.0, 0.5], [-1.0, -0.5]]
>>> len(fan_triangles(shape_outline(box)))
6
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

CIRCLE_SEGMENTS = 40
CAP_SEGMENTS = 12


def _to_world(body: pymunk.Body, points) -> np.ndarray:
    """Body-local points to world points (one rotation and translation, vectorised)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(body.angle), math.sin(body.angle)
    rot = np.array([[c, s], [-s, c]])
    return pts @ rot + np.array([body.position.x, body.position.y])


def ring(center, radius: float, segments: int = CIRCLE_SEGMENTS, start: float = 0.0) -> np.ndarray:
    """Points on a circle, counter-clockwise from angle ``start``."""
    t = start + np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    return np.stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)], axis=1)


def stadium(a, b, radius: float, segments: int = CAP_SEGMENTS) -> np.ndarray:
    """Outline of the segment ``a``-``b`` thickened by ``radius`` (round caps)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = b - a
    angle = math.atan2(d[1], d[0]) if np.any(d) else 0.0
    t = np.linspace(-0.5 * math.pi, 0.5 * math.pi, segments)
    cap_b = np.stack([b[0] + radius * np.cos(angle + t), b[1] + radius * np.sin(angle + t)], axis=1)
    cap_a = np.stack([a[0] + radius * np.cos(angle + math.pi + t), a[1] + radius * np.sin(angle + math.pi + t)],
                     axis=1)
    return np.concatenate([cap_b, cap_a])


def shape_outline(shape: pymunk.Shape, min_radius: float = 0.0) -> np.ndarray:
    """World-space convex outline (K, 2) of a pymunk shape at its body's current transform.

    ``min_radius`` thickens segments thinner than it, so a zero-radius wall stays visible.
    """
    body = shape.body
    if isinstance(shape, pymunk.Poly):
        return _to_world(body, [(v.x, v.y) for v in shape.get_vertices()])
    if isinstance(shape, pymunk.Circle):
        center = _to_world(body, [tuple(shape.offset)])[0]
        return ring(center, shape.radius, start=body.angle)
    if isinstance(shape, pymunk.Segment):
        a, b = _to_world(body, [tuple(shape.a), tuple(shape.b)])
        return stadium(a, b, max(shape.radius, min_radius))
    raise TypeError(f"cannot draw {type(shape).__name__}")


def fan_triangles(outline: np.ndarray) -> np.ndarray:
    """Triangles (3 (K - 2), 2) filling a convex outline, as a flat vertex list."""
    k = len(outline)
    if k < 3:
        return np.zeros((0, 2))
    first = np.repeat(outline[:1], k - 2, axis=0)
    return np.stack([first, outline[1:-1], outline[2:]], axis=1).reshape(-1, 2)


def outline_triangles(outline: np.ndarray, width: float) -> np.ndarray:
    """Triangles (6 K, 2) of a closed line of ``width`` along the outline (a quad per edge)."""
    a = outline
    b = np.roll(outline, -1, axis=0)
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / length[:, None] * (0.5 * width)
    a0, a1, b0, b1 = a - normal, a + normal, b - normal, b + normal
    return np.stack([a0, b0, b1, a0, b1, a1], axis=1).reshape(-1, 2)
