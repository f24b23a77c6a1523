"""The swept clamp (Unity's ``MovePosition`` in the thesis) as numba kernels.

Each particle is a disc of radius ``particle_radius`` that moves in a straight line from
where it was (``previous``) to where the solver put it (``position``). The move is tested
against every collider it can reach, grown by the particle's radius (a ray against the
Minkowski sum: circles and capsules, convex polygons as the union of their edge capsules).
At the first contact the particle stops, keeps the tangential part of the rest of its move
less friction, and tries again from there (up to ``SWEEP_PASSES`` times, for corners).

Moving shapes are swept in their body's own frame: the start is taken into the frame of the
body's previous transform, the end into its current one, so a paddle that sweeps over a
particle carries it along instead of passing through it. What the clamp removes from a
particle's move is recorded per particle, for the coupling to hand to the body.

The same geometry answers distance queries: :func:`find_contacts` lists the colliders within
a kernel radius of each particle, for the solvers' wall density and pressure push.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from game.physics.colliders import CIRCLE, POLYGON, SEGMENT

NO_HIT = 2.0
SWEEP_PASSES = 3
PUSH_PASSES = 4  # push-out iterations for a particle that ends inside a collider
STATIC_PASSES = 2  # then out of the static geometry only (a corner of two walls takes two)
# a particle left inside a body slides along the wall it was pushed out of when the body's normal
# there leans along the wall by at least this (the sine of its angle to the wall's normal)
SLIDE_LEAN = 0.1


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def to_local(px, py, tx, ty, angle):
    c = math.cos(angle)
    s = math.sin(angle)
    dx = px - tx
    dy = py - ty
    return c * dx + s * dy, -s * dx + c * dy


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def to_world(px, py, tx, ty, angle):
    c = math.cos(angle)
    s = math.sin(angle)
    return c * px - s * py + tx, s * px + c * py + ty


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def rotate(px, py, angle):
    c = math.cos(angle)
    s = math.sin(angle)
    return c * px - s * py, s * px + c * py


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def ray_circle(sx, sy, dx, dy, cx, cy, radius):
    """Entering hit of ``s + t d`` (t in [0, 1]) with a circle: (t, nx, ny); t = NO_HIT if none."""
    fx = sx - cx
    fy = sy - cy
    c = fx * fx + fy * fy - radius * radius
    if c <= 0.0:
        return NO_HIT, 0.0, 0.0  # starts inside: not an entering hit
    a = dx * dx + dy * dy
    if a <= 1e-30:
        return NO_HIT, 0.0, 0.0
    b = fx * dx + fy * dy
    if b >= 0.0:
        return NO_HIT, 0.0, 0.0  # moving away
    disc = b * b - a * c
    if disc < 0.0:
        return NO_HIT, 0.0, 0.0
    t = (-b - math.sqrt(disc)) / a
    if t < 0.0 or t > 1.0:
        return NO_HIT, 0.0, 0.0
    nx = fx + t * dx
    ny = fy + t * dy
    norm = math.sqrt(nx * nx + ny * ny)
    if norm <= 0.0:
        return NO_HIT, 0.0, 0.0
    return t, nx / norm, ny / norm


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def ray_capsule(sx, sy, dx, dy, ax, ay, bx, by, radius):
    """Entering hit of ``s + t d`` with the capsule around segment a-b: (t, nx, ny)."""
    ex = bx - ax
    ey = by - ay
    length = math.sqrt(ex * ex + ey * ey)
    best_t, best_nx, best_ny = ray_circle(sx, sy, dx, dy, ax, ay, radius)
    t, nx, ny = ray_circle(sx, sy, dx, dy, bx, by, radius)
    if t < best_t:
        best_t, best_nx, best_ny = t, nx, ny
    if length <= 1e-15:
        return best_t, best_nx, best_ny
    ux = ex / length
    uy = ey / length
    # the two flat sides: lines offset by +-radius along the normal
    side_x = -uy
    side_y = ux
    dist0 = (sx - ax) * side_x + (sy - ay) * side_y
    rate = dx * side_x + dy * side_y
    for sign in (1.0, -1.0):
        d0 = sign * dist0
        dr = sign * rate
        if d0 > radius and dr < 0.0:
            t = (radius - d0) / dr
            if 0.0 <= t <= 1.0 and t < best_t:
                hx = sx + t * dx - ax
                hy = sy + t * dy - ay
                along = hx * ux + hy * uy
                if 0.0 <= along <= length:
                    best_t = t
                    best_nx = sign * side_x
                    best_ny = sign * side_y
    return best_t, best_nx, best_ny


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def distance_segment(px, py, ax, ay, bx, by):
    """Distance from p to segment a-b and the unit direction from the segment to p."""
    ex = bx - ax
    ey = by - ay
    e2 = ex * ex + ey * ey
    t = 0.0
    if e2 > 0.0:
        t = ((px - ax) * ex + (py - ay) * ey) / e2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    qx = px - (ax + t * ex)
    qy = py - (ay + t * ey)
    d = math.sqrt(qx * qx + qy * qy)
    if d > 0.0:
        return d, qx / d, qy / d
    if e2 > 0.0:
        length = math.sqrt(e2)
        return 0.0, -ey / length, ex / length
    return 0.0, 0.0, 1.0


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def signed_distance(k, px, py, kind, radius, a, b, vertices, vertex_start, vertex_count, outer):
    """Signed distance from p (in the shape's frame) to shape k's surface, and the outward normal.

    A polygon's surface is its outline edges (``outer``): an edge it shares with another convex
    piece of its collider is inside the solid, so a point inside the piece is as deep as its
    nearest outline edge and leaves through it, never through the cut into the next piece.
    """
    if kind[k] == CIRCLE:
        qx = px - a[k, 0]
        qy = py - a[k, 1]
        d = math.sqrt(qx * qx + qy * qy)
        if d > 0.0:
            return d - radius[k], qx / d, qy / d
        return -radius[k], 0.0, 1.0
    if kind[k] == SEGMENT:
        d, nx, ny = distance_segment(px, py, a[k, 0], a[k, 1], b[k, 0], b[k, 1])
        return d - radius[k], nx, ny
    start = vertex_start[k]
    count = vertex_count[k]
    # convex, counter-clockwise: inside when on the inner side of every edge
    inside = True
    cut = False  # some edge is shared with another piece
    best_plane = -1e300
    plane_nx = 0.0
    plane_ny = 1.0
    best_d = 1e300
    best_nx = 0.0
    best_ny = 1.0
    best_onx = 0.0
    best_ony = 1.0
    for m in range(count):
        ax = vertices[start + m, 0]
        ay = vertices[start + m, 1]
        n2 = start + (m + 1) % count
        bx = vertices[n2, 0]
        by = vertices[n2, 1]
        ex = bx - ax
        ey = by - ay
        length = math.sqrt(ex * ex + ey * ey)
        if length <= 0.0:
            continue
        onx = ey / length
        ony = -ex / length
        plane = (px - ax) * onx + (py - ay) * ony
        if plane > 0.0:
            inside = False
        if not outer[start + m]:
            cut = True
            continue
        if plane > best_plane:
            best_plane = plane
            plane_nx = onx
            plane_ny = ony
        d, nx, ny = distance_segment(px, py, ax, ay, bx, by)
        if d < best_d:
            best_d = d
            best_nx = nx
            best_ny = ny
            best_onx = onx
            best_ony = ony
    if best_d == 1e300:
        return 1e300, 0.0, 1.0  # a piece with no outline edge: the other pieces around it answer
    if inside:
        if not cut:
            return best_plane - radius[k], plane_nx, plane_ny
        # out to the nearest point of the outline (the direction to it is the outward normal)
        if best_d > 0.0:
            return -best_d - radius[k], -best_nx, -best_ny
        return -radius[k], best_onx, best_ony
    return best_d - radius[k], best_nx, best_ny


@nb.njit(cache=True, no_cfunc_wrapper=True)
def bury_edges(kind, radius, a, b, vertices, vertex_start, vertex_count, outer, static, samples=8, offset=1e-6):
    """Mark (``outer[v] = False``) every static polygon edge that lies against other static solids
    along its whole length: a box standing on the floor or against a wall, or sunk into it.

    Such a face is inside the solid the two colliders make, like the cut between the pieces of a
    concave polygon: a particle pressed into the box (by a body, at the foot of the box) leaves it
    through a free face, never through the face on the floor, out of which the floor would push it
    straight back in (it was trapped inside the box and ran along the floor at the speed the
    relaxation gave it). An edge counts as covered where a point ``offset`` (m) outside it lies
    inside another static shape, at ``samples`` points along it."""
    exposed = outer.copy()  # decisions use the outline as it was, so the order of shapes does not matter
    for si in range(static.shape[0]):
        k = static[si]
        if kind[k] != POLYGON:
            continue
        start = vertex_start[k]
        count = vertex_count[k]
        for m in range(count):
            v = start + m
            if not exposed[v]:
                continue
            ax = vertices[v, 0]
            ay = vertices[v, 1]
            bx = vertices[start + (m + 1) % count, 0]
            by = vertices[start + (m + 1) % count, 1]
            ex = bx - ax
            ey = by - ay
            length = math.sqrt(ex * ex + ey * ey)
            if length <= 0.0:
                continue
            onx = ey / length  # outward (counter-clockwise polygon)
            ony = -ex / length
            buried = True
            for j in range(samples):
                f = (j + 0.5) / samples
                px = ax + f * ex + offset * onx
                py = ay + f * ey + offset * ony
                covered = False
                for sj in range(static.shape[0]):
                    q = static[sj]
                    if q == k or box_gap(q, px, py, kind, radius, a, b) > 0.0:
                        continue
                    d, _, _ = signed_distance(q, px, py, kind, radius, a, b, vertices, vertex_start, vertex_count,
                                              exposed)
                    if d < 0.0:
                        covered = True
                        break
                if not covered:
                    buried = False
                    break
            if buried:
                outer[v] = False


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def shape_box(k, kind, a, b):
    """Shape k's box without its radius (lo_x, lo_y, hi_x, hi_y): a circle's is its centre, a
    segment's its ends', a polygon's ``a`` to ``b``."""
    if kind[k] == CIRCLE:
        return a[k, 0], a[k, 1], a[k, 0], a[k, 1]
    return min(a[k, 0], b[k, 0]), min(a[k, 1], b[k, 1]), max(a[k, 0], b[k, 0]), max(a[k, 1], b[k, 1])


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def box_gap(k, px, py, kind, radius, a, b):
    """A lower bound of the signed distance from p to shape k: how far p lies outside the shape's
    box (:func:`shape_box`) grown by its radius, along the farther axis, negative inside the box
    (minus the distance to its nearest side: the shape lies in its box, so nothing in it is
    deeper)."""
    lx, ly, hx, hy = shape_box(k, kind, a, b)
    return max(lx - px, px - hx, ly - py, py - hy) - radius[k]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def box_missed(k, lo_x, lo_y, hi_x, hi_y, grow, kind, radius, a, b):
    """True when the box ``lo``-``hi`` misses shape k's box (:func:`shape_box`) grown by its radius
    and ``grow``: a move with that box cannot hit the shape (:func:`ray_shape` would find nothing)."""
    lx, ly, hx, hy = shape_box(k, kind, a, b)
    r = radius[k] + grow
    return lo_x > hx + r or hi_x < lx - r or lo_y > hy + r or hi_y < ly - r


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def ray_shape(k, sx, sy, ex, ey, grow, kind, radius, a, b, vertices, vertex_start, vertex_count, outer):
    """Entering hit of the move s -> e (shape frame) with shape k grown by ``grow``: (t, nx, ny).

    A polygon is the union of its outline edges' capsules: a cut it shares with another piece of
    its collider stops nothing (the move enters the solid through the outline, or not at all)."""
    dx = ex - sx
    dy = ey - sy
    r = radius[k] + grow
    if kind[k] == CIRCLE:
        return ray_circle(sx, sy, dx, dy, a[k, 0], a[k, 1], r)
    if kind[k] == SEGMENT:
        return ray_capsule(sx, sy, dx, dy, a[k, 0], a[k, 1], b[k, 0], b[k, 1], r)
    if (min(sx, ex) > b[k, 0] + r or max(sx, ex) < a[k, 0] - r
            or min(sy, ey) > b[k, 1] + r or max(sy, ey) < a[k, 1] - r):
        return NO_HIT, 0.0, 0.0  # the move's box misses the polygon's grown box
    sd, _, _ = signed_distance(k, sx, sy, kind, radius, a, b, vertices, vertex_start, vertex_count, outer)
    if sd < grow:
        return NO_HIT, 0.0, 0.0  # starts inside: the push-out handles it
    start = vertex_start[k]
    count = vertex_count[k]
    best_t = NO_HIT
    best_nx = 0.0
    best_ny = 0.0
    for m in range(count):
        if not outer[start + m]:
            continue
        n2 = start + (m + 1) % count
        t, nx, ny = ray_capsule(sx, sy, dx, dy, vertices[start + m, 0], vertices[start + m, 1],
                                vertices[n2, 0], vertices[n2, 1], r)
        if t < best_t:
            best_t, best_nx, best_ny = t, nx, ny
    return best_t, best_nx, best_ny


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def earliest_hit(sx, sy, ex, ey, first_pass, grow, kind, radius, a, b, vertices, vertex_start, vertex_count, outer,
                 body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving,
                 body_previous, body_current):
    """First contact of the move s -> e (world) with any collider.

    Returns (t, contact_x, contact_y, normal_x, normal_y, shape) in world coordinates; t is
    NO_HIT when nothing is hit. On the first pass moving shapes are swept from their previous
    to their current transform; later passes start at the end of the step (current only).
    :func:`nothing_near` repeats this pass's cell range and body margins to skip a move none of
    them can touch: a change to one belongs in the other (shared helpers cost seconds of compile).
    """
    best_t = NO_HIT
    best_cx = ex
    best_cy = ey
    best_nx = 0.0
    best_ny = 0.0
    best_k = -1
    dx = ex - sx
    dy = ey - sy
    lo_x = min(sx, ex)
    hi_x = max(sx, ex)
    lo_y = min(sy, ey)
    hi_y = max(sy, ey)
    x0 = int(math.floor((lo_x - origin_x) * inv_cell))
    x1 = int(math.floor((hi_x - origin_x) * inv_cell))
    y0 = int(math.floor((lo_y - origin_y) * inv_cell))
    y1 = int(math.floor((hi_y - origin_y) * inv_cell))
    x0 = max(x0, 0)
    y0 = max(y0, 0)
    x1 = min(x1, gnx - 1)
    y1 = min(y1, gny - 1)
    for cy in range(y0, y1 + 1):
        for cx in range(x0, x1 + 1):
            c = cy * gnx + cx
            for m in range(cell_start[c], cell_start[c + 1]):
                k = cell_shapes[m]
                if box_missed(k, lo_x, lo_y, hi_x, hi_y, grow, kind, radius, a, b):
                    continue
                t, nx, ny = ray_shape(k, sx, sy, ex, ey, grow, kind, radius, a, b, vertices, vertex_start,
                                      vertex_count, outer)
                if t < best_t:
                    best_t = t
                    best_nx = nx
                    best_ny = ny
                    best_k = k
                    best_cx = sx + t * dx
                    best_cy = sy + t * dy
    move = math.sqrt(dx * dx + dy * dy)
    for m in range(moving.shape[0]):
        k = moving[m]
        q = body[k]
        cur_x = body_current[q, 0]
        cur_y = body_current[q, 1]
        cur_a = body_current[q, 2]
        margin = grow + move
        if first_pass:
            # the body's own motion this step, at its farthest point
            margin += math.sqrt((cur_x - body_previous[q, 0]) ** 2 + (cur_y - body_previous[q, 1]) ** 2)
            margin += body_current[q, 3] * abs(cur_a - body_previous[q, 2])
        if out_of_reach(ex, ey, body_current, q, margin):
            continue
        if first_pass:
            lsx, lsy = to_local(sx, sy, body_previous[q, 0], body_previous[q, 1], body_previous[q, 2])
        else:
            lsx, lsy = to_local(sx, sy, cur_x, cur_y, cur_a)
        lex, ley = to_local(ex, ey, cur_x, cur_y, cur_a)
        t, nx, ny = ray_shape(k, lsx, lsy, lex, ley, grow, kind, radius, a, b, vertices, vertex_start,
                              vertex_count, outer)
        if t < best_t:
            best_t = t
            best_nx, best_ny = rotate(nx, ny, cur_a)
            best_k = k
            best_cx, best_cy = to_world(lsx + t * (lex - lsx), lsy + t * (ley - lsy), cur_x, cur_y, cur_a)
    return best_t, best_cx, best_cy, best_nx, best_ny, best_k


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def deepest_overlap(px, py, grow, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                    cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving, body_current):
    """The collider p overlaps most (distance below ``grow``): (distance, nx, ny, shape) or shape -1."""
    best_d = grow
    best_nx = 0.0
    best_ny = 0.0
    best_k = -1
    cx = int(math.floor((px - origin_x) * inv_cell))
    cy = int(math.floor((py - origin_y) * inv_cell))
    if 0 <= cx < gnx and 0 <= cy < gny:
        c = cy * gnx + cx
        for m in range(cell_start[c], cell_start[c + 1]):
            k = cell_shapes[m]
            if box_gap(k, px, py, kind, radius, a, b) >= best_d:
                continue
            d, nx, ny = signed_distance(k, px, py, kind, radius, a, b, vertices, vertex_start, vertex_count,
                                        outer)
            if d < best_d:
                best_d, best_nx, best_ny, best_k = d, nx, ny, k
    for m in range(moving.shape[0]):
        k = moving[m]
        q = body[k]
        if out_of_reach(px, py, body_current, q, grow):
            continue
        lx, ly = to_local(px, py, body_current[q, 0], body_current[q, 1], body_current[q, 2])
        if box_gap(k, lx, ly, kind, radius, a, b) >= best_d:
            continue
        d, nx, ny = signed_distance(k, lx, ly, kind, radius, a, b, vertices, vertex_start, vertex_count, outer)
        if d < best_d:
            wx, wy = rotate(nx, ny, body_current[q, 2])
            best_d, best_nx, best_ny, best_k = d, wx, wy, k
    return best_d, best_nx, best_ny, best_k


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def shape_extent(k, kind, radius, a, b, vertices, vertex_start, vertex_count):
    """Distance from the shape frame's origin to the farthest point of shape k."""
    if kind[k] == CIRCLE:
        return math.sqrt(a[k, 0] ** 2 + a[k, 1] ** 2) + radius[k]
    if kind[k] == SEGMENT:
        return max(math.sqrt(a[k, 0] ** 2 + a[k, 1] ** 2), math.sqrt(b[k, 0] ** 2 + b[k, 1] ** 2)) + radius[k]
    far = 0.0
    for m in range(vertex_start[k], vertex_start[k] + vertex_count[k]):
        far = max(far, math.sqrt(vertices[m, 0] ** 2 + vertices[m, 1] ** 2))
    return far + radius[k]


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def slide_out(px, py, back_x, back_y, k, grow, skin, kind, radius, a, b, vertices, vertex_start, vertex_count,
              outer, body, body_current):
    """Move p (world) out of moving shape k along the shape's surface: back the way the particle
    came (``back``: its position before the step), else away from the body's centre.

    For a particle squeezed between a body and a surface facing it (a crate resting on the floor,
    a ball plugging a funnel), where pushing out of either one pushes it into the other: it leaves
    the gap sideways, and never through to the far side of the plug.
    """
    q = body[k]
    bx = body_current[q, 0]
    by = body_current[q, 1]
    angle = body_current[q, 2]
    lx, ly = to_local(px, py, bx, by, angle)
    _, nx, ny = signed_distance(k, lx, ly, kind, radius, a, b, vertices, vertex_start, vertex_count, outer)
    tx = -ny
    ty = nx
    bx_l, by_l = to_local(back_x, back_y, bx, by, angle)
    along = tx * (bx_l - lx) + ty * (by_l - ly)
    if along < 0.0 or (along == 0.0 and tx * lx + ty * ly < 0.0):
        tx = -tx
        ty = -ty
    return exit_along(px, py, lx, ly, tx, ty, k, grow, skin, kind, radius, a, b, vertices, vertex_start,
                      vertex_count, outer, bx, by, angle)


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def exit_along(px, py, lx, ly, tx, ty, k, grow, skin, kind, radius, a, b, vertices, vertex_start, vertex_count,
               outer, bx, by, angle):
    """Where p (world; ``lx``, ``ly`` in the frame of shape k's body at ``bx``, ``by``, ``angle``)
    leaves shape k grown by ``grow`` when moved along the unit direction t (that frame), plus the
    skin; p itself when the line does not meet the shape on that side."""
    reach = shape_extent(k, kind, radius, a, b, vertices, vertex_start, vertex_count) + grow
    reach += math.sqrt(lx * lx + ly * ly) + 2.0 * grow
    fx = lx + reach * tx
    fy = ly + reach * ty
    t, _, _ = ray_shape(k, fx, fy, lx, ly, grow, kind, radius, a, b, vertices, vertex_start, vertex_count, outer)
    if t > 1.0:
        return px, py
    ox = fx + t * (lx - fx) + skin * tx
    oy = fy + t * (ly - fy) + skin * ty
    return to_world(ox, oy, bx, by, angle)


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def slide_along_wall(px, py, wall_nx, wall_ny, grow, skin, kind, radius, a, b, vertices, vertex_start, vertex_count,
                     outer, body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving,
                     body_current):
    """p moved along the wall of normal ``wall_n`` it was pushed out of, out of the body whose
    shape its centre lies in, to ``grow`` and the skin beyond it: the way along the wall the
    body's normal at p leans to. p itself when its centre is in no body, when that normal meets
    the wall square on (a face flat against the wall leaves no way out along it) or when the
    slide would end inside the static geometry (a corner)."""
    _, nx, ny, k = deepest_overlap(px, py, 0.0, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                                   cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving,
                                   body_current)
    if k < 0 or body[k] < 0:
        return px, py
    tx = -wall_ny
    ty = wall_nx
    lean = tx * nx + ty * ny
    if lean < 0.0:
        tx = -tx
        ty = -ty
        lean = -lean
    if lean < SLIDE_LEAN:
        return px, py
    q = body[k]
    bx = body_current[q, 0]
    by = body_current[q, 1]
    angle = body_current[q, 2]
    lx, ly = to_local(px, py, bx, by, angle)
    ltx, lty = rotate(tx, ty, -angle)
    qx, qy = exit_along(px, py, lx, ly, ltx, lty, k, grow, skin, kind, radius, a, b, vertices, vertex_start,
                        vertex_count, outer, bx, by, angle)
    _, _, _, wall = deepest_overlap(qx, qy, grow, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                                    cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving[:0],
                                    body_current)
    if wall >= 0:
        return px, py
    return qx, qy


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def push_out(ex, ey, d, nx, ny, particle_radius, skin, move_x, move_y, stopped_x, stopped_y):
    """One push-out of the point e, ``d`` from a surface of normal n, to its radius and skin; the
    part of the particle's move (``move``, less what was already ``stopped``) that went into the
    surface is added to ``stopped``. Returns (ex, ey, stopped_x, stopped_y)."""
    lift = particle_radius - d + skin
    ex += lift * nx
    ey += lift * ny
    into = (move_x - stopped_x) * nx + (move_y - stopped_y) * ny
    if into < 0.0:
        stopped_x += into * nx
        stopped_y += into * ny
    return ex, ey, stopped_x, stopped_y


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def nothing_near(sx, sy, ex, ey, grow, static_box, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx,
                 gny, body, moving, body_previous, body_current):
    """True when no collider can touch the move s -> e: the move's box, grown by ``grow``, misses
    the box of every static shape listed in the cells it covers (``ColliderSet.static_box``: the
    shape's box grown by its radius, what :func:`ray_shape` and :func:`box_gap` reject before any
    edge) and every moving shape is out of reach, by the very tests :func:`earliest_hit` makes on
    its first pass (which also cover :func:`deepest_overlap` at e). Such a move is left as it is.
    The raster lists a shape in every cell within a cell size of it: the boxes let the water in
    that band skip too."""
    if not (math.isfinite(sx) and math.isfinite(sy) and math.isfinite(ex) and math.isfinite(ey)):
        return False
    lo_x = min(sx, ex)
    hi_x = max(sx, ex)
    lo_y = min(sy, ey)
    hi_y = max(sy, ey)
    x0 = max(int(math.floor((lo_x - origin_x) * inv_cell)), 0)
    x1 = min(int(math.floor((hi_x - origin_x) * inv_cell)), gnx - 1)
    y0 = max(int(math.floor((lo_y - origin_y) * inv_cell)), 0)
    y1 = min(int(math.floor((hi_y - origin_y) * inv_cell)), gny - 1)
    for cy in range(y0, y1 + 1):
        for cx in range(x0, x1 + 1):
            c = cy * gnx + cx
            for m in range(cell_start[c], cell_start[c + 1]):
                k = cell_shapes[m]
                if (lo_x <= static_box[k, 2] + grow and hi_x >= static_box[k, 0] - grow
                        and lo_y <= static_box[k, 3] + grow and hi_y >= static_box[k, 1] - grow):
                    return False
    move = math.sqrt((ex - sx) ** 2 + (ey - sy) ** 2)
    for m in range(moving.shape[0]):
        q = body[moving[m]]
        cur_x = body_current[q, 0]
        cur_y = body_current[q, 1]
        margin = grow + move
        margin += math.sqrt((cur_x - body_previous[q, 0]) ** 2 + (cur_y - body_previous[q, 1]) ** 2)
        margin += body_current[q, 3] * abs(body_current[q, 2] - body_previous[q, 2])
        if not out_of_reach(ex, ey, body_current, q, margin):
            return False
    return True


# compiled without numba's reference counting (``_nrt=False``, as every function here that
# allocates nothing): the arrays handed to the inlined skip test (nothing_near) were otherwise
# counted up and down, atomically, for every particle, which made this loop 2.2 times slower than
# numba's parallel transform of it (whose loop body is compiled without the counts)
@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, _nrt=False)
def sweep_particles(start, stop, position, previous, particle_radius, skin, fluid_friction,
                    kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body, friction, elasticity,
                    cell_start, cell_shapes, static_box, origin_x, origin_y, inv_cell, gnx, gny, moving,
                    body_previous, body_current, hit_body, hit_move):
    """Clamp the move previous -> position of every particle in ``[start, stop)`` against the
    colliders (step 7; run over all of them by :func:`game.threads.split`).

    ``hit_body[i]`` gets the moving body whose surface stopped the particle (-1: none or a
    static one) and ``hit_move[i]`` what the clamp took off the particle's move (m), so the
    coupling can give the body the opposite impulse where the particle ends (its new position).
    Empty arrays keep no record (a scene whose coupling does not read it).
    """
    record = hit_body.shape[0] > 0
    for i in range(start, stop):
        sx = previous[i, 0]
        sy = previous[i, 1]
        ex = position[i, 0]
        ey = position[i, 1]
        if nothing_near(sx, sy, ex, ey, particle_radius, static_box, cell_start, cell_shapes, origin_x, origin_y,
                        inv_cell, gnx, gny, body, moving, body_previous, body_current):
            # most of the water, away from every collider: what the passes below would conclude
            if record:
                hit_body[i] = -1
                hit_move[i, 0] = 0.0
                hit_move[i, 1] = 0.0
            continue
        target_x = ex
        target_y = ey
        touched = -1
        for p in range(SWEEP_PASSES):
            t, cx, cy, nx, ny, k = earliest_hit(
                sx, sy, ex, ey, p == 0, particle_radius, kind, radius, a, b, vertices, vertex_start,
                vertex_count, outer, body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny,
                moving, body_previous, body_current,
            )
            if k < 0:
                break
            if body[k] >= 0 and touched < 0:
                touched = body[k]
            # the rest of the move, split into normal and tangential parts
            rx = ex - cx
            ry = ey - cy
            into = rx * nx + ry * ny
            tx = rx - into * nx
            ty = ry - into * ny
            keep = 1.0 - fluid_friction * friction[k]
            if keep < 0.0:
                keep = 0.0
            bounce = -elasticity[k] * into if into < 0.0 else 0.0
            sx = cx + skin * nx
            sy = cy + skin * ny
            ex = sx + keep * tx + bounce * nx
            ey = sy + keep * ty + bounce * ny
            if p == SWEEP_PASSES - 1:
                ex = sx
                ey = sy
        # a particle that starts or ends inside a collider (spawned there, or squeezed by a
        # body) is pushed out along the nearest surface normal; one squeezed between a body and
        # a surface facing it slides out of the body along its face. Both are corrections of
        # position only: they give the particle no speed and the body no impulse (a squeezed
        # particle moved a few centimetres in one substep would otherwise fling both). A particle
        # pushed out of a surface does lose the part of its move that went into it (``stopped``),
        # as at a swept contact: kept, it would carry the particle back in at the next substep, and
        # one wedged in a corner narrower than itself would keep a speed it gains every substep
        fixed_x = ex
        fixed_y = ey
        stopped_x = 0.0
        stopped_y = 0.0
        pushed = False
        first_k = -1
        first_nx = 0.0
        first_ny = 0.0
        walled = False  # whether a static shape pushed the particle out, and the last one's normal
        wall_nx = 0.0
        wall_ny = 0.0
        for _ in range(PUSH_PASSES):
            d, nx, ny, k = deepest_overlap(
                ex, ey, particle_radius, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving, body_current,
            )
            if k < 0:
                break
            pushed = True
            if body[k] >= 0 and touched < 0:
                touched = body[k]
            if first_k >= 0 and k != first_k and nx * first_nx + ny * first_ny < -0.3:
                squeezer = k if body[k] >= 0 else first_k
                if body[squeezer] >= 0:
                    ex, ey = slide_out(ex, ey, previous[i, 0], previous[i, 1], squeezer, particle_radius, skin,
                                       kind, radius, a, b, vertices, vertex_start, vertex_count, outer,
                                       body, body_current)
                    first_k = -1
                    continue
            if first_k < 0:
                first_k = k
                first_nx = nx
                first_ny = ny
            if body[k] < 0:
                walled = True
                wall_nx = nx
                wall_ny = ny
            ex, ey, stopped_x, stopped_y = push_out(ex, ey, d, nx, ny, particle_radius, skin, fixed_x - previous[i, 0],
                                                    fixed_y - previous[i, 1], stopped_x, stopped_y)
        # the last word goes to the static geometry: a particle the passes above could not free
        # (pressed by a body's corner into a wall, where no two normals face each other) ends out
        # of the wall, never in it or past the world's bounds; if that leaves it inside the body,
        # the body's own push slides it out at the next substep
        for _ in range(STATIC_PASSES if pushed else 0):
            d, nx, ny, k = deepest_overlap(
                ex, ey, particle_radius, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving[:0], body_current,
            )
            if k < 0:
                break
            walled = True
            wall_nx = nx
            wall_ny = ny
            ex, ey, stopped_x, stopped_y = push_out(ex, ey, d, nx, ny, particle_radius, skin, fixed_x - previous[i, 0],
                                                    fixed_y - previous[i, 1], stopped_x, stopped_y)
        # a particle the static geometry's last word left inside a body (pressed by the body's
        # face or corner against a wall or the floor, where no two normals face each other) slides
        # along that wall out of the body, if that leaves it clear of the static geometry: the way
        # out the body's own push would only find at the next substep, from inside the wall
        if walled:
            ex, ey = slide_along_wall(ex, ey, wall_nx, wall_ny, particle_radius, skin, kind, radius, a, b, vertices,
                                      vertex_start, vertex_count, outer, body, cell_start, cell_shapes, origin_x,
                                      origin_y, inv_cell, gnx, gny, moving, body_current)
        # what the corrections undid of the move, taken together, is stopped too: a particle slid
        # out of a body's face into a pocket (between the body, the floor and a wall) was carried
        # back the way it came by two pushes, neither of which faced its move, and would otherwise
        # keep the whole move as speed, gain more at every substep and leave at hundreds of m/s
        if pushed:
            cx = ex - fixed_x
            cy = ey - fixed_y
            c2 = cx * cx + cy * cy
            rx = fixed_x - previous[i, 0] - stopped_x
            ry = fixed_y - previous[i, 1] - stopped_y
            against = rx * cx + ry * cy
            if against < 0.0 and c2 > 0.0:
                stopped_x += against * cx / c2
                stopped_y += against * cy / c2
        position[i, 0] = ex
        position[i, 1] = ey
        previous[i, 0] += ex - fixed_x + stopped_x
        previous[i, 1] += ey - fixed_y + stopped_y
        if record:
            hit_body[i] = touched
            hit_move[i, 0] = target_x - fixed_x
            hit_move[i, 1] = target_y - fixed_y


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, _nrt=False)
def find_contacts(start, stop, count, position, reach, kind, radius, a, b, vertices, vertex_start, vertex_count,
                  outer, body, group, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving,
                  body_current, slots, contact_span, contact_distance, contact_normal, contact_owner, contact_point,
                  overflow):
    """For every particle of ``[start, stop)`` (of ``count``) the nearest surfaces within ``reach``
    (one per collider group, at most ``slots``): distance, outward normal, surface point and shape
    index, in the store's slots ``contact_span[i, 0]`` to ``contact_span[i, 1]``.

    The range fills its share of the store (``[start, stop)``'s share of its length) in particle
    order; a particle that finds fewer than ``slots`` slots left gets no contacts and sets
    ``overflow[0]``: the caller grows the store and searches again."""
    store = contact_distance.shape[0]
    count = max(count, 1)
    cursor = start * store // count
    end = stop * store // count
    for i in range(start, stop):
        px = position[i, 0]
        py = position[i, 1]
        base = cursor
        contact_span[i, 0] = base
        contact_span[i, 1] = base
        if base + slots > end:
            overflow[0] = 1
            continue
        n = 0
        cx = int(math.floor((px - origin_x) * inv_cell))
        cy = int(math.floor((py - origin_y) * inv_cell))
        lo = 0
        hi = 0
        if 0 <= cx < gnx and 0 <= cy < gny:
            c = cy * gnx + cx
            lo = cell_start[c]
            hi = cell_start[c + 1]
        total = (hi - lo) + moving.shape[0]
        for m in range(total):
            if m < hi - lo:
                k = cell_shapes[lo + m]
                if box_gap(k, px, py, kind, radius, a, b) >= reach:
                    continue
                d, nx, ny = signed_distance(k, px, py, kind, radius, a, b, vertices, vertex_start, vertex_count,
                                            outer)
            else:
                k = moving[m - (hi - lo)]
                q = body[k]
                if out_of_reach(px, py, body_current, q, reach):
                    continue
                lx, ly = to_local(px, py, body_current[q, 0], body_current[q, 1], body_current[q, 2])
                if box_gap(k, lx, ly, kind, radius, a, b) >= reach:
                    continue
                d, lnx, lny = signed_distance(k, lx, ly, kind, radius, a, b, vertices, vertex_start,
                                              vertex_count, outer)
                nx, ny = rotate(lnx, lny, body_current[q, 2])
            if d >= reach:
                continue
            # one contact per collider group: the nearest of its pieces
            same = -1
            for s in range(n):
                if group[contact_owner[base + s]] == group[k]:
                    same = s
            # its group's slot if this piece is nearer, else a new one, else the farthest if farther
            slot = -1
            if same >= 0:
                if d < contact_distance[base + same]:
                    slot = same
            elif n < slots:
                slot = n
                n += 1
            else:
                worst = d
                for s in range(n):
                    if contact_distance[base + s] > worst:
                        worst = contact_distance[base + s]
                        slot = s
            if slot < 0:
                continue
            contact_distance[base + slot] = d
            contact_normal[base + slot, 0] = nx
            contact_normal[base + slot, 1] = ny
            contact_owner[base + slot] = k
            contact_point[base + slot, 0] = px - d * nx
            contact_point[base + slot, 1] = py - d * ny
        contact_span[i, 1] = base + n
        cursor = base + n


def transforms_array(bodies, reach=None) -> np.ndarray:
    """(B, 4) array of (x, y, angle, reach) of pymunk bodies, for the kernels above.

    ``reach`` is the distance from the body's origin to the farthest point of its shapes: a
    particle farther than that (plus its own radius) from the body cannot touch it, which lets
    every kernel skip the bodies far from a particle at the cost of one distance. It depends on
    the shapes alone: a caller that steps the same bodies passes it (:func:`body_reach` of each)
    rather than have it measured again from the shapes' vertices at every substep.
    """
    out = np.zeros((max(len(bodies), 1), 4))
    for q, body_ in enumerate(bodies):
        position = body_.position
        out[q, 0] = position.x
        out[q, 1] = position.y
        out[q, 2] = body_.angle
        out[q, 3] = body_reach(body_) if reach is None else reach[q]
    return out


def body_reach(body_) -> float:
    import pymunk

    reach = 0.0
    for shape in body_.shapes:
        if isinstance(shape, pymunk.Circle):
            far = math.hypot(*shape.offset) + shape.radius
        elif isinstance(shape, pymunk.Segment):
            far = max(math.hypot(*shape.a), math.hypot(*shape.b)) + shape.radius
        else:
            far = max((math.hypot(*v) for v in shape.get_vertices()), default=0.0) + shape.radius
        reach = max(reach, far)
    return reach


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def out_of_reach(px, py, transforms, q, margin):
    """True when p (world) is farther than the body's reach plus ``margin`` from its origin."""
    dx = px - transforms[q, 0]
    dy = py - transforms[q, 1]
    r = transforms[q, 3] + margin
    return dx * dx + dy * dy > r * r
