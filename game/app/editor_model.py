"""The level editor's model: an immutable Level per history entry, geometry of the things on it,
and the editing operations. No arcade here, so all of it runs and is tested without OpenGL.

Everything the editor changes goes through :class:`History`: each change replaces the current
:class:`game.level.Level` (frozen) by a new one and keeps the old one, so undo gives back exactly
the level that was there.

>>> history = History(new_level("tank.json"))
>>> box = Collider("box", center=(1.0, 0.5), size=(0.4, 0.2))
>>> level, ref = add_item(history.level, "colliders", box)
>>> history.set(level, "add box")
True
>>> history.undo(), history.level.colliders
('add box', ())
>>> history.redo(), get_item(history.level, ref) == box
('add box', True)
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from game.level import (
    BlockEmitter,
    Collider,
    Fluid,
    Level,
    LevelError,
    Oscillate,
    Rotate,
    StreamEmitter,
    World,
    level_to_dict,
    parse_level,
)

GRID = 0.05  # m, the snapping step
NEW_WORLD = (8.0, 4.5)  # m, a new level's world
NEW_SOLVER = "pbf"  # a new level's fluid solver, as the campaign's water levels
ROUND = 6  # decimals (µm) every coordinate the editor computes is rounded to
MIN_SIZE = 0.01  # m: resizing never makes a side or radius smaller than this
ANGLE_STEP = math.radians(15.0)  # rotation snaps to this with snapping on
STREAM_SECONDS = 0.25  # a stream's arrow is as long as its water travels in this time
DEFAULT_DENSITY = 500.0  # kg/m²: a new dynamic body floats half submerged
DEFAULT_MOTION = Oscillate(axis=(1.0, 0.0), amplitude=0.2, period=2.0)
DEFAULT_ROTATE = Rotate(speed=1.0)
DEFAULT_SEGMENT_RADIUS = 0.01
DEFAULT_STREAM = {"width": 0.1, "rate": 400.0}
DEFAULT_TARGET = 0.5
HISTORY_LIMIT = 5000
BODIES = ("static", "dynamic", "kinematic")
SECTIONS = ("colliders", "emitters", "zones")

Vec = tuple[float, float]


def r(value: float) -> float:
    """A computed coordinate, rounded so that 0.1 + 0.2 is written as 0.3.

    >>> r(0.1 + 0.2)
    0.3
    """
    return round(float(value), ROUND) + 0.0  # + 0.0 turns -0.0 into 0.0


def snap(value: float, step: float = GRID) -> float:
    """The grid line nearest ``value``.

    >>> snap(0.337), snap(-0.02)
    (0.35, 0.0)
    """
    return r(round(value / step) * step)


def snap_point(point, on: bool = True) -> Vec:
    """``point`` on the grid (``on``) or merely rounded."""
    if on:
        return (snap(point[0]), snap(point[1]))
    return (r(point[0]), r(point[1]))


def clamp_to_world(point, world: World) -> Vec:
    w, h = world.size
    return (min(max(point[0], 0.0), w), min(max(point[1], 0.0), h))


def level_title(path) -> str:
    """A new level's name from its file name: ``my_first-level.json`` -> ``My first level``."""
    words = re.sub(r"[_\-\s]+", " ", Path(path).stem).strip()
    return words[:1].upper() + words[1:] if words else ""


def new_level(path) -> Level:
    """The level a path that does not exist starts with: a closed 8 x 4.5 m world of water on the
    solver the campaign's water levels use (PBF: it keeps deep water incompressible)."""
    return Level(World(NEW_WORLD), fluid=Fluid(solver=NEW_SOLVER), name=level_title(path), path=os.fspath(path))


# ---------------------------------------------------------------------------------------------
# Items: colliders, emitters and zones, addressed by section and index


@dataclass(frozen=True)
class Ref:
    """Where an item is in the level: ``section`` (colliders, emitters, zones) and its index."""

    section: str
    index: int


def get_item(level: Level, ref: Ref) -> Any:
    return getattr(level, ref.section)[ref.index]


def has_item(level: Level, ref: Ref | None) -> bool:
    return ref is not None and 0 <= ref.index < len(getattr(level, ref.section))


def replace_item(level: Level, ref: Ref, item: Any) -> Level:
    items = list(getattr(level, ref.section))
    items[ref.index] = item
    return replace(level, **{ref.section: tuple(items)})


def remove_item(level: Level, ref: Ref) -> Level:
    items = list(getattr(level, ref.section))
    del items[ref.index]
    return replace(level, **{ref.section: tuple(items)})


def add_item(level: Level, section: str, item: Any) -> tuple[Level, Ref]:
    items = getattr(level, section) + (item,)
    return replace(level, **{section: items}), Ref(section, len(items) - 1)


def describe(item: Any) -> str:
    """A short name for an item: ``dynamic box "crate"``, ``goal zone``, ``stream emitter``."""
    if isinstance(item, Collider):
        body = "" if item.body == "static" else f"{item.body} "
        name = f' "{item.id}"' if item.id else ""
        return f"{body}{item.kind}{name}"
    if isinstance(item, BlockEmitter | StreamEmitter):
        return f"{item.kind} emitter"
    name = f' "{item.id}"' if item.id else ""
    return f"{item.kind} zone{name}"


# ---------------------------------------------------------------------------------------------
# Geometry


def rotate(v, angle: float) -> Vec:
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def box_corners(c: Collider) -> list[Vec]:
    """A box's corners in world coordinates, counter-clockwise from its local bottom-left."""
    hw, hh = 0.5 * c.size[0], 0.5 * c.size[1]
    out = []
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        dx, dy = rotate((sx * hw, sy * hh), c.angle)
        out.append((c.center[0] + dx, c.center[1] + dy))
    return out


def polygon_centroid(points: Sequence[Vec]) -> Vec:
    """The area centroid of a polygon (the mean of its points when it has no area)."""
    area = cx = cy = 0.0
    n = len(points)
    for i in range(n):
        (x0, y0), (x1, y1) = points[i], points[(i + 1) % n]
        cross = x0 * y1 - x1 * y0
        area += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    if abs(area) < 1e-12:
        return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n)
    return (cx / (3.0 * area), cy / (3.0 * area))


def rect_of(item: Any) -> tuple[float, float, float, float]:
    """The bounding rectangle ``(x0, y0, x1, y1)`` of an item."""
    if isinstance(item, Collider):
        if item.kind == "segment":
            rad = item.radius or 0.0
            xs, ys = (item.a[0], item.b[0]), (item.a[1], item.b[1])
            return (min(xs) - rad, min(ys) - rad, max(xs) + rad, max(ys) + rad)
        if item.kind == "circle":
            x, y = item.center
            return (x - item.radius, y - item.radius, x + item.radius, y + item.radius)
        points = box_corners(item) if item.kind == "box" else list(item.points)
        xs, ys = [p[0] for p in points], [p[1] for p in points]
        return (min(xs), min(ys), max(xs), max(ys))
    if isinstance(item, StreamEmitter):
        tip = stream_tip(item)
        half = 0.5 * item.width
        xs, ys = (item.position[0], tip[0]), (item.position[1], tip[1])
        return (min(xs) - half, min(ys) - half, max(xs) + half, max(ys) + half)
    return (item.min[0], item.min[1], item.max[0], item.max[1])


def area_of(item: Any) -> float:
    """How much of the world an item covers (picking prefers the smallest item under the pointer)."""
    if isinstance(item, Collider):
        if item.kind == "segment":
            return 2.0 * (item.radius or 0.0) * math.dist(item.a, item.b)
        if item.kind == "circle":
            return math.pi * item.radius**2
        if item.kind == "box":
            return abs(item.size[0] * item.size[1])
        pts = item.points
        return 0.5 * abs(sum(pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0] * pts[i][1]
                             for i in range(len(pts))))
    if isinstance(item, StreamEmitter):
        return 0.0
    return abs((item.max[0] - item.min[0]) * (item.max[1] - item.min[1]))


def distance_to_segment(p, a, b) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def inside_polygon(p, points: Sequence[Vec]) -> bool:
    x, y = p
    inside = False
    n = len(points)
    for i in range(n):
        (x0, y0), (x1, y1) = points[i], points[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def stream_unit(item: StreamEmitter) -> Vec:
    dx, dy = item.direction
    length = math.hypot(dx, dy)
    return (1.0, 0.0) if length == 0 else (dx / length, dy / length)


def stream_tip(item: StreamEmitter) -> Vec:
    """The end of a stream's arrow: where its water is after STREAM_SECONDS (at least a stub)."""
    ux, uy = stream_unit(item)
    length = max(item.speed * STREAM_SECONDS, 0.05)
    return (item.position[0] + ux * length, item.position[1] + uy * length)


def hits(item: Any, p, tolerance: float) -> bool:
    """Whether the world point ``p`` is on ``item`` (within ``tolerance`` metres of its outline)."""
    if isinstance(item, Collider):
        if item.kind == "segment":
            return distance_to_segment(p, item.a, item.b) <= (item.radius or 0.0) + tolerance
        if item.kind == "circle":
            return math.dist(p, item.center) <= item.radius + tolerance
        points = box_corners(item) if item.kind == "box" else list(item.points)
        if inside_polygon(p, points):
            return True
        return any(distance_to_segment(p, points[i], points[(i + 1) % len(points)]) <= tolerance
                   for i in range(len(points)))
    if isinstance(item, StreamEmitter):
        return distance_to_segment(p, item.position, stream_tip(item)) <= max(0.5 * item.width, tolerance)
    (x0, y0), (x1, y1) = item.min, item.max
    return x0 - tolerance <= p[0] <= x1 + tolerance and y0 - tolerance <= p[1] <= y1 + tolerance


def pick(level: Level, p, tolerance: float) -> Ref | None:
    """The item under ``p``: of all the items there, the one covering the least area (so a body
    inside a goal zone is picked rather than the zone); the later one on a tie."""
    best: tuple[float, int, Ref] | None = None
    order = 0
    for section in SECTIONS:
        for index, item in enumerate(getattr(level, section)):
            order += 1
            x0, y0, x1, y1 = rect_of(item)
            if not (x0 - tolerance <= p[0] <= x1 + tolerance and y0 - tolerance <= p[1] <= y1 + tolerance):
                continue
            if hits(item, p, tolerance):
                key = (area_of(item), -order, Ref(section, index))
                if best is None or key[:2] < best[:2]:
                    best = key
    return best[2] if best is not None else None


def anchor_of(item: Any) -> Vec:
    """The point of an item that lands on the grid when it is moved with snapping on."""
    if isinstance(item, Collider):
        if item.kind == "segment":
            return item.a
        if item.kind in ("box", "circle"):
            return item.center
        return item.points[0]
    if isinstance(item, StreamEmitter):
        return item.position
    return item.min


def _shift(p, dx: float, dy: float) -> Vec:
    return (r(p[0] + dx), r(p[1] + dy))


def moved(item: Any, dx: float, dy: float) -> Any:
    """``item`` moved by ``(dx, dy)`` metres."""
    if isinstance(item, Collider):
        if item.kind == "segment":
            return replace(item, a=_shift(item.a, dx, dy), b=_shift(item.b, dx, dy))
        if item.kind in ("box", "circle"):
            return replace(item, center=_shift(item.center, dx, dy))
        return replace(item, points=tuple(_shift(p, dx, dy) for p in item.points))
    if isinstance(item, StreamEmitter):
        return replace(item, position=_shift(item.position, dx, dy))
    return replace(item, min=_shift(item.min, dx, dy), max=_shift(item.max, dx, dy))


def move_by_drag(item: Any, start, now, snapping: bool) -> Any:
    """``item`` dragged from world point ``start`` to ``now``; with ``snapping`` its anchor point
    (a box's centre, a zone's min corner, ...) lands on the grid."""
    dx, dy = now[0] - start[0], now[1] - start[1]
    if snapping:
        ax, ay = anchor_of(item)
        tx, ty = snap_point((ax + dx, ay + dy))
        dx, dy = tx - ax, ty - ay
    return moved(item, dx, dy)


def handles(item: Any, px: float) -> list[tuple[str, Vec]]:
    """The drag handles of an item: ``(name, world point)``; ``px`` is one window pixel in metres
    (the rotation handle stands a fixed number of pixels off the shape)."""
    if isinstance(item, Collider):
        if item.kind == "segment":
            return [("a", item.a), ("b", item.b)]
        if item.kind == "circle":
            return [("radius", (item.center[0] + item.radius, item.center[1]))]
        if item.kind == "box":
            out = [(f"corner{k}", p) for k, p in enumerate(box_corners(item))]
            up = rotate((0.0, 0.5 * item.size[1] + 24.0 * px), item.angle)
            out.append(("rotate", (item.center[0] + up[0], item.center[1] + up[1])))
            return out
        out = [(f"point{k}", p) for k, p in enumerate(item.points)]
        cx, cy = polygon_centroid(item.points)
        top = max(p[1] for p in item.points)
        out.append(("rotate", (cx, top + 24.0 * px)))
        return out
    if isinstance(item, StreamEmitter):
        return [("tip", stream_tip(item))]
    (x0, y0), (x1, y1) = item.min, item.max
    return [("corner0", (x0, y0)), ("corner1", (x1, y0)), ("corner2", (x1, y1)), ("corner3", (x0, y1))]


def _angle_of(center, p) -> float:
    return math.atan2(p[1] - center[1], p[0] - center[0])


def drag_handle(item: Any, name: str, start, now, snapping: bool) -> Any:
    """``item`` (as it was when the drag began) with handle ``name`` dragged from ``start`` to
    ``now`` (world points, not yet snapped)."""
    p = snap_point(now, snapping)
    if isinstance(item, Collider):
        if item.kind == "segment":
            return replace(item, **{name: p})
        if item.kind == "circle":
            radius = math.dist(now, item.center)
            radius = snap(radius) if snapping else r(radius)
            return replace(item, radius=max(radius, MIN_SIZE))
        if name == "rotate":
            if item.kind == "box":
                angle = _angle_of(item.center, now) - 0.5 * math.pi
                if snapping:
                    angle = round(angle / ANGLE_STEP) * ANGLE_STEP
                angle = math.remainder(angle, 2.0 * math.pi)
                return replace(item, angle=r(angle) if abs(r(angle)) > 0 else 0.0)
            center = polygon_centroid(item.points)
            turn = _angle_of(center, now) - _angle_of(center, start)
            if snapping:
                turn = round(turn / ANGLE_STEP) * ANGLE_STEP
            points = []
            for q in item.points:
                dx, dy = rotate((q[0] - center[0], q[1] - center[1]), turn)
                points.append((r(center[0] + dx), r(center[1] + dy)))
            return replace(item, points=tuple(points))
        if item.kind == "box":
            k = int(name[len("corner"):])
            corners = box_corners(item)
            opposite = corners[(k + 2) % 4]
            # the pointer and the fixed corner in the box's own frame
            qx, qy = rotate((p[0] - item.center[0], p[1] - item.center[1]), -item.angle)
            ox, oy = rotate((opposite[0] - item.center[0], opposite[1] - item.center[1]), -item.angle)
            w, h = max(abs(qx - ox), MIN_SIZE), max(abs(qy - oy), MIN_SIZE)
            mx = ox + math.copysign(w, qx - ox) * 0.5 if qx != ox else ox + 0.5 * w
            my = oy + math.copysign(h, qy - oy) * 0.5 if qy != oy else oy + 0.5 * h
            dx, dy = rotate((mx, my), item.angle)
            return replace(item, center=(r(item.center[0] + dx), r(item.center[1] + dy)), size=(r(w), r(h)))
        k = int(name[len("point"):])
        points = list(item.points)
        points[k] = p
        return replace(item, points=tuple(points))
    if isinstance(item, StreamEmitter):
        dx, dy = p[0] - item.position[0], p[1] - item.position[1]
        length = math.hypot(dx, dy)
        if length < 1e-9:
            return item
        return replace(item, direction=(r(dx / length), r(dy / length)), speed=r(length / STREAM_SECONDS))
    k = int(name[len("corner"):])
    (x0, y0), (x1, y1) = item.min, item.max
    fixed = [(x1, y1), (x0, y1), (x0, y0), (x1, y0)][k]
    return replace(item, **rect_between(fixed, p))


def rect_between(a, b) -> dict[str, Vec]:
    """``min`` and ``max`` of the rectangle with opposite corners ``a`` and ``b``, never thinner
    than MIN_SIZE."""
    x0, x1 = sorted((a[0], b[0]))
    y0, y1 = sorted((a[1], b[1]))
    if x1 - x0 < MIN_SIZE:
        x1 = x0 + MIN_SIZE
    if y1 - y0 < MIN_SIZE:
        y1 = y0 + MIN_SIZE
    return {"min": (r(x0), r(y0)), "max": (r(x1), r(y1))}


# ---------------------------------------------------------------------------------------------
# Making things with the tools


def make_segment(a, b) -> Collider | None:
    if math.dist(a, b) < MIN_SIZE:
        return None
    return Collider("segment", a=tuple(a), b=tuple(b), radius=DEFAULT_SEGMENT_RADIUS)


def make_box(a, b) -> Collider | None:
    w, h = abs(b[0] - a[0]), abs(b[1] - a[1])
    if w < MIN_SIZE or h < MIN_SIZE:
        return None
    return Collider("box", center=(r(0.5 * (a[0] + b[0])), r(0.5 * (a[1] + b[1]))), size=(r(w), r(h)))


def make_circle(center, rim, snapping: bool) -> Collider | None:
    radius = math.dist(center, rim)
    radius = snap(radius) if snapping else r(radius)
    if radius < MIN_SIZE:
        return None
    return Collider("circle", center=tuple(center), radius=radius)


def make_polygon(points: Sequence[Vec]) -> Collider | None:
    pts: list[Vec] = []
    for p in points:
        if not pts or math.dist(pts[-1], p) >= 1e-9:
            pts.append(tuple(p))
    if len(pts) > 1 and math.dist(pts[0], pts[-1]) < 1e-9:
        pts.pop()
    if len(pts) < 3:
        return None
    return Collider("polygon", points=tuple(pts))


def make_block(a, b) -> BlockEmitter | None:
    if abs(b[0] - a[0]) < MIN_SIZE or abs(b[1] - a[1]) < MIN_SIZE:
        return None
    return BlockEmitter(**rect_between(a, b))


def make_stream(position, toward) -> StreamEmitter:
    """A stream at ``position``, aimed at ``toward``; the drag's length gives the speed (a click
    makes a stream of 1 m/s to the right)."""
    dx, dy = toward[0] - position[0], toward[1] - position[1]
    length = math.hypot(dx, dy)
    if length < MIN_SIZE:
        direction, speed = (1.0, 0.0), 1.0
    else:
        direction, speed = (r(dx / length), r(dy / length)), r(length / STREAM_SECONDS)
    return StreamEmitter(position=tuple(position), direction=direction, speed=speed, **DEFAULT_STREAM)


def make_zone(kind: str, a, b):
    from game.level import Zone

    if abs(b[0] - a[0]) < MIN_SIZE or abs(b[1] - a[1]) < MIN_SIZE:
        return None
    return Zone(kind, target=DEFAULT_TARGET if kind == "goal" else None, **rect_between(a, b))


# ---------------------------------------------------------------------------------------------
# Body types


def with_body(collider: Collider, body: str) -> Collider:
    """``collider`` as a ``body`` (static, dynamic or kinematic) body, with the density or motion
    the new type needs (and without those it refuses)."""
    if body == collider.body:
        return collider
    if body == "dynamic":
        return replace(collider, body=body, density=collider.density or DEFAULT_DENSITY, motion=None)
    if body == "kinematic":
        return replace(collider, body=body, density=None, motion=collider.motion or DEFAULT_MOTION)
    return replace(collider, body="static", density=None, motion=None)


def next_body(collider: Collider) -> Collider | None:
    """The next body type (static -> dynamic -> kinematic -> static); None for a segment, which
    is always static."""
    if collider.kind == "segment":
        return None
    return with_body(collider, BODIES[(BODIES.index(collider.body) + 1) % len(BODIES)])


# ---------------------------------------------------------------------------------------------
# The properties panel: fields of the selection (or of the level when nothing is selected)


@dataclass(frozen=True)
class Field:
    """One row of the properties panel.

    ``kind``: ``number`` (a finite number), ``optional`` (a number, or empty for none), ``text``
    (empty for none where the key is optional), ``choice`` (a button that cycles ``options``) or
    ``info`` (shown, not editable).
    """

    key: str
    label: str
    kind: str
    value: Any
    options: tuple[str, ...] = ()

    @property
    def text(self) -> str:
        return show_value(self.value, self.kind)


def show_value(value: Any, kind: str = "number") -> str:
    """A value as the panel shows it.

    >>> show_value(0.15000000000000002), show_value(None, "optional"), show_value(400.0)
    ('0.15', '', '400')
    """
    if value is None:
        return ""
    if isinstance(value, float | int) and not isinstance(value, bool):
        return f"{value:.10g}"
    return str(value)


def parse_number(text: str, optional: bool = False) -> float | None:
    """A number typed in the panel; ValueError (with a message for the user) when it is not one."""
    text = text.strip()
    if not text:
        if optional:
            return None
        raise ValueError("a number is needed")
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"not a finite number: {text!r}")
    return value + 0.0


def _vec_fields(prefix: str, label: str, vec: Vec, kind: str = "number") -> list[Field]:
    return [Field(f"{prefix}.x", f"{label} x", kind, vec[0]), Field(f"{prefix}.y", f"{label} y", kind, vec[1])]


def level_fields(level: Level) -> list[Field]:
    world, fluid = level.world, level.fluid
    return [
        Field("name", "name", "text", level.name),
        Field("description", "description", "text", level.description),
        Field("duration", "duration (s)", "optional", level.duration),
        *_vec_fields("world.size", "world", world.size),
        *_vec_fields("world.gravity", "gravity", world.gravity),
        Field("world.bounds", "bounds", "choice", world.bounds, ("closed", "open")),
        Field("fluid.preset", "fluid", "choice", fluid.preset, ("water", "honey")),
        Field("fluid.solver", "solver", "choice", fluid.solver, ("clavet", "pbf", "flip")),
        Field("fluid.spacing", "spacing (m)", "number", fluid.spacing),
    ]


def item_fields(item: Any) -> list[Field]:
    """The panel rows of a collider, emitter or zone."""
    if isinstance(item, Collider):
        out = [Field("id", "id", "text", item.id)]
        if item.kind == "segment":
            out.append(Field("body", "body", "info", "static (always)"))
        else:
            out.append(Field("body", "body (Tab)", "choice", item.body, BODIES))
        if item.body == "dynamic":
            out.append(Field("density", "density (kg/m²)", "number", item.density))
        out += [Field("friction", "friction", "number", item.friction),
                Field("elasticity", "elasticity", "number", item.elasticity)]
        if item.kind == "segment":
            out += _vec_fields("a", "a", item.a) + _vec_fields("b", "b", item.b)
            out.append(Field("radius", "radius (m)", "number", item.radius))
        elif item.kind == "circle":
            out += _vec_fields("center", "centre", item.center)
            out.append(Field("radius", "radius (m)", "number", item.radius))
        elif item.kind == "box":
            out += _vec_fields("center", "centre", item.center) + _vec_fields("size", "size", item.size)
            out.append(Field("angle", "angle (deg)", "number", round(math.degrees(item.angle), 9) + 0.0))
        else:
            out.append(Field("points", "points", "info", len(item.points)))
        motion = item.motion
        if item.body == "kinematic" and motion is not None:
            out.append(Field("motion", "motion", "choice", motion.kind, ("oscillate", "rotate")))
            if isinstance(motion, Oscillate):
                out += _vec_fields("motion.axis", "axis", motion.axis)
                out += [Field("motion.amplitude", "amplitude (m)", "number", motion.amplitude),
                        Field("motion.period", "period (s)", "number", motion.period),
                        Field("motion.phase", "phase (rad)", "number", motion.phase)]
            else:
                out.append(Field("motion.speed", "speed (rad/s)", "number", motion.speed))
        return out
    if isinstance(item, BlockEmitter):
        return _vec_fields("min", "min", item.min) + _vec_fields("max", "max", item.max)
    if isinstance(item, StreamEmitter):
        return [*_vec_fields("position", "position", item.position),
                *_vec_fields("direction", "direction", item.direction),
                Field("speed", "speed (m/s)", "number", item.speed),
                Field("width", "width (m)", "number", item.width),
                Field("rate", "rate (1/s)", "number", item.rate),
                Field("start", "start (s)", "number", item.start),
                Field("stop", "stop (s)", "optional", item.stop)]
    out = [Field("id", "id", "text", item.id)]
    if item.kind == "goal":
        out.append(Field("target", "target (0-1)", "number", item.target))
    return out + _vec_fields("min", "min", item.min) + _vec_fields("max", "max", item.max)


def _set_vec(vec: Vec, axis: str, value: float) -> Vec:
    return (value, vec[1]) if axis == "x" else (vec[0], value)


def _typed(field: Field, text: str) -> Any:
    if field.kind == "text":
        text = text.strip()
        return text if text or field.key in ("name", "description") else None
    return parse_number(text, optional=field.kind == "optional")


def set_field(obj: Any, field: Field, text: str) -> Any:
    """``obj`` (a Level, collider, emitter or zone) with ``field`` set from the typed ``text``.

    ValueError when the text is not a value of the field's kind.

    >>> box = Collider("box", center=(1.0, 1.0), size=(0.2, 0.2))
    >>> set_field(box, Field("size.x", "size x", "number", 0.2), "0.5").size
    (0.5, 0.2)
    """
    value = _typed(field, text)
    key = field.key
    if isinstance(obj, Level):
        if key in ("name", "description", "duration"):
            return replace(obj, **{key: value})
        head, name, *axis = key.split(".")
        part = getattr(obj, head)
        current = getattr(part, name)
        new = _set_vec(current, axis[0], value) if axis else value
        return replace(obj, **{head: replace(part, **{name: new})})
    if key == "angle":
        return replace(obj, angle=math.radians(value) + 0.0)
    if key.startswith("motion."):
        _, name, *axis = key.split(".")
        motion = obj.motion
        new = _set_vec(getattr(motion, name), axis[0], value) if axis else value
        return replace(obj, motion=replace(motion, **{name: new}))
    name, *axis = key.split(".")
    if axis:
        return replace(obj, **{name: _set_vec(getattr(obj, name), axis[0], value)})
    return replace(obj, **{name: value})


def cycle_field(obj: Any, field: Field) -> Any:
    """``obj`` with a choice field set to its next option."""
    options = field.options
    nxt = options[(options.index(field.value) + 1) % len(options)] if field.value in options else options[0]
    if field.key == "body":
        return with_body(obj, nxt)
    if field.key == "motion":
        return replace(obj, motion=DEFAULT_ROTATE if nxt == "rotate" else DEFAULT_MOTION)
    head, name = field.key.split(".")
    return replace(obj, **{head: replace(getattr(obj, head), **{name: nxt})})


# ---------------------------------------------------------------------------------------------
# Checking and the history


def problem(level: Level, source: str) -> LevelError | None:
    """Why ``level`` could not be saved (the loader's first complaint), or None when it can."""
    try:
        data = json.loads(json.dumps(level_to_dict(level), allow_nan=False))
        back = parse_level(data, source)
    except LevelError as err:
        return err
    except (TypeError, ValueError, AttributeError) as err:
        return LevelError(source, "", f"cannot be written as JSON: {err}")
    if back != level:
        return LevelError(source, "", "would not load back the same")
    return None


def problem_ref(err: LevelError | None) -> Ref | None:
    """The item an error names (``colliders[3].radius`` -> collider 3), if any."""
    if err is None:
        return None
    match = re.match(r"(colliders|emitters|zones)\[(\d+)\]", err.field or "")
    return Ref(match.group(1), int(match.group(2))) if match else None


class History:
    """The level being edited and every level before it (undo) and after it (redo).

    ``preview`` shows a change while the mouse is still dragging without making a history entry;
    ``commit`` then makes the whole drag one entry.
    """

    def __init__(self, level: Level, limit: int = HISTORY_LIMIT):
        self.level = level
        self.limit = limit
        self.undo_stack: list[tuple[Level, str]] = []
        self.redo_stack: list[tuple[Level, str]] = []

    def set(self, level: Level, label: str) -> bool:
        """Make ``level`` the current level; False (and nothing recorded) when nothing changed."""
        if level == self.level:
            return False
        self._push(self.level, label)
        self.level = level
        return True

    def _push(self, before: Level, label: str) -> None:
        self.undo_stack.append((before, label))
        if len(self.undo_stack) > self.limit:
            del self.undo_stack[0]
        self.redo_stack.clear()

    def preview(self, level: Level) -> None:
        self.level = level

    def commit(self, before: Level, label: str) -> bool:
        """End a preview that started at ``before``: one history entry if anything changed."""
        if self.level == before:
            self.level = before
            return False
        self._push(before, label)
        return True

    @property
    def can_undo(self) -> bool:
        return bool(self.undo_stack)

    @property
    def can_redo(self) -> bool:
        return bool(self.redo_stack)

    def undo(self) -> str | None:
        if not self.undo_stack:
            return None
        before, label = self.undo_stack.pop()
        self.redo_stack.append((self.level, label))
        self.level = before
        return label

    def redo(self) -> str | None:
        if not self.redo_stack:
            return None
        after, label = self.redo_stack.pop()
        self.undo_stack.append((self.level, label))
        self.level = after
        return label


# ---------------------------------------------------------------------------------------------
# Files: what the editor opens, where it saves, the autosave


@dataclass
class Opened:
    """What ``splashbox edit PATH`` starts with.

    ``level``: the level to edit; ``save_path``: where Ctrl+S writes it; ``saved``: the level as
    it is on disk at ``save_path`` (None when nothing is saved there yet); ``notes``: what an
    import had to leave out or change.
    """

    level: Level
    save_path: Path
    saved: Level | None
    source: Path
    imported: bool = False
    notes: tuple[str, ...] = ()


def is_tiled_json(path: Path) -> bool:
    """A ``.json`` file that is a Tiled map rather than a level."""
    try:
        with open(path, encoding="utf-8-sig") as handle:
            data = json.load(handle)
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "layers" in data and data.get("format") is None and (
        data.get("type") == "map" or "tiledversion" in data or "orientation" in data)


def imported_save_path(path: Path) -> Path:
    """Where an imported Tiled map is saved: ``map.tmx`` -> ``map.json``; a Tiled ``map.json`` ->
    ``map.level.json`` (never over the map itself)."""
    if path.suffix.lower() == ".json":
        return path.with_name(path.stem + ".level.json")
    return path.with_suffix(".json")


def open_for_editing(path, read_level: Callable[[Path], Level] | None = None) -> Opened:
    """The level at ``path`` (a LevelError when it exists and is not a valid level), a new level
    when it does not exist, or the import of a Tiled map (``.tmx``, or a ``.json`` Tiled map)."""
    from game.level import load_level

    path = Path(path)
    read = read_level or load_level
    if path.suffix.lower() in (".tmx", ".json") and path.is_file() and (
            path.suffix.lower() == ".tmx" or is_tiled_json(path)):
        from game.app.tiled_import import import_tiled

        level, notes = import_tiled(path)
        target = imported_save_path(path)
        level = replace(level, path=os.fspath(target))
        return Opened(level, target, None, path, imported=True, notes=tuple(notes))
    if not path.exists():
        return Opened(new_level(path), path, None, path)
    level = read(path)
    return Opened(level, path, level, path)


def autosave_path(path) -> Path:
    """The autosave beside a level file: ``levels/07.json`` -> ``levels/.07.autosave.json``."""
    path = Path(path)
    return path.with_name(f".{path.stem}.autosave.json")


def default_new_path(folder: Path) -> Path:
    """The first free ``untitled.json``, ``untitled-2.json``, ... in ``folder``."""
    candidate = folder / "untitled.json"
    n = 2
    while candidate.exists() or autosave_path(candidate).exists():
        candidate = folder / f"untitled-{n}.json"
        n += 1
    return candidate


def autosave_text(level: Level) -> bytes:
    """The autosave's bytes: the level's JSON (also when it would not load yet)."""
    return (json.dumps(level_to_dict(level), indent=2, allow_nan=False) + "\n").encode("utf-8")


def read_autosave(path: Path) -> Level:
    """The level kept in an autosave; LevelError when it cannot be read back."""
    from game.level import load_level

    return load_level(path, max_particles=None)
