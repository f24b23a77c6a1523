"""Bad input, tried systematically: mangled level and replay files either load or are refused
with one line naming the file and the field; never a traceback, a hang or an unbounded
allocation (CONTRACT.md sections 1, 2 and 4).

Two layers:

- in-process, many examples: ``parse_level`` / ``load_level`` return a Level or raise LevelError,
  ``parse_replay`` / ``load_replay`` return a Replay or raise ReplayError; any other exception, or
  a call that outlives ``CALL_SECONDS``, fails the test. The inputs are the valid levels of
  ``levels/``, ``tests/levels/`` and ``tests/fuzz/`` and a valid replay, mangled: keys dropped and
  added, values of the wrong type, extreme numbers, NaN and infinities (as values and as JSON
  literals such as ``NaN`` and ``1e999``), degenerate polygons, deep nesting, invalid UTF-8,
  truncation, corrupt bytes, oversized files;
- the real command line, a few examples: ``splashbox run`` and ``splashbox replay`` exit 0, or
  exit 2 with one stderr line ``error: <file>: ...``.

Every hypothesis test is derandomized, has a fixed example budget and writes no example database.
``SPLASHBOX_FUZZ_SCALE=20`` multiplies the budgets for a longer search (still deterministic).
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import re
import signal
import sys
import threading
import time
import tracemalloc
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the package is used from the source tree, not installed
    sys.path.insert(0, str(ROOT))

from conftest import run_cli  # noqa: E402

import game.level as level_module  # noqa: E402
from game.level import (  # noqa: E402
    DEFAULT_MAX_PARTICLES,
    DEFAULT_SECONDS,
    FORMAT,
    MAX_COLLIDERS,
    MAX_EMITTERS,
    MAX_FILE_BYTES,
    MAX_LEVEL_POLYGON_POINTS,
    MAX_POLYGON_POINTS,
    MAX_WORLD_CELLS,
    MAX_ZONES,
    Level,
    LevelError,
    emitter_count,
    level_to_dict,
    load_level,
    parse_level,
)
from game.replay import MAX_FILE_BYTES as MAX_REPLAY_BYTES  # noqa: E402
from game.replay import Replay, ReplayError, compare, load_replay, parse_replay  # noqa: E402

FUZZ_DIR = Path(__file__).resolve().parent / "fuzz"
SEED_FILES = sorted(
    [*(ROOT / "levels").glob("*.json"), *(ROOT / "tests" / "levels").glob("*.json"), *FUZZ_DIR.glob("*.json")]
)
SEED_BYTES: dict[str, bytes] = {path.name: path.read_bytes() for path in SEED_FILES}
SEEDS: dict[str, Any] = {name: json.loads(data) for name, data in SEED_BYTES.items()}
SEED_NAMES = sorted(SEEDS)

REPLAY_SEED: dict[str, Any] = {
    "format": "splashbox.replay/1",
    "level": "level.json",
    "level_sha256": "0123456789abcdef" * 4,
    "dt": 1 / 120,
    "steps": 120,
    "events": [
        {"step": 10, "type": "grab", "point": [0.5, 0.45]},
        {"step": 11, "type": "move", "point": [0.55, 0.45]},
        {"step": 30, "type": "release"},
    ],
    "expect": {"state_hash": "ab" * 32, "won": False, "goals": {"spill": 0.25}, "platform": "Linux-x86_64"},
}

# the replay above and those recorded for the levels
REPLAY_SEEDS: dict[str, Any] = {"constructed": REPLAY_SEED} | {
    path.name: json.loads(path.read_bytes()) for path in sorted((ROOT / "levels" / "replays").glob("*.json"))
}

FUZZ_SCALE = float(os.environ.get("SPLASHBOX_FUZZ_SCALE", "1"))
CALL_SECONDS = 10.0  # one load: generous on a busy machine, far below a hang


def budget(examples: int) -> int:
    return max(1, round(examples * FUZZ_SCALE))


FUZZ = settings(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)

# ---------------------------------------------------------------------------------------------
# What loading must do


class Hang(BaseException):
    """Raised into a load that runs too long; not an Exception, so no ``except OSError`` (the
    loaders' file handling, which would catch a TimeoutError) or ``except Exception`` hides it."""


@contextlib.contextmanager
def time_limit(seconds: float = CALL_SECONDS) -> Iterator[None]:
    """Fail with Hang when the block runs longer than ``seconds``."""

    def expire(signum: int, frame: object) -> None:
        raise Hang(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


_PATH_STEP = re.compile(r'\.?([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]|\[("(?:[^"\\]|\\.)*")\]')


def path_steps(field: str) -> list[str | int]:
    """The keys and indices of a JSON path such as ``colliders[3].radius`` or ``world["a b"]``."""
    steps: list[str | int] = []
    position = 0
    while position < len(field):
        match = _PATH_STEP.match(field, position)
        assert match and (position > 0 or not field.startswith(".")), f"malformed JSON path {field!r}"
        name, index, quoted = match.groups()
        steps.append(name if name is not None else int(index) if index is not None else json.loads(quoted))
        position = match.end()
    return steps


def assert_names_a_field(field: str, data: Any, top_keys: tuple[str, ...]) -> None:
    """``field`` is a JSON path into ``data``: it starts at a key of the file or of the format, and
    at most its last two steps are missing from ``data`` (a required key, or a defaulted object)."""
    steps = path_steps(field)
    assert steps, "an error inside the document must name a field"
    assert steps[0] in top_keys or (isinstance(data, Mapping) and steps[0] in data), field
    node: Any = data
    found = 0
    for step in steps:
        if isinstance(step, str) and isinstance(node, Mapping) and step in node:
            node = node[step]
        elif isinstance(step, int) and isinstance(node, list) and step < len(node):
            node = node[step]
        else:
            break
        found += 1
    assert len(steps) - found <= 2, f"{field} is not a path into the file"


def assert_one_line(err: LevelError, source: str) -> None:
    """The error is ``<file>: <field>: <message>`` (or ``<file>: <message>``) on one line."""
    text = str(err)
    assert text.splitlines() == [text], f"more than one line: {text!r}"
    assert err.file == source and err.message, repr(text)
    assert text == (f"{source}: {err.field}: {err.message}" if err.field else f"{source}: {err.message}")


def floats_in(value: Any) -> Iterator[float]:
    if is_dataclass(value):
        for f in fields(value):
            yield from floats_in(getattr(value, f.name))
    elif isinstance(value, tuple | list):
        for item in value:
            yield from floats_in(item)
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield float(value)


def assert_usable(level: Level) -> None:
    """What an accepted level guarantees to the simulation: finite numbers, a bounded grid,
    particle count and polygon work, and a JSON form that loads back equal."""
    assert isinstance(level, Level)
    assert all(math.isfinite(x) for x in floats_in(level))
    (width, height), spacing = level.world.size, level.fluid.spacing
    assert width * height / (spacing * spacing) <= MAX_WORLD_CELLS
    seconds = level.duration if level.duration is not None else DEFAULT_SECONDS
    assert sum(emitter_count(e, spacing, seconds) for e in level.emitters) <= DEFAULT_MAX_PARTICLES
    assert len(level.emitters) <= MAX_EMITTERS and len(level.colliders) <= MAX_COLLIDERS
    assert len(level.zones) <= MAX_ZONES
    points = [len(c.points) for c in level.colliders if c.points is not None]
    assert all(3 <= n <= MAX_POLYGON_POINTS for n in points) and sum(points) <= MAX_LEVEL_POLYGON_POINTS
    for collider in level.colliders:
        if collider.body == "dynamic":
            assert collider.density is not None and 0 < collider.density <= level_module.MAX_DENSITY
    text = json.dumps(level_to_dict(level), ensure_ascii=False, allow_nan=False)
    assert parse_level(json.loads(text.encode("utf-8")), "again.json") == level


def check_parse(data: Any, source: str = "fuzz.json") -> Level | LevelError:
    with time_limit():
        try:
            level = parse_level(data, source)
        except LevelError as err:
            assert_one_line(err, source)
            if isinstance(data, Mapping):
                assert_names_a_field(err.field, data, level_module._TOP_KEYS)
            return err
    assert_usable(level)
    return level


def decoded(data: bytes, encoding: str = "utf-8-sig") -> tuple[bool, Any]:
    """What the bytes are as JSON text, found independently of the loader: (ok, value). A level
    may start with a byte order mark, a replay may not."""
    try:
        return True, json.loads(data.decode(encoding))
    except (ValueError, RecursionError):
        return False, None


def check_load(path: Path, data: bytes) -> Level | LevelError:
    """``load_level`` on a file holding ``data``; a problem with the text is reported for the file
    as a whole, a problem with a decoded object names a field."""
    path.write_bytes(data)
    source = str(path)
    with time_limit():
        try:
            level = load_level(path)
        except LevelError as err:
            assert_one_line(err, source)
            ok, value = decoded(data)
            if not ok:
                assert err.field == "", str(err)
                assert err.message.startswith(("invalid JSON", "not UTF-8 text")), str(err)
            elif not isinstance(value, Mapping):
                assert err.field == "" and "top level must be a JSON object" in err.message, str(err)
            else:
                assert_names_a_field(err.field, value, level_module._TOP_KEYS)
            return err
    assert level.path == source
    assert_usable(level)
    return level


def check_parse_replay(data: Any, source: str = "fuzz-replay.json") -> Replay | ReplayError:
    with time_limit():
        try:
            replay = parse_replay(data, source)
        except ReplayError as err:
            assert_one_line(err, source)
            if isinstance(data, Mapping):
                assert_names_a_field(err.field, data, REPLAY_TOP_KEYS)
            return err
    assert isinstance(replay, Replay)
    assert 0 < replay.dt <= 0.1 and 0 <= replay.steps <= 10_000_000
    steps = [e.step for e in replay.events]
    assert steps == sorted(steps) and all(0 <= s < max(replay.steps, 1) for s in steps)
    for event in replay.events:
        assert event.type in ("grab", "move", "release")
        assert (event.point is None) == (event.type == "release")
        assert event.point is None or all(math.isfinite(x) for x in event.point)
    return replay


REPLAY_TOP_KEYS = ("format", "level", "level_sha256", "dt", "steps", "events", "expect")

# ---------------------------------------------------------------------------------------------
# Mangling JSON


EXTREME_NUMBERS: list[Any] = [
    0, -0.0, 1, -1, 0.5, -0.5, 2, 3, 1e-320, 5e-324, -5e-324, 1e-9, 1e-3, 0.999, 1.0000001, 50,
    1e3, 1e4, 1e4 + 1, 1e6, 1e6 + 1, 1e9, 1e12, 1e15, 1e300, -1e300, 1.7976931348623157e308,
    -1.7976931348623157e308, math.nan, math.inf, -math.inf, 2**31, 2**53 + 1, 2**63, -(2**63), 2**64,
    10**30, -(10**30),
]  # fmt: skip
HUGE_INTEGERS: list[int] = [10**400, -(10**400), 10**4000]  # beyond any float
KNOWN_KEYS = sorted(
    {
        *level_module._TOP_KEYS, *level_module._WORLD_KEYS, *level_module._FLUID_KEYS,
        *(k for keys in level_module._EMITTER_KEYS.values() for k in keys),
        *(k for keys in level_module._MOTION_KEYS.values() for k in keys),
        *(k for keys in level_module._COLLIDER_KEYS.values() for k in keys),
        *(k for keys in level_module._ZONE_KEYS.values() for k in keys),
        *REPLAY_TOP_KEYS, "type", "point", "state_hash", "won", "goals", "platform", "iterations", "sigma",
    }
)  # fmt: skip
WORDS = [
    "block", "stream", "segment", "box", "circle", "polygon", "goal", "drain", "oscillate", "rotate",
    "static", "dynamic", "kinematic", "closed", "open", "water", "honey", "clavet", "pbf", "grab",
    "move", "release", FORMAT, "splashbox.replay/1", "splashbox.level/2", "crate", "body0", "goal0",
]  # fmt: skip
ODD_STRINGS = [
    "", " ", "\t", "\n", "\r\n", "line\nbreak", "a\u2028b", "a\u2029b", "next\x85line", "\x00", "\x1b[2J",
    "\ud800", "\udfff", "caf\u00e9", "\U0001f30a", "\ufeff", '"', "\\", "x" * 10_000, "1e999", "NaN",
]  # fmt: skip


def json_numbers(*, huge_integers: bool = True) -> st.SearchStrategy[Any]:
    extremes = st.sampled_from(EXTREME_NUMBERS + (HUGE_INTEGERS if huge_integers else []))
    return extremes | st.floats() | st.integers(-(2**64), 2**64)


def json_keys(*, odd: bool = True) -> st.SearchStrategy[str]:
    """Object keys: the format's own, random text and (``odd``) empty, blank, line breaks, quotes."""
    keys = st.sampled_from(KNOWN_KEYS) | st.text(max_size=8)
    if odd:
        return keys | st.sampled_from(ODD_STRINGS) | st.sampled_from(["0", "a.b", "a[0]", "x y", "$"])
    return keys.filter(lambda k: k.isidentifier() and k.isascii())


def json_values(*, huge_integers: bool = True, odd_keys: bool = True) -> st.SearchStrategy[Any]:
    numbers = json_numbers(huge_integers=huge_integers)
    strings = st.sampled_from(WORDS + ODD_STRINGS) | st.text(max_size=12)
    keys = json_keys(odd=odd_keys)
    scalars = st.none() | st.booleans() | numbers | strings
    return st.recursive(
        scalars,
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
        max_leaves=10,
    )


def nodes(value: Any, path: tuple = ()) -> Iterator[tuple[tuple, Any]]:
    """Every (path, value) in a JSON tree, the root first."""
    yield path, value
    if isinstance(value, dict):
        for key, item in value.items():
            yield from nodes(item, path + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from nodes(item, path + (i,))


def replaced(tree: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    holder = tree
    for step in path[:-1]:
        holder = holder[step]
    holder[path[-1]] = value
    return tree


def degenerate_polygons() -> st.SearchStrategy[list[list[float]]]:
    """Point lists that are not good polygons, or only just: too few or too many points, repeats,
    collinear points, crossings, zero and tiny areas, huge coordinates."""
    small = st.lists(st.lists(st.integers(0, 3), min_size=2, max_size=2), min_size=0, max_size=7)
    return st.one_of(
        small,
        st.just([[0, 0], [1, 1], [2, 2]]),  # collinear
        st.just([[0, 0], [1, 0], [1, 0], [0, 1]]),  # a repeated point
        st.just([[0, 0], [2, 2], [2, 0], [0, 2]]),  # a bow tie
        st.just([[0, 0], [1, 0], [0, 0], [1, 0]]),  # folds back on itself
        st.just([[0, 0], [1e-300, 0], [0, 1e-300]]),  # an area that underflows
        st.just([[0, 0], [1e6, 0], [1e6, 1e-6]]),  # a sliver
        st.just([[-1e6, -1e6], [1e6, -1e6], [1e6, 1e6]]),
        st.just([[0, 0], [1e300, 0], [0, 1e300]]),
        st.integers(3, 3000).map(
            lambda n: [[math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)] for k in range(n)]
        ),
        st.integers(3, 3000).map(lambda n: [[0.5, 0.5]] * n),
    )


@dataclass(frozen=True)
class Vocabulary:
    """What mangling draws from: any JSON value, numbers, object keys, and whether number literals
    may be huge (thousands of digits)."""

    values: st.SearchStrategy[Any]
    numbers: st.SearchStrategy[Any]
    keys: st.SearchStrategy[str]
    huge_literals: bool = True


def vocabulary(*, huge_integers: bool = True, odd_keys: bool = True) -> Vocabulary:
    return Vocabulary(
        json_values(huge_integers=huge_integers, odd_keys=odd_keys),
        json_numbers(huge_integers=huge_integers),
        json_keys(odd=odd_keys),
        huge_literals=huge_integers,
    )


@st.composite
def mutated(draw: st.DrawFn, seed: Any, words: Vocabulary) -> Any:
    """``seed`` with one to four random changes."""
    tree = copy.deepcopy(seed)
    for _ in range(draw(st.integers(1, 4))):
        everything = list(nodes(tree))
        operation = draw(st.sampled_from(["drop", "add", "replace", "number", "swap", "copy", "polygon"]))
        if operation == "drop":
            holders = [(p, v) for p, v in everything if isinstance(v, dict | list) and v]
            if holders:
                _, holder = draw(st.sampled_from(holders))
                key = draw(st.sampled_from(list(holder.keys()) if isinstance(holder, dict) else range(len(holder))))
                del holder[key]
        elif operation == "add":
            objects = [v for _, v in everything if isinstance(v, dict)]
            if objects:
                key = draw(words.keys)
                draw(st.sampled_from(objects))[key] = draw(words.values)
        elif operation == "replace":
            path, _ = draw(st.sampled_from(everything))
            tree = replaced(tree, path, draw(words.values))
        elif operation == "number":
            numbers_at = [p for p, v in everything if _is_number(v)]
            if numbers_at:
                tree = replaced(tree, draw(st.sampled_from(numbers_at)), draw(words.numbers))
        elif operation == "swap":  # a piece of the file where another belongs
            path, _ = draw(st.sampled_from(everything))
            _, other = draw(st.sampled_from(list(nodes(seed))))
            tree = replaced(tree, path, copy.deepcopy(other))
        elif operation == "copy":  # a list item twice (duplicate ids, more particles)
            lists = [v for _, v in everything if isinstance(v, list) and v]
            if lists:
                chosen = draw(st.sampled_from(lists))
                chosen.append(copy.deepcopy(draw(st.sampled_from(chosen))))
        else:
            path, _ = draw(st.sampled_from(everything))
            tree = replaced(tree, path, draw(degenerate_polygons()))
    return tree


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


_NUMBER_TOKEN = re.compile(rb"(?<![\w.\"])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.\"])")
NUMBER_LITERALS = [
    b"NaN", b"-NaN", b"Infinity", b"-Infinity", b"1e999", b"-1e999", b"1e-999", b"1E400", b"-0", b"0e0",
    b"1" + b"0" * 5000, b"0x10", b"1.", b".5", b"+1", b"01",
]  # fmt: skip


@st.composite
def mangled_bytes(draw: st.DrawFn, seed: Any, words: Vocabulary) -> bytes:
    """A file's bytes: a mutated tree as JSON text, then perhaps changes to the text and bytes."""
    tree = draw(mutated(seed, words)) if draw(st.booleans()) else copy.deepcopy(seed)
    text = json.dumps(tree, allow_nan=True, ensure_ascii=draw(st.booleans()), indent=draw(st.sampled_from([None, 2])))
    data = text.encode("utf-8", "surrogatepass")  # a lone surrogate becomes bytes that are not UTF-8
    literals = [x for x in NUMBER_LITERALS if words.huge_literals or len(x) < 100]
    for _ in range(draw(st.integers(0, 3))):
        change = draw(st.sampled_from(["literal", "truncate", "byte", "insert", "bom", "deep", "trailing"]))
        if change == "literal":
            tokens = list(_NUMBER_TOKEN.finditer(data))
            if tokens:
                token = draw(st.sampled_from(tokens))
                data = data[: token.start()] + draw(st.sampled_from(literals)) + data[token.end() :]
        elif change == "truncate":
            data = data[: draw(st.integers(0, len(data)))]
        elif change == "byte" and data:
            at = draw(st.integers(0, len(data) - 1))
            data = data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1 :]
        elif change == "insert":
            at = draw(st.integers(0, len(data)))
            junk = draw(st.sampled_from([b"\xff", b"\xc0\xaf", b"\xed\xa0\x80", b"\xe9", b"\x00", b",", b"}", b"]"]))
            data = data[:at] + junk + data[at:]
        elif change == "bom":
            data = b"\xef\xbb\xbf" + data
        elif change == "deep":
            tokens = list(_NUMBER_TOKEN.finditer(data))
            if tokens:
                token = draw(st.sampled_from(tokens))
                depth = draw(st.sampled_from([2, 30, 500, 990, 1100, 20_000]))
                nest = draw(st.sampled_from([(b"[", b"]"), (b'{"a":', b"}")]))
                deep = nest[0] * depth + b"1" + nest[1] * depth
                data = data[: token.start()] + deep + data[token.end() :]
        else:
            data = data + draw(st.sampled_from([b"\n", b" x", b"{}", b"\x00"]))
    return data


seeds = st.sampled_from(SEED_NAMES)
LEVEL_WORDS = vocabulary()


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


# ---------------------------------------------------------------------------------------------
# Levels in-process


def test_the_seeds_are_valid_levels() -> None:
    assert len(SEEDS) >= 6, SEED_NAMES  # levels/ and the every-kind level of tests/fuzz/
    for path in SEED_FILES:
        assert_usable(load_level(path))


@given(seeds.flatmap(lambda name: mutated(SEEDS[name], LEVEL_WORDS)))
@settings(FUZZ, max_examples=budget(400))
def test_mangled_level_objects_load_or_name_the_field(data: Any) -> None:
    check_parse(data)


@given(seeds.flatmap(lambda name: mangled_bytes(SEEDS[name], LEVEL_WORDS)))
@settings(FUZZ, max_examples=budget(250))
def test_mangled_level_files_load_or_give_one_line(fuzz_dir: Path, data: bytes) -> None:
    check_load(fuzz_dir / "mangled.json", data)


def _cases(kind: str) -> Iterator[tuple[str, tuple, Any]]:
    """Every single-field change of every seed: ``(seed, path, new value)``; ``kind`` picks the
    changes: an extreme number for each number, each wrong type for each value, each odd string
    for each string, or each key dropped."""
    wrong_types: list[Any] = [None, True, "1", [], {}, [1.0, 2.0], [[0, 0], [1, 0]], {"kind": "x"}]
    for name in SEED_NAMES:
        for path, value in nodes(SEEDS[name]):
            if not path:
                continue
            if kind == "number" and _is_number(value):
                for number in EXHAUSTIVE_NUMBERS:
                    yield name, path, number
            elif kind == "type":
                for other in wrong_types:
                    if type(other) is not type(value):
                        yield name, path, other
            elif kind == "string" and isinstance(value, str):
                for text in ODD_STRINGS + [value + "\u2028", value.upper()]:
                    yield name, path, text
            elif kind == "drop":
                yield name, path, _DROP


_DROP = object()
# one of each kind of trouble: sign, zero, subnormal, just past a bound, huge, not finite, not a float
EXHAUSTIVE_NUMBERS: list[Any] = [
    -1,
    0,
    -0.0,
    5e-324,
    1e-9,
    1e6 + 1,
    1e300,
    -1e300,
    math.nan,
    math.inf,
    -math.inf,
    10**400,
]


@pytest.mark.parametrize("kind", ["number", "type", "string", "drop"])
def test_every_field_changed_alone(kind: str) -> None:
    """Exhaustive: each number made extreme, each value given each wrong type, each string made
    odd (line breaks, lone surrogates, control characters, 10,000 characters), each key dropped."""
    outcomes = {"level": 0, "error": 0}
    for name, path, value in _cases(kind):
        data = json.loads(SEED_BYTES[name])  # a fresh copy, faster than deepcopy
        if value is _DROP:
            holder = data
            for step in path[:-1]:
                holder = holder[step]
            del holder[path[-1]]
        else:
            data = replaced(data, path, value)
        try:
            outcome = check_parse(data, f"{name}")
        except AssertionError as failure:
            raise AssertionError(f"{name} at {path!r} = {value!r}: {failure}") from None
        if isinstance(outcome, LevelError):
            assert outcome.field, f"{name} at {path!r}: {outcome}"
            outcomes["error"] += 1
        else:
            outcomes["level"] += 1
    assert outcomes["error"] > 0


@given(seeds, st.floats(0, 1, exclude_max=True))
@settings(FUZZ, max_examples=budget(150))
def test_a_truncated_level_is_invalid_json(fuzz_dir: Path, name: str, fraction: float) -> None:
    data = SEED_BYTES[name].rstrip()
    cut = data[: int(fraction * len(data))]
    outcome = check_load(fuzz_dir / "cut.json", cut)
    assert isinstance(outcome, LevelError) and outcome.field == "", outcome
    assert outcome.message.startswith("invalid JSON at line "), outcome.message


@given(seeds, st.data())
@settings(FUZZ, max_examples=budget(100))
def test_bytes_that_are_not_utf8_are_refused_where_they_are(fuzz_dir: Path, name: str, data: st.DataObject) -> None:
    text = SEED_BYTES[name]
    at = data.draw(st.integers(0, len(text)), label="offset")
    bad = data.draw(st.sampled_from([b"\x80", b"\xff", b"\xfe", b"\xc3(", b"\xed\xa0\x80", b"\xf8\x88\x80\x80\x80"]))
    mangled = text[:at] + bad + text[at:]
    outcome = check_load(fuzz_dir / "latin.json", mangled)
    assert isinstance(outcome, LevelError) and outcome.field == ""
    line = mangled.count(b"\n", 0, at) + 1
    column = at - (mangled.rfind(b"\n", 0, at) + 1) + 1
    assert outcome.message == f"not UTF-8 text: byte 0x{bad[0]:02x} at line {line}, column {column}"


def _nested(depth: int, kind: str) -> Any:
    value: Any = 1.0
    for _ in range(depth):
        value = [value] if kind == "array" else {"kind": value}
    return value


@pytest.mark.parametrize("depth", [10, 900, 5_000, 100_000])
@pytest.mark.parametrize("kind", ["array", "object"])
def test_deep_nesting_gives_one_line(fuzz_dir: Path, depth: int, kind: str) -> None:
    # in a decoded object: the parser must not recurse into it
    for path in [("world", "size"), ("colliders", 0), ("fluid", "params", "sigma"), ("name",)]:
        data = replaced(copy.deepcopy(SEEDS["every-kind.json"]), path, _nested(depth, kind))
        assert isinstance(check_parse(data), LevelError)
    # in a file: the decoder must not blow the stack either
    opening, closing = (b"[", b"]") if kind == "array" else (b'{"a":', b"}")
    text = b'{"format": "splashbox.level/1", "world": {"size": ' + opening * depth + b"1" + closing * depth + b"}}"
    outcome = check_load(fuzz_dir / "deep.json", text)
    assert isinstance(outcome, LevelError)
    if depth >= 5_000:
        assert outcome.message == "invalid JSON: nested too deeply"


def test_a_100_mb_level_is_refused_by_its_size_without_being_read(fuzz_dir: Path) -> None:
    path = fuzz_dir / "huge.json"
    with open(path, "wb") as handle:  # a valid start, then a sparse hole: nothing is held in memory
        handle.write(SEED_BYTES["every-kind.json"][:-2] + b", ")
        handle.truncate(100 * 1024 * 1024)
    tracemalloc.start()
    started = time.perf_counter()
    try:
        with pytest.raises(LevelError) as caught:
            load_level(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - started < 1.0
    assert peak < 1024 * 1024, f"{peak} bytes allocated to refuse the file"
    assert_one_line(caught.value, str(path))
    assert caught.value.message == f"file too large ({100 * 1024 * 1024} bytes, the limit is {MAX_FILE_BYTES})"


def _feed_fifo(path: Path, total: int) -> threading.Thread:
    def write() -> None:
        chunk = b" " * (1024 * 1024)
        with contextlib.suppress(BrokenPipeError), open(path, "wb") as pipe:
            for _ in range(total // len(chunk)):
                pipe.write(chunk)

    thread = threading.Thread(target=write, daemon=True)
    thread.start()
    return thread


def test_an_endless_pipe_is_read_only_up_to_the_limit(fuzz_dir: Path) -> None:
    path = fuzz_dir / "pipe.json"
    os.mkfifo(path)
    writer = _feed_fifo(path, MAX_FILE_BYTES + 8 * 1024 * 1024)  # st_size is 0: only the read can stop it
    with time_limit(), pytest.raises(LevelError) as caught:
        load_level(path)
    writer.join(timeout=CALL_SECONDS)
    assert_one_line(caught.value, str(path))
    assert caught.value.message == f"file too large (more than {MAX_FILE_BYTES} bytes)"


# -- polygons ---------------------------------------------------------------------------------


def _orient(p: tuple[int, int], q: tuple[int, int], r: tuple[int, int]) -> int:
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def _touch(a: tuple, b: tuple, c: tuple, d: tuple) -> bool:
    """Closed segments ab and cd share a point (exact: integer coordinates)."""

    def within(p: tuple, q: tuple, r: tuple) -> bool:
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    o1, o2, o3, o4 = _orient(a, b, c), _orient(a, b, d), _orient(c, d, a), _orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return (
        (o1 == 0 and within(a, b, c))
        or (o2 == 0 and within(a, b, d))
        or (o3 == 0 and within(c, d, a))
        or (o4 == 0 and within(c, d, b))
    )


def simple_polygon(points: list[tuple[int, int]]) -> bool:
    """Brute force, every pair of edges: neighbours share only their common point, others nothing."""
    n = len(points)
    if n < 3 or any(points[i] == points[(i + 1) % n] for i in range(n)):
        return False
    edges = [(points[i], points[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            (a, b), (c, d) = edges[i], edges[j]
            if j == i + 1 or (i == 0 and j == n - 1):
                # neighbours: a fold back along the shared point is an overlap
                shared, x, y = (b, a, d) if j == i + 1 else (a, b, c)
                u = (x[0] - shared[0], x[1] - shared[1])
                v = (y[0] - shared[0], y[1] - shared[1])
                if _orient(shared, x, y) == 0 and u[0] * v[0] + u[1] * v[1] > 0:
                    return False
            elif _touch(a, b, c, d):
                return False
    return True


def convex_polygon(points: list[tuple[int, int]]) -> bool:
    n = len(points)
    turns = [_orient(points[i - 1], points[i], points[(i + 1) % n]) for i in range(n)]
    return all(t >= 0 for t in turns) or all(t <= 0 for t in turns)


@given(
    st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4)), min_size=3, max_size=9),
    st.sampled_from(["static", "dynamic", "kinematic"]),
)
@settings(FUZZ, max_examples=budget(400))
def test_a_polygon_is_accepted_exactly_when_it_is_simple(points: list[tuple[int, int]], body: str) -> None:
    collider: dict[str, Any] = {"kind": "polygon", "points": [list(p) for p in points], "body": body}
    if body == "dynamic":
        collider["density"] = 500.0
    elif body == "kinematic":
        collider["motion"] = {"kind": "rotate", "speed": 1.0}
    data = {"format": FORMAT, "world": {"size": [5.0, 5.0]}, "colliders": [collider]}
    outcome = check_parse(data)
    good = simple_polygon(points) and (body == "static" or convex_polygon(points))
    if good:
        assert isinstance(outcome, Level), f"{points} ({body}) refused: {outcome}"
        assert outcome.colliders[0].points == tuple((float(x), float(y)) for x, y in points)
    else:
        assert isinstance(outcome, LevelError), f"{points} ({body}) accepted"
        assert outcome.field.startswith("colliders[0].points"), str(outcome)


def _regular(n: int, cx: float = 0.0, cy: float = 0.0, r: float = 1.0) -> list[list[float]]:
    return [[cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n)] for k in range(n)]


def test_polygon_point_limits() -> None:
    base = {"format": FORMAT, "world": {"size": [100.0, 100.0]}, "fluid": {"spacing": 0.1}}
    at_limit = [{"kind": "polygon", "points": _regular(MAX_POLYGON_POINTS, 50, 50, 10)}]
    assert isinstance(check_parse(base | {"colliders": at_limit}), Level)
    for n in (MAX_POLYGON_POINTS + 1, 3000, 100_000):
        err = check_parse(base | {"colliders": [{"kind": "polygon", "points": [[0, 0]] * n}]})
        assert isinstance(err, LevelError) and err.field == "colliders[0].points", err
        assert f"at most {MAX_POLYGON_POINTS} points, got {n}" in err.message
    # many large polygons: the quadratic crossing check is bounded for the level as a whole
    count = MAX_LEVEL_POLYGON_POINTS // MAX_POLYGON_POINTS + 1
    many = [{"kind": "polygon", "points": _regular(MAX_POLYGON_POINTS, 50, 50, 10)}] * count
    started = time.perf_counter()
    err = check_parse(base | {"colliders": many})
    assert isinstance(err, LevelError) and err.field == f"colliders[{count - 1}].points", err
    assert f"at most {MAX_LEVEL_POLYGON_POINTS} points in all" in err.message
    assert time.perf_counter() - started < CALL_SECONDS


@pytest.mark.parametrize(
    "section, item, limit",
    [
        ("colliders", {"kind": "segment", "a": [0.1, 0.1], "b": [0.2, 0.2]}, MAX_COLLIDERS),
        ("zones", {"kind": "drain", "min": [0.0, 0.0], "max": [0.1, 0.1]}, MAX_ZONES),
        ("emitters", {"kind": "stream", "position": [0.5, 0.5], "direction": [1, 0], "speed": 1.0,
                      "width": 0.1, "rate": 1.0, "start": 9.0}, MAX_EMITTERS),
    ],
)  # fmt: skip
def test_the_number_of_objects_is_bounded(section: str, item: dict, limit: int) -> None:
    base = {"format": FORMAT, "world": {"size": [1.0, 1.0]}, "duration": 5.0}
    if limit <= 1000:  # (10,000 colliders take a second to check)
        assert isinstance(check_parse(base | {section: [item] * limit}), Level)
    err = check_parse(base | {section: [item] * (limit + 1)})
    assert isinstance(err, LevelError) and err.field == section
    assert err.message == f"a level may have at most {limit} {section}, got {limit + 1}"


# -- regressions: inputs the fuzzing found that the parser used to let through -----------------

CIRCLE = {"kind": "circle", "center": [0.5, 0.5], "radius": 0.1}
BOX = {"kind": "box", "center": [0.5, 0.5], "size": [0.1, 0.1]}
STREAM = {"kind": "stream", "position": [0.5, 0.5], "direction": [1.0, 0.0], "speed": 1.0, "width": 0.1,
          "rate": 10.0}  # fmt: skip


def _moving(motion: dict) -> dict:
    return {"colliders": [BOX | {"body": "kinematic", "motion": motion}]}


@pytest.mark.parametrize(
    "change, field, message",
    [
        # a step's substep count overflowed (OverflowError) or the grid crashed on infinite positions
        ({"world": {"size": [1, 1], "gravity": [0, -1e300]}}, "world.gravity[1]",
         "must be between -1000 and 1000 m/s², got -1e+300"),
        ({"world": {"size": [1, 1], "gravity": [1e300, 0]}}, "world.gravity[0]", "must be between -1000"),
        ({"emitters": [STREAM | {"speed": 1e300}]}, "emitters[0].speed", "must be <= 1000 m/s, got 1e+300"),
        # sin() of an infinite phase (ValueError) or a body moving at 1e300 m/s
        (_moving({"kind": "oscillate", "axis": [1, 0], "amplitude": 0, "period": 5e-324}),
         "colliders[0].motion.period", "must be >= 0.001 s, got 5e-324"),
        (_moving({"kind": "oscillate", "axis": [1, 0], "amplitude": 1e6, "period": 1}),
         "colliders[0].motion.period", "moves the body at up to 6.28e+06 m/s"),
        (_moving({"kind": "rotate", "speed": -1e300}), "colliders[0].motion.speed",
         "must be between -1000 and 1000 rad/s, got -1e+300"),
        # a body whose mass is 0 or infinite turned every particle and the body to NaN
        ({"colliders": [CIRCLE | {"radius": 1e-300, "body": "dynamic", "density": 500}]},
         "colliders[0].density", "gives the body a mass of 0 kg"),
        ({"colliders": [BOX | {"size": [1e-200, 0.1], "body": "dynamic", "density": 1000}]},
         "colliders[0].density", "less than 1e-06 kg"),
        ({"colliders": [CIRCLE | {"body": "dynamic", "density": 1e308}]}, "colliders[0].density",
         "must be <= 100000 kg/m², got 1e+308"),
        ({"colliders": [BOX | {"body": "dynamic", "density": 500, "friction": 1e200}]},
         "colliders[0].friction", "must be in [0.0, 100.0], got 1e+200"),
        # `splashbox run` without --seconds overflowed computing the step count
        ({"duration": 1.7e308}, "duration", "must be <= 86400 s (one day), got 1.7e+308"),
        # text that cannot be written back as UTF-8
        ({"name": "\ud800"}, "name", "must be Unicode text, it holds a lone surrogate \\ud800"),
        ({"colliders": [CIRCLE | {"id": "a\udfffb"}]}, "colliders[0].id", "lone surrogate \\udfff"),
    ],
)  # fmt: skip
def test_values_that_would_break_the_simulation_are_refused(change: dict, field: str, message: str) -> None:
    data = {"format": FORMAT, "world": {"size": [1.0, 1.0]}} | change
    err = check_parse(data)
    assert isinstance(err, LevelError), f"accepted: {change}"
    assert err.field == field and message in err.message, str(err)


@pytest.mark.parametrize("text", ["cl\u2028osed", "cl\u2029osed", "cl\x85osed", "cl\x0bosed", "cl\x1eosed", "cl\rosed"])
def test_a_shown_value_with_a_line_break_stays_on_one_line(text: str) -> None:
    err = check_parse({"format": FORMAT, "world": {"size": [1.0, 1.0], "bounds": text}})
    assert isinstance(err, LevelError) and err.field == "world.bounds"
    assert err.message.startswith('unknown bounds "cl\\'), err.message


def test_the_limits_themselves_are_accepted() -> None:
    level = parse_level(json.loads((FUZZ_DIR / "at-the-limits.json").read_text()), "at-the-limits.json")
    assert_usable(level)


# ---------------------------------------------------------------------------------------------
# Replays in-process

# Inputs that game/replay.py does not handle yet; the general fuzzing below leaves them out and
# the xfail tests at the end of this section keep each of them as a reproduction:
# - an unknown key is pasted raw into the JSON path: a key with a line break makes the error two
#   lines, an empty key leaves the error without a field, "0" or "a.b" make a path that is not one;
# - an integer beyond the float range raises OverflowError from math.isfinite;
# - an integer literal of more than 4300 digits raises ValueError from json.loads;
# - "expect" is not checked: a parsed replay's expect can make compare() raise.
REPLAY_WORDS = vocabulary(huge_integers=False, odd_keys=False)


replay_seeds = st.sampled_from(sorted(REPLAY_SEEDS))


def test_the_replay_seeds_are_valid_replays() -> None:
    for name, data in REPLAY_SEEDS.items():
        assert isinstance(check_parse_replay(data, name), Replay)


@given(replay_seeds.flatmap(lambda name: mutated(REPLAY_SEEDS[name], REPLAY_WORDS)))
@settings(FUZZ, max_examples=budget(300))
def test_mangled_replay_objects_parse_or_name_the_field(data: Any) -> None:
    check_parse_replay(data)


@given(replay_seeds.flatmap(lambda name: mangled_bytes(REPLAY_SEEDS[name], REPLAY_WORDS)))
@settings(FUZZ, max_examples=budget(200))
def test_mangled_replay_files_load_or_give_one_line(fuzz_dir: Path, data: bytes) -> None:
    path = fuzz_dir / "mangled-replay.json"
    path.write_bytes(data)
    source = str(path)
    with time_limit():
        try:
            replay = load_replay(source)
        except ReplayError as err:
            assert_one_line(err, source)
            ok, value = decoded(data, "utf-8")
            if ok and isinstance(value, Mapping) and not _odd_keys(value):  # odd keys: a known bug, below
                assert_names_a_field(err.field, value, REPLAY_TOP_KEYS)
            elif not ok:
                assert err.field == "", str(err)
            return
    assert check_parse_replay(json.loads(data.decode("utf-8")), source) == replay


def _odd_keys(value: Any) -> bool:
    """Whether an object in ``value`` has a key that is not a plain name (a byte changed in a key)."""
    return any(
        isinstance(node, dict) and not all(k.isidentifier() and k.isascii() for k in node) for _, node in nodes(value)
    )


@given(st.floats(0, 1, exclude_max=True))
@settings(FUZZ, max_examples=budget(60))
def test_a_truncated_replay_is_invalid_json(fuzz_dir: Path, fraction: float) -> None:
    text = json.dumps(REPLAY_SEED, indent=2).encode()
    path = fuzz_dir / "cut-replay.json"
    path.write_bytes(text[: int(fraction * len(text))])
    with pytest.raises(ReplayError) as caught:
        load_replay(str(path))
    assert_one_line(caught.value, str(path))
    assert caught.value.field == "" and caught.value.message.startswith("not valid JSON"), str(caught.value)


def test_a_100_mb_replay_is_refused_by_its_size(fuzz_dir: Path) -> None:
    path = fuzz_dir / "huge-replay.json"
    with open(path, "wb") as handle:
        handle.write(json.dumps(REPLAY_SEED)[:-1].encode() + b", ")
        handle.truncate(100 * 1024 * 1024)
    tracemalloc.start()
    started = time.perf_counter()
    try:
        with pytest.raises(ReplayError) as caught:
            load_replay(str(path))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - started < 1.0 and peak < 1024 * 1024
    assert_one_line(caught.value, str(path))
    assert "file too large" in caught.value.message and str(MAX_REPLAY_BYTES) in caught.value.message


def _replay_error(call: Callable[[], object]) -> ReplayError | None:
    try:
        call()
    except ReplayError as err:
        return err
    return None


@pytest.mark.parametrize("key", ["bad\u2028key\nhere", "", "0", "x y"])
@pytest.mark.parametrize("where", ["top", "event", "expect"])
def test_replay_odd_unknown_key_is_named_on_one_line(where: str, key: str) -> None:
    data = copy.deepcopy(REPLAY_SEED)
    {"top": data, "event": data["events"][0], "expect": data["expect"]}[where][key] = 1
    err = check_parse_replay(data)
    assert isinstance(err, ReplayError)


@pytest.mark.parametrize("field", ["dt", "steps", "point"])
def test_replay_integer_beyond_the_float_range_is_refused(field: str) -> None:
    data = copy.deepcopy(REPLAY_SEED)
    if field == "point":
        data["events"][0]["point"] = [10**400, 0.5]
    else:
        data[field] = 10**400
    assert isinstance(check_parse_replay(data), ReplayError)


def test_replay_integer_literal_of_5000_digits_is_refused(fuzz_dir: Path) -> None:
    path = fuzz_dir / "digits-replay.json"
    path.write_text(json.dumps(REPLAY_SEED).replace('"steps": 120', '"steps": 1' + "0" * 5000))
    with pytest.raises(ReplayError):
        load_replay(str(path))


@pytest.mark.parametrize(
    "expect",
    [{"goals": [0.5]}, {"goals": {"spill": "most"}}, {"goals": {"spill": None}},
     {"state_hash": 7, "platform": "<this machine>"}],
)  # fmt: skip
def test_replay_expect_that_parses_can_be_compared(expect: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    import game.replay

    monkeypatch.setattr(game.replay, "platform_tag", lambda: "<this machine>")
    replay = check_parse_replay(REPLAY_SEED | {"expect": expect})
    if isinstance(replay, ReplayError):
        return  # refusing it at load is a fix too
    summary = {"won": False, "goals": [{"id": "spill", "fraction": 0.25}], "state_hash": "ab" * 32}
    compare(replay, summary)


def test_an_endless_replay_pipe_is_read_only_up_to_the_limit(fuzz_dir: Path) -> None:
    path = fuzz_dir / "pipe-replay.json"
    os.mkfifo(path)
    writer = _feed_fifo(path, MAX_REPLAY_BYTES + 4 * 1024 * 1024)
    with time_limit():
        err = _replay_error(lambda: load_replay(str(path)))
    writer.join(timeout=CALL_SECONDS)
    assert err is not None and "too large" in err.message, err


# ---------------------------------------------------------------------------------------------
# Through the command line (each start costs about a second: a few examples only)


def _assert_refused(proc: Any, path: Path, field: str) -> None:
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert lines[0].startswith(f"error: {path}: {field}"), lines[0]
    assert proc.stdout == ""


def _write_mangled(path: Path, how: str) -> str:
    """A bad level file; returns the start of the field its error names ("" for the file)."""
    good = SEED_BYTES["every-kind.json"]
    if how == "truncated":
        path.write_bytes(good[: len(good) // 2])
        return "invalid JSON"
    if how == "nan literal":
        path.write_bytes(good.replace(b'"gravity": [0.0, -9.81]', b'"gravity": [0.0, NaN]'))
        return "world.gravity[1]: must be a finite number, got NaN"
    if how == "not utf-8":
        path.write_bytes(good.replace(b"Every kind", b"Every k\xefnd"))
        return "not UTF-8 text"
    if how == "deep":
        path.write_bytes(b'{"format": "splashbox.level/1", "world": ' + b"[" * 50_000 + b"]" * 50_000 + b"}")
        return "invalid JSON: nested too deeply"
    assert how == "100 MB"
    with open(path, "wb") as handle:
        handle.write(good)
        handle.truncate(100 * 1024 * 1024)
    return "file too large"


@pytest.mark.parametrize("how", ["truncated", "nan literal", "not utf-8", "deep", "100 MB"])
def test_cli_run_refuses_a_mangled_level_with_one_line(tmp_path: Path, how: str) -> None:
    path = tmp_path / "mangled.json"
    field = _write_mangled(path, how)
    proc = run_cli("run", path, "--seconds", "0.01", "--json", timeout=120)
    _assert_refused(proc, path, field)


def test_cli_run_accepts_a_level_at_every_limit(tmp_path: Path) -> None:
    path = tmp_path / "at-the-limits.json"
    path.write_bytes((FUZZ_DIR / "at-the-limits.json").read_bytes())
    proc = run_cli("run", path, "--seconds", "0.01", "--json", timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]

    def refuse(constant: str) -> None:
        raise AssertionError(f"the summary holds {constant}: not JSON")

    summary = json.loads(proc.stdout, parse_constant=refuse)
    assert summary["nan"] == 0 and summary["steps"] == 1


@pytest.mark.parametrize(
    "how, field",
    [("bad value", "dt: must be finite"), ("100 MB", "file too large")],
)
def test_cli_replay_refuses_a_mangled_replay_with_one_line(tmp_path: Path, how: str, field: str) -> None:
    (tmp_path / "level.json").write_bytes(SEED_BYTES["every-kind.json"])
    path = tmp_path / "mangled-replay.json"
    text = json.dumps(REPLAY_SEED, indent=2).encode()
    if how == "bad value":
        path.write_bytes(text.replace(b'"dt": 0.008333333333333333', b'"dt": -1e999'))
    else:
        with open(path, "wb") as handle:
            handle.write(text)
            handle.truncate(100 * 1024 * 1024)
    proc = run_cli("replay", path, timeout=120)
    _assert_refused(proc, path, field)
