"""The pymunk side of a level: static walls, dynamic and kinematic bodies, and the grab joint.

>>> from game.level import parse_level
>>> level = parse_level({"format": "splashbox.level/1", "world": {"size": [2.0, 1.0]},
...     "colliders": [{"kind": "box", "center": [1.0, 0.5], "size": [0.2, 0.2],
...                    "body": "dynamic", "density": 500.0, "id": "crate"}]})
>>> world = World(level)
>>> [b.id for b in world.bodies], round(world.bodies[0].body.mass, 3)
(['crate'], 20.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk
import pymunk.autogeometry

from game.level import Collider, Level

# The grip is a damped spring from the pointer to the point it took hold of (a soft mouse joint):
# stiff enough to drag a body through water at once, soft enough that a pointer pressed into a wall
# pushes the body into it with a bounded force instead of a rigid constraint fighting the contacts.
GRIP_FREQUENCY = 10.0  # Hz: the spring's natural frequency for the held body's own mass
GRIP_DAMPING = 1.0  # damping ratio, on the velocity relative to the pointer's (critical: no lag, no ring)
GRIP_FORCE_PER_KG = 500.0  # N per kg of the held body at most (50 g): drags firmly, never teleports
WALL_THICKNESS = 1.0  # m, the closed world's walls lie outside the world rectangle
COLLISION_SLOP = 0.001  # m of overlap pymunk lets resting bodies keep
# The share of an overlap (beyond the slop) pymunk leaves after a second of its push-out: its
# default, 0.0018, takes 1.3 % of it away in a substep of 1/480 s, this a quarter (two thirds in a
# 1/120 s step; pymunk pushes out through a velocity of its own, which gives the body none). The
# fluid's impulses reach a body's velocity before pymunk moves it, which it does before it solves
# the step's contacts: a body the water presses against a wall moves into it every substep, and the
# push-out balanced that at 1.3-1.6 cm with the default (a 0.1 m box a stream held in a tank's
# corner), at 2 mm with this. Feeding the impulses as forces inside pymunk's step instead (the
# contacts then see them) left 0.4 mm, but the extra substep of lag made a light box (density 50)
# dragged under water spin up and burst.
COLLISION_BIAS = 1e-60


@dataclass
class Grip:
    """The pointer's hold on a dynamic body: where on the body (``anchor_b``, in its frame), and
    how much lighter the body is at that point than at its centre (``leverage``, m / m_point =
    1 + m r^2 / I: 1 at the centre, 4 at a box's corner)."""

    body: pymunk.Body
    anchor_b: tuple[float, float]
    leverage: float = 1.0

    def force(self, target: pymunk.Vec2d, target_velocity: pymunk.Vec2d,
              dt: float) -> tuple[float, float, pymunk.Vec2d]:
        """The spring's force on the held point for a substep of ``dt``, and that point in the world.

        ``m (w^2 e + 2 z w (u - v))`` with ``e`` the pointer's offset from the point, ``u`` its
        velocity and ``v`` the point's, at most ``GRIP_FORCE_PER_KG`` per kg. It is applied
        explicitly once per substep, so the damping of the point's own motion, ``2 z w leverage``
        per second, must stay below 2 / dt (beyond, it overshoots and the body jitters). ``w`` is
        lowered to keep it at 1.5 / dt at most: at the water's 1/480 s that never binds (a corner
        needs 90 rad/s, the spring has 63); at one substep of 1/120 s a corner's grip softens to
        3.6 Hz.
        """
        body = self.body
        point = body.local_to_world(self.anchor_b)
        velocity = body.velocity_at_world_point(point)
        w = min(2.0 * math.pi * GRIP_FREQUENCY, 1.5 / (2.0 * GRIP_DAMPING * self.leverage * dt))
        k = body.mass * w * w
        c = body.mass * 2.0 * GRIP_DAMPING * w
        fx = k * (target.x - point.x) + c * (target_velocity.x - velocity.x)
        fy = k * (target.y - point.y) + c * (target_velocity.y - velocity.y)
        limit = GRIP_FORCE_PER_KG * body.mass
        size = math.hypot(fx, fy)
        if size > limit:
            fx, fy = fx * limit / size, fy * limit / size
        return fx, fy, point


@dataclass
class Body:
    """A non-static body of the level: its id, pymunk body and level collider."""

    id: str
    body: pymunk.Body
    collider: Collider
    shapes: list


def _polygon_pieces(points) -> list[list[tuple[float, float]]]:
    """Convex pieces of a simple polygon (the polygon itself when it is convex)."""
    pts = [tuple(map(float, p)) for p in points]
    if _is_convex(pts):
        return [pts]
    area = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]))
    if area < 0:
        pts = pts[::-1]
    pieces = pymunk.autogeometry.convex_decomposition(pts + [pts[0]], 0.0)
    out = []
    for piece in pieces:
        verts = [(float(v.x), float(v.y)) for v in piece]
        if len(verts) > 1 and verts[0] == verts[-1]:
            verts = verts[:-1]
        if len(verts) >= 3:
            out.append(verts)
    return out or [pts]


def _is_convex(pts) -> bool:
    sign = 0
    n = len(pts)
    for i in range(n):
        (x0, y0), (x1, y1), (x2, y2) = pts[i], pts[(i + 1) % n], pts[(i + 2) % n]
        cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
        if abs(cross) < 1e-12:
            continue
        s = 1 if cross > 0 else -1
        if sign == 0:
            sign = s
        elif s != sign:
            return False
    return True


def _centroid(pts) -> tuple[float, float, float]:
    """Area-weighted centroid and area of a simple polygon."""
    area = cx = cy = 0.0
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]):
        cross = x0 * y1 - x1 * y0
        area += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    area *= 0.5
    return cx / (6.0 * area), cy / (6.0 * area), abs(area)


def collider_outline(c: Collider) -> tuple[tuple[float, float], list[list[tuple[float, float]]]]:
    """The collider's centre and its convex pieces relative to it (boxes and polygons)."""
    if c.kind == "box":
        w, h = c.size
        hw, hh = 0.5 * w, 0.5 * h
        ca, sa = math.cos(c.angle), math.sin(c.angle)
        corners = [(-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)]
        return tuple(c.center), [[(ca * x - sa * y, sa * x + ca * y) for x, y in corners]]
    if c.kind == "polygon":
        cx, cy, _ = _centroid([tuple(p) for p in c.points])
        rel = [(float(x) - cx, float(y) - cy) for x, y in c.points]
        return (cx, cy), _polygon_pieces(rel)
    raise ValueError(c.kind)


class World:
    """Builds the pymunk Space of a level and keeps its non-static bodies in level order."""

    def __init__(self, level: Level):
        self.level = level
        self.space = pymunk.Space()
        self.space.gravity = tuple(level.world.gravity)
        # pymunk's defaults assume pixels: 0.1 of allowed overlap is 10 cm in our metres
        self.space.collision_slop = COLLISION_SLOP
        self.space.collision_bias = COLLISION_BIAS
        self.static_shapes: list[tuple[pymunk.Shape, int]] = []  # (shape, collider group)
        self.bodies: list[Body] = []
        self.kinematic: list[tuple[Body, object, tuple[float, float], float]] = []
        ids = level.body_ids()
        index = 0
        for group, collider in enumerate(level.colliders):
            if collider.body == "static":
                for shape in self._shapes(self.space.static_body, collider, static=True):
                    self.static_shapes.append((shape, group))
                continue
            body = self._body(collider)
            shapes = self._shapes(body, collider, static=False)
            self.space.add(body, *shapes)
            entry = Body(ids[index], body, collider, shapes)
            index += 1
            self.bodies.append(entry)
            if collider.body == "kinematic":
                self.kinematic.append((entry, collider.motion, tuple(body.position), float(body.angle)))
        self.wall_groups = []
        if level.world.bounds == "closed":
            self._walls(len(level.colliders))
        for shape, _ in self.static_shapes:
            self.space.add(shape)
        self.by_id = {b.id: b for b in self.bodies}
        self.mouse = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.space.add(self.mouse)  # in the space, so its velocity carries it through the substeps
        self.grip: Grip | None = None
        self.held: Body | None = None
        self.grip_target: tuple[float, float] | None = None
        self.time = 0.0

    # -- construction ---------------------------------------------------------------------
    def _body(self, c: Collider) -> pymunk.Body:
        if c.body == "kinematic":
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        else:
            body = pymunk.Body(1.0, 1.0)
        if c.kind == "circle":
            body.position = tuple(c.center)
        else:
            center, _ = collider_outline(c)
            body.position = center
        return body

    def _shapes(self, body: pymunk.Body, c: Collider, static: bool) -> list[pymunk.Shape]:
        shapes: list[pymunk.Shape] = []
        if c.kind == "segment":
            shapes.append(pymunk.Segment(body, tuple(c.a), tuple(c.b), float(c.radius or 0.0)))
        elif c.kind == "circle":
            offset = tuple(c.center) if static else (0.0, 0.0)
            shapes.append(pymunk.Circle(body, float(c.radius), offset))
        else:
            center, pieces = collider_outline(c)
            for piece in pieces:
                if static:
                    piece = [(x + center[0], y + center[1]) for x, y in piece]
                shapes.append(pymunk.Poly(body, piece))
        for shape in shapes:
            shape.friction = float(c.friction)
            shape.elasticity = float(c.elasticity)
            if c.body == "dynamic":
                shape.density = float(c.density)
        return shapes

    def _walls(self, first_group: int) -> None:
        w, h = self.level.world.size
        t = WALL_THICKNESS
        boxes = [
            [(-t, -t), (w + t, -t), (w + t, 0.0), (-t, 0.0)],  # floor
            [(-t, h), (w + t, h), (w + t, h + t), (-t, h + t)],  # ceiling
            [(-t, 0.0), (0.0, 0.0), (0.0, h), (-t, h)],  # left
            [(w, 0.0), (w + t, 0.0), (w + t, h), (w, h)],  # right
        ]
        for k, pts in enumerate(boxes):
            shape = pymunk.Poly(self.space.static_body, pts)
            shape.friction = 0.5
            self.static_shapes.append((shape, first_group + k))
            self.wall_groups.append(first_group + k)

    # -- the step ---------------------------------------------------------------------------
    def drive_kinematic(self, t: float, dt: float) -> None:
        """Set every kinematic body's velocity so it reaches its motion's pose at ``t + dt``."""
        for entry, motion, (x0, y0), a0 in self.kinematic:
            body = entry.body
            if motion.kind == "oscillate":
                ax, ay = motion.axis
                norm = math.hypot(ax, ay)
                ax, ay = ax / norm, ay / norm
                omega = 2.0 * math.pi / motion.period

                def offset(time, ax=ax, ay=ay, omega=omega, motion=motion):
                    s = motion.amplitude * math.sin(omega * time + motion.phase)
                    return s * ax, s * ay

                ox0, oy0 = offset(t)
                ox1, oy1 = offset(t + dt)
                # exact poses (no drift), with the matching velocity for pymunk's contacts
                body.position = (x0 + ox0, y0 + oy0)
                body.velocity = ((ox1 - ox0) / dt, (oy1 - oy0) / dt)
            elif motion.kind == "rotate":
                body.angle = a0 + motion.speed * t
                body.angular_velocity = motion.speed

    def grab(self, point: tuple[float, float]) -> bool:
        """Take hold of the dynamic body under ``point``; False when there is none."""
        self.release()
        hit = self.space.point_query_nearest(tuple(point), 0.0, pymunk.ShapeFilter())
        if hit is None or hit.shape is None or hit.shape.body.body_type != pymunk.Body.DYNAMIC:
            return False
        body = hit.shape.body
        entry = next((b for b in self.bodies if b.body is body), None)
        if entry is None:
            return False
        self.mouse.position = tuple(point)
        self.mouse.velocity = (0.0, 0.0)
        self.grip_target = None
        local = body.world_to_local(tuple(point))
        arm = local - body.center_of_gravity
        leverage = 1.0 + body.mass * arm.get_length_sqrd() / body.moment if body.moment > 0.0 else 1.0
        self.grip = Grip(body, (float(local.x), float(local.y)), leverage)
        self.held = entry
        return True

    def move_grip(self, point: tuple[float, float], dt: float) -> None:
        """Move the grip toward ``point`` over the next step (the space's substeps carry it there)."""
        if self.grip is None:
            return
        old = self.mouse.position
        self.grip_target = (float(point[0]), float(point[1]))
        self.mouse.velocity = ((point[0] - old.x) / dt, (point[1] - old.y) / dt)

    def pull_grip(self, dt: float) -> None:
        """Before a substep's ``space.step`` of ``dt``: the grip's spring force on the held body
        (pymunk clears a body's forces after every step, so this is set anew each substep)."""
        if self.grip is None or self.grip.body.space is None:
            return
        fx, fy, point = self.grip.force(self.mouse.position, self.mouse.velocity, dt)
        self.grip.body.apply_force_at_world_point((fx, fy), point)

    def settle_grip(self) -> None:
        """End of a step: the grip stands at its target until the next move."""
        if self.grip is None:
            return
        if self.grip_target is not None:
            self.mouse.position = self.grip_target
            self.grip_target = None
        self.mouse.velocity = (0.0, 0.0)

    def release(self) -> None:
        self.grip = None
        self.held = None
        self.grip_target = None
