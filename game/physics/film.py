"""The water that seeps under a body lying on a static surface.

A body's buoyancy comes from the particles pressing on its faces (the coupling). A face that lies on
the floor, or against a wall, has none: the gap is pymunk's slop (1 mm) and a particle needs two of
its radii to fit. So a light box standing on dry ground stayed on the floor when the water came, the
water above and beside it only pressing it down. Real water seeps into such a gap; this carries the
neighbouring water's pressure into it.

A polygon face of a dynamic body has a film where points along it (at a tenth, half and nine
tenths) lie near a static surface that faces it: each point's share is whole while the gap there
is narrower than a particle and fades to nothing at twice that (by then particles fit into the gap
and press on the face themselves); the face's film is the mean of its points' shares. The film's
pressure at each end of the face is that of the water just beyond the end, off the surface: rho g
times the height of the column of particles above it, one spacing wide, and nothing where it is dry
(the water that seeps in leaks out there to the air: water above a plug with air below drains
through the gap rather than lifting the plug with its whole pressure); an end that runs into a
static solid takes the other end's pressure (the water has no way out there), and a face closed at
both ends gets none. The film pushes the body off the surface with the mean of the two ends'
pressures over the face's length, at the centroid of that linear load.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from game.physics.world import COLLISION_SLOP
from game.threads import blocks

SAMPLES = (0.1, 0.5, 0.9)  # where along a face its gap is measured
FACING = -0.7  # the static surface's normal against the face's outward normal: at most this cosine
_ANY = pymunk.ShapeFilter()


def _static_gap(statics, point, normal, reach: float) -> float | None:
    """Distance from ``point`` to the nearest of the static shapes ``statics`` within ``reach`` that
    faces ``normal`` (negative inside it), or None."""
    best = None
    for shape in statics:
        hit = shape.point_query(point)
        if hit.distance > reach:
            continue
        gx, gy = hit.gradient
        if gx * normal[0] + gy * normal[1] > FACING:
            continue
        if best is None or hit.distance < best:
            best = hit.distance
    return best


def _inside_static(statics, point) -> bool:
    return any(shape.point_query(point).distance < 0.0 for shape in statics)


class Columns:
    """The particles binned into square cells one spacing wide, in a frame whose rows run against
    gravity: how many lie at or above a point in its column, and whether any lies near it. Each
    question looks at every particle's cell: there are a few a step (two a sealed face), and a
    table of every cell over the water's box would take more memory than the particles do (a
    step that built one held 110 bytes a particle more in the 10k dam break)."""

    def __init__(self, position: np.ndarray, spacing: float, up):
        self.spacing = spacing
        self.up = up
        n = len(position)
        low = [math.inf, math.inf]
        for lo, hi in blocks(n):  # a block at a time: whole columns of temporaries weighed 32 bytes a particle
            u, w = self._frame(position[lo:hi, 0], position[lo:hi, 1])
            low = [min(low[0], float(w.min())), min(low[1], float(u.min()))]
        self.lo = (low[0] - spacing, low[1] - spacing)
        self.cols = np.empty(n, np.int32)
        self.rows = np.empty(n, np.int32)
        for lo, hi in blocks(n):
            u, w = self._frame(position[lo:hi, 0], position[lo:hi, 1])
            w -= self.lo[0]
            w /= spacing
            np.copyto(self.cols[lo:hi], w, casting="unsafe")  # toward zero, as astype
            u -= self.lo[1]
            u /= spacing
            np.copyto(self.rows[lo:hi], u, casting="unsafe")

    def _frame(self, x, y):
        """Height and distance across of the point(s) (x, y)."""
        up = self.up
        return x * up[0] + y * up[1], y * up[0] - x * up[1]

    def cell(self, point):
        u, w = self._frame(point[0], point[1])
        return int(math.floor((w - self.lo[0]) / self.spacing)), int(math.floor((u - self.lo[1]) / self.spacing))

    def at(self, point) -> tuple[int, bool]:
        """(how many particles lie at or above ``point`` in its column, whether any lies in its cell or
        the eight around it)."""
        c, r = self.cell(point)
        column = self.cols == c
        above = int(np.count_nonzero(column & (self.rows >= max(r, 0))))
        beside = np.abs(self.cols - c) <= 1
        near = bool(np.any(beside & (np.abs(self.rows - r) <= 1)))
        return above, near


def _end_pressure(columns: Columns, statics, point, weight: float) -> float | None:
    """The film's pressure at one end of a face: None (closed) when ``point`` (beyond the end, off
    the surface the face lies on) is inside a static solid, else that of the water column above it
    (``weight`` is rho g; 0 where it is dry: open to the air)."""
    if _inside_static(statics, point):
        return None
    above, near = columns.at(point)
    if not near:
        return 0.0
    return weight * above * columns.spacing


def film_forces(space: pymunk.Space, bodies, position: np.ndarray, spacing: float, particle_radius: float,
                gravity, density: float) -> dict[int, tuple[float, float, float]]:
    """What the films under the faces of each dynamic body give it: ``{q: (Fx, Fy, torque about its
    centre)}`` for the bodies that have one. ``bodies`` are the world's (``game.physics.world.Body``);
    ``position`` the particles' positions; ``density`` the water's (kg/m^3: the plane is a metre
    deep, as the particles' masses are)."""
    g = math.hypot(gravity[0], gravity[1])
    out: dict[int, tuple[float, float, float]] = {}
    if g == 0.0 or len(position) == 0:
        return out
    up = (-gravity[0] / g, -gravity[1] / g)
    width = 2.0 * particle_radius  # the widest gap no particle fits into
    reach = 2.0 * width
    binned: list[Columns] = []

    def columns() -> Columns:  # binned once a face is found sealed
        if not binned:
            binned.append(Columns(position, spacing, up))
        return binned[0]

    for q, entry in enumerate(bodies):
        body = entry.body
        if body.body_type != pymunk.Body.DYNAMIC or body.space is None:
            continue
        total = [0.0, 0.0, 0.0]
        for shape in entry.shapes:
            if not isinstance(shape, pymunk.Poly):
                continue
            box = shape.bb
            near = pymunk.BB(box.left - reach, box.bottom - reach, box.right + reach, box.top + reach)
            statics = [s for s in space.bb_query(near, _ANY) if s.body.body_type == pymunk.Body.STATIC]
            if not statics:
                continue
            corners = [body.local_to_world(v) for v in shape.get_vertices()]
            for k, a in enumerate(corners):
                _face(statics, body, a, corners[(k + 1) % len(corners)], columns, width, reach, density * g, total)
        if total != [0.0, 0.0, 0.0]:
            out[q] = (total[0], total[1], total[2])
    return out


def _face(statics, body, a, b, columns, width, reach, weight, out) -> None:
    ex, ey = b.x - a.x, b.y - a.y
    length = math.hypot(ex, ey)
    if length < 1e-9:
        return
    tx, ty = ex / length, ey / length
    normal = (ty, -tx)  # outward: pymunk's polygons are counter-clockwise
    # each sample's share of the film: whole while no particle fits into its gap, nothing from twice that
    # (out of reach or facing no static surface: nothing), so a tilting face loses its film gradually
    share = 0.0
    for f in SAMPLES:
        gap = _static_gap(statics, (a.x + ex * f, a.y + ey * f), normal, reach)
        if gap is not None:
            share += min(max(2.0 - max(gap, 0.0) / width, 0.0), 1.0) / len(SAMPLES)
    if share <= 0.0:
        return
    binned = columns()
    s = binned.spacing
    lift = 0.5 * width + COLLISION_SLOP  # off the surface the face lies on (it may sink into it by the slop)
    p1 = _end_pressure(binned, statics, (a.x - tx * s - normal[0] * lift, a.y - ty * s - normal[1] * lift), weight)
    p2 = _end_pressure(binned, statics, (b.x + tx * s - normal[0] * lift, b.y + ty * s - normal[1] * lift), weight)
    if p1 is None and p2 is None:
        return
    p1 = p2 if p1 is None else p1  # a closed end: the water that seeps in has no way out there
    p2 = p1 if p2 is None else p2
    if p1 + p2 <= 0.0:
        return
    force = 0.5 * (p1 + p2) * length * share
    c = length * (p1 + 2.0 * p2) / (3.0 * (p1 + p2))  # the linear load's centroid, from a
    rx = a.x + tx * c - body.position.x
    ry = a.y + ty * c - body.position.y
    fx = -normal[0] * force
    fy = -normal[1] * force
    out[0] += fx
    out[1] += fy
    out[2] += rx * fy - ry * fx
