"""Import of a Tiled map (``.tmx``, or Tiled's ``.json``) as a level, read with pytiled_parser.

The map's size is the world (``pixels_per_metre`` map property, default 100: a 800 x 450 px map
is an 8 x 4.5 m world); Tiled's y axis points down and the level's up, so the map is flipped.
Tile layers are ignored. Every object of the visible object layers becomes, by its class (its
``type`` in older Tiled versions; an object without one takes its layer's class, else
``collider``):

- ``collider`` (also ``solid``, ``wall``, ``body``): rectangle -> box (rotation kept), ellipse ->
  circle (a polygon when it is not round), polygon -> polygon, polyline -> segments, one per
  edge. Properties ``body`` (static / dynamic / kinematic), ``density``, ``friction``,
  ``elasticity``, ``id`` (default: the object's name), ``radius`` (segments), and for a kinematic
  body ``motion`` (oscillate / rotate) with ``axis_x``, ``axis_y``, ``amplitude``, ``period``,
  ``phase`` or ``speed``.
- ``goal`` and ``drain`` (rectangles): zones; a goal's ``target`` property (default 0.5), its
  name is its id.
- ``block`` (also ``water``): a rectangle filled with water at the start.
- ``stream`` (also ``tap``): a point with ``direction_x``, ``direction_y``, or a polyline from the
  nozzle in the direction of flow; properties ``speed`` (2 m/s), ``width`` (0.1 m), ``rate``
  (400 /s), ``start``, ``stop``.

Map properties ``name``, ``description``, ``duration``, ``bounds``, ``gravity_x``, ``gravity_y``,
``spacing``, ``preset`` and ``solver`` set the level's. What cannot be imported is left out and
listed in the notes :func:`import_tiled` returns; the level itself is checked by the editor like
any other.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from game.app.editor_model import (
    DEFAULT_DENSITY,
    DEFAULT_MOTION,
    DEFAULT_SEGMENT_RADIUS,
    DEFAULT_TARGET,
    NEW_SOLVER,
    r,
)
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
    Zone,
)

PIXELS_PER_METRE = 100.0
ELLIPSE_POINTS = 32
COLLIDER_CLASSES = ("", "collider", "solid", "wall", "body")
ZONE_CLASSES = ("goal", "drain")
BLOCK_CLASSES = ("block", "water")
STREAM_CLASSES = ("stream", "tap")


def _number(props: dict, name: str, default: float | None, where: str) -> float | None:
    value = props.get(name, default)
    if value is None or isinstance(value, bool):
        return default
    if isinstance(value, int | float):
        return float(value)
    try:
        return float(str(value))
    except ValueError:
        raise LevelError(where, f"properties.{name}", f"must be a number, got {value!r}") from None


def _text(props: dict, name: str, default: str | None = None) -> str | None:
    value = props.get(name, default)
    return None if value is None else str(value)


class _Importer:
    def __init__(self, path: Path, tiled_map: Any):
        self.path = path
        self.map = tiled_map
        props = dict(tiled_map.properties or {})
        self.props = props
        source = str(path)
        self.ppm = _number(props, "pixels_per_metre", PIXELS_PER_METRE, source) or PIXELS_PER_METRE
        if not self.ppm > 0:
            raise LevelError(source, "properties.pixels_per_metre", f"must be > 0, got {self.ppm:g}")
        tw, th = tiled_map.tile_size
        mw, mh = tiled_map.map_size
        self.width_px, self.height_px = float(mw * tw), float(mh * th)
        if not (self.width_px > 0 and self.height_px > 0):
            raise LevelError(source, "", "the map has no size")
        self.height = self.height_px / self.ppm
        self.notes: list[str] = []
        self.colliders: list[Collider] = []
        self.emitters: list[Any] = []
        self.zones: list[Zone] = []
        self.ids: set[str] = set()
        self.zone_ids: set[str] = set()

    # -- coordinates ------------------------------------------------------------------------
    def world(self, x_px: float, y_px: float) -> tuple[float, float]:
        return (r(x_px / self.ppm), r(self.height - y_px / self.ppm))

    def placed(self, obj, offset, u: float, v: float) -> tuple[float, float]:
        """A point given relative to the object's origin (pixels, y down), rotated clockwise
        with the object, in world metres."""
        theta = math.radians(obj.rotation or 0.0)
        c, s = math.cos(theta), math.sin(theta)
        x = obj.coordinates.x + offset[0] + c * u - s * v
        y = obj.coordinates.y + offset[1] + s * u + c * v
        return self.world(x, y)

    # -- the map ----------------------------------------------------------------------------
    def run(self) -> tuple[Level, list[str]]:
        from pytiled_parser.layer import LayerGroup, ObjectLayer

        def walk(layers, offset, parent_visible):
            for layer in layers or ():
                ox = offset[0] + float(getattr(layer.offset, "x", 0.0) or 0.0)
                oy = offset[1] + float(getattr(layer.offset, "y", 0.0) or 0.0)
                visible = parent_visible and layer.visible
                if isinstance(layer, LayerGroup):
                    walk(layer.layers, (ox, oy), visible)
                elif not isinstance(layer, ObjectLayer):
                    self.notes.append(f"layer {layer.name!r}: only object layers are imported")
                elif not visible:
                    self.notes.append(f"layer {layer.name!r}: hidden, left out")
                else:
                    default = (getattr(layer, "class_", None) or "").strip().lower()
                    for obj in layer.tiled_objects:
                        self.object(obj, (ox, oy), default, layer.name)

        walk(self.map.layers, (0.0, 0.0), True)
        props, source = self.props, str(self.path)
        gravity = (_number(props, "gravity_x", 0.0, source), _number(props, "gravity_y", -9.81, source))
        world = World((r(self.width_px / self.ppm), r(self.height)), gravity=gravity,
                      bounds=_text(props, "bounds", "closed"))
        fluid = Fluid(preset=_text(props, "preset", "water"), spacing=_number(props, "spacing", 0.02, source),
                      solver=_text(props, "solver", NEW_SOLVER))
        level = Level(world, fluid, name=_text(props, "name", self.path.stem.replace("_", " ")),
                      description=_text(props, "description", ""),
                      duration=_number(props, "duration", None, source), emitters=tuple(self.emitters),
                      colliders=tuple(self.colliders), zones=tuple(self.zones))
        return level, self.notes

    def object(self, obj, offset, default_class: str, layer: str) -> None:
        from pytiled_parser.tiled_object import Ellipse, Point, Polygon, Polyline, Rectangle

        what = f"object {obj.id}" + (f" {obj.name!r}" if obj.name else "") + f" (layer {layer!r})"
        if not obj.visible:
            self.notes.append(f"{what}: hidden, left out")
            return
        kind = (obj.class_ or "").strip().lower() or default_class or ""
        props = dict(obj.properties or {})
        where = f"{self.path}: {what}"
        if type(obj) not in (Rectangle, Ellipse, Polygon, Polyline, Point):
            self.notes.append(f"{what}: a {type(obj).__name__.lower()} object cannot be imported")
            return
        if kind in COLLIDER_CLASSES:
            self.collider(obj, offset, props, what, where)
        elif kind in ZONE_CLASSES:
            self.zone(obj, offset, kind, props, what, where)
        elif kind in BLOCK_CLASSES:
            lo, hi = self.rectangle(obj, offset, what, "a water block")
            if lo is not None:
                self.emitters.append(BlockEmitter(lo, hi))
        elif kind in STREAM_CLASSES:
            self.stream(obj, offset, props, what, where)
        else:
            self.notes.append(f"{what}: unknown class {kind!r} (collider, goal, drain, block or stream), left out")

    def rectangle(self, obj, offset, what: str, role: str):
        """An axis-aligned rectangle's min and max corners in metres (its bounding box, with a
        note, when the object is rotated or not a rectangle)."""
        from pytiled_parser.tiled_object import Rectangle

        corners = self.outline(obj, offset)
        if not corners:
            self.notes.append(f"{what}: {role} must be a rectangle, left out")
            return None, None
        if not isinstance(obj, Rectangle) or (obj.rotation or 0.0) % 360.0:
            self.notes.append(f"{what}: {role} is an upright rectangle; its bounding box is used")
        xs, ys = [p[0] for p in corners], [p[1] for p in corners]
        lo, hi = (min(xs), min(ys)), (max(xs), max(ys))
        if not (hi[0] > lo[0] and hi[1] > lo[1]):
            self.notes.append(f"{what}: {role} has no area, left out")
            return None, None
        return lo, hi

    def outline(self, obj, offset) -> list[tuple[float, float]]:
        from pytiled_parser.tiled_object import Ellipse, Point, Rectangle

        if isinstance(obj, Point):
            return []
        if isinstance(obj, Rectangle | Ellipse):
            w, h = obj.size.width, obj.size.height
            return [self.placed(obj, offset, u, v) for u, v in ((0, 0), (w, 0), (w, h), (0, h))]
        return [self.placed(obj, offset, p.x, p.y) for p in obj.points]

    # -- kinds --------------------------------------------------------------------------------
    def unique_id(self, wanted: str | None, used: set[str], what: str) -> str | None:
        if not wanted:
            return None
        name, n = wanted, 2
        while name in used:
            name = f"{wanted}-{n}"
            n += 1
        if name != wanted:
            self.notes.append(f"{what}: id {wanted!r} is taken, renamed {name!r}")
        used.add(name)
        return name

    def collider(self, obj, offset, props, what: str, where: str) -> None:
        from pytiled_parser.tiled_object import Ellipse, Point, Polyline, Rectangle

        body = (_text(props, "body", "static") or "static").strip().lower()
        if body not in ("static", "dynamic", "kinematic"):
            self.notes.append(f"{what}: body {body!r} is not static, dynamic or kinematic; static is used")
            body = "static"
        common: dict[str, Any] = {
            "friction": _number(props, "friction", 0.5, where),
            "elasticity": _number(props, "elasticity", 0.0, where),
        }
        wanted_id = _text(props, "id") or obj.name or None
        if isinstance(obj, Point):
            self.notes.append(f"{what}: a point has no shape to collide with, left out")
            return
        if isinstance(obj, Polyline):
            if body != "static":
                self.notes.append(f"{what}: a polyline becomes segments, which are always static")
            radius = _number(props, "radius", DEFAULT_SEGMENT_RADIUS, where)
            points = self.outline(obj, offset)
            if len(points) < 2:
                self.notes.append(f"{what}: a polyline needs two points, left out")
                return
            for k, (a, b) in enumerate(zip(points, points[1:])):
                if a == b:
                    continue
                seg_id = self.unique_id(wanted_id if k == 0 else None, self.ids, what)
                self.colliders.append(Collider("segment", id=seg_id, a=a, b=b, radius=radius, **common))
            return
        if body == "dynamic":
            common["density"] = _number(props, "density", DEFAULT_DENSITY, where)
        elif body == "kinematic":
            common["motion"] = self.motion(props, where)
        common["body"] = body
        common["id"] = self.unique_id(wanted_id, self.ids, what)
        if isinstance(obj, Rectangle):
            w, h = obj.size.width, obj.size.height
            center = self.placed(obj, offset, 0.5 * w, 0.5 * h)
            angle = r(math.remainder(-math.radians(obj.rotation or 0.0), 2.0 * math.pi)) + 0.0
            self.colliders.append(Collider("box", center=center, size=(r(w / self.ppm), r(h / self.ppm)),
                                           angle=angle, **common))
        elif isinstance(obj, Ellipse):
            w, h = obj.size.width, obj.size.height
            center = self.placed(obj, offset, 0.5 * w, 0.5 * h)
            if abs(w - h) <= 0.01 * max(w, h):
                self.colliders.append(Collider("circle", center=center, radius=r(0.25 * (w + h) / self.ppm),
                                               **common))
            else:
                ring = []
                for k in range(ELLIPSE_POINTS):
                    t = 2.0 * math.pi * k / ELLIPSE_POINTS
                    ring.append(self.placed(obj, offset, 0.5 * w * (1 + math.cos(t)), 0.5 * h * (1 + math.sin(t))))
                self.notes.append(f"{what}: an ellipse that is not round becomes a polygon of {ELLIPSE_POINTS} points")
                self.colliders.append(Collider("polygon", points=tuple(ring), **common))
        else:
            self.colliders.append(Collider("polygon", points=tuple(self.outline(obj, offset)), **common))

    def motion(self, props, where: str):
        kind = (_text(props, "motion", "oscillate") or "oscillate").strip().lower()
        if kind == "rotate":
            return Rotate(speed=_number(props, "speed", 1.0, where))
        d = DEFAULT_MOTION
        return Oscillate(axis=(_number(props, "axis_x", d.axis[0], where), _number(props, "axis_y", d.axis[1], where)),
                         amplitude=_number(props, "amplitude", d.amplitude, where),
                         period=_number(props, "period", d.period, where),
                         phase=_number(props, "phase", 0.0, where))

    def zone(self, obj, offset, kind: str, props, what: str, where: str) -> None:
        lo, hi = self.rectangle(obj, offset, what, f"a {kind} zone")
        if lo is None:
            return
        target = _number(props, "target", DEFAULT_TARGET, where) if kind == "goal" else None
        zone_id = self.unique_id(_text(props, "id") or obj.name or None, self.zone_ids, what)
        self.zones.append(Zone(kind, lo, hi, id=zone_id, target=target))

    def stream(self, obj, offset, props, what: str, where: str) -> None:
        from pytiled_parser.tiled_object import Point, Polyline

        if isinstance(obj, Point):
            position = self.placed(obj, offset, 0.0, 0.0)
            direction = (_number(props, "direction_x", 1.0, where), _number(props, "direction_y", 0.0, where))
        elif isinstance(obj, Polyline) and len(obj.points) >= 2:
            a, b = self.outline(obj, offset)[:2]
            position = a
            length = math.dist(a, b) or 1.0
            direction = (r((b[0] - a[0]) / length), r((b[1] - a[1]) / length))
        else:
            self.notes.append(f"{what}: a stream is a point or a polyline (nozzle first), left out")
            return
        self.emitters.append(StreamEmitter(
            position=position, direction=direction, speed=_number(props, "speed", 2.0, where),
            width=_number(props, "width", 0.1, where), rate=_number(props, "rate", 400.0, where),
            start=_number(props, "start", 0.0, where), stop=_number(props, "stop", None, where)))


def import_tiled(path) -> tuple[Level, list[str]]:
    """The level a Tiled map describes, and notes on what could not be imported as it is.

    A map that cannot be read raises LevelError naming the file.
    """
    import pytiled_parser

    path = Path(path)
    try:
        tiled_map = pytiled_parser.parse_map(path)
    except LevelError:
        raise
    except FileNotFoundError:
        raise LevelError(str(path), "", "no such file") from None
    except Exception as err:  # pytiled_parser raises many kinds on a malformed map
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise LevelError(str(path), "", f"cannot read the Tiled map: {message}") from None
    return _Importer(path, tiled_map).run()
