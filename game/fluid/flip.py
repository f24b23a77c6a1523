"""A grid pressure projection for the particles: FLIP blended with PIC on a MAC grid.

The particle solvers (Clavet, PBF) make the water incompressible through its particle pairs: five
or more neighbour passes a substep, and a substep that may move a particle only a share of the
kernel radius. This solver carries the particles' velocities to the faces of a staggered grid of
cells ``kernel_scale`` spacings wide, makes that velocity field divergence free there (one
pressure solve over the water's cells, conjugate gradients with a multigrid preconditioner), and
brings the change back to the particles. A particle's part is two transfers to a few faces; the
substep is limited by the cells a particle crosses (``cfl``, in cells).

The level's colliders are faces of the grid: a face is closed when the line between the centres
of its two cells meets a collider or either centre lies inside one, found with the swept clamp's
own queries (the static colliders once, the moving bodies every substep, in their boxes). A
closed face moves with what closes it, so a body pushes the water; the pressure on a body's faces
is what the water gives it (buoyancy, a jet's push), summed into the Simulation's body impulses.
A body's faces are weighed by how much of each it covers (:func:`cover_faces`: lines across the
face), and its push is taken where those lines reach its surface, so the force and the torque
follow the body's true outline, not the cells' staircase. The particles still move by the swept
clamp, so none passes through a wall.

A grid projection keeps the grid's cells from compressing, not the particles: they drift into
clusters and lose volume over time. Cells holding more particles than at rest get a divergence
that moves the excess out, cells inside the water holding fewer one that draws particles in
(``volume_correction``: the share of the difference undone a substep).

One step (the Simulation's substep, after the prediction ``v += g dt, x += v dt``):

1. the particles' velocities (and their mass, for the cells' density) go to the faces, from
   where the particles were at the start of the substep;
2. the faces closed by colliders take the colliders' velocity; the open ones with no particle
   near take their neighbours' (two layers), and this is the field before the solve;
3. the pressure solve makes the water's cells divergence free (plus the volume correction);
4. each particle's velocity becomes ``flip`` x (its own + the field's change) + (1 - ``flip``) x
   the field, and it moves with the field (midpoint rule) from where it started; the field is
   taken where the move ends if it is faster there (above ``ahead_speed``), and where the field is
   slower than ``slow_speed`` the FLIP share is ``flip_slow`` (:func:`to_particles`);
5. after the Simulation's swept clamp, a particle the clamp did not stop keeps that velocity
   (:meth:`FlipSolver.viscosity`, which sets every velocity); a stopped one gets the clamp's,
   ``v = (x - x_prev) / dt``.

Every kernel is a serial loop or gathers only: the same bits for any thread count.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from game.fluid.grid import cell_of, counting_sort
from game.fluid.kernels import COINCIDENT, separation_direction
from game.physics.colliders import CIRCLE, POLYGON
from game.physics.sweep import deepest_overlap, earliest_hit, signed_distance
from game.threads import split

CLOSED = 1  # a face's mark in the closed arrays (0: open)
SAMPLES = 4  # lines across a face that measure how much of it a body covers (cover_faces)
DIVERGED = 1e6  # a relative residual the solve gives up at: its pressure is dropped for the substep
# the pressure solve's multigrid preconditioner (_precondition): a level of a few cells is the last,
# solved by this many sweeps each way; the coarse correction is scaled up by OVERCORRECTION (a block's
# one value is a poor fit for the smooth error it stands for: 8 iterations at 5k-100k particles with
# 1.8, 23 with 1.0; 2 and over would lose the preconditioner's positivity)
COARSEST = 16
COARSE_SWEEPS = 10
OVERCORRECTION = 1.8
INSIDE = 1e-9  # m: a cell's centre this close to a collider's surface or inside it is inside
# cells from the water the grid's passes work to (water_band): a particle's move samples the field
# a few cells from its own at most, and the extension's second ring differs from the whole grid's
# only at the band's edge
BAND_REACH = 6
SPREAD_TO = 0.5  # spacings: a pair nearer than min_gap is pushed apart to this (spread_apart)


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def classify(i0, i1, j0, j1, ox, oy, dx, nx, ny, solid, cell_owner, u_closed, u_owner, v_closed, v_owner,
             kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body, cell_start, cell_shapes,
             origin_x, origin_y, inv_cell, gnx, gny, moving, body_current):
    """Close the cells ``[i0, i1) x [j0, j1)`` whose centre is inside a collider and the faces
    around them whose two centres a collider separates (only ever closes: a first pass over the
    static colliders, then the moving ones over the static result). ``*_owner`` is the body that
    closes it, -1 a static collider or the grid's edge."""
    i0 = max(i0, 0)
    j0 = max(j0, 0)
    i1 = min(i1, nx)
    j1 = min(j1, ny)
    # earliest_hit's first_pass, False as a value: numba gives a constant False a type of its own, and
    # compiled the query once more for it than for the sweep (1.1 s of a first start)
    later = dx < 0.0
    for i in range(i0, i1):
        for j in range(j0, j1):
            cx = ox + (i + 0.5) * dx
            cy = oy + (j + 0.5) * dx
            _, _, _, k = deepest_overlap(cx, cy, INSIDE, kind, radius, a, b, vertices, vertex_start, vertex_count,
                                         outer, body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx,
                                         gny, moving, body_current)
            if k >= 0 and not solid[i, j]:
                solid[i, j] = 1
                cell_owner[i, j] = body[k]
    # u faces (i, j) lie between cells (i - 1, j) and (i, j); v faces (i, j) between (i, j - 1) and (i, j)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1):
            if u_closed[i, j]:
                continue
            if i == 0 or i == nx:
                u_closed[i, j] = CLOSED
                u_owner[i, j] = -1
                continue
            if solid[i - 1, j] or solid[i, j]:
                u_closed[i, j] = CLOSED
                u_owner[i, j] = cell_owner[i - 1, j] if solid[i - 1, j] else cell_owner[i, j]
                continue
            sx = ox + (i - 0.5) * dx
            sy = oy + (j + 0.5) * dx
            _, _, _, _, _, k = earliest_hit(sx, sy, sx + dx, sy, later, 0.0, kind, radius, a, b, vertices,
                                            vertex_start, vertex_count, outer, body, cell_start, cell_shapes,
                                            origin_x, origin_y, inv_cell, gnx, gny, moving, body_current,
                                            body_current)
            if k >= 0:
                u_closed[i, j] = CLOSED
                u_owner[i, j] = body[k]
    for i in range(i0, i1):
        for j in range(j0, j1 + 1):
            if v_closed[i, j]:
                continue
            if j == 0 or j == ny:
                v_closed[i, j] = CLOSED
                v_owner[i, j] = -1
                continue
            if solid[i, j - 1] or solid[i, j]:
                v_closed[i, j] = CLOSED
                v_owner[i, j] = cell_owner[i, j - 1] if solid[i, j - 1] else cell_owner[i, j]
                continue
            sx = ox + (i + 0.5) * dx
            sy = oy + (j - 0.5) * dx
            _, _, _, _, _, k = earliest_hit(sx, sy, sx, sy + dx, later, 0.0, kind, radius, a, b, vertices,
                                            vertex_start, vertex_count, outer, body, cell_start, cell_shapes,
                                            origin_x, origin_y, inv_cell, gnx, gny, moving, body_current,
                                            body_current)
            if k >= 0:
                v_closed[i, j] = CLOSED
                v_owner[i, j] = body[k]


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def cover_faces(q, ox, oy, dx, nx, ny, solid, u_closed, u_owner, v_closed, v_owner, cover, box, kind, radius, a, b,
                vertices, vertex_start, vertex_count, outer, body, cell_start, cell_shapes, origin_x, origin_y,
                inv_cell, gnx, gny, moving, body_current):
    """How much of each face in body ``q``'s box (``box[q]``: its first column and row, its
    columns and rows, and where its faces start in ``cover``) the body covers, in ``SAMPLES``
    lines parallel to the line between the face's two cell centres, spread across the face. Each
    face gets ``COVER`` numbers (:func:`_slot`): how many lines reach the body from the lower
    cell's centre (that cell's water presses on the body there), how many from the upper's, how
    many meet it at all, and for each of the two sides the mean share of a cell from the centre
    to where the lines reach the body's surface and the mean offset of those lines across the
    face, in cells (where the cell's pressure acts on the body).

    Whether a face is closed stays :func:`classify`'s (its middle line); from a water cell beside
    a cell whose centre is inside the body, the lines run on through that cell (its water is not
    in the solve). The counts weigh the pressure the body gets and the water it moves through the
    face by the part it covers, and an open face's flow by the part it leaves. An open face
    covered in part gets ``q`` as its owner; one a static collider closes is left alone."""
    i0 = box[q, 0]
    j0 = box[q, 1]
    i1 = i0 + box[q, 2]
    j1 = j0 + box[q, 3]
    cos = math.cos(body_current[q, 2])
    sin = math.sin(body_current[q, 2])
    for i in range(max(i0, 1), min(i1 + 1, nx)):
        for j in range(j0, j1):
            if (u_closed[i, j] and u_owner[i, j] < 0) or (solid[i - 1, j] and solid[i, j]):
                continue
            if u_owner[i, j] >= 0 and u_owner[i, j] != q:
                continue
            _cover(cover, _slot(box, q, 0, i, j), u_owner, i, j, ox + (i - 0.5) * dx, oy + (j + 0.5) * dx, 1.0, 0.0,
                   solid[i, j] != 0, solid[i - 1, j] != 0, dx, q, cos, sin, kind, radius, a, b, vertices,
                   vertex_start, vertex_count, outer, body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx,
                   gny, moving, body_current)
    for i in range(i0, i1):
        for j in range(max(j0, 1), min(j1 + 1, ny)):
            if (v_closed[i, j] and v_owner[i, j] < 0) or (solid[i, j - 1] and solid[i, j]):
                continue
            if v_owner[i, j] >= 0 and v_owner[i, j] != q:
                continue
            _cover(cover, _slot(box, q, 1, i, j), v_owner, i, j, ox + (i + 0.5) * dx, oy + (j - 0.5) * dx, 0.0, 1.0,
                   solid[i, j] != 0, solid[i, j - 1] != 0, dx, q, cos, sin, kind, radius, a, b, vertices,
                   vertex_start, vertex_count, outer, body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx,
                   gny, moving, body_current)


COVER = 7  # numbers a face near a body gets in the cover buffer: lines from below, from above, any; where and
# across (in cells) the lines from below reach the body; the same from above


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _slot(box, q, axis, i, j):
    """Where u (``axis`` 0) or v (1) face (i, j) starts in the cover buffer of body ``q``'s box."""
    i0 = box[q, 0]
    j0 = box[q, 1]
    rows = box[q, 3] + axis  # a column of v faces has one more than its cells
    return box[q, 4 + axis] + ((i - i0) * rows + (j - j0)) * COVER


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _cover(cover, at, owner, i, j, sx, sy, ax, ay, ext_lo, ext_hi, dx, q, cos, sin, kind, radius, a, b, vertices,
           vertex_start, vertex_count, outer, body, cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny,
           moving, body_current):
    """:func:`cover_faces` for face (i, j) (its numbers from ``cover[at]``), whose lines run along
    the axis (ax, ay) from the lower cell's centre (sx, sy); ``ext_lo``: the upper cell's centre is
    inside, so the lines from below run on to its far side (``ext_hi`` the same from above).
    Nothing when the face's centre lies farther from the body than any line reaches."""
    later = dx < 0.0  # earliest_hit's first_pass, False as a value (classify says why)
    reach = 1.3 * dx if (ext_lo or ext_hi) else 0.75 * dx
    if _body_distance(sx + 0.5 * ax * dx, sy + 0.5 * ay * dx, q, cos, sin, kind, radius, a, b, vertices, vertex_start,
                      vertex_count, outer, body, moving, body_current) > reach:
        return
    lo = 0
    hi = 0
    hit = 0
    lo_t = 0.0
    hi_t = 0.0
    lo_off = 0.0
    hi_off = 0.0
    for s in range(SAMPLES):
        off = (s + 0.5) / SAMPLES - 0.5  # across the face, in cells
        px = sx + ay * off * dx  # across an axis: (ay, ax)
        py = sy + ax * off * dx
        ex = px + ax * dx
        ey = py + ay * dx
        d0 = _body_distance(px, py, q, cos, sin, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                            moving, body_current)
        d1 = _body_distance(ex, ey, q, cos, sin, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
                            moving, body_current)
        inside0 = d0 < INSIDE
        inside1 = d1 < INSIDE
        if inside0 or inside1:
            hit += 1
        if not inside0:  # from below
            t = _reach(d0, d1, ext_lo, ex + 0.5 * ax * dx, ey + 0.5 * ay * dx, q, cos, sin, kind, radius, a, b,
                       vertices, vertex_start, vertex_count, outer, body, moving, body_current)
            if t >= 0.0:
                lo += 1
                lo_t += t
                lo_off += off
        if not inside1:  # from above
            t = _reach(d1, d0, ext_hi, px - 0.5 * ax * dx, py - 0.5 * ay * dx, q, cos, sin, kind, radius, a, b,
                       vertices, vertex_start, vertex_count, outer, body, moving, body_current)
            if t >= 0.0:
                hi += 1
                hi_t += t
                hi_off += off
        if not inside0 and not inside1 and d0 + d1 < dx:  # a part between the two ends may cross the line
            t, _, _, _, _, k = earliest_hit(px, py, ex, ey, later, 0.0, kind, radius, a, b, vertices, vertex_start,
                                            vertex_count, outer, body, cell_start, cell_shapes, origin_x, origin_y,
                                            inv_cell, gnx, gny, moving, body_current, body_current)
            if k >= 0 and body[k] == q:
                # and where it leaves, from the other end (a body as wide as most of the line: a
                # ball between two centres has its top there, not at its bottom)
                back, _, _, _, _, k = earliest_hit(ex, ey, px, py, later, 0.0, kind, radius, a, b, vertices,
                                                   vertex_start, vertex_count, outer, body, cell_start, cell_shapes,
                                                   origin_x, origin_y, inv_cell, gnx, gny, moving, body_current,
                                                   body_current)
                hit += 1
                lo += 1
                hi += 1
                lo_t += t
                hi_t += back if k >= 0 and body[k] == q else 1.0 - t
                lo_off += off
                hi_off += off
    cover[at] = lo
    cover[at + 1] = hi
    cover[at + 2] = hit
    cover[at + 3] = lo_t / lo if lo > 0 else 0.5
    cover[at + 4] = lo_off / lo if lo > 0 else 0.0
    cover[at + 5] = hi_t / hi if hi > 0 else 0.5
    cover[at + 6] = hi_off / hi if hi > 0 else 0.0
    if hit > 0 and owner[i, j] < 0:
        owner[i, j] = q


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _reach(near, far, extend, x, y, q, cos, sin, kind, radius, a, b, vertices, vertex_start, vertex_count, outer,
           body, moving, body_current):
    """Where a line from an end outside body ``q`` (signed distance ``near``) reaches it, in cells
    from that end: before the far end (``far``, inside), or with ``extend`` before (x, y), half a
    cell beyond it (the distance is linear along the line for a flat surface); -1 if neither."""
    if far < INSIDE:
        return near / (near - far)
    if extend:
        beyond = _body_distance(x, y, q, cos, sin, kind, radius, a, b, vertices, vertex_start, vertex_count, outer,
                                body, moving, body_current)
        if beyond < INSIDE:
            return 1.0 + 0.5 * far / (far - beyond)
    return -1.0


# (not inlined either: _cover would hold five copies of it)
@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _body_distance(px, py, q, cos, sin, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body, moving,
                   body_current):
    """Signed distance from p (world) to body ``q``'s nearest moving shape (below 0: inside);
    ``cos``, ``sin`` of its angle."""
    best = np.inf
    rx = px - body_current[q, 0]
    ry = py - body_current[q, 1]
    lx = cos * rx + sin * ry
    ly = -sin * rx + cos * ry
    for m in range(moving.shape[0]):
        k = moving[m]
        if body[k] != q:
            continue
        d, _, _ = signed_distance(k, lx, ly, kind, radius, a, b, vertices, vertex_start, vertex_count, outer)
        if d < best:
            best = d
    return best


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def body_box(q, kind, radius, a, b, vertices, vertex_start, vertex_count, body, moving, body_current):
    """Body ``q``'s box in the world now (its moving shapes', grown by their radii): a plank's is
    as long and as thin as the plank, where a box of its reach would be as tall as it is long."""
    cos = math.cos(body_current[q, 2])
    sin = math.sin(body_current[q, 2])
    x = body_current[q, 0]
    y = body_current[q, 1]
    lo_x = np.inf
    lo_y = np.inf
    hi_x = -np.inf
    hi_y = -np.inf
    for m in range(moving.shape[0]):
        k = moving[m]
        if body[k] != q:
            continue
        r = radius[k]
        if kind[k] == POLYGON:  # its vertices (a and b hold its box)
            first = vertex_start[k]
            count = vertex_count[k]
        else:  # a circle's centre or a segment's two ends
            first = 0
            count = 1 if kind[k] == CIRCLE else 2
        for n in range(count):
            if kind[k] == POLYGON:
                px = vertices[first + n, 0]
                py = vertices[first + n, 1]
            elif n == 0:
                px = a[k, 0]
                py = a[k, 1]
            else:
                px = b[k, 0]
                py = b[k, 1]
            wx = x + cos * px - sin * py
            wy = y + sin * px + cos * py
            lo_x = min(lo_x, wx - r)
            lo_y = min(lo_y, wy - r)
            hi_x = max(hi_x, wx + r)
            hi_y = max(hi_y, wy + r)
    return lo_x, lo_y, hi_x, hi_y


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def open_share(ox, oy, dx, nx, ny, share, kind, radius, a, b, vertices, vertex_start, vertex_count, outer, body,
               cell_start, cell_shapes, origin_x, origin_y, inv_cell, gnx, gny, moving, body_current):
    """Each cell centre's share of the particles a uniform water around it would give it, with the
    static solids taking their part of its reach (bilinear weights, sampled 4 x 4 per cell): 7/8
    next to a wall on a cell boundary, 1 in open water. Cells with no open sample keep 1."""
    samples = 4
    share[:, :] = 0.0
    step = dx / samples
    for i in range(nx):
        for j in range(ny):
            for si in range(samples):
                for sj in range(samples):
                    px = ox + i * dx + (si + 0.5) * step
                    py = oy + j * dx + (sj + 0.5) * step
                    _, _, _, k = deepest_overlap(px, py, INSIDE, kind, radius, a, b, vertices, vertex_start,
                                                 vertex_count, outer, body, cell_start, cell_shapes, origin_x,
                                                 origin_y, inv_cell, gnx, gny, moving, body_current)
                    if k >= 0:
                        continue
                    # bilinear weights onto the four centres around the sample, those inside
                    ci, cj, w00, w10, w01, w11 = _bilinear((px - ox) / dx - 0.5, (py - oy) / dx - 0.5)
                    _add_inside(share, ci, cj, nx, ny, w00)
                    _add_inside(share, ci + 1, cj, nx, ny, w10)
                    _add_inside(share, ci, cj + 1, nx, ny, w01)
                    _add_inside(share, ci + 1, cj + 1, nx, ny, w11)
    full = float(samples * samples)
    for i in range(nx):
        for j in range(ny):
            value = share[i, j] / full
            share[i, j] = value if value > 0.05 else 1.0


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _add_inside(field, i, j, ni, nj, value):
    if 0 <= i < ni and 0 <= j < nj:
        field[i, j] += value


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _weights(f):
    """Cell index and the linear weight of the next node for a position ``f`` in node units."""
    i = int(math.floor(f))
    return i, f - i


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _bilinear(fx, fy):
    """The node below and left of node coordinates (fx, fy) and the bilinear weights of it and the
    three others: (i, j, w00, w10, w01, w11)."""
    i, tx = _weights(fx)
    j, ty = _weights(fy)
    return i, j, (1.0 - tx) * (1.0 - ty), tx * (1.0 - ty), (1.0 - tx) * ty, tx * ty


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _splat(field, weight, fx, fy, value):
    """Add ``value`` with bilinear weights at node coordinates (fx, fy) to ``field`` and the weights
    to ``weight``; nothing when the four nodes are not all inside."""
    i, j, w00, w10, w01, w11 = _bilinear(fx, fy)
    if 0 <= i and i + 1 < field.shape[0] and 0 <= j and j + 1 < field.shape[1]:
        field[i, j] += w00 * value
        weight[i, j] += w00
        field[i + 1, j] += w10 * value
        weight[i + 1, j] += w10
        field[i, j + 1] += w01 * value
        weight[i, j + 1] += w01
        field[i + 1, j + 1] += w11 * value
        weight[i + 1, j + 1] += w11


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def to_grid(n, position, velocity, ox, oy, dx, nx, ny, u, uw, v, vw, mass, cell, first, end):
    """Each particle's velocity onto the faces (bilinear weights; ``u``, ``v`` end as the weighted
    means), its weight onto the cells' centres (``mass``: particles per cell) and its cell
    (``cell[i, j]`` is 1 where a particle lies in it); ``first[i]`` and ``end[i]`` the first row of
    column ``i`` that holds a particle and the one after its last (``ny`` and 0: none)."""
    for i in range(nx):
        first[i] = ny
        end[i] = 0
    u[:, :] = 0.0
    uw[:, :] = 0.0
    v[:, :] = 0.0
    vw[:, :] = 0.0
    mass[:, :] = 0.0
    cell[:, :] = 0
    inv = 1.0 / dx
    for p in range(n):
        x = (position[p, 0] - ox) * inv
        y = (position[p, 1] - oy) * inv
        _splat(u, uw, x, y - 0.5, velocity[p, 0])  # u faces sit at (i, j + 1/2)
        _splat(v, vw, x - 0.5, y, velocity[p, 1])  # v faces at (i + 1/2, j)
        # cell centres at (i + 1/2, j + 1/2)
        i, j, w00, w10, w01, w11 = _bilinear(x - 0.5, y - 0.5)
        if 0 <= i and i + 1 < nx and 0 <= j and j + 1 < ny:
            mass[i, j] += w00
            mass[i + 1, j] += w10
            mass[i, j + 1] += w01
            mass[i + 1, j + 1] += w11
        ci = int(math.floor(x))
        cj = int(math.floor(y))
        if 0 <= ci < nx and 0 <= cj < ny:
            cell[ci, cj] = 1
            if cj < first[ci]:
                first[ci] = cj
            if cj >= end[ci]:
                end[ci] = cj + 1
    for i in range(nx + 1):
        for j in range(ny):
            if uw[i, j] > 0.0:
                u[i, j] /= uw[i, j]
    for i in range(nx):
        for j in range(ny + 1):
            if vw[i, j] > 0.0:
                v[i, j] /= vw[i, j]


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def solid_velocity(nx, ny, ox, oy, dx, dt, u, u_closed, u_owner, v, v_closed, v_owner, body_previous, body_current):
    """A closed face moves with what closes it: a static collider not at all, a body with its
    velocity at the face's centre over this substep (its transforms before and after it)."""
    inv = 1.0 / dt
    for i in range(nx + 1):
        for j in range(ny):
            if u_closed[i, j]:
                q = u_owner[i, j]
                u[i, j] = 0.0 if q < 0 else body_u(j, oy, dx, inv, body_previous, body_current, q)
    for i in range(nx):
        for j in range(ny + 1):
            if v_closed[i, j]:
                q = v_owner[i, j]
                v[i, j] = 0.0 if q < 0 else body_v(i, ox, dx, inv, body_previous, body_current, q)


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def body_u(j, oy, dx, inv, body_previous, body_current, q):
    """Body ``q``'s horizontal velocity over the substep (1 / ``inv`` long) at row ``j``'s u faces."""
    return (_moved(body_previous, body_current, q, 0, inv)
            - _moved(body_previous, body_current, q, 2, inv) * oy_of(j, oy, dx, body_current, q))


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def body_v(i, ox, dx, inv, body_previous, body_current, q):
    """The same upward, at column ``i``'s v faces."""
    return (_moved(body_previous, body_current, q, 1, inv)
            + _moved(body_previous, body_current, q, 2, inv) * ox_of(i, ox, dx, body_current, q))


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _moved(body_previous, body_current, q, c, inv):
    """Body ``q``'s velocity over the substep in transform component ``c`` (x, y, angle)."""
    return (body_current[q, c] - body_previous[q, c]) * inv


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def extrapolate(nx, ny, u, u_known, v, v_known, layers, band):
    """Give the open faces no particle or fluid cell defines (``*_known`` 0) the mean of their
    known neighbours, ``layers`` rings out (the known flags are updated: 2 for a filled face),
    on the faces of ``band``'s rows 2-5 (:func:`water_band`)."""
    for layer in range(layers):
        mark = 2 + layer
        for i in range(1, nx):
            for j in range(band[4, i], band[5, i]):
                if u_known[i, j]:
                    continue
                total = 0.0
                count = 0
                if u_known[i - 1, j] and u_known[i - 1, j] < mark:
                    total += u[i - 1, j]
                    count += 1
                if u_known[i + 1, j] and u_known[i + 1, j] < mark:
                    total += u[i + 1, j]
                    count += 1
                if j > 0 and u_known[i, j - 1] and u_known[i, j - 1] < mark:
                    total += u[i, j - 1]
                    count += 1
                if j + 1 < ny and u_known[i, j + 1] and u_known[i, j + 1] < mark:
                    total += u[i, j + 1]
                    count += 1
                if count:
                    u[i, j] = total / count
                    u_known[i, j] = mark
        for i in range(nx):
            for j in range(band[2, i], band[3, i]):
                if v_known[i, j]:
                    continue
                total = 0.0
                count = 0
                if v_known[i, j - 1] and v_known[i, j - 1] < mark:
                    total += v[i, j - 1]
                    count += 1
                if v_known[i, j + 1] and v_known[i, j + 1] < mark:
                    total += v[i, j + 1]
                    count += 1
                if i > 0 and v_known[i - 1, j] and v_known[i - 1, j] < mark:
                    total += v[i - 1, j]
                    count += 1
                if i + 1 < nx and v_known[i + 1, j] and v_known[i + 1, j] < mark:
                    total += v[i + 1, j]
                    count += 1
                if count:
                    v[i, j] = total / count
                    v_known[i, j] = mark


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def known_faces(nx, ny, uw, u_closed, u_owner, u_known, vw, v_closed, v_owner, v_known, fluid, cell, solid, stage,
                band):
    """Which faces hold a value before extrapolation: closed ones, and open ones a particle
    reached (``stage`` 0, before the solve) or next to a water cell or an air cell that holds
    particles (1, after it: a free-surface cell less than half full, whose particles fly on with
    their own velocity; the water's, carried out to them, would take their fall away). For the
    field's change (2) a face a static collider closes has none: it takes the water's beside it,
    so a particle next to a wall gets the same change as one a cell away (a wall's own zero
    would leave it the gravity the solve took from the water, substep after substep).

    The field itself keeps a static solid's zeros inside it, so a particle in the first row beside
    a wall samples them with the row's and slides slower than the water a cell out: a wall's
    friction at the scale of a cell. Taking the water's instead (free slip) left a shallow pool
    sloshing (the volume case's drift 0.014 -> 0.10, the dam break's front 0.033 -> 0.055)."""
    for i in range(nx + 1):
        for j in range(band[8, i], band[9, i]):
            if u_closed[i, j]:
                u_known[i, j] = 0 if (stage == 2 and u_owner[i, j] < 0) else 1
            elif stage > 0:
                u_known[i, j] = 1 if (fluid[i - 1, j] or fluid[i, j] or _holds(i - 1, j, cell, solid)
                                      or _holds(i, j, cell, solid)) else 0
            else:
                u_known[i, j] = 1 if uw[i, j] > 0.0 else 0
    for i in range(nx):
        for j in range(band[6, i], band[7, i]):
            if v_closed[i, j]:
                v_known[i, j] = 0 if (stage == 2 and v_owner[i, j] < 0) else 1
            elif stage > 0:
                v_known[i, j] = 1 if (fluid[i, j - 1] or fluid[i, j] or _holds(i, j - 1, cell, solid)
                                      or _holds(i, j, cell, solid)) else 0
            else:
                v_known[i, j] = 1 if vw[i, j] > 0.0 else 0


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def assemble(nx, ny, ox, oy, dx, dt, gx, gy, u, u_closed, u_owner, v, v_closed, v_owner, cover, box, solid, cell, mass,
             rest_mass, share, correction, fluid, index, ci, cj, left, right, down, up, group, queue, diag, rhs,
             airy, entry_cell, entry_body, entry_w, entry_shift, wr, wu, body_inverse, body_previous, body_current,
             band):
    """The pressure system over the cells ``fluid`` marks 1 (FlipSolver.solve's docstring), found in
    the rows ``band[0]`` to ``band[1]`` of :func:`water_band` and numbered column by column as over
    the whole grid: the cells' numbering (in ``index``, which the caller set to -1 everywhere),
    neighbours, the weights of the links right and up (``wr``, ``wu``: the share of the face a body
    leaves open, 1 where none covers it), diagonal and right-hand side and the body entries.
    ``airy`` gets each cell's open faces to the air. Returns the cells, the entries, and the cells'
    largest and summed excess of particles."""
    inv = 1.0 / dt
    m = np.int64(0)  # (a literal 0 compiled _ground_sealed once more, for that type)
    for i in range(nx):
        for j in range(band[0, i], band[1, i]):
            if fluid[i, j] == 1:
                index[i, j] = m
                m += 1
    worst = 0.0
    total = 0.0
    entries = np.int64(0)
    no = np.int64(0)  # (literal arguments would compile _side once for each)
    yes = np.int64(1)
    for i in range(nx):
        for j in range(band[0, i], band[1, i]):
            k = index[i, j]
            if k < 0:
                continue
            ci[k] = i
            cj[k] = j
            left[k] = -1
            right[k] = -1
            down[k] = -1
            up[k] = -1
            wr[k] = 1.0
            wu[k] = 1.0
            # each face: open (to a neighbour or the air), or closed; a body may cover part of an
            # open face and need not cover all of a closed one (cover_faces): the water flows through
            # the part left open, and where the body covers the face (an entry: the cell's outward
            # normal s and the face's velocity per body velocity, w = s J, times the part) the
            # body's velocity moves the water and the cell's pressure pushes the body
            # a face to an air cell: the surface lies theta of the way to its centre
            air = 1.0 / _theta(mass, rest_mass, share, i, j)
            cx = ox + (i + 0.5) * dx
            cy = oy + (j + 0.5) * dx
            e = 0.0
            open_air = 0.0
            w, pushed, entries = _side(cover, box, u_owner[i, j], no, i, j, yes, u_closed[i, j], k, cx, cy, -1.0, 0.0,
                                       dx, dt, gx, gy, inv, body_inverse, body_previous, body_current, entry_cell,
                                       entry_body, entry_w, entry_shift, entries)
            f_left = w * u[i, j]
            if not u_closed[i, j]:
                left[k] = index[i - 1, j]
                e += w if left[k] >= 0 else w * air
                open_air += 0.0 if left[k] >= 0 else w
            w, out, entries = _side(cover, box, u_owner[i + 1, j], no, i + 1, j, no, u_closed[i + 1, j], k, cx, cy,
                                    1.0, 0.0, dx, dt, gx, gy, inv, body_inverse, body_previous, body_current,
                                    entry_cell, entry_body, entry_w, entry_shift, entries)
            pushed += out
            f_right = w * u[i + 1, j]
            if not u_closed[i + 1, j]:
                right[k] = index[i + 1, j]
                wr[k] = w
                e += w if right[k] >= 0 else w * air
                open_air += 0.0 if right[k] >= 0 else w
            w, out, entries = _side(cover, box, v_owner[i, j], yes, i, j, yes, v_closed[i, j], k, cx, cy, 0.0, -1.0,
                                    dx, dt, gx, gy, inv, body_inverse, body_previous, body_current, entry_cell,
                                    entry_body, entry_w, entry_shift, entries)
            pushed += out
            f_down = w * v[i, j]
            if not v_closed[i, j]:
                down[k] = index[i, j - 1]
                e += w if down[k] >= 0 else w * air
                open_air += 0.0 if down[k] >= 0 else w
            w, out, entries = _side(cover, box, v_owner[i, j + 1], yes, i, j + 1, no, v_closed[i, j + 1], k, cx, cy,
                                    0.0, 1.0, dx, dt, gx, gy, inv, body_inverse, body_previous, body_current,
                                    entry_cell, entry_body, entry_w, entry_shift, entries)
            pushed += out
            f_up = w * v[i, j + 1]
            if not v_closed[i, j + 1]:
                up[k] = index[i, j + 1]
                wu[k] = w
                e += w if up[k] >= 0 else w * air
                open_air += 0.0 if up[k] >= 0 else w
            airy[k] = open_air
            diag[k] = e
            excess = mass[i, j] / (rest_mass * share[i, j]) - 1.0
            if excess > worst:
                worst = excess
            total += abs(excess) if excess > 0.0 else 0.0
            # a cell below its share of particles contracts only inside the water (at the surface
            # a cell is partly air)
            inner = (_filled(i - 1, j, nx, ny, cell, solid) and _filled(i + 1, j, nx, ny, cell, solid)
                     and _filled(i, j - 1, nx, ny, cell, solid) and _filled(i, j + 1, nx, ny, cell, solid))
            lowest = -0.5 if inner else 0.0
            source = correction * min(max(excess, lowest), 1.0) * dx / dt
            rhs[k] = source - (f_right - f_left + f_up - f_down) - pushed
    # a cell no open face leads out of (water shut in between a body and a wall, or in a pocket
    # of a body) takes no part: its water cannot move but with the body, and as an unknown it
    # could only hold the body to the water's volume there (its particles move with the faces
    # around them)
    kept = 0
    for e in range(entries):
        if diag[entry_cell[e]] > 0.0:
            entry_cell[kept] = entry_cell[e]
            entry_body[kept] = entry_body[e]
            entry_shift[kept] = entry_shift[e]
            for c in range(3):
                entry_w[kept, c] = entry_w[e, c]
            kept += 1
    entries = kept
    _ground_sealed(m, left, right, down, up, diag, airy, group, queue)
    return m, entries, worst, total


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def solve_pressure(m, tolerance, max_iterations, ci, cj, left, right, down, up, wr, wu, diag, rhs, x, res, z, d, az,
                   entries, entry_cell, entry_body, entry_w, body_inverse, body_sum, scale, warm, agg, level_start,
                   cmap, lci, lcj, lleft, lright, ldown, lup, lagg, lwr, lwu, ldiag, lb, lx):
    """Conjugate gradients preconditioned by a multigrid V-cycle (``_hierarchy``, ``_precondition``:
    the iterations stay about as many however large the water), from x = 0 or (``warm``) from the x
    given, to a largest residual of ``tolerance`` times the right-hand side's; returns the
    iterations and that ratio reached (a diverged solve leaves x = 0)."""
    r0 = 0.0
    for k in range(m):
        if diag[k] == 0.0 or not warm:
            x[k] = 0.0
        r0 = max(r0, abs(rhs[k]) if diag[k] > 0.0 else 0.0)
    if warm:
        _multiply(m, x, az, diag, left, right, down, up, wr, wu, entries, entry_cell, entry_body, entry_w, body_inverse,
                  body_sum, scale)
    for k in range(m):
        res[k] = (rhs[k] - (az[k] if warm else 0.0)) if diag[k] > 0.0 else 0.0
    iterations = 0
    start = 0.0
    for k in range(m):
        start = max(start, abs(res[k]))
    relative = start / r0 if r0 > 0.0 else 0.0
    if m > 0 and r0 > 0.0 and start > tolerance * r0:
        levels = _hierarchy(m, ci, cj, left, right, down, up, wr, wu, diag, agg, level_start, cmap, lci, lcj, lleft,
                            lright, ldown, lup, lagg, lwr, lwu, ldiag)
        sigma = _precondition(m, res, z, left, right, down, up, wr, wu, diag, agg, levels, level_start, lleft, lright,
                              ldown, lup, lagg, lwr, lwu, ldiag, lb, lx)
        for k in range(m):
            d[k] = z[k]
        while iterations < max_iterations:
            iterations += 1
            dot = _multiply(m, d, az, diag, left, right, down, up, wr, wu, entries, entry_cell, entry_body, entry_w,
                            body_inverse, body_sum, scale)
            if dot <= 0.0:
                break
            alpha = sigma / dot
            largest = 0.0
            for k in range(m):
                x[k] += alpha * d[k]
                res[k] -= alpha * az[k]
                largest = max(largest, abs(res[k]))
            relative = largest / r0
            if relative <= tolerance:
                break
            if not relative < DIVERGED:  # (NaN included) drop it: no pressure this substep
                for k in range(m):
                    x[k] = 0.0
                break
            fresh = _precondition(m, res, z, left, right, down, up, wr, wu, diag, agg, levels, level_start, lleft,
                                  lright, ldown, lup, lagg, lwr, lwu, ldiag, lb, lx)
            beta = fresh / sigma
            sigma = fresh
            for k in range(m):
                d[k] = z[k] + beta * d[k]
    return iterations, relative


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def mark_water(nx, ny, u_owner, v_owner, cell, solid, mass, rest_mass, share, fluid, band):
    """``fluid`` 1 on the cells the pressure solve takes as water (FlipSolver.solve), 0 on the others
    in ``band[0]`` to ``band[1]`` (every cell that holds a particle lies there, :func:`water_band`;
    the caller clears the rest)."""
    for i in range(nx):
        for j in range(band[0, i], band[1, i]):
            fluid[i, j] = 1 if (cell[i, j] > 0 and not solid[i, j]) else 0
    # a cell at the free surface whose fill puts the surface below its centre is air: its centre
    # lies above the water, and its pressure there is the air's (not beside a body: its fill
    # does not count the part of the cell the body takes)
    for i in range(nx):
        for j in range(band[0, i], band[1, i]):
            if (fluid[i, j] == 1 and mass[i, j] < 0.5 * rest_mass * share[i, j]
                    and u_owner[i, j] < 0 and u_owner[i + 1, j] < 0 and v_owner[i, j] < 0 and v_owner[i, j + 1] < 0
                    and _beside_air(i, j, nx, ny, cell, solid)):
                fluid[i, j] = 0  # (the test reads the particle counts, not these marks)


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def open_tension(m, x, ci, cj, fluid):
    """Water cannot pull: each of the ``m`` cells the solve left under tension (x < 0) opens to the
    air (``fluid`` 2), and the solve is to run again without it (its particles fly on with the faces
    around them), from the last solve's pressure where it pushed: the cells still water keep their
    order, so their values close up in ``x``. Returns how many opened."""
    opened = 0
    for k in range(m):
        if x[k] < 0.0:
            fluid[ci[k], cj[k]] = 2
            opened += 1
    if opened > 0:
        kept = 0
        for k in range(m):
            if fluid[ci[k], cj[k]] == 1:
                x[kept] = max(x[k], 0.0)
                kept += 1
    return opened


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False)
def apply_pressure(nx, ny, ox, oy, dx, u, u_closed, u_owner, v, v_closed, v_owner, mass, rest_mass, share, fluid,
                   index, x, entries, entry_cell, entry_body, entry_w, entry_shift, body_inverse, body_current,
                   body_sum, scale):
    """Subtract the last solve's pressure gradient (x, on the cells ``fluid`` marks 1) from the open
    faces next to water; give each body its impulse (``body_sum``) and move its closed faces with
    the velocity that gives."""
    # the pressure where it pushes, from the last solve (its cells are the ones ``fluid`` marks 1)
    for i in range(1, nx):
        for j in range(ny):
            if u_closed[i, j]:
                continue
            if fluid[i - 1, j] == 1 and fluid[i, j] == 1:
                u[i, j] -= x[index[i, j]] - x[index[i - 1, j]]
            elif fluid[i - 1, j] == 1:
                u[i, j] += x[index[i - 1, j]] / _theta(mass, rest_mass, share, i - 1, j)
            elif fluid[i, j] == 1:
                u[i, j] -= x[index[i, j]] / _theta(mass, rest_mass, share, i, j)
    for i in range(nx):
        for j in range(1, ny):
            if v_closed[i, j]:
                continue
            if fluid[i, j - 1] == 1 and fluid[i, j] == 1:
                v[i, j] -= x[index[i, j]] - x[index[i, j - 1]]
            elif fluid[i, j - 1] == 1:
                v[i, j] += x[index[i, j - 1]] / _theta(mass, rest_mass, share, i, j - 1)
            elif fluid[i, j] == 1:
                v[i, j] -= x[index[i, j]] / _theta(mass, rest_mass, share, i, j)
    for i in range(nx):
        for j in range(ny):
            if fluid[i, j] == 2:  # an opened cell holds water for the faces' extrapolation
                fluid[i, j] = 1
    # each body's impulse, and its closed faces move with the velocity it gives. The solve's
    # pressure lies at the cells' centres, off the body's surface: a covered part gets the cell's
    # plus the weight of the water between the centre and where the lines across the face reach
    # the body (``entry_shift``, g . (surface - centre) in the pressure's units, _side; without it
    # a floating body sat rho g dx / 2 too high), never a pull where the cell had a push. The
    # shift is not in the solve: the water beside a body is off
    # divergence free by it (0.09 m/s, 2 % of a cell a substep, beside a tilted floating box).
    # Taken into the right-hand side instead (consistent), the solve gives part of it back: the
    # floating case read 0.067 against 0.036 at its 4 s (both about 0.08 at 6 s, the boxes still
    # rocking), Archimedes' pool the same within 0.01.
    body_sum[:, :] = 0.0
    for e in range(entries):
        q = entry_body[e]
        k = entry_cell[e]
        value = x[k] + entry_shift[e]
        if x[k] >= 0.0 and value < 0.0:
            value = 0.0
        value *= scale
        for c in range(3):
            body_sum[q, c] += entry_w[e, c] * value
    for i in range(nx + 1):
        for j in range(ny):
            q = u_owner[i, j]
            if u_closed[i, j] and q >= 0 and body_inverse[q, 0] > 0.0:
                u[i, j] += body_sum[q, 0] * body_inverse[q, 0] - oy_of(j, oy, dx, body_current, q) * body_sum[q, 2] * \
                    body_inverse[q, 2]
    for i in range(nx):
        for j in range(ny + 1):
            q = v_owner[i, j]
            if v_closed[i, j] and q >= 0 and body_inverse[q, 0] > 0.0:
                v[i, j] += body_sum[q, 1] * body_inverse[q, 1] + ox_of(i, ox, dx, body_current, q) * body_sum[q, 2] * \
                    body_inverse[q, 2]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _entry(entry_cell, entry_body, entry_w, entry_shift, n, k, q, wx, wy, arm, shift):
    """Record entry ``n`` (water cell ``k`` beside a face of body ``q``: w = (wx, wy, arm), the
    face's hydrostatic ``shift``); returns the count of entries."""
    entry_cell[n] = k
    entry_body[n] = q
    entry_w[n, 0] = wx
    entry_w[n, 1] = wy
    entry_w[n, 2] = arm
    entry_shift[n] = shift
    return n + 1


# a function of its own, not inlined: assemble calls it for each of a cell's four faces, and four
# inlined copies took 2 s more of the first compile than one compiled function (the same bits)
@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _side(cover, box, q, axis, fi, fj, upper, closed, k, cx, cy, nx_, ny_, dx, dt, gx, gy, inv, body_inverse,
          body_previous, body_current, entry_cell, entry_body, entry_w, entry_shift, entries):
    """Water cell ``k`` (centre (cx, cy)) at its face (fi, fj) of ``axis`` (0: u, 1: v), whose
    outward normal is (nx_, ny_); ``upper``: the cell is the face's upper one, ``q`` the face's
    owner. Returns the share of the face open to the water, the water the owner moves out of the
    cell through its part of the face (its velocity over the substep), and the count of entries,
    one more for a dynamic owner: its push and turn per unit of the cell's pressure, at the points
    where the lines across the face reach the body, and the weight of the water between the cell's
    centre and those points (``entry_shift``)."""
    if q < 0:
        return (0.0 if closed else 1.0), 0.0, entries
    at = _slot(box, q, axis, fi, fj)
    w = 0.0 if closed else 1.0 - cover[at + 2] / SAMPLES
    side = at + 3 + (2 if upper else 0)
    c = cover[at + (1 if upper else 0)] / SAMPLES
    if c <= 0.0:
        return w, 0.0, entries
    t = cover[side] * dx  # from the centre along the normal
    across = cover[side + 1] * dx  # and across the face: (ny_, nx_) up to sign, the axis across
    tx = abs(ny_)
    ty = abs(nx_)
    rx = cx + nx_ * t + tx * across - body_current[q, 0]
    ry = cy + ny_ * t + ty * across - body_current[q, 1]
    arm = ny_ * rx - nx_ * ry
    moved = c * (nx_ * _moved(body_previous, body_current, q, 0, inv) + ny_ * _moved(body_previous, body_current, q, 1,
                                                                                      inv)
                 + arm * _moved(body_previous, body_current, q, 2, inv))
    if body_inverse[q, 0] > 0.0:
        shift = ((gx * nx_ + gy * ny_) * t + (gx * tx + gy * ty) * across) * dt / dx
        entries = _entry(entry_cell, entry_body, entry_w, entry_shift, entries, k, q, c * nx_, c * ny_, c * arm, shift)
    return w, moved, entries


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def oy_of(j, oy, dx, body_current, q):
    """Height of row ``j``'s cell centres above body ``q``'s centre."""
    return oy + (j + 0.5) * dx - body_current[q, 1]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def ox_of(i, ox, dx, body_current, q):
    """The same across, for column ``i``."""
    return ox + (i + 0.5) * dx - body_current[q, 0]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _row(k, x, diag, left, right, down, up, wr, wu):
    """(A x)[k] for the cells' matrix A without the bodies' entries: the diagonal, less each open
    link's weight times the neighbour (cell k's links right and up weigh ``wr[k]``, ``wu[k]``)."""
    t = diag[k] * x[k]
    if left[k] >= 0:
        t -= wr[left[k]] * x[left[k]]
    if right[k] >= 0:
        t -= wr[k] * x[right[k]]
    if down[k] >= 0:
        t -= wu[down[k]] * x[down[k]]
    if up[k] >= 0:
        t -= wu[k] * x[up[k]]
    return t


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _multiply(m, d, out, diag, left, right, down, up, wr, wu, entries, entry_cell, entry_body, entry_w, body_inverse,
              body_sum, scale):
    """out = (A + W^T M^-1 W scale) d; returns d . out."""
    for k in range(m):
        out[k] = _row(k, d, diag, left, right, down, up, wr, wu)
    if entries > 0:
        body_sum[:, :] = 0.0
        for e in range(entries):
            q = entry_body[e]
            value = d[entry_cell[e]]
            for c in range(3):
                body_sum[q, c] += entry_w[e, c] * value
        for q in range(body_sum.shape[0]):
            for c in range(3):
                body_sum[q, c] *= body_inverse[q, c] * scale
        for e in range(entries):
            q = entry_body[e]
            out[entry_cell[e]] += (entry_w[e, 0] * body_sum[q, 0] + entry_w[e, 1] * body_sum[q, 1]
                                   + entry_w[e, 2] * body_sum[q, 2])
    dot = 0.0
    for k in range(m):
        dot += out[k] * d[k]
    return dot


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _ground_sealed(m, left, right, down, up, diag, airy, group, queue):
    """Give every group of water cells that no air face bounds (water sealed in static solids, in a
    kinematic body, or between a body and a wall) one air face of its own at its first cell:
    without one its pressure has no reference, the matrix is singular (a body's faces do not
    always fix it: the water it shuts in against a wall pushes it both ways at once), and the
    solve diverged (pressures of 1e15, every particle flung out; a crate dragged into a basin's
    wall, 11 s into the soak). The group's water then keeps its shape but not its volume exactly."""
    for k in range(m):
        group[k] = -1
    for start in range(m):
        if group[start] >= 0 or diag[start] == 0.0:
            continue
        head = 0
        tail = 1
        queue[0] = start
        group[start] = start
        grounded = False
        while head < tail:
            k = queue[head]
            head += 1
            for other in (left[k], right[k], down[k], up[k]):
                if other >= 0 and group[other] < 0:
                    group[other] = start
                    queue[tail] = other
                    tail += 1
            if airy[k] > 1e-9:
                grounded = True
        if not grounded:
            diag[start] += 1.0


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _theta(mass, rest_mass, share, i, j):
    """The surface's share of the way from water cell (i, j) toward an air cell's centre."""
    return _surface_share(mass[i, j] / (rest_mass * share[i, j]))


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _surface_share(filled):
    """Where the water's surface lies, from a cell's centre toward an air cell's, as a share of the
    way (the ghost fluid boundary: the air's zero pressure there instead of at the air cell's
    centre). ``filled`` is the cell's particles over its rest share: bilinear weights give a
    full cell below with the surface s cells above the centre 1 - (1 - s)^2 / 2, and (1 + s)^2 / 2
    for a surface below it (s < 0). Kept within [0.2, 1] (a surface nearer the centre would make
    the solve stiff)."""
    f = min(max(filled, 0.0), 1.0)
    if f >= 0.5:
        s = 1.0 - math.sqrt(2.0 * (1.0 - f))
    else:
        s = math.sqrt(2.0 * f) - 1.0
    return min(max(s, 0.2), 1.0)


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _holds(i, j, cell, solid):
    """Cell (i, j) (inside the grid) has a particle in it and no solid."""
    return 0 <= i < cell.shape[0] and 0 <= j < cell.shape[1] and cell[i, j] > 0 and not solid[i, j]


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _beside_air(i, j, nx, ny, cell, solid):
    """Cell (i, j) has a neighbour inside the grid with no particle and no solid in it."""
    for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        a = i + di
        b = j + dj
        if 0 <= a < nx and 0 <= b < ny and cell[a, b] == 0 and not solid[a, b]:
            return True
    return False


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _filled(i, j, nx, ny, cell, solid):
    """Cell (i, j) holds water or is solid (outside the grid counts as solid)."""
    if i < 0 or j < 0 or i >= nx or j >= ny:
        return True
    return cell[i, j] > 0 or solid[i, j] != 0


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _smooth(s, e, step, b, x, left, right, down, up, wr, wu, diag):
    """One Gauss-Seidel sweep over cells ``s`` to ``e`` (forward for ``step`` 1, backward for -1) of
    A x = b, A the cells' matrix without the bodies' entries (neighbour k: its link's weight)."""
    k = s if step > 0 else e - 1
    for _ in range(e - s):
        dk = diag[k]
        if dk > 0.0:
            t = b[k]
            if left[k] >= 0:
                t += wr[left[k]] * x[left[k]]
            if right[k] >= 0:
                t += wr[k] * x[right[k]]
            if down[k] >= 0:
                t += wu[down[k]] * x[down[k]]
            if up[k] >= 0:
                t += wu[k] * x[up[k]]
            x[k] = t / dk
        k += step


@nb.njit(cache=True, no_cfunc_wrapper=True, inline="always")
def _coarsest(s, e, b, x, left, right, down, up, wr, wu, diag):
    """The coarsest level's solve: ``COARSE_SWEEPS`` Gauss-Seidel sweeps each way (symmetric)."""
    forward, backward = np.int64(1), np.int64(-1)  # (literals compile _smooth once more for each)
    for _ in range(COARSE_SWEEPS):
        _smooth(s, e, forward, b, x, left, right, down, up, wr, wu, diag)
        _smooth(s, e, backward, b, x, left, right, down, up, wr, wu, diag)


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _restrict(s, e, b, x, left, right, down, up, wr, wu, diag, agg, coarse_b):
    """Add each cell's residual b - A x to its block's right-hand side on the next level."""
    for k in range(s, e):
        c = agg[k]
        if c >= 0:
            coarse_b[c] += b[k] - _row(k, x, diag, left, right, down, up, wr, wu)


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _coarsen(s, e, ci, cj, left, right, down, up, wr, wu, diag, agg, cmap, first, lci, lcj, lleft, lright, ldown, lup,
             lwr, lwu, ldiag):
    """The next level of cells ``s`` to ``e``: each block of 2 x 2 of them one cell (its index
    ``agg``, from ``first`` in the level arrays), with the matrix P^T A P of the blocks (P: each
    cell takes its block's value), again five entries a row. Returns the end of the new level, or
    -1 if the level arrays have no room for it."""
    room = lci.shape[0]
    end = first
    for k in range(s, e):
        agg[k] = -1
        if diag[k] <= 0.0:
            continue
        bi = ci[k] >> 1
        bj = cj[k] >> 1
        c = cmap[bi, bj]
        if c < 0:
            if end >= room:
                for j in range(first, end):
                    cmap[lci[j], lcj[j]] = -1
                return -1
            c = end
            end += 1
            cmap[bi, bj] = c
            lci[c] = bi
            lcj[c] = bj
            lleft[c] = -1
            lright[c] = -1
            ldown[c] = -1
            lup[c] = -1
            lwr[c] = 0.0
            lwu[c] = 0.0
            ldiag[c] = 0.0
        agg[k] = c
    for k in range(s, e):
        c = agg[k]
        if c < 0:
            continue
        ldiag[c] += diag[k]
        if right[k] >= 0 and agg[right[k]] >= 0:
            other = agg[right[k]]
            if other == c:  # a link inside the block: its two cells' share of it cancels out
                ldiag[c] -= 2.0 * wr[k]
            else:
                lwr[c] += wr[k]
                lright[c] = other
                lleft[other] = c
        if up[k] >= 0 and agg[up[k]] >= 0:
            other = agg[up[k]]
            if other == c:
                ldiag[c] -= 2.0 * wu[k]
            else:
                lwu[c] += wu[k]
                lup[c] = other
                ldown[other] = c
    for c in range(first, end):
        cmap[lci[c], lcj[c]] = -1
    return end


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _hierarchy(m, ci, cj, left, right, down, up, wr, wu, diag, agg, start, cmap, lci, lcj, lleft, lright, ldown, lup,
               lagg, lwr, lwu, ldiag):
    """The multigrid levels below the water's cells (``_coarsen``), level l >= 1 in ``start[l - 1]``
    to ``start[l]`` of the level arrays, down to a few cells or until a level shrinks by less than a
    fifth (spray: cells apart). Returns the number of levels, the cells' own included."""
    start[0] = 0
    if m <= COARSEST:
        return 1
    first = np.int64(0)  # (a literal 0 compiled _coarsen once more, for that type)
    end = _coarsen(first, m, ci, cj, left, right, down, up, wr, wu, diag, agg, cmap, first, lci, lcj, lleft, lright,
                   ldown, lup, lwr, lwu, ldiag)
    if end < 0:
        return 1
    start[1] = end
    levels = 2
    size = m
    while levels < start.shape[0] and end - start[levels - 2] > COARSEST and (end - start[levels - 2]) < 0.8 * size:
        s = start[levels - 2]
        size = end - s
        nxt = _coarsen(s, end, lci, lcj, lleft, lright, ldown, lup, lwr, lwu, ldiag, lagg, cmap, end, lci, lcj, lleft,
                       lright, ldown, lup, lwr, lwu, ldiag)
        if nxt < 0:
            break
        start[levels] = nxt
        end = nxt
        levels += 1
    return levels


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _precondition(m, res, z, left, right, down, up, wr, wu, diag, agg, levels, start, lleft, lright, ldown, lup, lagg,
                  lwr, lwu, ldiag, lb, lx):
    """z = B res for one V-cycle of the levels (``_hierarchy``): a forward Gauss-Seidel sweep on
    the way down, each level's residual summed into its blocks, sweeps both ways on the coarsest,
    the coarse correction (times ``OVERCORRECTION``) and a backward sweep on the way up. The
    sweeps mirror each other, so B is symmetric, and positive (the correction's scale is under 2):
    a preconditioner for conjugate gradients. Returns z . res."""
    for k in range(m):
        z[k] = 0.0
    # (literals would compile _smooth and _restrict once more for each: typed values, one signature)
    first, forward, backward = np.int64(0), np.int64(1), np.int64(-1)
    if levels > 1:
        _smooth(first, m, forward, res, z, left, right, down, up, wr, wu, diag)
        for c in range(start[levels - 1]):
            lb[c] = 0.0
            lx[c] = 0.0
        _restrict(first, m, res, z, left, right, down, up, wr, wu, diag, agg, lb)
        for level in range(1, levels - 1):
            s = start[level - 1]
            e = start[level]
            _smooth(s, e, forward, lb, lx, lleft, lright, ldown, lup, lwr, lwu, ldiag)
            _restrict(s, e, lb, lx, lleft, lright, ldown, lup, lwr, lwu, ldiag, lagg, lb)
        _coarsest(start[levels - 2], start[levels - 1], lb, lx, lleft, lright, ldown, lup, lwr, lwu, ldiag)
        for level in range(levels - 2, 0, -1):
            s = start[level - 1]
            e = start[level]
            for k in range(s, e):
                if lagg[k] >= 0:
                    lx[k] += OVERCORRECTION * lx[lagg[k]]
            _smooth(s, e, backward, lb, lx, lleft, lright, ldown, lup, lwr, lwu, ldiag)
        for k in range(m):
            if agg[k] >= 0:
                z[k] += OVERCORRECTION * lx[agg[k]]
        _smooth(first, m, backward, res, z, left, right, down, up, wr, wu, diag)
    else:
        _coarsest(first, m, res, z, left, right, down, up, wr, wu, diag)
    total = 0.0
    for k in range(m):
        total += z[k] * res[k]
    return total


@nb.njit(cache=True, no_cfunc_wrapper=True, _nrt=False, no_cpython_wrapper=True)
def _sample(field, fx, fy):
    """Bilinear value of a face array at node coordinates (fx, fy), clamped to its extent."""
    ni = field.shape[0]
    nj = field.shape[1]
    i = int(math.floor(fx))
    j = int(math.floor(fy))
    i = min(max(i, 0), ni - 2)
    j = min(max(j, 0), nj - 2)
    tx = min(max(fx - i, 0.0), 1.0)
    ty = min(max(fy - j, 0.0), 1.0)
    return ((1.0 - tx) * (1.0 - ty) * field[i, j] + tx * (1.0 - ty) * field[i + 1, j]
            + (1.0 - tx) * ty * field[i, j + 1] + tx * ty * field[i + 1, j + 1])


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, _nrt=False)
def to_particles(start, stop, position, previous, velocity, new_velocity, ox, oy, dx, dt, u, v, du, dv, flip,
                 flip_slow, slow2, ahead2, awake):
    """Each particle's new velocity (FLIP: its own plus the field's change, blended with the field's
    own, PIC) and its move with the field from where it started (midpoint rule). Until the clamp's
    result is settled (``settle_velocity``) ``velocity`` holds where the field moved it: the old
    velocity is read here, and the new one is made from the clamp's result.

    The FLIP share is ``flip_slow`` where the field at the particle is slower than
    ``sqrt(slow2)`` (still water settles, its particles' own velocities damped more), else
    ``flip``. The PIC share is the field where the move starts, or where it ends when the field
    there is the faster and faster than ``sqrt(ahead2)``: a particle accelerating into an opening
    would otherwise take the slower water's velocity it leaves, substep after substep.

    A particle that is not ``awake`` (sleeping regions) stays where it is, at rest."""
    inv = 1.0 / dx
    for p in range(start, stop):
        if not awake[p]:
            new_velocity[p, 0] = 0.0
            new_velocity[p, 1] = 0.0
            velocity[p, 0] = position[p, 0] = previous[p, 0]
            velocity[p, 1] = position[p, 1] = previous[p, 1]
            continue
        x = (previous[p, 0] - ox) * inv
        y = (previous[p, 1] - oy) * inv
        gu = _sample(u, x, y - 0.5)
        gv = _sample(v, x - 0.5, y)
        mx = x + 0.5 * dt * gu * inv
        my = y + 0.5 * dt * gv * inv
        mu = _sample(u, mx, my - 0.5)
        mv = _sample(v, mx - 0.5, my)
        start_speed2 = gu * gu + gv * gv
        share = flip_slow if start_speed2 < slow2 else flip
        pu = gu
        pv = gv
        ex = x + dt * mu * inv
        ey = y + dt * mv * inv
        eu = _sample(u, ex, ey - 0.5)
        ev = _sample(v, ex - 0.5, ey)
        end_speed2 = eu * eu + ev * ev
        if end_speed2 > start_speed2 and end_speed2 > ahead2:
            pu = eu
            pv = ev
        new_velocity[p, 0] = share * (velocity[p, 0] + _sample(du, x, y - 0.5)) + (1.0 - share) * pu
        new_velocity[p, 1] = share * (velocity[p, 1] + _sample(dv, x - 0.5, y)) + (1.0 - share) * pv
        velocity[p, 0] = previous[p, 0] + dt * mu
        velocity[p, 1] = previous[p, 1] + dt * mv
        position[p, 0] = velocity[p, 0]
        position[p, 1] = velocity[p, 1]


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, _nrt=False)
def spread_apart(start, stop, target, position, ids, ox, oy, dx, nx, ny, cell_start, order, gap, reach, awake):
    """Each awake particle's ``target`` pushed away from the others nearer than ``gap``, into
    ``position``: half of each such pair's shortfall to ``reach``, the whole push at most half
    ``reach``. Two particles at the very same point part along the deterministic
    :func:`~game.fluid.kernels.separation_direction` of their ids. Gathers only (``target`` is
    read, each particle writes its own slot), over the cells ``dx`` wide that
    :func:`~game.fluid.grid.counting_sort` binned the targets into (in id order within a cell), so
    the sum's order and its bits do not depend on the slots' order or the thread count; a
    non-finite neighbour is passed over."""
    inv = 1.0 / dx
    gap2 = gap * gap
    most = 0.5 * reach
    for p in range(start, stop):
        px = target[p, 0]
        py = target[p, 1]
        position[p, 0] = px
        position[p, 1] = py
        if not awake[p]:
            continue
        # only the cells the gap around the particle reaches
        i0, j0 = cell_of(px - gap, py - gap, ox, oy, inv, inv, nx, ny)
        i1, j1 = cell_of(px + gap, py + gap, ox, oy, inv, inv, nx, ny)
        sx = 0.0
        sy = 0.0
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                for k in range(cell_start[c], cell_start[c + 1]):
                    q = order[k]
                    rx = px - target[q, 0]
                    ry = py - target[q, 1]
                    r2 = rx * rx + ry * ry
                    if not r2 < gap2 or q == p:  # (a NaN distance is not under the gap)
                        continue
                    r = math.sqrt(r2)
                    if r < COINCIDENT:
                        ux, uy = separation_direction(ids[q], ids[p])  # from q toward p
                    else:
                        ux = rx / r
                        uy = ry / r
                    push = 0.5 * (reach - r)
                    sx += push * ux
                    sy += push * uy
        length = math.sqrt(sx * sx + sy * sy)
        if length > most:
            sx *= most / length
            sy *= most / length
        position[p, 0] = px + sx
        position[p, 1] = py + sy


@nb.njit(cache=True, no_cfunc_wrapper=True, nogil=True, _nrt=False)
def settle_velocity(start, stop, position, previous, velocity, new_velocity, dt):
    """After the clamp: a particle it left where the field moved it (``velocity`` holds where that
    was) keeps its FLIP velocity; one it stopped gets ``v = (x - x_prev) / dt``."""
    inv = 1.0 / dt
    for p in range(start, stop):
        if position[p, 0] == velocity[p, 0] and position[p, 1] == velocity[p, 1]:
            velocity[p, 0] = new_velocity[p, 0]
            velocity[p, 1] = new_velocity[p, 1]
        else:
            velocity[p, 0] = (position[p, 0] - previous[p, 0]) * inv
            velocity[p, 1] = (position[p, 1] - previous[p, 1]) * inv


def water_band(band, nx: int, ny: int, window: np.ndarray) -> None:
    """The rows of each column that the grid's passes work on (the field's extension, the water's
    marks, the system's assembly; the pressure's application and the solids' faces cover the whole
    grid: banded, their loops cost the first start more compile than they saved), from each
    column's first row that holds a particle and the row after its last (``band[10]``, ``band[11]``,
    :func:`to_grid`); each pair of rows of ``band`` is the start and end of a loop over ``j`` at
    column ``i``:

    - 0, 1: the cells within ``BAND_REACH`` cells (either way, and as many columns aside) of a cell
      that holds a particle (an empty column's rows are 0 to 0);
    - 2, 3: the v faces between those cells (rows 1 to ny - 1 at most), 4, 5: the u faces at ``i``
      beside them (between cells i - 1 and i: both columns' rows);
    - 6, 7 and 8, 9: the v and u faces of the cells one cell further out (where the known faces are
      marked: the extension reads its neighbours).

    Farther out no particle samples the field (a particle's move in a substep samples it a few
    cells from its own at most) and no cell is water, so the work is the water's, not the world's:
    the bench's dam break covers 23-30 % of its grid with the band. Off it the field keeps what it
    holds (the transfer's zero, a closed face its collider's velocity) where the extension would
    have carried its neighbours' values into it; the marks there are stale, and nothing reads them.

    numpy over the columns (``window``: room for four rows of them), not a kernel: about 90 us a
    substep against a kernel's 22, but the kernel's compile cost the first start 0.4 s, on the
    half of it that ends last (docs/performance.md)."""
    first, end = band[10, :nx], band[11, :nx]
    lo, hi, a, b = (row[:nx] for row in window)
    lo[:] = first
    hi[:] = end
    covered = 0  # lo, hi hold the least first and greatest end within ``covered`` columns either way
    for out in range(2):
        reach = BAND_REACH + out
        for shift in range(covered + 1, reach + 1):
            np.minimum(lo[shift:], first[:-shift], out=lo[shift:])
            np.minimum(lo[:-shift], first[shift:], out=lo[:-shift])
            np.maximum(hi[shift:], end[:-shift], out=hi[shift:])
            np.maximum(hi[:-shift], end[shift:], out=hi[:-shift])
        covered = reach
        cells = 6 * out  # the cells' rows (0, 1, or 6, 7 until the outer band's v faces replace them)
        np.subtract(lo, reach, out=a)
        np.maximum(a, 0, out=a)
        np.add(hi, reach, out=b)
        np.minimum(b, ny, out=b)
        empty = hi == 0
        a[empty] = 0
        b[empty] = 0
        band[cells, :nx] = a
        band[cells + 1, :nx] = b
        faces = 4 + 4 * out  # u faces at i: the cells' rows of columns i - 1 and i
        band[faces, 0], band[faces + 1, 0] = a[0], b[0]
        band[faces, nx], band[faces + 1, nx] = a[-1], b[-1]
        np.minimum(a[:-1], a[1:], out=band[faces, 1:nx])
        np.maximum(b[:-1], b[1:], out=band[faces + 1, 1:nx])
        if out == 0:  # the v faces between the cells
            np.maximum(a, 1, out=band[2, :nx])
            np.add(b, 1, out=band[3, :nx])
            np.minimum(band[3, :nx], ny, out=band[3, :nx])
            np.maximum(band[3, :nx], band[2, :nx], out=band[3, :nx])
        else:  # every v face of the cells
            np.add(b, 1, out=band[7, :nx])
            np.minimum(band[7, :nx], ny + 1, out=band[7, :nx])


class FlipSolver:
    """FLIP / PIC on a MAC grid of cells ``kernel_scale`` spacings wide (module docstring).

    ``params`` are the resolved values of :data:`game.fluid.presets.SOLVER_PARAMETERS["flip"]`.
    ``max_density_error`` and ``mean_density_error`` are the water cells' largest and mean excess
    of particles over their rest share (bilinear weights onto the cells' centres), each substep.
    :meth:`attach` gives it the level's colliders and the domain before the first step.
    """

    name = "flip"
    uses_colliders = True  # the Simulation calls attach() and passes the bodies' transforms to relax()
    # the Simulation leaves the velocities after the clamp to viscosity(): until then the particles'
    # velocity column holds where the field moved each one (the clamp's result is compared with it)
    sets_velocity = True

    def __init__(self, spacing: float, params: dict[str, float]):
        self.spacing = float(spacing)
        self.params = dict(params)
        self.kernel_radius = params["kernel_scale"] * spacing  # the cell size
        self.flip = float(params["flip"])
        self.flip_slow = float(params["flip_slow"])
        self.slow2 = float(params["slow_speed"]) ** 2
        self.ahead2 = float(params["ahead_speed"]) ** 2
        self.correction = float(params["volume_correction"])
        self.tolerance = float(params["tolerance"])
        self.iterations = int(params["iterations"])
        self.separation = int(params["separation"])
        self.gap = float(params["min_gap"]) * spacing
        self.rest_mass = (self.kernel_radius / self.spacing) ** 2
        self.max_density_error = 0.0
        self.mean_density_error = 0.0
        self.last_iterations = 0
        self.last_residual = 0.0
        self.last_solves = 0
        self.capacity = 0
        self.colliders = None
        self.result = np.zeros(5)

    def attach(self, colliders, lower, upper, gravity=(0.0, -9.81), *, static: bool = True) -> None:
        """Lay the grid over ``lower``-``upper`` and close the faces the static colliders close.
        ``static`` False leaves them out (nothing closed, every cell's share 1): the first compile's
        helper (``game.sim._grid_half``) compiles the grid's own kernels so, without the distance
        functions of the clamp that the other process compiles anyway."""
        dx = self.kernel_radius
        self.gravity = (float(gravity[0]), float(gravity[1]))
        self.colliders = colliders
        self.origin = (float(lower[0]), float(lower[1]))
        self.nx = nx = max(2, int(math.ceil((upper[0] - lower[0]) / dx)))
        self.ny = ny = max(2, int(math.ceil((upper[1] - lower[1]) / dx)))
        self.solid = np.zeros((nx, ny), np.int8)
        # the body that closes a cell or face (-1: none or static), two bytes while they fit
        owner_type = np.int16 if colliders.body.max(initial=-1) < np.iinfo(np.int16).max else np.int32
        self.owner = np.full((nx, ny), -1, owner_type)
        self.u_closed = np.zeros((nx + 1, ny), np.int8)
        self.u_owner = np.full((nx + 1, ny), -1, owner_type)
        self.v_closed = np.zeros((nx, ny + 1), np.int8)
        self.v_owner = np.full((nx, ny + 1), -1, owner_type)
        c = colliders
        none_moving = np.zeros(0, np.int64)
        self.no_bodies = np.zeros((1, 4))
        self.share = np.ones((nx, ny), np.float32)  # single precision (7 digits) holds a share
        if static:
            classify(0, nx, 0, ny, self.origin[0], self.origin[1], dx, nx, ny, self.solid, self.owner,
                     self.u_closed, self.u_owner, self.v_closed, self.v_owner, *self._shapes(c), c.cell_start,
                     c.cell_shapes, c.origin[0], c.origin[1], 1.0 / c.cell_size, c.nx, c.ny, none_moving,
                     self.no_bodies)
            open_share(self.origin[0], self.origin[1], dx, nx, ny, self.share, *self._shapes(c), c.cell_start,
                       c.cell_shapes, c.origin[0], c.origin[1], 1.0 / c.cell_size, c.nx, c.ny, none_moving,
                       self.no_bodies)
        self.no_static = np.zeros(2, c.cell_start.dtype)  # a raster of one empty cell: the bodies' own shapes
        # the static cells and faces of each box the bodies were closed in, to put back before they
        # are closed again, last box first (a whole static copy of the six arrays took 12 bytes a particle)
        self.patches: list[tuple[tuple[int, int, int, int], tuple[np.ndarray, ...]]] = []
        self.cover = np.zeros(0, np.float32)  # how much of each face near a body it covers, box by box
        self.box = np.zeros((1, 6), np.int64)  # per body: its box's first column and row, size, cover offsets
        self.u = np.zeros((nx + 1, ny))
        self.u_old = np.zeros_like(self.u)
        self.uw = self.u_old  # the transfer's weights, until the field before the solve is kept there
        self.u_known = np.zeros((nx + 1, ny), np.int8)
        self.v = np.zeros((nx, ny + 1))
        self.v_old = np.zeros_like(self.v)
        self.vw = self.v_old
        self.v_known = np.zeros((nx, ny + 1), np.int8)
        self.mass = np.zeros((nx, ny), np.float32)  # a few particles' weights: single precision holds them
        self.cell = np.zeros((nx, ny), np.int8)  # which cells hold a particle (the solve asks no more)
        self.band = np.zeros((12, nx + 1), np.int64)  # the rows the grid's passes work on (water_band)
        self._window = np.zeros((4, nx + 1), np.int64)
        self.fluid = np.zeros((nx, ny), np.int8)
        self.index = np.zeros((nx, ny), np.int32)
        self.cell_start = np.zeros(nx * ny + 1 if self.gap > 0.0 else 0, np.int32)
        self.system = self._system(0)
        self.blocks = np.full((nx // 2 + 1, ny // 2 + 1), -1, np.int32)  # a level's 2 x 2 blocks, while it is made
        self.levels = self._levels(0)
        self.entries = self._entries(0)
        self.weights = (np.ones(0), np.ones(0))  # each water cell's links right and up: 1 unless a body covers part
        self.body_sum = np.zeros((1, 3))

    @staticmethod
    def _system(size: int):
        """The solve's arrays for ``size`` water cells (there are never more than particles). The
        sealed groups' search (``group``, ``queue``) runs before the solve's residual and
        preconditioned residual are written, in their memory."""
        ci, cj, left, right, down, up, agg = (np.zeros(size, np.int32) for _ in range(7))
        diag, rhs, x, res, z, d, az = (np.zeros(size) for _ in range(7))
        group, queue = res.view(np.int32)[:size], z.view(np.int32)[:size]
        return ci, cj, left, right, down, up, group, queue, agg, diag, rhs, x, res, z, d, az

    def _levels(self, size: int):
        """The multigrid levels' arrays for ``size`` water cells: a level has about a quarter of the
        cells of the one above, so half as many again hold them all (a level that finds no room is
        not made: the one above is the coarsest)."""
        room = size // 2 + 4 * COARSEST
        return ((np.zeros(24, np.int64), self.blocks) + tuple(np.zeros(room, np.int32) for _ in range(7))
                + tuple(np.zeros(room) for _ in range(5)))

    @staticmethod
    def _entries(size: int):
        """Slots for ``size`` (water cell, body face) pairs: two for each face a body closes."""
        return np.zeros(size, np.int32), np.zeros(size, np.int32), np.zeros((size, 3)), np.zeros(size)

    @staticmethod
    def _shapes(c):
        return c.kind, c.radius, c.a, c.b, c.vertices, c.vertex_start, c.vertex_count, c.outer, c.body

    def _reserve(self, capacity: int) -> None:
        if capacity <= self.capacity:
            return
        self.capacity = capacity
        self.new_velocity = np.zeros((capacity, 2), np.float32)  # a velocity to 7 digits
        # spread() comes after the new velocities are taken (settle_velocity): its binning of the
        # particles into the cells (the order and each slot's cell) is kept in their memory
        ints = self.new_velocity.reshape(-1).view(np.int32)
        self.order, self.slot_cell = ints[:capacity], ints[capacity:]

    def rows(self, capacity: int) -> np.ndarray:
        """A (capacity, 2) single precision buffer whose contents the next substep overwrites (the
        new velocities'), lent to the sleeping regions' bookkeeping between the steps."""
        self._reserve(capacity)
        return self.new_velocity[:capacity]

    def _box(self, i0: int, i1: int, j0: int, j1: int) -> tuple[np.ndarray, ...]:
        """Views of what ``classify`` over the cells ``[i0, i1) x [j0, j1)`` may write."""
        return (self.solid[i0:i1, j0:j1], self.owner[i0:i1, j0:j1], self.u_closed[i0:i1 + 1, j0:j1],
                self.u_owner[i0:i1 + 1, j0:j1], self.v_closed[i0:i1, j0:j1 + 1], self.v_owner[i0:i1, j0:j1 + 1])

    def _close_bodies(self, body_current) -> None:
        """The static faces again, then those the moving bodies close now (each in its box). Once
        the last moving body is gone (lost: out of the world), the static faces alone, for good."""
        c = self.colliders
        for box, saved in reversed(self.patches):  # a box saved after another over it holds the other's marks
            for view, before in zip(self._box(*box), saved):
                view[...] = before
        self.patches = []
        if c.moving.shape[0] == 0:
            return
        dx = self.kernel_radius
        ox, oy = self.origin
        if self.box.shape[0] != body_current.shape[0]:
            self.box = np.zeros((body_current.shape[0], 6), np.int64)
        self.box[:] = 0
        size = 0
        bodies = []
        for q in np.unique(c.body[c.moving]):
            lo_x, lo_y, hi_x, hi_y = body_box(q, c.kind, c.radius, c.a, c.b, c.vertices, c.vertex_start,
                                              c.vertex_count, c.body, c.moving, body_current)
            i0 = max(int(math.floor((lo_x - ox) / dx)) - 1, 0)
            i1 = min(int(math.floor((hi_x - ox) / dx)) + 2, self.nx)
            j0 = max(int(math.floor((lo_y - oy) / dx)) - 1, 0)
            j1 = min(int(math.floor((hi_y - oy) / dx)) + 2, self.ny)
            if i1 <= i0 or j1 <= j0:
                continue
            bodies.append(q)
            width, height = i1 - i0, j1 - j0
            self.box[q] = (i0, j0, width, height, size, size + (width + 1) * height * COVER)
            size += ((width + 1) * height + width * (height + 1)) * COVER
            self.patches.append(((i0, i1, j0, j1), tuple(view.copy() for view in self._box(i0, i1, j0, j1))))
            classify(i0, i1, j0, j1, ox, oy, dx, self.nx, self.ny, self.solid, self.owner, self.u_closed,
                     self.u_owner, self.v_closed, self.v_owner, *self._shapes(c), self.no_static, c.cell_shapes,
                     c.origin[0], c.origin[1], 1.0 / c.cell_size, 1, 1, c.moving, body_current)
        if len(self.cover) < size:
            self.cover = np.zeros(size + size // 4, np.float32)
        self.cover[:size] = 0.0
        for q in bodies:  # once every body's cells are marked
            cover_faces(q, ox, oy, dx, self.nx, self.ny, self.solid, self.u_closed, self.u_owner, self.v_closed,
                        self.v_owner, self.cover, self.box, *self._shapes(c), self.no_static, c.cell_shapes,
                        c.origin[0], c.origin[1], 1.0 / c.cell_size, 1, 1, c.moving, body_current)
        owned = 2 * (int(np.count_nonzero(self.u_owner >= 0)) + int(np.count_nonzero(self.v_owner >= 0)))
        if len(self.entries[0]) < owned:
            self.entries = self._entries(owned)

    def relax(self, particles, neighbours, contacts, dt: float, awake: np.ndarray, active=None, *,
              body_previous=None, body_current=None, body_inverse=None, impulse=None, density=1000.0) -> None:
        """One projection (module docstring, 1-4): moves the particles from ``previous`` with the
        field and adds the pressure on the bodies' faces to ``impulse``."""
        if body_current is not None:
            self._close_bodies(body_current)
        moving = body_current is not None and self.colliders.moving.shape[0] > 0
        self.to_grid(particles)
        if not moving:
            body_previous = body_current = self.no_bodies
        self.solids(dt, body_previous, body_current)
        self.extend(0, self.u, self.v)
        self.u_old[:] = self.u
        self.v_old[:] = self.v
        if body_inverse is None or not moving:
            body_inverse = self.no_bodies[:, :3]
        self.solve(dt, body_inverse, body_previous, body_current, density)
        self.last_iterations = int(self.result[0])
        self.last_residual = float(self.result[1])
        self.last_solves = int(self.result[4])
        self.max_density_error = float(self.result[2])
        self.mean_density_error = float(self.result[3])
        self.extend(1, self.u, self.v)
        # the field's change, for FLIP (u_old becomes du in place)
        np.subtract(self.u, self.u_old, out=self.u_old)
        np.subtract(self.v, self.v_old, out=self.v_old)
        self.extend(2, self.u_old, self.v_old)
        self.to_particles(particles, dt)
        if moving and impulse is not None:
            impulse[:self.body_sum.shape[0], 0:3] += self.body_sum

    def solids(self, dt: float, body_previous: np.ndarray, body_current: np.ndarray) -> None:
        """The closed faces' velocities: zero on a static collider's, a body's own motion over the
        substep on its faces (:func:`solid_velocity`)."""
        solid_velocity(self.nx, self.ny, self.origin[0], self.origin[1], self.kernel_radius, dt, self.u, self.u_closed,
                       self.u_owner, self.v, self.v_closed, self.v_owner, body_previous, body_current)

    def extend(self, stage: int, u: np.ndarray, v: np.ndarray) -> None:
        """The faces the water's velocity is known on at ``stage`` (:func:`known_faces`: 0 before the
        solve, 1 after it, 2 for the field's change), and the field ``u``, ``v`` carried from them
        two cells out into the rest (:func:`extrapolate`)."""
        known_faces(self.nx, self.ny, self.uw, self.u_closed, self.u_owner, self.u_known, self.vw, self.v_closed,
                    self.v_owner, self.v_known, self.fluid, self.cell, self.solid, stage, self.band)
        extrapolate(self.nx, self.ny, u, self.u_known, v, self.v_known, 2, self.band)

    def _fit(self) -> None:
        """Room in the solve's arrays for the cells that hold a particle (at least as many as the
        water's cells, which the solve takes from them)."""
        wet = int(np.count_nonzero(self.cell))
        if len(self.system[0]) < wet:
            self.system = self._system(wet + wet // 4)
            self.weights = (np.ones(wet + wet // 4), np.ones(wet + wet // 4))
            self.levels = self._levels(wet + wet // 4)

    def to_grid(self, particles) -> None:
        """Step 1: the particles' velocities onto the faces, from where they were at the substep's
        start, and how full each cell is."""
        band = self.band
        to_grid(particles.count, particles.previous, particles.velocity, self.origin[0], self.origin[1],
                self.kernel_radius, self.nx, self.ny, self.u, self.uw, self.v, self.vw, self.mass, self.cell, band[10],
                band[11])
        water_band(band, self.nx, self.ny, self._window)

    def to_particles(self, particles, dt: float) -> None:
        """Step 5: each particle's new velocity from the field and its change (``u_old``, ``v_old``
        by then), and its move with the field from where it started."""
        self._reserve(particles.capacity)
        split(to_particles, particles.count, particles.position, particles.previous, particles.velocity,
              self.new_velocity, self.origin[0], self.origin[1], self.kernel_radius, dt, self.u, self.v, self.u_old,
              self.v_old, self.flip, self.flip_slow, self.slow2, self.ahead2, particles.awake)

    def spread(self, particles) -> None:
        """After the substep: the particles nearer each other than ``min_gap`` pushed apart to
        :data:`SPREAD_TO` of a spacing from where they are (``previous``, which the Simulation has
        set to their positions) into ``position`` (:func:`spread_apart`). The Simulation clamps
        that move like any other, so no push crosses a wall, and no velocity changes. Nothing else
        keeps two particles apart: they sample the same field, so two that meet (where a body
        squeezes water against a wall, the clamp and the push-out put particles on one point)
        would move as one for good, and a cell holding such a group counts it many times. Only
        pairs far nearer than water's particles come at rest are pushed: calm water is left as
        it is (wider gaps stirred it: docs/solvers.md)."""
        n = particles.count
        start = particles.previous
        counting_sort(start, particles.ids, n, self.origin[0], self.origin[1], 1.0 / self.kernel_radius,
                      1.0 / self.kernel_radius, self.nx, self.ny, self.cell_start, self.order, self.slot_cell)
        split(spread_apart, n, start, particles.position, particles.ids, self.origin[0], self.origin[1],
              self.kernel_radius, self.nx, self.ny, self.cell_start, self.order, self.gap, SPREAD_TO * self.spacing,
              particles.awake)

    def solve(self, dt: float, body_inverse: np.ndarray, body_previous: np.ndarray, body_current: np.ndarray,
              density: float) -> None:
        """The pressure solve on the faces as they stand (module docstring, 3): make the water's
        cells divergence free. It solves for the pressure (in units of ``p dt / (rho dx)``) with
        conjugate gradients and a multigrid preconditioner (:func:`solve_pressure`), air cells at
        zero pressure (a cell at the free surface less than half full among them: :func:`mark_water`),
        closed faces without flow through them, and subtracts its gradient from the open faces next
        to water (:func:`apply_pressure`).

        A dynamic body's faces (the parts of them it covers, ``cover``) are unknowns of the same
        solve (the variational coupling of rigid bodies): the pressure in the water's cells beside
        them changes the body's velocity by ``body_inverse`` (1 / mass, 1 / mass, 1 / moment) times
        its impulse (rho dx^2 times the pressure, into the face), and the face then moves with the
        body. The system stays symmetric and positive: each body adds W^T M^-1 W to the cells'
        matrix (:func:`assemble`). ``body_sum`` ends as each body's impulse (x, y, torque).

        A cell holding more particles than ``rest_mass`` times its ``share`` (its centre's share of
        them at rest, less what static solids take of its reach) is asked to expand by
        ``correction`` of its excess this substep, and one inside the water with fewer to contract.

        Water does not pull: after a solve, the cells it left at a negative pressure are opened to
        the air and the solve runs again without them, up to ``separation`` times (an active set for
        p >= 0: :func:`open_tension`). Where water leaves a wall's sharp edge or parts from a body,
        the solve would otherwise hold it back with a suction (a jet leaving a sharp-edged opening
        read 0.81 of sqrt(2 g h) without it, its upper edge slowed by a tension of 0.3 m of water at
        the lip; 0.84 with it).

        ``result`` gets the conjugate gradient iterations (every solve's), the last solve's relative
        residual, the largest and the mean excess density of the water's cells and the solves run.
        (The steps are kernels of their own, called from here: the first start's helper process
        compiles them, with the transfers, on a grid without colliders: ``game.sim._grid_half``.)"""
        self._fit()
        if self.body_sum.shape[0] != body_inverse.shape[0]:
            self.body_sum = np.zeros((body_inverse.shape[0], 3))
        dx = self.kernel_radius
        nx, ny = self.nx, self.ny
        ox, oy = self.origin
        gx, gy = self.gravity
        ci, cj, left, right, down, up, group, queue, agg, diag, rhs, x, res, z, d, az = self.system
        entry_cell, entry_body, entry_w, entry_shift = self.entries
        wr, wu = self.weights
        scale = density * dx * dx
        self.fluid.fill(0)  # (off the band as well: the kernels leave the rows off it as they are)
        mark_water(nx, ny, self.u_owner, self.v_owner, self.cell, self.solid, self.mass, self.rest_mass, self.share,
                   self.fluid, self.band)
        iterations = 0
        relative = 0.0
        solves = 0
        water = 0
        worst = 0.0
        total = 0.0
        entries = 0
        for attempt in range(self.separation + 1):
            self.index.fill(-1)
            m, entries, excess_worst, excess_total = assemble(
                nx, ny, ox, oy, dx, dt, gx, gy, self.u, self.u_closed, self.u_owner, self.v, self.v_closed,
                self.v_owner, self.cover, self.box, self.solid, self.cell, self.mass, self.rest_mass, self.share,
                self.correction, self.fluid, self.index, ci, cj, left, right, down, up, group, queue, diag, rhs, az,
                entry_cell, entry_body, entry_w, entry_shift, wr, wu, body_inverse, body_previous, body_current,
                self.band)
            if attempt == 0:  # the density figures count every water cell
                water = m
                worst = excess_worst
                total = excess_total
            spent, relative = solve_pressure(m, self.tolerance, self.iterations, ci, cj, left, right, down, up, wr,
                                             wu, diag, rhs, x, res, z, d, az, entries, entry_cell, entry_body,
                                             entry_w, body_inverse, self.body_sum, scale, attempt > 0, agg,
                                             *self.levels)
            iterations += spent
            solves += 1
            if attempt == self.separation or open_tension(m, x, ci, cj, self.fluid) == 0:
                break
        apply_pressure(nx, ny, ox, oy, dx, self.u, self.u_closed, self.u_owner, self.v, self.v_closed, self.v_owner,
                       self.mass, self.rest_mass, self.share, self.fluid, self.index, x, entries, entry_cell,
                       entry_body, entry_w, entry_shift, body_inverse, body_current, self.body_sum, scale)
        self.result[:] = (iterations, relative, worst, total / water if water > 0 else 0.0, solves)

    def pressure_field(self) -> np.ndarray:
        """The last solve's pressure on the cells (in units of ``p dt / (rho dx)``, 0 off its cells),
        made when asked for: the solve keeps it in its cells' order only."""
        field = np.zeros((self.nx, self.ny))
        wet = self.index >= 0
        x = self.system[11]  # (_system's order: ci, cj, left, right, down, up, group, queue, agg, diag, rhs, x, ...)
        field[wet] = x[self.index[wet]]
        return field

    def viscosity(self, particles, neighbours, dt: float, awake: np.ndarray) -> None:
        """After the clamp, in place of ``v = (x - x_prev) / dt`` (``sets_velocity``): the particles
        it did not stop keep their FLIP velocity (module docstring, 5)."""
        split(settle_velocity, particles.count, particles.position, particles.previous, particles.velocity,
              self.new_velocity, dt)
