"""Snapshot of the pymunk shapes into flat arrays that numba kernels can query.

Every shape becomes one row: a kind (circle, segment or convex polygon), its radius, its
geometry (in world coordinates for static shapes, in the body's own frame for moving ones),
the index of the moving body it belongs to (-1 for static), and the collider group it came
from (a concave static polygon is several convex pieces of one group).

Static shapes are exported once and rasterised into a coarse grid, so a particle checks
only the shapes of its own cells. Moving shapes are few: each step only their bodies'
previous and current transforms are written.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

CIRCLE, SEGMENT, POLYGON = 0, 1, 2


class ColliderSet:
    """Flat arrays of shapes plus the static raster.

    ``kind, radius, body, group, friction, elasticity`` have one entry per shape;
    ``a`` and ``b`` hold circle centre / segment ends; polygons use ``vertex_start`` and
    ``vertex_count`` into ``vertices`` (counter-clockwise).
    """

    def __init__(self, shapes: list[tuple[pymunk.Shape, int, int]], lower, upper, cell_size: float):
        # shapes: (shape, moving body index or -1, group)
        count = len(shapes)
        self.count = count
        self.kind = np.zeros(count, dtype=np.int64)
        self.radius = np.zeros(count)
        self.body = np.full(count, -1, dtype=np.int64)
        self.group = np.zeros(count, dtype=np.int64)
        self.friction = np.zeros(count)
        self.elasticity = np.zeros(count)
        self.a = np.zeros((count, 2))
        self.b = np.zeros((count, 2))
        self.vertex_start = np.zeros(count, dtype=np.int64)
        self.vertex_count = np.zeros(count, dtype=np.int64)
        vertices: list[tuple[float, float]] = []
        for k, (shape, body_index, group) in enumerate(shapes):
            moving = body_index >= 0
            self.body[k] = body_index
            self.group[k] = group
            self.friction[k] = shape.friction
            self.elasticity[k] = shape.elasticity
            to_world = (lambda v: v) if moving else shape.body.local_to_world
            if isinstance(shape, pymunk.Circle):
                self.kind[k] = CIRCLE
                self.radius[k] = shape.radius
                self.a[k] = tuple(to_world(shape.offset))
            elif isinstance(shape, pymunk.Segment):
                self.kind[k] = SEGMENT
                self.radius[k] = shape.radius
                self.a[k] = tuple(to_world(shape.a))
                self.b[k] = tuple(to_world(shape.b))
            else:
                self.kind[k] = POLYGON
                self.radius[k] = shape.radius
                points = [tuple(to_world(v)) for v in shape.get_vertices()]
                if _signed_area(points) < 0:
                    points.reverse()
                self.vertex_start[k] = len(vertices)
                self.vertex_count[k] = len(points)
                vertices.extend(points)
        self.vertices = np.array(vertices, dtype=np.float64).reshape(-1, 2)
        self.static = np.nonzero(self.body < 0)[0].astype(np.int64)
        self.moving = np.nonzero(self.body >= 0)[0].astype(np.int64)
        self._raster(lower, upper, cell_size)

    def _raster(self, lower, upper, cell_size: float) -> None:
        """Coarse grid of static shapes: cell -> shapes whose box, grown by ``cell_size``, covers it.

        The growth (one cell size, at least a kernel radius plus a particle's move per
        substep) means a particle finds every shape it can touch in the one cell it is in.
        """
        self.cell_size = float(cell_size)
        self.origin = (float(lower[0]), float(lower[1]))
        self.nx = max(1, int(math.ceil((upper[0] - lower[0]) / cell_size)))
        self.ny = max(1, int(math.ceil((upper[1] - lower[1]) / cell_size)))
        cells: list[list[int]] = [[] for _ in range(self.nx * self.ny)]
        for k in self.static:
            lo, hi = self.bounds(int(k))
            x0 = max(0, int((lo[0] - cell_size - self.origin[0]) // cell_size))
            x1 = min(self.nx - 1, int((hi[0] + cell_size - self.origin[0]) // cell_size))
            y0 = max(0, int((lo[1] - cell_size - self.origin[1]) // cell_size))
            y1 = min(self.ny - 1, int((hi[1] + cell_size - self.origin[1]) // cell_size))
            for cy in range(y0, y1 + 1):
                row = cy * self.nx
                for cx in range(x0, x1 + 1):
                    cells[row + cx].append(int(k))
        self.cell_start = np.zeros(len(cells) + 1, dtype=np.int64)
        self.cell_start[1:] = np.cumsum([len(c) for c in cells])
        flat = [k for c in cells for k in c]
        self.cell_shapes = np.array(flat, dtype=np.int64)

    def bounds(self, k: int) -> tuple[tuple[float, float], tuple[float, float]]:
        """Axis-aligned box of shape ``k`` (its own coordinates) grown by its radius."""
        r = self.radius[k]
        if self.kind[k] == CIRCLE:
            pts = self.a[k : k + 1]
        elif self.kind[k] == SEGMENT:
            pts = np.stack([self.a[k], self.b[k]])
        else:
            s = self.vertex_start[k]
            pts = self.vertices[s : s + self.vertex_count[k]]
        lo = pts.min(axis=0) - r
        hi = pts.max(axis=0) + r
        return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))

    def extent(self, k: int) -> float:
        """Largest distance from the shape's frame origin to any of its points (moving shapes)."""
        r = self.radius[k]
        if self.kind[k] == CIRCLE:
            return float(np.hypot(*self.a[k]) + r)
        if self.kind[k] == SEGMENT:
            return float(max(np.hypot(*self.a[k]), np.hypot(*self.b[k])) + r)
        s = self.vertex_start[k]
        pts = self.vertices[s : s + self.vertex_count[k]]
        return float(np.max(np.hypot(pts[:, 0], pts[:, 1])) + r)


def _signed_area(points) -> float:
    area = 0.0
    for i in range(len(points)):
        x0, y0 = points[i]
        x1, y1 = points[(i + 1) % len(points)]
        area += x0 * y1 - x1 * y0
    return 0.5 * area
