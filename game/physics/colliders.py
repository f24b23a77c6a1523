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
BOX_MARGIN = 1e-9  # m a static shape's box is grown by beyond its radius (rounding)


class ColliderSet:
    """Flat arrays of shapes plus the static raster.

    ``kind, radius, body, group, friction, elasticity`` have one entry per shape;
    ``a`` and ``b`` hold circle centre / segment ends / a polygon's box (lowest and highest
    corner, without the radius); polygons use ``vertex_start`` and
    ``vertex_count`` into ``vertices`` (counter-clockwise); ``outer[v]`` is True when the edge
    from vertex ``v`` to the next one of its polygon is part of the collider's outline, False
    when it is shared with another convex piece of the same collider, or when a static polygon's
    edge lies against other static solids (:func:`~game.physics.sweep.bury_edges`): inside the solid.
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
                # a polygon's a and b hold its box (shape frame, without the radius): the kernels
                # skip a polygon whose box is out of reach before testing its edges
                self.a[k] = (min(x for x, _ in points), min(y for _, y in points))
                self.b[k] = (max(x for x, _ in points), max(y for _, y in points))
        self.vertices = np.array(vertices, dtype=np.float64).reshape(-1, 2)
        self.outer = outline_edges(self.kind, self.body, self.group, self.vertices, self.vertex_start,
                                   self.vertex_count)
        self.static = np.nonzero(self.body < 0)[0].astype(np.int64)
        self.moving = np.nonzero(self.body >= 0)[0].astype(np.int64)
        if len(self.vertices):
            from game.physics.sweep import bury_edges

            bury_edges(self.kind, self.radius, self.a, self.b, self.vertices, self.vertex_start, self.vertex_count,
                       self.outer, self.static)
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
        # (cell, shape) pairs, shapes in index order, then sorted by cell (stable: each cell lists its
        # shapes in index order). A list per cell of the grid held 56 bytes a cell that Python's
        # allocator kept resident (30-50 bytes a particle of the dam break at 10k)
        at: list[int] = []
        shape_of: list[int] = []
        for k in self.static:
            lo, hi = self.bounds(int(k))
            x0 = max(0, int((lo[0] - cell_size - self.origin[0]) // cell_size))
            x1 = min(self.nx - 1, int((hi[0] + cell_size - self.origin[0]) // cell_size))
            y0 = max(0, int((lo[1] - cell_size - self.origin[1]) // cell_size))
            y1 = min(self.ny - 1, int((hi[1] + cell_size - self.origin[1]) // cell_size))
            for cy in range(y0, y1 + 1):
                row = cy * self.nx
                at.extend(range(row + x0, row + x1 + 1))
                shape_of.extend([int(k)] * max(x1 - x0 + 1, 0))
        at_cell = np.array(at, dtype=np.int64)
        order = np.argsort(at_cell, kind="stable")
        self.cell_start = np.zeros(self.nx * self.ny + 1, dtype=np.int64)
        self.cell_start[1:] = np.cumsum(np.bincount(at_cell, minlength=self.nx * self.ny))
        self.cell_shapes = np.array(shape_of, dtype=np.int64)[order]
        # every static shape's box grown by its radius and a hair, so that a test against it is
        # never less careful than the kernels' own box tests (the sweep's skip, ``nothing_near``)
        self.static_box = np.zeros((self.count, 4))
        for k in self.static:
            (lx, ly), (hx, hy) = self.bounds(int(k))
            self.static_box[k] = (lx - BOX_MARGIN, ly - BOX_MARGIN, hx + BOX_MARGIN, hy + BOX_MARGIN)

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


def outline_edges(kind, body, group, vertices, vertex_start, vertex_count, tolerance: float = 1e-9) -> np.ndarray:
    """Per vertex: whether the polygon edge starting there is part of its collider's outline.

    An edge is inside the solid when other pieces of the same collider (same group, same body)
    cover it with edges running the other way (the decomposition's cuts; a cut may be split on
    one side by a later cut, so coverage is checked along the edge), or when it is shorter than
    ``tolerance`` (a sliver the decomposition leaves). ``tolerance`` is in metres, scaled up with
    the coordinates' size.
    """
    outer = np.ones(len(vertices), dtype=np.bool_)
    pieces: dict[tuple[int, int], list[int]] = {}
    for k in range(len(kind)):
        if kind[k] == POLYGON:
            pieces.setdefault((int(group[k]), int(body[k])), []).append(k)
    for members in pieces.values():
        if len(members) < 2:
            continue
        rows = []  # (piece, vertex index, ax, ay, bx, by)
        for k in members:
            s, n = int(vertex_start[k]), int(vertex_count[k])
            for m in range(n):
                a = vertices[s + m]
                b = vertices[s + (m + 1) % n]
                rows.append((k, s + m, a[0], a[1], b[0], b[1]))
        edges = np.array([r[2:] for r in rows], dtype=np.float64)
        owner = np.array([r[0] for r in rows])
        scale = max(1.0, float(np.max(np.abs(edges))))
        eps = tolerance * scale
        lo_x = np.minimum(edges[:, 0], edges[:, 2]) - eps
        hi_x = np.maximum(edges[:, 0], edges[:, 2]) + eps
        lo_y = np.minimum(edges[:, 1], edges[:, 3]) - eps
        hi_y = np.maximum(edges[:, 1], edges[:, 3]) + eps
        order = np.argsort(lo_x, kind="stable")
        sorted_lo = lo_x[order]
        for e, (k, v, ax, ay, bx, by) in enumerate(rows):
            ex, ey = bx - ax, by - ay
            length = math.hypot(ex, ey)
            if length <= eps:
                outer[v] = False
                continue
            ux, uy = ex / length, ey / length
            # candidates: edges of the other pieces whose boxes overlap this one's
            near = order[: np.searchsorted(sorted_lo, hi_x[e], side="right")]
            near = near[(hi_x[near] >= lo_x[e]) & (lo_y[near] <= hi_y[e]) & (hi_y[near] >= lo_y[e])
                        & (owner[near] != k)]
            covered = []
            for f in near:
                cx, cy, dx, dy = edges[f]
                # collinear with this edge, running the other way
                if abs((cx - ax) * uy - (cy - ay) * ux) > eps or abs((dx - ax) * uy - (dy - ay) * ux) > eps:
                    continue
                t0 = (cx - ax) * ux + (cy - ay) * uy
                t1 = (dx - ax) * ux + (dy - ay) * uy
                if t1 >= t0:
                    continue
                covered.append((t1, t0))
            covered.sort()
            reach = 0.0
            for t0, t1 in covered:
                if t0 > reach + eps:
                    break
                reach = max(reach, t1)
            if reach >= length - eps:
                outer[v] = False
    return outer


def _signed_area(points) -> float:
    area = 0.0
    for i in range(len(points)):
        x0, y0 = points[i]
        x1, y1 = points[(i + 1) % len(points)]
        area += x0 * y1 - x1 * y0
    return 0.5 * area
