"""The level model: load, validate and save ``splashbox.level/1`` files.

A level is one JSON object (see ``docs/level-format.md``). :func:`load_level` reads a file and
:func:`parse_level` checks a decoded object; both return a frozen :class:`Level` or raise a
:class:`LevelError` that names the file and the JSON path of the first problem:

>>> level = parse_level({"format": FORMAT, "world": {"size": [4, 3]}})
>>> level.world
World(size=(4.0, 3.0), gravity=(0.0, -9.81), bounds='closed')
>>> parse_level({"format": FORMAT, "world": {"size": [4, 3], "gravty": [0, -9.81]}}, "a.json")
Traceback (most recent call last):
    ...
game.level.LevelError: a.json: world.gravty: unknown key (did you mean "gravity"?)

:func:`save_level` writes atomically and only a level that loads back equal. This module is
plain Python (standard library only) so that tools can check levels without the simulation.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import secrets
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any, ClassVar

from game.fluid.presets import PRESETS, SOLVERS, parameter_table

__all__ = [
    "FORMAT",
    "MAX_FILE_BYTES",
    "DEFAULT_MAX_PARTICLES",
    "DEFAULT_SECONDS",
    "MAX_WORLD_SIDE",
    "MAX_WORLD_CELLS",
    "MIN_SPACING",
    "MAX_SPACING",
    "MAX_POLYGON_POINTS",
    "MAX_COORDINATE",
    "MAX_LEVEL_POLYGON_POINTS",
    "MAX_EMITTERS",
    "MAX_COLLIDERS",
    "MAX_ZONES",
    "MAX_DURATION",
    "MAX_GRAVITY",
    "MAX_SPEED",
    "MAX_ANGULAR_SPEED",
    "MIN_PERIOD",
    "MAX_DENSITY",
    "MIN_BODY_MASS",
    "MAX_FRICTION",
    "LevelError",
    "World",
    "Fluid",
    "BlockEmitter",
    "StreamEmitter",
    "Emitter",
    "Oscillate",
    "Rotate",
    "Motion",
    "Collider",
    "Zone",
    "Level",
    "block_lattice",
    "stream_count",
    "emitter_count",
    "write_atomic",
    "parse_level",
    "load_level",
    "level_to_dict",
    "save_level",
    "level_sha256",
]

FORMAT = "splashbox.level/1"
MAX_FILE_BYTES = 16 * 1024 * 1024
DEFAULT_MAX_PARTICLES = 200_000
DEFAULT_SECONDS = 5.0  # how long a level without a duration runs (the CLI's default too)
MAX_WORLD_SIDE = 10_000.0  # m
MAX_WORLD_CELLS = 50_000_000  # world area / spacing^2: bounds the size of the neighbour grid
MIN_SPACING = 0.001  # m
MAX_SPACING = 1.0  # m
MAX_POLYGON_POINTS = 1000  # the self-intersection check can be quadratic in the point count
MAX_COORDINATE = 1_000_000.0  # m: bound on positions and lengths, far beyond any world
# Bounds on how much work a file may ask of the loader (and of the simulation that follows it):
# a 16 MiB file can hold hundreds of thousands of objects, and the polygon check's cost grows
# with the square of a polygon's point count.
MAX_LEVEL_POLYGON_POINTS = 10_000  # all polygons of a level together
MAX_EMITTERS = 1_000
MAX_COLLIDERS = 10_000
MAX_ZONES = 1_000
# Physical bounds, far beyond any playable level, that keep the simulation's arithmetic finite
# (a step's substep count, a kinematic body's phase, a body's mass and its contacts).
MAX_DURATION = 86_400.0  # s: one day
MAX_GRAVITY = 1_000.0  # m/s², each component: about 100 g
MAX_SPEED = 1_000.0  # m/s: a stream's speed and a kinematic body's peak speed
MAX_ANGULAR_SPEED = 1_000.0  # rad/s: a rotating kinematic body
MIN_PERIOD = 0.001  # s: an oscillating kinematic body
MAX_DENSITY = 100_000.0  # kg/m²: a hundred times water
MIN_BODY_MASS = 1e-6  # kg: a dynamic body's density times its area
MAX_FRICTION = 100.0  # pymunk multiplies the two frictions of a contact

Vec2 = tuple[float, float]


class LevelError(Exception):
    """A level that cannot be used: which file, where in it (a JSON path) and what is wrong.

    >>> str(LevelError("levels/07.json", "colliders[3].radius", "must be > 0, got -0.1"))
    'levels/07.json: colliders[3].radius: must be > 0, got -0.1'
    >>> str(LevelError("levels/07.json", "", "no such file"))
    'levels/07.json: no such file'
    """

    def __init__(self, file: str, field: str, message: str) -> None:
        super().__init__(file, field, message)
        self.file = file
        self.field = field
        self.message = message

    def __str__(self) -> str:
        if self.field:
            return f"{self.file}: {self.field}: {self.message}"
        return f"{self.file}: {self.message}"


# ---------------------------------------------------------------------------------------------
# The model


def _as_tuple(value: Any) -> Any:
    """Lists become tuples (recursively) so a level built by hand compares equal to a loaded one."""
    if isinstance(value, list | tuple):
        return tuple(_as_tuple(item) for item in value)
    return value


def _freeze(obj: Any, *names: str) -> None:
    for name in names:
        object.__setattr__(obj, name, _as_tuple(getattr(obj, name)))


@dataclass(frozen=True)
class World:
    """The world rectangle from (0, 0) to ``size`` (m), its gravity (m/s²) and what its edges do.

    ``bounds`` is ``"closed"`` (walls on the four sides) or ``"open"`` (particles leaving are
    removed).
    """

    size: Vec2
    gravity: Vec2 = (0.0, -9.81)
    bounds: str = "closed"

    def __post_init__(self) -> None:
        _freeze(self, "size", "gravity")


@dataclass(frozen=True)
class Fluid:
    """The fluid: a named preset, the particle spacing (m), the solver and single overrides.

    ``params`` holds ``(name, value)`` pairs sorted by name (a mapping is accepted and sorted):

    >>> Fluid(params={"sigma": 0.5, "beta": 1.0}).params_dict()
    {'beta': 1.0, 'sigma': 0.5}
    """

    preset: str = "water"
    spacing: float = 0.02
    solver: str = "clavet"
    params: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        params: Any = self.params
        if isinstance(params, Mapping):
            params = list(params.items())
        if isinstance(params, list | tuple):
            pairs = [_as_tuple(pair) for pair in params]
            if all(isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str) for p in pairs):
                pairs.sort(key=lambda pair: pair[0])
            params = tuple(pairs)
        object.__setattr__(self, "params", params)

    def params_dict(self) -> dict[str, float]:
        """The overrides as a new dict, name -> value."""
        return dict(self.params)


@dataclass(frozen=True)
class BlockEmitter:
    """A rectangle filled with particles at start-up, on a square lattice (see block_lattice)."""

    kind: ClassVar[str] = "block"
    min: Vec2
    max: Vec2

    def __post_init__(self) -> None:
        _freeze(self, "min", "max")


@dataclass(frozen=True)
class StreamEmitter:
    """``rate`` particles per second leaving ``position`` along ``direction`` at ``speed`` m/s.

    They are spread across ``width`` m and emitted from ``start`` to ``stop`` s (``None``: to the
    end of the run). ``direction`` is kept as given; only its direction matters.
    """

    kind: ClassVar[str] = "stream"
    position: Vec2
    direction: Vec2
    speed: float
    width: float
    rate: float
    start: float = 0.0
    stop: float | None = None

    def __post_init__(self) -> None:
        _freeze(self, "position", "direction")


Emitter = BlockEmitter | StreamEmitter


@dataclass(frozen=True)
class Oscillate:
    """Kinematic motion: ``amplitude * sin(2 pi t / period + phase)`` (m) along ``axis``."""

    kind: ClassVar[str] = "oscillate"
    axis: Vec2
    amplitude: float
    period: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        _freeze(self, "axis")


@dataclass(frozen=True)
class Rotate:
    """Kinematic motion: spin about the collider's centre at ``speed`` rad/s, counter-clockwise."""

    kind: ClassVar[str] = "rotate"
    speed: float


Motion = Oscillate | Rotate


@dataclass(frozen=True)
class Collider:
    """A solid the fluid cannot enter: a segment, box, circle or polygon.

    Which shape fields are used depends on ``kind``: segment ``a``, ``b``, ``radius``; box
    ``center``, ``size``, ``angle``; circle ``center``, ``radius``; polygon ``points`` (world
    coordinates). ``body`` is ``static``, ``dynamic`` (needs ``density``, kg/m²) or ``kinematic``
    (moved by ``motion``).

    >>> Collider("segment", a=(0.0, 0.0), b=(1.0, 0.0)).radius
    0.0
    """

    kind: str
    body: str = "static"
    id: str | None = None
    friction: float = 0.5
    elasticity: float = 0.0
    density: float | None = None
    motion: Motion | None = None
    a: Vec2 | None = None
    b: Vec2 | None = None
    radius: float | None = None
    center: Vec2 | None = None
    size: Vec2 | None = None
    angle: float = 0.0
    points: tuple[Vec2, ...] | None = None

    def __post_init__(self) -> None:
        _freeze(self, "a", "b", "center", "size", "points")
        if self.kind == "segment" and self.radius is None:
            object.__setattr__(self, "radius", 0.0)


@dataclass(frozen=True)
class Zone:
    """A rectangle of the world: a ``goal`` (met when ``target`` of all emitted particles are in
    it) or a ``drain`` (removes the particles that enter it)."""

    kind: str
    min: Vec2
    max: Vec2
    id: str | None = None
    target: float | None = None

    def __post_init__(self) -> None:
        _freeze(self, "min", "max")


@dataclass(frozen=True)
class Level:
    """One level. ``path`` is the file it was loaded from and takes no part in ``==``.

    >>> level = parse_level({"format": FORMAT, "world": {"size": [2, 1]}, "colliders": [
    ...     {"kind": "circle", "center": [1, 0.5], "radius": 0.1, "body": "dynamic", "density": 500},
    ...     {"kind": "box", "center": [1, 0.2], "size": [0.2, 0.1], "body": "dynamic",
    ...      "density": 300, "id": "crate"}]})
    >>> level.body_ids()
    ['body0', 'crate']
    """

    world: World
    fluid: Fluid = field(default_factory=Fluid)
    name: str = ""
    description: str = ""
    duration: float | None = None
    emitters: tuple[Emitter, ...] = ()
    colliders: tuple[Collider, ...] = ()
    zones: tuple[Zone, ...] = ()
    path: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        _freeze(self, "emitters", "colliders", "zones")

    def body_ids(self) -> list[str]:
        """Ids of the non-static colliders in level order; ``body<k>`` where none is given, k
        counting the non-static colliders from 0."""
        bodies = [c for c in self.colliders if c.body != "static"]
        return [c.id if c.id is not None else f"body{k}" for k, c in enumerate(bodies)]

    def goal_ids(self) -> list[str]:
        """Ids of the goal zones in level order; ``goal<k>`` where none is given, k counting the
        goals from 0."""
        goals = [z for z in self.zones if z.kind == "goal"]
        return [z.id if z.id is not None else f"goal{k}" for k, z in enumerate(goals)]


# ---------------------------------------------------------------------------------------------
# Particle counts


def block_lattice(emitter: BlockEmitter, spacing: float) -> tuple[int, int, float, float]:
    """The lattice a block emitter fills: ``(nx, ny, x0, y0)``.

    Particles sit at ``(x0 + i*spacing, y0 + j*spacing)`` for ``i < nx``, ``j < ny``, the lattice
    centred in the rectangle:

    >>> block_lattice(BlockEmitter((0.0, 0.0), (1.0, 0.5)), 0.1)
    (10, 5, 0.05, 0.05)
    """
    (x_min, y_min), (x_max, y_max) = emitter.min, emitter.max
    width, height = x_max - x_min, y_max - y_min
    # The epsilon keeps a rectangle that is an exact multiple of the spacing from losing a row.
    nx = max(0, math.floor(width / spacing + 1e-9))
    ny = max(0, math.floor(height / spacing + 1e-9))
    x0 = x_min + (width - nx * spacing) / 2 + spacing / 2
    y0 = y_min + (height - ny * spacing) / 2 + spacing / 2
    return nx, ny, x0, y0


def stream_count(emitter: StreamEmitter, seconds: float) -> int:
    """How many particles a stream emits in a run of ``seconds``.

    >>> stream_count(StreamEmitter((0, 1), (1, 0), 2.0, 0.1, rate=400, stop=2.5), seconds=10.0)
    1000
    """
    end = seconds if emitter.stop is None else min(emitter.stop, seconds)
    count = emitter.rate * (end - emitter.start)
    if not count > 0:
        return 0
    if not math.isfinite(count):
        raise OverflowError("stream particle count is not finite")
    return math.ceil(count)


def emitter_count(emitter: Emitter, spacing: float, seconds: float) -> int:
    """How many particles ``emitter`` creates in a run of ``seconds`` at ``spacing``."""
    if isinstance(emitter, BlockEmitter):
        nx, ny, _, _ = block_lattice(emitter, spacing)
        return nx * ny
    return stream_count(emitter, seconds)


# ---------------------------------------------------------------------------------------------
# Validation

_TOP_KEYS = ("format", "name", "description", "duration", "world", "fluid", "emitters", "colliders", "zones")
_WORLD_KEYS = ("size", "gravity", "bounds")
_FLUID_KEYS = ("preset", "spacing", "solver", "params")
_EMITTER_KEYS = {
    "block": ("kind", "min", "max"),
    "stream": ("kind", "position", "direction", "speed", "width", "rate", "start", "stop"),
}
_MOTION_KEYS = {
    "oscillate": ("kind", "axis", "amplitude", "period", "phase"),
    "rotate": ("kind", "speed"),
}
_COLLIDER_COMMON = ("kind", "body", "id", "friction", "elasticity", "density", "motion")
_COLLIDER_KEYS = {
    "segment": _COLLIDER_COMMON + ("a", "b", "radius"),
    "box": _COLLIDER_COMMON + ("center", "size", "angle"),
    "circle": _COLLIDER_COMMON + ("center", "radius"),
    "polygon": _COLLIDER_COMMON + ("points",),
}
_ZONE_KEYS = {
    "goal": ("kind", "id", "min", "max", "target"),
    "drain": ("kind", "id", "min", "max"),
}
_BODIES = ("static", "dynamic", "kinematic")
_BOUNDS = ("closed", "open")


class _DecodedObject(dict):
    """A JSON object as decoded by load_level, remembering keys that appeared more than once."""

    duplicates: tuple[str, ...] = ()


def _decode_object(pairs: list[tuple[str, Any]]) -> _DecodedObject:
    obj = _DecodedObject()
    seen_twice = []
    for key, value in pairs:
        if key in obj and key not in seen_twice:
            seen_twice.append(key)
        obj[key] = value
    if seen_twice:
        obj.duplicates = tuple(seen_twice)
    return obj


def _key_path(path: str, key: str) -> str:
    """``path.key``, or ``path["odd key"]`` for a key that is not a plain name."""
    if key.isidentifier() and key.isascii():
        return f"{path}.{key}" if path else key
    return f"{path}[{json.dumps(key)}]"


def _show(value: Any) -> str:
    """A JSON value as a short single-line text for an error message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        if abs(value) < 10**30:
            return str(value)
        return f"{value:.3e}" if abs(value) < 10**300 else "a huge integer"
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "Infinity" if value > 0 else "-Infinity"
        return repr(value)
    if isinstance(value, str):
        return _printable(json.dumps(value[:60] + ("..." if len(value) > 60 else ""), ensure_ascii=False))
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, list | tuple):
        if len(value) <= 4 and all(_is_number(v) for v in value):
            return "[" + ", ".join(_show(v) for v in value) + "]"
        return f"an array of {len(value)}"
    return type(value).__name__


def _printable(text: str) -> str:
    r"""``text`` with each character that is not printable (line and paragraph separators, C1
    controls, lone surrogates) written as its JSON escape, so that a message stays one line.

    >>> print(_printable('"a\u2028b"'))
    "a\u2028b"
    """
    return "".join(c if c.isprintable() else json.dumps(c)[1:-1] for c in text)


def _type_name(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return f"the number {_show(value)}"
    if isinstance(value, str):
        return f"the string {_show(value)}"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, list | tuple):
        return "an array"
    return f"a {type(value).__name__}"


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _choices(options: Iterable[str]) -> str:
    return ", ".join(json.dumps(o) for o in options)


class _Checker:
    """Walks a decoded level, converting it to the model; the first problem raises LevelError."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.polygon_points = 0  # points of the polygons checked so far

    def fail(self, path: str, message: str) -> LevelError:
        return LevelError(self.source, path, message)

    # -- JSON shapes --------------------------------------------------------------------------

    def object(self, value: Any, path: str, allowed: Sequence[str], what: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(path, f"must be an object, got {_type_name(value)}")
        for key in getattr(value, "duplicates", ()):
            raise self.fail(_key_path(path, key), "appears twice in the same object")
        for key in value:
            if key not in allowed:
                raise self.fail(_key_path(path, str(key)), self.unknown_key(str(key), allowed, what))
        return value

    @staticmethod
    def unknown_key(key: str, allowed: Sequence[str], what: str) -> str:
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.7)
        if close:
            return f"unknown key (did you mean {json.dumps(close[0])}?)"
        if what:
            return f"unknown key for {what} (it takes {', '.join(allowed)})"
        return "unknown key"

    def require(self, obj: Mapping[str, Any], key: str, path: str, why: str = "") -> Any:
        if key not in obj:
            raise self.fail(_key_path(path, key), f"required{why}")
        return obj[key]

    def array(self, value: Any, path: str) -> list[Any]:
        if not isinstance(value, list | tuple):
            raise self.fail(path, f"must be an array, got {_type_name(value)}")
        return list(value)

    def string(self, value: Any, path: str, *, non_empty: bool = False) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"must be a string, got {_type_name(value)}")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError as exc:
            escape = json.dumps(value[exc.start])[1:-1]
            raise self.fail(path, f"must be Unicode text, it holds a lone surrogate {escape}") from None
        if non_empty and not value.strip():
            raise self.fail(path, "must not be empty")
        return value

    def choice(self, value: Any, path: str, options: Sequence[str], what: str) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"must be one of {_choices(options)}, got {_type_name(value)}")
        if value not in options:
            close = difflib.get_close_matches(value, options, n=1, cutoff=0.6)
            hint = f" (did you mean {json.dumps(close[0])}?)" if close else ""
            raise self.fail(path, f"unknown {what} {_show(value)}{hint}; one of {_choices(options)}")
        return value

    def number(self, value: Any, path: str) -> float:
        if not _is_number(value):
            raise self.fail(path, f"must be a number, got {_type_name(value)}")
        try:
            number = float(value)
        except OverflowError:
            raise self.fail(path, "must be a finite number, got a number too large") from None
        if not math.isfinite(number):
            raise self.fail(path, f"must be a finite number, got {_show(value)}")
        return number

    def vec2(self, value: Any, path: str) -> Vec2:
        if not isinstance(value, list | tuple):
            raise self.fail(path, f"must be an array of two numbers [x, y], got {_type_name(value)}")
        if len(value) != 2:
            raise self.fail(path, f"must be an array of two numbers [x, y], got {len(value)} items")
        return (self.number(value[0], f"{path}[0]"), self.number(value[1], f"{path}[1]"))

    def point(self, value: Any, path: str) -> Vec2:
        """A position (m): a vector within MAX_COORDINATE of the origin."""
        point = self.vec2(value, path)
        for axis in (0, 1):
            self.length(point[axis], f"{path}[{axis}]", value[axis], signed=True)
        return point

    def length(self, number: float, path: str, raw: Any, *, signed: bool = False) -> float:
        """``number`` (already checked) if within MAX_COORDINATE m."""
        if abs(number) > MAX_COORDINATE:
            bound = f"{MAX_COORDINATE:.0f}"
            rule = f"must be between -{bound} and {bound} m" if signed else f"must be <= {bound} m"
            raise self.fail(path, f"{rule}, got {_show(raw)}")
        return number

    def bounded(self, number: float, path: str, raw: Any, highest: float, unit: str, *, signed: bool = False) -> float:
        """``number`` (already checked) if its size is at most ``highest`` (in ``unit``)."""
        if abs(number) > highest:
            rule = f"must be between -{highest:g} and {highest:g}" if signed else f"must be <= {highest:g}"
            raise self.fail(path, f"{rule} {unit}, got {_show(raw)}")
        return number

    def section(self, data: Mapping[str, Any], key: str, highest: int) -> list[Any]:
        """The array ``data[key]`` (empty when absent) of at most ``highest`` items."""
        items = self.array(data.get(key, []), key)
        if len(items) > highest:
            raise self.fail(key, f"a level may have at most {highest} {key}, got {len(items)}")
        return items

    # -- numbers with rules -------------------------------------------------------------------

    def positive(self, value: Any, path: str) -> float:
        number = self.number(value, path)
        if not number > 0:
            raise self.fail(path, f"must be > 0, got {_show(value)}")
        return number

    def at_least(self, value: Any, path: str, lowest: float) -> float:
        number = self.number(value, path)
        if number < lowest:
            raise self.fail(path, f"must be >= {_show(lowest)}, got {_show(value)}")
        return number

    def within(self, value: Any, path: str, lowest: float, highest: float) -> float:
        number = self.number(value, path)
        if not lowest <= number <= highest:
            raise self.fail(path, f"must be in [{_show(lowest)}, {_show(highest)}], got {_show(value)}")
        return number

    def rectangle(self, obj: Mapping[str, Any], path: str) -> tuple[Vec2, Vec2]:
        low = self.point(self.require(obj, "min", path), _key_path(path, "min"))
        high = self.point(self.require(obj, "max", path), _key_path(path, "max"))
        for axis, name in ((0, "x"), (1, "y")):
            if high[axis] < low[axis]:
                raise self.fail(
                    _key_path(path, "max"),
                    f"inverted rectangle: max.{name} {_show(high[axis])} is below min.{name} "
                    f"{_show(low[axis])}",
                )
            if high[axis] == low[axis]:
                raise self.fail(
                    _key_path(path, "max"),
                    f"empty rectangle: max.{name} equals min.{name} ({_show(low[axis])})",
                )
        return low, high

    # -- the sections -------------------------------------------------------------------------

    def level(self, data: Any, max_particles: int | None) -> Level:
        if not isinstance(data, Mapping):
            raise self.fail("", f"the top level must be a JSON object, got {_type_name(data)}")
        for key in getattr(data, "duplicates", ()):
            raise self.fail(_key_path("", key), "appears twice in the same object")
        self.format(data)
        for key in data:
            if key not in _TOP_KEYS:
                message = self.unknown_key(str(key), _TOP_KEYS, "")
                for section, keys in (("world", _WORLD_KEYS), ("fluid", _FLUID_KEYS)):
                    if key in keys and message == "unknown key":
                        message = f"unknown key at the top level (it belongs inside {json.dumps(section)})"
                raise self.fail(_key_path("", str(key)), message)

        name = self.string(data.get("name", ""), "name")
        description = self.string(data.get("description", ""), "description")
        duration = data.get("duration")
        if duration is not None:
            duration = self.positive(duration, "duration")
        world = self.world(self.require(data, "world", ""))
        fluid = self.fluid(data.get("fluid", {}), world)
        emitters = tuple(
            self.emitter(item, f"emitters[{i}]", world, fluid.spacing)
            for i, item in enumerate(self.section(data, "emitters", MAX_EMITTERS))
        )
        colliders = tuple(
            self.collider(item, f"colliders[{i}]")
            for i, item in enumerate(self.section(data, "colliders", MAX_COLLIDERS))
        )
        zones = tuple(
            self.zone(item, f"zones[{i}]")
            for i, item in enumerate(self.section(data, "zones", MAX_ZONES))
        )
        level = Level(
            world=world,
            fluid=fluid,
            name=name,
            description=description,
            duration=duration,
            emitters=emitters,
            colliders=colliders,
            zones=zones,
        )
        self.unique_ids(colliders, "colliders", [c.body != "static" for c in colliders], "body")
        self.unique_ids(zones, "zones", [z.kind == "goal" for z in zones], "goal")
        self.particle_limit(level, max_particles)
        # Checked after the particle limit: a stream that a long duration overfills is named first.
        if duration is not None:
            self.bounded(duration, "duration", data["duration"], MAX_DURATION, "s (one day)")
        return level

    def format(self, data: Mapping[str, Any]) -> None:
        value = self.require(data, "format", "", f' (a level starts with "format": "{FORMAT}")')
        if value == FORMAT:
            return
        if (
            isinstance(value, str)
            and value.startswith("splashbox.")
            and not value.startswith("splashbox.level/")
        ):
            raise self.fail("format", f"this is a {_show(value)} file, not a level ({json.dumps(FORMAT)})")
        raise self.fail("format", f"must be {json.dumps(FORMAT)}, got {_show(value)}")

    def world(self, value: Any) -> World:
        obj = self.object(value, "world", _WORLD_KEYS, "world")
        size = self.vec2(
            self.require(obj, "size", "world", " (the world's [width, height] in m)"), "world.size"
        )
        for axis in (0, 1):
            if not 0 < size[axis] <= MAX_WORLD_SIDE:
                raise self.fail(
                    f"world.size[{axis}]",
                    f"must be > 0 and <= {MAX_WORLD_SIDE:g} m, got {_show(obj['size'][axis])}",
                )
        raw_gravity = obj.get("gravity", [0.0, -9.81])
        gravity = self.vec2(raw_gravity, "world.gravity")
        for axis in (0, 1):
            self.bounded(gravity[axis], f"world.gravity[{axis}]", raw_gravity[axis], MAX_GRAVITY, "m/s²", signed=True)
        bounds = self.choice(obj.get("bounds", "closed"), "world.bounds", _BOUNDS, "bounds")
        return World(size=size, gravity=gravity, bounds=bounds)

    def fluid(self, value: Any, world: World) -> Fluid:
        obj = self.object(value, "fluid", _FLUID_KEYS, "fluid")
        preset = self.choice(obj.get("preset", "water"), "fluid.preset", tuple(PRESETS), "preset")
        spacing = self.within(obj.get("spacing", 0.02), "fluid.spacing", MIN_SPACING, MAX_SPACING)
        solver = self.choice(obj.get("solver", "clavet"), "fluid.solver", SOLVERS, "solver")
        if solver not in PRESETS[preset]:
            raise self.fail("fluid.solver", f"the {preset} preset has no values for the {solver} solver")
        cells = world.size[0] * world.size[1] / (spacing * spacing)
        if cells > MAX_WORLD_CELLS:
            raise self.fail(
                "fluid.spacing",
                f"a {world.size[0]:g} x {world.size[1]:g} m world at spacing {spacing:g} m needs "
                f"{cells:.3g} grid cells, more than {MAX_WORLD_CELLS}; "
                "use a larger spacing or a smaller world",
            )
        table = parameter_table(solver)
        params_value = obj.get("params", {})
        if not isinstance(params_value, Mapping):
            raise self.fail("fluid.params", f"must be an object, got {_type_name(params_value)}")
        for key in getattr(params_value, "duplicates", ()):
            raise self.fail(_key_path("fluid.params", key), "appears twice in the same object")
        params: list[tuple[str, float]] = []
        for name, raw in params_value.items():
            path = _key_path("fluid.params", str(name))
            if name not in table:
                close = difflib.get_close_matches(str(name), list(table), n=1, cutoff=0.7)
                hint = f" (did you mean {json.dumps(close[0])}?)" if close else ""
                raise self.fail(path, f"unknown parameter of the {solver} solver{hint}")
            parameter = table[name]
            number = self.within(raw, path, parameter.minimum, parameter.maximum)
            if parameter.integer:
                if number != int(number):
                    raise self.fail(path, f"must be a whole number, got {_show(raw)}")
                params.append((name, int(number)))
            else:
                params.append((name, number))
        return Fluid(preset=preset, spacing=spacing, solver=solver, params=tuple(params))

    def emitter(self, value: Any, path: str, world: World, spacing: float) -> Emitter:
        every_key = tuple(dict.fromkeys(k for keys in _EMITTER_KEYS.values() for k in keys))
        obj = self.object(value, path, every_key, "an emitter")
        kind = self.choice(
            self.require(obj, "kind", path), f"{path}.kind", tuple(_EMITTER_KEYS), "emitter kind"
        )
        obj = self.object(obj, path, _EMITTER_KEYS[kind], f"a {kind} emitter")
        if kind == "block":
            low, high = self.rectangle(obj, path)
            if low[0] < 0 or low[1] < 0:
                raise self.fail(f"{path}.min", f"must lie inside the world, got {_show(list(low))}")
            if high[0] > world.size[0] or high[1] > world.size[1]:
                raise self.fail(
                    f"{path}.max",
                    f"must lie inside the world (size {_show(list(world.size))}), got {_show(list(high))}",
                )
            block = BlockEmitter(min=low, max=high)
            nx, ny, _, _ = block_lattice(block, spacing)
            if nx == 0 or ny == 0:
                raise self.fail(
                    path,
                    f"the block is too small for one particle at spacing {spacing:g} m "
                    f"(it needs at least {spacing:g} m on each side)",
                )
            return block
        position = self.vec2(self.require(obj, "position", path), f"{path}.position")
        if not (0 <= position[0] <= world.size[0] and 0 <= position[1] <= world.size[1]):
            raise self.fail(
                f"{path}.position",
                f"must lie inside the world (size {_show(list(world.size))}), got {_show(list(position))}",
            )
        direction = self.vec2(self.require(obj, "direction", path), f"{path}.direction")
        if direction == (0.0, 0.0):
            raise self.fail(f"{path}.direction", "must not be [0, 0]")
        speed = self.at_least(self.require(obj, "speed", path), f"{path}.speed", 0.0)
        self.bounded(speed, f"{path}.speed", obj["speed"], MAX_SPEED, "m/s")
        width = self.positive(self.require(obj, "width", path), f"{path}.width")
        self.length(width, f"{path}.width", obj["width"])
        rate = self.positive(self.require(obj, "rate", path), f"{path}.rate")
        start = self.at_least(obj.get("start", 0.0), f"{path}.start", 0.0)
        stop = obj.get("stop")
        if stop is not None:
            stop = self.number(stop, f"{path}.stop")
            if not stop > start:
                raise self.fail(
                    f"{path}.stop", f"must be after start ({_show(start)} s), got {_show(obj['stop'])}"
                )
        return StreamEmitter(position, direction, speed, width, rate, start=start, stop=stop)

    def motion(self, value: Any, path: str) -> Motion:
        every_key = tuple(dict.fromkeys(k for keys in _MOTION_KEYS.values() for k in keys))
        obj = self.object(value, path, every_key, "a motion")
        kind = self.choice(
            self.require(obj, "kind", path), f"{path}.kind", tuple(_MOTION_KEYS), "motion kind"
        )
        obj = self.object(
            obj, path, _MOTION_KEYS[kind], f"an {kind} motion" if kind == "oscillate" else f"a {kind} motion"
        )
        if kind == "rotate":
            speed = self.number(self.require(obj, "speed", path, " (rad/s)"), f"{path}.speed")
            self.bounded(speed, f"{path}.speed", obj["speed"], MAX_ANGULAR_SPEED, "rad/s", signed=True)
            return Rotate(speed=speed)
        axis = self.vec2(self.require(obj, "axis", path), f"{path}.axis")
        if axis == (0.0, 0.0):
            raise self.fail(f"{path}.axis", "must not be [0, 0]")
        amplitude = self.at_least(self.require(obj, "amplitude", path, " (m)"), f"{path}.amplitude", 0.0)
        self.length(amplitude, f"{path}.amplitude", obj["amplitude"])
        period = self.positive(self.require(obj, "period", path, " (s)"), f"{path}.period")
        if period < MIN_PERIOD:
            raise self.fail(f"{path}.period", f"must be >= {MIN_PERIOD:g} s, got {_show(obj['period'])}")
        peak = 2 * math.pi * amplitude / period
        if peak > MAX_SPEED:
            raise self.fail(
                f"{path}.period",
                f"moves the body at up to {peak:.3g} m/s (2 pi amplitude / period), more than {MAX_SPEED:g} m/s",
            )
        phase = self.number(obj.get("phase", 0.0), f"{path}.phase")
        return Oscillate(axis=axis, amplitude=amplitude, period=period, phase=phase)

    def collider(self, value: Any, path: str) -> Collider:
        every_key = tuple(dict.fromkeys(k for keys in _COLLIDER_KEYS.values() for k in keys))
        obj = self.object(value, path, every_key, "a collider")
        kind = self.choice(
            self.require(obj, "kind", path), f"{path}.kind", tuple(_COLLIDER_KEYS), "collider kind"
        )
        obj = self.object(obj, path, _COLLIDER_KEYS[kind], f"a {kind} collider")

        body = self.choice(obj.get("body", "static"), f"{path}.body", _BODIES, "body")
        if kind == "segment" and body != "static":
            raise self.fail(f"{path}.body", f"a segment can only be static, got {_show(body)}")
        body_id = obj.get("id")
        if body_id is not None:
            body_id = self.string(body_id, f"{path}.id", non_empty=True)
        friction = self.within(obj.get("friction", 0.5), f"{path}.friction", 0.0, MAX_FRICTION)
        elasticity = self.within(obj.get("elasticity", 0.0), f"{path}.elasticity", 0.0, 1.0)

        density = obj.get("density")
        if body == "dynamic":
            if density is None:
                raise self.fail(f"{path}.density", "required for a dynamic collider (kg/m², > 0)")
            density = self.positive(density, f"{path}.density")
            self.bounded(density, f"{path}.density", obj["density"], MAX_DENSITY, "kg/m²")
        elif density is not None:
            raise self.fail(f"{path}.density", f"only a dynamic collider has a density (this one is {body})")

        motion = obj.get("motion")
        if body == "kinematic":
            if motion is None:
                raise self.fail(
                    f"{path}.motion", 'required for a kinematic collider ("oscillate" or "rotate")'
                )
            motion = self.motion(motion, f"{path}.motion")
        elif motion is not None:
            raise self.fail(f"{path}.motion", f"only a kinematic collider has a motion (this one is {body})")

        common = dict(
            kind=kind,
            body=body,
            id=body_id,
            friction=friction,
            elasticity=elasticity,
            density=density,
            motion=motion,
        )
        if kind == "segment":
            a = self.point(self.require(obj, "a", path), f"{path}.a")
            b = self.point(self.require(obj, "b", path), f"{path}.b")
            if a == b:
                raise self.fail(f"{path}.b", f"must differ from a, both are {_show(list(a))}")
            radius = self.at_least(obj.get("radius", 0.0), f"{path}.radius", 0.0)
            self.length(radius, f"{path}.radius", obj.get("radius"))
            return Collider(**common, a=a, b=b, radius=radius)
        if kind == "box":
            center = self.point(self.require(obj, "center", path), f"{path}.center")
            size = self.vec2(self.require(obj, "size", path, " ([width, height] in m)"), f"{path}.size")
            for axis in (0, 1):
                if not size[axis] > 0:
                    raise self.fail(f"{path}.size[{axis}]", f"must be > 0, got {_show(obj['size'][axis])}")
                self.length(size[axis], f"{path}.size[{axis}]", obj["size"][axis])
            angle = self.number(obj.get("angle", 0.0), f"{path}.angle")
            self.mass(density, size[0] * size[1], path)
            return Collider(**common, center=center, size=size, angle=angle)
        if kind == "circle":
            center = self.point(self.require(obj, "center", path), f"{path}.center")
            radius = self.positive(self.require(obj, "radius", path, " (m)"), f"{path}.radius")
            self.length(radius, f"{path}.radius", obj["radius"])
            self.mass(density, math.pi * radius * radius, path)
            return Collider(**common, center=center, radius=radius)
        points = self.polygon(self.require(obj, "points", path), f"{path}.points", body)
        self.mass(density, abs(_signed_area(points)), path)
        return Collider(**common, points=points)

    def mass(self, density: float | None, area: float, path: str) -> None:
        """A dynamic body (``density`` not None) must weigh at least MIN_BODY_MASS."""
        if density is None:
            return
        mass = density * area
        if not mass >= MIN_BODY_MASS:
            raise self.fail(
                f"{path}.density",
                f"gives the body a mass of {mass:.3g} kg ({area:.3g} m² at {density:g} kg/m²), "
                f"less than {MIN_BODY_MASS:g} kg",
            )

    def polygon(self, value: Any, path: str, body: str) -> tuple[Vec2, ...]:
        items = self.array(value, path)
        if len(items) < 3:
            raise self.fail(path, f"a polygon needs at least 3 points, got {len(items)}")
        if len(items) > MAX_POLYGON_POINTS:
            raise self.fail(path, f"a polygon may have at most {MAX_POLYGON_POINTS} points, got {len(items)}")
        self.polygon_points += len(items)
        if self.polygon_points > MAX_LEVEL_POLYGON_POINTS:
            raise self.fail(
                path, f"the polygons of a level may have at most {MAX_LEVEL_POLYGON_POINTS} points in all"
            )
        points = tuple(self.point(item, f"{path}[{i}]") for i, item in enumerate(items))
        n = len(points)
        for i in range(n):
            if points[i] == points[(i + 1) % n]:
                raise self.fail(
                    f"{path}[{(i + 1) % n}]", f"repeats the point before it, {_show(list(points[i]))}"
                )
        xs = [p[0] for p in points]
        ys = [p[1] for p in points]
        extent = max(max(xs) - min(xs), max(ys) - min(ys))
        if _collinear(points, extent):
            raise self.fail(path, "the polygon has zero area (its points lie on one line)")
        crossing = _self_intersection(points)
        if crossing is not None:
            i, j = crossing
            raise self.fail(
                path,
                f"the polygon crosses itself: the edge from point {i} meets the edge from point {j}",
            )
        area = _signed_area(points)
        if abs(area) <= 1e-9 * extent * extent:
            raise self.fail(path, f"the polygon has (nearly) zero area, {area:.3g} m²")
        if body != "static":
            reflex = _reflex_vertex(points, area)
            if reflex is not None:
                raise self.fail(
                    path,
                    f"a {body} polygon must be convex, it turns the other way at point {reflex} "
                    "(only a static polygon may be concave)",
                )
        return points

    def zone(self, value: Any, path: str) -> Zone:
        every_key = tuple(dict.fromkeys(k for keys in _ZONE_KEYS.values() for k in keys))
        obj = self.object(value, path, every_key, "a zone")
        kind = self.choice(self.require(obj, "kind", path), f"{path}.kind", tuple(_ZONE_KEYS), "zone kind")
        if kind == "drain" and "target" in obj:
            raise self.fail(f"{path}.target", "only a goal has a target")
        obj = self.object(obj, path, _ZONE_KEYS[kind], f"a {kind} zone")
        zone_id = obj.get("id")
        if zone_id is not None:
            zone_id = self.string(zone_id, f"{path}.id", non_empty=True)
        low, high = self.rectangle(obj, path)
        target = None
        if kind == "goal":
            raw = self.require(obj, "target", path, " (the fraction of all emitted particles, in (0, 1])")
            target = self.number(raw, f"{path}.target")
            if not 0 < target <= 1:
                raise self.fail(f"{path}.target", f"must be > 0 and <= 1, got {_show(raw)}")
        return Zone(kind=kind, min=low, max=high, id=zone_id, target=target)

    # -- whole-level rules --------------------------------------------------------------------

    def unique_ids(
        self, items: Sequence[Collider | Zone], section: str, named: list[bool], prefix: str
    ) -> None:
        """Ids must be unique, counting the default ``<prefix><k>`` ids of the ``named`` items."""
        owner: dict[str, int] = {}
        k = 0
        for i, item in enumerate(items):
            given = item.id
            effective = given
            if named[i]:
                if given is None:
                    effective = f"{prefix}{k}"
                k += 1
            if effective is None:
                continue
            if effective in owner:
                other = f"{section}[{owner[effective]}]"
                if given is not None:
                    raise self.fail(
                        f"{section}[{i}].id", f"duplicate id {_show(given)}, already used by {other}"
                    )
                raise self.fail(
                    f"{section}[{i}]",
                    f"its default id {_show(effective)} is already used by {other}; "
                    "give one of them another id",
                )
            owner[effective] = i

    def particle_limit(self, level: Level, max_particles: int | None) -> None:
        if max_particles is None:
            return
        seconds = level.duration if level.duration is not None else DEFAULT_SECONDS
        counts: list[float] = []
        for emitter in level.emitters:
            try:
                counts.append(emitter_count(emitter, level.fluid.spacing, seconds))
            except OverflowError:
                counts.append(math.inf)
        total: float = 0
        grand_total = sum(counts)
        for i, count in enumerate(counts):
            total += count
            if total > max_particles:
                if not math.isfinite(grand_total):
                    shown = "an unbounded number of"
                elif grand_total > 1e15:
                    shown = f"{grand_total:.3g}"
                else:
                    shown = str(int(grand_total))
                raise self.fail(
                    f"emitters[{i}]",
                    f"would create {shown} particles in all, more than the limit of {max_particles}",
                )


def _signed_area(points: Sequence[Vec2]) -> float:
    """Shoelace formula: positive for counter-clockwise points."""
    n = len(points)
    twice = 0.0
    for i in range(n):
        (x1, y1), (x2, y2) = points[i], points[(i + 1) % n]
        twice += x1 * y2 - x2 * y1
    return twice / 2


def _collinear(points: Sequence[Vec2], extent: float) -> bool:
    """Whether all points lie (within rounding) on the line through the first and the point
    farthest from it."""
    first = points[0]
    # Products, not ** 2: a product overflows to inf where a power raises OverflowError.
    far = max(
        points, key=lambda p: (p[0] - first[0]) * (p[0] - first[0]) + (p[1] - first[1]) * (p[1] - first[1])
    )
    tolerance = 1e-9 * extent * extent
    return all(abs(_orientation(first, far, p)) <= tolerance for p in points)


def _orientation(p: Vec2, q: Vec2, r: Vec2) -> float:
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def _on_segment(p: Vec2, q: Vec2, r: Vec2) -> bool:
    """Whether r, known to be collinear with p-q, lies within the segment's bounding box."""
    return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])


def _segments_touch(p1: Vec2, p2: Vec2, q1: Vec2, q2: Vec2) -> bool:
    d1 = _orientation(q1, q2, p1)
    d2 = _orientation(q1, q2, p2)
    d3 = _orientation(p1, p2, q1)
    d4 = _orientation(p1, p2, q2)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    return (
        (d1 == 0 and _on_segment(q1, q2, p1))
        or (d2 == 0 and _on_segment(q1, q2, p2))
        or (d3 == 0 and _on_segment(p1, p2, q1))
        or (d4 == 0 and _on_segment(p1, p2, q2))
    )


def _self_intersection(points: Sequence[Vec2]) -> tuple[int, int] | None:
    """A pair (i, j), i < j, of edges (edge i runs from point i to i+1) that meet other than
    neighbours at their shared point; None for a simple polygon."""
    n = len(points)
    edges = [(points[i], points[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        # Neighbouring edges share a point; they only overlap if one folds back along the other.
        a, b = edges[i]
        c = edges[(i + 1) % n][1]
        if _orientation(a, b, c) == 0 and (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1]) < 0:
            return min(i, (i + 1) % n), max(i, (i + 1) % n)
    # Sweep the edges in order of their left end: an edge need only be tested against the edges
    # that start before its right end, which keeps ordinary outlines far from n^2 tests.
    boxes = [(min(a[0], b[0]), max(a[0], b[0]), min(a[1], b[1]), max(a[1], b[1])) for a, b in edges]
    order = sorted(range(n), key=lambda k: boxes[k][0])
    for position, i in enumerate(order):
        _, x_hi, y_lo, y_hi = boxes[i]
        for j in order[position + 1 :]:
            bx_lo, _, by_lo, by_hi = boxes[j]
            if bx_lo > x_hi:
                break
            if by_lo > y_hi or by_hi < y_lo:
                continue
            gap = abs(i - j)
            if gap == 1 or gap == n - 1:
                continue
            if _segments_touch(edges[i][0], edges[i][1], edges[j][0], edges[j][1]):
                return min(i, j), max(i, j)
    return None


def _reflex_vertex(points: Sequence[Vec2], area: float) -> int | None:
    """The first point where a simple polygon turns against its winding, or None if convex."""
    n = len(points)
    winding = 1.0 if area > 0 else -1.0
    for i in range(n):
        turn = _orientation(points[i - 1], points[i], points[(i + 1) % n])
        if turn * winding < 0:
            return i
    return None


def parse_level(
    data: Any, source: str = "<level>", *, max_particles: int | None = DEFAULT_MAX_PARTICLES
) -> Level:
    """Validate a decoded JSON object and build its :class:`Level`.

    ``source`` names the file in errors. ``max_particles`` bounds the particles all emitters
    create together (``None``: no bound).

    >>> parse_level({"format": FORMAT, "world": {"size": [1, 1]},
    ...              "colliders": [{"kind": "circle", "center": [0.5, 0.5], "radius": -0.1}]}, "07.json")
    Traceback (most recent call last):
        ...
    game.level.LevelError: 07.json: colliders[0].radius: must be > 0, got -0.1
    """
    return _Checker(source).level(data, max_particles)


# ---------------------------------------------------------------------------------------------
# Files


def _read_limited(path: str | os.PathLike[str], source: str) -> bytes:
    try:
        with open(path, "rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raise LevelError(source, "", f"file too large ({size} bytes, the limit is {MAX_FILE_BYTES})")
            # st_size is 0 for pipes and some special files: bound the read itself as well.
            data = handle.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise LevelError(source, "", "no such file") from None
    except IsADirectoryError:
        raise LevelError(source, "", "is a directory, not a level file") from None
    except PermissionError:
        raise LevelError(source, "", "permission denied") from None
    except OSError as exc:
        raise LevelError(source, "", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise LevelError(source, "", f"file too large (more than {MAX_FILE_BYTES} bytes)")
    return data


def _decode(data: bytes, source: str) -> Any:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise LevelError(
            source, "", f"not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column {column}"
        ) from None
    try:
        return json.loads(text, object_pairs_hook=_decode_object)
    except json.JSONDecodeError as exc:
        raise LevelError(
            source, "", f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise LevelError(source, "", "invalid JSON: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer literal with thousands of digits
        message = str(exc).splitlines()[0] if str(exc) else "unreadable value"
        raise LevelError(source, "", f"invalid JSON: {message}") from None


def load_level(path: str | os.PathLike[str], *, max_particles: int | None = DEFAULT_MAX_PARTICLES) -> Level:
    """Read, decode and validate the level file at ``path``; any problem raises LevelError.

    >>> load_level("levels/no-such-level.json")
    Traceback (most recent call last):
        ...
    game.level.LevelError: levels/no-such-level.json: no such file
    """
    source = os.fspath(path)
    data = _decode(_read_limited(path, source), source)
    return replace(parse_level(data, source, max_particles=max_particles), path=source)


def _vec(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _motion_to_dict(motion: Any) -> Any:
    if isinstance(motion, Rotate):
        return {"kind": "rotate", "speed": motion.speed}
    if isinstance(motion, Oscillate):
        out: dict[str, Any] = {
            "kind": "oscillate",
            "axis": _vec(motion.axis),
            "amplitude": motion.amplitude,
            "period": motion.period,
        }
        if motion.phase != 0.0:
            out["phase"] = motion.phase
        return out
    return motion


def _emitter_to_dict(emitter: Any) -> Any:
    if isinstance(emitter, BlockEmitter):
        return {"kind": "block", "min": _vec(emitter.min), "max": _vec(emitter.max)}
    if isinstance(emitter, StreamEmitter):
        out: dict[str, Any] = {
            "kind": "stream",
            "position": _vec(emitter.position),
            "direction": _vec(emitter.direction),
            "speed": emitter.speed,
            "width": emitter.width,
            "rate": emitter.rate,
        }
        if emitter.start != 0.0:
            out["start"] = emitter.start
        if emitter.stop is not None:
            out["stop"] = emitter.stop
        return out
    return emitter


def _collider_to_dict(collider: Collider) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": collider.kind}
    if collider.id is not None:
        out["id"] = collider.id
    for name in ("a", "b", "center", "size"):
        value = getattr(collider, name)
        if value is not None:
            out[name] = _vec(value)
    if collider.radius is not None and not (collider.kind == "segment" and collider.radius == 0.0):
        out["radius"] = collider.radius
    if collider.angle != 0.0:
        out["angle"] = collider.angle
    if collider.points is not None:
        points = collider.points
        out["points"] = [_vec(p) for p in points] if isinstance(points, tuple) else points
    if collider.body != "static":
        out["body"] = collider.body
    if collider.density is not None:
        out["density"] = collider.density
    if collider.motion is not None:
        out["motion"] = _motion_to_dict(collider.motion)
    if collider.friction != 0.5:
        out["friction"] = collider.friction
    if collider.elasticity != 0.0:
        out["elasticity"] = collider.elasticity
    return out


def _zone_to_dict(zone: Zone) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": zone.kind}
    if zone.id is not None:
        out["id"] = zone.id
    out["min"] = _vec(zone.min)
    out["max"] = _vec(zone.max)
    if zone.target is not None:
        out["target"] = zone.target
    return out


def level_to_dict(level: Level) -> dict[str, Any]:
    """The JSON form of ``level``; :func:`parse_level` turns it back into an equal Level.

    Per-object defaults (static body, friction 0.5, ...) are left out; the world, the fluid and
    the three lists are always written.

    >>> level_to_dict(Level(World((2.0, 1.0))))["world"]
    {'size': [2.0, 1.0], 'gravity': [0.0, -9.81], 'bounds': 'closed'}
    """
    out: dict[str, Any] = {"format": FORMAT, "name": level.name}
    if level.description:
        out["description"] = level.description
    if level.duration is not None:
        out["duration"] = level.duration
    world = level.world
    out["world"] = {"size": _vec(world.size), "gravity": _vec(world.gravity), "bounds": world.bounds}
    fluid = level.fluid
    out["fluid"] = {"preset": fluid.preset, "spacing": fluid.spacing, "solver": fluid.solver}
    if fluid.params:
        out["fluid"]["params"] = dict(fluid.params)
    out["emitters"] = [_emitter_to_dict(e) for e in level.emitters]
    out["colliders"] = [_collider_to_dict(c) for c in level.colliders]
    out["zones"] = [_zone_to_dict(z) for z in level.zones]
    return out


def _first_difference(a: Any, b: Any, path: str) -> str | None:
    """The path of the first field where two model objects differ (None when equal)."""
    if is_dataclass(a) and type(a) is type(b):
        for f in fields(a):
            if f.compare:
                found = _first_difference(getattr(a, f.name), getattr(b, f.name), _key_path(path, f.name))
                if found is not None:
                    return found
        return None
    if isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = _first_difference(x, y, f"{path}[{i}]")
            if found is not None:
                return found
        return None
    return None if a == b else path


def _json_text(value: Any, depth: int = 0) -> str:
    """JSON indented by 2, with arrays of plain values (vectors) kept on one line.

    >>> print(_json_text({"size": [4.0, 3.0], "params": {}}))
    {
      "size": [4.0, 3.0],
      "params": {}
    }
    """
    inner = "  " * (depth + 1)
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        items = [
            f"{inner}{json.dumps(str(k), ensure_ascii=False)}: {_json_text(v, depth + 1)}"
            for k, v in value.items()
        ]
        return "{\n" + ",\n".join(items) + "\n" + "  " * depth + "}"
    if isinstance(value, list | tuple):
        if not value:
            return "[]"
        if not any(isinstance(v, Mapping | list | tuple) for v in value):
            return "[" + ", ".join(_json_text(v, depth + 1) for v in value) + "]"
        items = [inner + _json_text(v, depth + 1) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + "  " * depth + "]"
    return json.dumps(value, ensure_ascii=False, allow_nan=False)


def _level_text(level: Level, source: str, max_particles: int | None) -> str:
    """The file text of ``level``, checked to load back equal; LevelError when it would not."""
    if not isinstance(level, Level):
        raise LevelError(source, "", f"not a Level: {type(level).__name__}")
    try:
        text = _json_text(level_to_dict(level)) + "\n"
    except (TypeError, ValueError, AttributeError) as exc:
        raise LevelError(source, "", f"cannot be written as JSON: {exc}") from None
    reloaded = parse_level(_decode(text.encode("utf-8"), source), source, max_particles=max_particles)
    if reloaded != level:
        where = _first_difference(level, reloaded, "") or ""
        raise LevelError(source, where, "would not load back the same (a value of the wrong type?)")
    return text


def save_level(
    level: Level, path: str | os.PathLike[str], *, max_particles: int | None = DEFAULT_MAX_PARTICLES
) -> None:
    """Write ``level`` to ``path`` atomically (JSON, indent 2, trailing newline).

    A level that would not load back equal is refused and nothing is written; see
    :func:`write_atomic` for how the old file survives a failed write.
    """
    source = os.fspath(path)
    write_atomic(source, _level_text(level, source, max_particles).encode("utf-8"))


def write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace ``path`` with ``data`` so that a reader sees the old file or the new one, never a part.

    The bytes go to a temporary file in the same directory that is synced and then renamed over
    ``path``; on failure the old file is untouched and a LevelError names the file.
    """
    source = os.fspath(path)
    target = os.path.realpath(source)  # write through a symlink rather than replacing it
    directory, name = os.path.split(target)
    temporary = os.path.join(directory, f".{name}.{secrets.token_hex(6)}.tmp")
    created = False
    try:
        try:
            mode: int | None = stat.S_IMODE(os.stat(target).st_mode)
        except FileNotFoundError:
            mode = None
        # 0o666 lets the umask decide a new file's permissions, as for any file the user saves.
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        created = True
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        if mode is not None:
            os.chmod(temporary, mode)
        os.replace(temporary, target)
        created = False
    except OSError as exc:
        if created:
            try:
                os.remove(temporary)
            except OSError:
                pass
        raise LevelError(source, "", f"cannot write: {exc.strerror or exc}") from None
    _sync_directory(directory)


def _sync_directory(directory: str) -> None:
    """Make the rename itself durable where the platform allows it (best effort)."""
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def level_sha256(path: str | os.PathLike[str]) -> str:
    """The hex SHA-256 of the file's bytes (what a replay records to pin its level)."""
    source = os.fspath(path)
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            for chunk in iter(lambda: handle.read(1 << 20), b""):
                digest.update(chunk)
    except FileNotFoundError:
        raise LevelError(source, "", "no such file") from None
    except OSError as exc:
        raise LevelError(source, "", f"cannot read: {exc.strerror or exc}") from None
    return digest.hexdigest()
