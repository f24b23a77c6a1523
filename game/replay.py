"""Replay files (CONTRACT.md section 4, ``splashbox.replay/1``): a player's inputs at
simulation-step numbers, the level they were played on, and the outcome they led to.

>>> replay = parse_replay({"format": "splashbox.replay/1", "level": "levels/01-vessels.json",
...     "dt": 1 / 120, "steps": 10, "events": [{"step": 2, "type": "grab", "point": [1.0, 0.5]},
...     {"step": 5, "type": "release"}]}, "demo.json")
>>> sorted(replay.events_by_step())
[2, 5]
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
from dataclasses import dataclass, field

from game.level import MAX_FILE_BYTES as LEVEL_MAX_FILE_BYTES
from game.level import (
    LevelError,
    _decode_object,
    _key_path,
    _read_limited,
    _show,
    _type_name,
    level_sha256,
    load_level,
    write_atomic,
)
from game.sim import MAX_DT, MIN_DT, Input

FORMAT = "splashbox.replay/1"
GOAL_TOLERANCE = 0.02  # --check: a goal fraction may differ by this much on another machine
WIN_GRACE_SECONDS = 1.0  # --check: a replay recorded as won may win this much later elsewhere
MAX_FILE_BYTES = LEVEL_MAX_FILE_BYTES  # replay files are read as level files are, with the same bound
MAX_STEPS = 10_000_000
EVENT_TYPES = ("grab", "move", "release")
TOP_KEYS = ("format", "level", "level_sha256", "dt", "steps", "events", "expect")
EVENT_KEYS = ("step", "type", "point")
EXPECT_KEYS = ("state_hash", "won", "goals", "platform")
HEX_DIGITS = "0123456789abcdef"


class ReplayError(LevelError):
    """A bad replay file: printed as one line ``<file>: <field>: <what>``, exit code 2."""


@dataclass(frozen=True)
class Event:
    step: int
    type: str
    point: tuple[float, float] | None = None


@dataclass(frozen=True)
class Replay:
    level: str
    dt: float
    steps: int
    events: tuple[Event, ...] = ()
    level_sha256: str | None = None
    expect: dict = field(default_factory=dict, compare=False)
    path: str | None = field(default=None, compare=False)

    def events_by_step(self) -> dict[int, list[Input]]:
        """The inputs to push before each step, by step number (in file order within a step)."""
        out: dict[int, list[Input]] = {}
        for e in self.events:
            out.setdefault(e.step, []).append(Input(e.type, e.point))
        return out


def _number(value, source, path, *, integer=False):
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ReplayError(source, path, f"must be a number, got {_type_name(value)}")
    if integer and isinstance(value, int):
        return value  # any size: the range checks that follow name it
    try:
        number = float(value)
    except OverflowError:
        raise ReplayError(source, path, "must be a finite number, got a number too large") from None
    if not math.isfinite(number):
        raise ReplayError(source, path, f"must be finite, got {_show(value)}")
    if integer:
        if number != int(number):
            raise ReplayError(source, path, f"must be a whole number, got {_show(value)}")
        return int(number)
    return number


def _object(value, source, path, allowed, what):
    """``value`` as an object whose keys are all in ``allowed`` (keys shown as level.py shows them)."""
    if not isinstance(value, dict):
        raise ReplayError(source, path, f"must be an object, got {_type_name(value)}")
    for key in getattr(value, "duplicates", ()):
        raise ReplayError(source, _key_path(path, key), "appears twice in the same object")
    for key in value:
        if key not in allowed:
            message = f"unknown key for {what} (it takes {', '.join(allowed)})"
            raise ReplayError(source, _key_path(path, str(key)), message)
    return value


def _digest(value, source, path):
    if not (isinstance(value, str) and len(value) == 64 and all(c in HEX_DIGITS for c in value)):
        raise ReplayError(source, path, f"must be a sha256 digest (64 lowercase hex digits), got {_show(value)}")
    return value


def _expect(value, source) -> dict:
    """The recorded outcome: ``won`` (true/false), ``goals`` (goal id to a fraction in [0, 1]),
    ``state_hash`` (a sha256 digest) and ``platform`` (text), each optional."""
    expect = _object(value, source, "expect", EXPECT_KEYS, "expect")
    out = {}
    if "won" in expect:
        if not isinstance(expect["won"], bool):
            raise ReplayError(source, "expect.won", f"must be true or false, got {_type_name(expect['won'])}")
        out["won"] = expect["won"]
    if "goals" in expect:
        goals = expect["goals"]
        if not isinstance(goals, dict):
            raise ReplayError(source, "expect.goals",
                              f"must be an object of goal id to fraction, got {_type_name(goals)}")
        for gid in getattr(goals, "duplicates", ()):
            raise ReplayError(source, _key_path("expect.goals", gid), "appears twice in the same object")
        fractions = {}
        for gid, fraction in goals.items():
            path = _key_path("expect.goals", str(gid))
            number = _number(fraction, source, path)
            if not 0.0 <= number <= 1.0:
                raise ReplayError(source, path, f"must be a fraction in [0, 1], got {_show(fraction)}")
            fractions[str(gid)] = number
        out["goals"] = fractions
    if "state_hash" in expect:
        out["state_hash"] = _digest(expect["state_hash"], source, "expect.state_hash")
    if "platform" in expect:
        if not isinstance(expect["platform"], str):
            raise ReplayError(source, "expect.platform", f"must be a string, got {_type_name(expect['platform'])}")
        out["platform"] = expect["platform"]
    return out


def parse_replay(data, source: str = "<replay>") -> Replay:
    """Validate a decoded replay object."""
    if not isinstance(data, dict):
        raise ReplayError(source, "", "a replay must be a JSON object")
    _object(data, source, "", TOP_KEYS, "a replay")
    if data.get("format") != FORMAT:
        raise ReplayError(source, "format", f"must be {FORMAT!r}, got {_show(data.get('format'))}")
    for key in ("level", "dt", "steps", "events"):
        if key not in data:
            raise ReplayError(source, key, "missing")
    level = data["level"]
    if not isinstance(level, str) or not level:
        raise ReplayError(source, "level", "must be the path of a level file")
    dt = _number(data["dt"], source, "dt")
    if not MIN_DT <= dt <= MAX_DT:
        raise ReplayError(source, "dt", f"must be in [{MIN_DT:g}, {MAX_DT:g}] s, got {_show(data['dt'])}")
    steps = _number(data["steps"], source, "steps", integer=True)
    if not 0 <= steps <= MAX_STEPS:
        raise ReplayError(source, "steps", f"must be in [0, {MAX_STEPS}], got {_show(steps)}")
    sha = data.get("level_sha256")
    if sha is not None:
        _digest(sha, source, "level_sha256")
    events = data["events"]
    if not isinstance(events, list):
        raise ReplayError(source, "events", f"must be a list, got {_type_name(events)}")
    parsed = []
    last = -1
    for k, e in enumerate(events):
        path = f"events[{k}]"
        _object(e, source, path, EVENT_KEYS, "an event")
        if "step" not in e or "type" not in e:
            raise ReplayError(source, path, "needs step and type")
        step = _number(e["step"], source, f"{path}.step", integer=True)
        if step < 0 or step >= max(steps, 1):
            raise ReplayError(source, f"{path}.step", f"must be in [0, {steps}), got {_show(step)}")
        if step < last:
            raise ReplayError(source, f"{path}.step", f"events out of order: {step} after {last}")
        last = step
        kind = e["type"]
        if kind not in EVENT_TYPES:
            raise ReplayError(source, f"{path}.type", f"must be one of {', '.join(EVENT_TYPES)}, got {_show(kind)}")
        point = None
        if kind in ("grab", "move"):
            p = e.get("point")
            if not isinstance(p, list) or len(p) != 2:
                raise ReplayError(source, f"{path}.point", f"must be [x, y], got {_show(p)}")
            point = (_number(p[0], source, f"{path}.point[0]"), _number(p[1], source, f"{path}.point[1]"))
        elif "point" in e:
            raise ReplayError(source, f"{path}.point", "a release takes no point")
        parsed.append(Event(step, kind, point))
    expect = _expect(data.get("expect", {}), source)
    return Replay(level, dt, steps, tuple(parsed), sha, expect, source)


def _read(path, source: str) -> bytes:
    """The file's bytes, read as level files are (level.py's bounded read): at most MAX_FILE_BYTES,
    whatever the file claims its size is (a pipe or a device claims 0)."""
    if os.path.isdir(path):
        raise ReplayError(source, "", "is a directory, not a replay file")
    try:
        return _read_limited(path, source)
    except ReplayError:
        raise
    except LevelError as err:
        raise ReplayError(err.file, err.field, err.message) from None


def _decode(data: bytes, source: str):
    """JSON in UTF-8 (no byte order mark), decoded as level files are, with the replay's wording."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise ReplayError(source, "", f"not UTF-8 text: byte 0x{data[err.start]:02x} at line {line}, "
                          f"column {column}") from None
    try:
        return json.loads(text, object_pairs_hook=_decode_object)
    except json.JSONDecodeError as err:
        raise ReplayError(source, "", f"not valid JSON: {err.msg} at line {err.lineno} column {err.colno}") from None
    except RecursionError:
        raise ReplayError(source, "", "not valid JSON: nested too deeply") from None
    except ValueError as err:  # e.g. an integer literal of thousands of digits
        message = str(err).splitlines()[0] if str(err) else "unreadable value"
        raise ReplayError(source, "", f"not valid JSON: {message}") from None


def load_replay(path: str) -> Replay:
    """Read and validate a replay file; every problem is a ReplayError naming the field."""
    source = str(path)
    return parse_replay(_decode(_read(path, source), source), source)


# -- where the level is -----------------------------------------------------------------------


def resolve_level(replay: Replay) -> str:
    """The level file a replay names: absolute, else beside the replay, else from the working folder."""
    name = replay.level
    if os.path.isabs(name):
        return name
    folder = os.path.dirname(os.path.abspath(replay.path)) if replay.path else os.getcwd()
    beside = os.path.normpath(os.path.join(folder, name))
    if os.path.exists(beside) or not os.path.exists(name):
        return beside
    return name


def platform_tag() -> str:
    """What a state hash depends on besides the inputs: OS, CPU model, Python and the numeric
    libraries (numba compiles for the CPU it runs on)."""
    import numba
    import numpy

    return (f"{platform.system()}-{platform.machine()} {_cpu_model()} py{sys.version_info.major}."
            f"{sys.version_info.minor} numpy{numpy.__version__} numba{numba.__version__}")


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return "cpu:" + "_".join(line.split(":", 1)[1].split())
    except OSError:
        pass
    return "cpu:" + (platform.processor() or "unknown").replace(" ", "_")


# -- recording --------------------------------------------------------------------------------


class Recorder:
    """Collects the inputs pushed into a Simulation (set ``sim.recorder``) and writes the replay.

    The game window, tests and tools record through this one class, so a replay holds exactly the
    inputs the Simulation took, at the step numbers it took them.
    """

    def __init__(self, level_path: str, dt: float):
        self.level_path = os.fspath(level_path)
        self.level_sha256 = level_sha256(self.level_path)
        self.dt = float(dt)
        self.events: list[dict] = []

    @classmethod
    def attach(cls, sim) -> Recorder:
        """Start recording ``sim`` (a Simulation loaded from a level file) from its current step."""
        if not sim.level.path:
            raise ValueError("only a level loaded from a file can be recorded")
        recorder = cls(sim.level.path, sim.dt)
        sim.recorder = recorder
        return recorder

    def record(self, step: int, event: Input) -> None:
        entry: dict = {"step": int(step), "type": event.type}
        if event.point is not None:
            entry["point"] = [float(event.point[0]), float(event.point[1])]
        self.events.append(entry)

    def to_dict(self, sim, replay_path: str | None = None) -> dict:
        """The replay of everything recorded so far, with ``sim``'s current outcome as expected."""
        level = self.level_path
        if replay_path is not None:
            folder = os.path.dirname(os.path.abspath(replay_path))
            level = os.path.relpath(os.path.abspath(level), folder)
        return {
            "format": FORMAT,
            "level": level.replace(os.sep, "/"),
            "level_sha256": self.level_sha256,
            "dt": self.dt,
            "steps": int(sim.step_count),
            "events": list(self.events),
            "expect": expected_outcome(sim),
        }

    def save(self, sim, path: str) -> str:
        """Write the replay atomically to ``path`` (folders are made); returns the path."""
        folder = os.path.dirname(os.path.abspath(path))
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as err:
            raise ReplayError(path, "", f"cannot make the folder: {err.strerror or err}") from None
        write_atomic(path, replay_text(self.to_dict(sim, path)).encode("utf-8"))
        return path


def replay_text(data: dict) -> str:
    """JSON with one event per line: readable, and diffs of a re-recorded replay stay small."""
    lines = []
    for key, value in data.items():
        if key == "events":
            if value:
                events = ",\n".join("    " + json.dumps(e) for e in value)
                lines.append(f'  "events": [\n{events}\n  ]')
            else:
                lines.append('  "events": []')
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


# A won replay is best saved once its goals have stopped moving: ended while a goal still fills,
# its outcome on another processor (whose last bits differ) can miss the check's 0.02.
SETTLE_BAND = 0.006  # each goal's fraction stays within this ...
SETTLE_SECONDS = 0.5  # ... over this much simulated time
SETTLE_LIMIT_SECONDS = 10.0  # and the wait for it ends this long after the win in any case


class GoalWatch:
    """Says when the goals have settled: every goal's fraction within :data:`SETTLE_BAND` over the
    last :data:`SETTLE_SECONDS`, given one :meth:`add` per step.

    >>> watch = GoalWatch(0.25)
    >>> for fraction in (0.3, 0.5, 0.502, 0.503):
    ...     watch.add([{"fraction": fraction}])
    >>> watch.settled
    True
    """

    def __init__(self, dt: float):
        self.window = max(1, int(round(SETTLE_SECONDS / dt)))
        self.history: list[tuple[float, ...]] = []

    def add(self, goals: list[dict]) -> None:
        """The goal report of one more step (``Simulation.goal_report()``)."""
        self.history.append(tuple(float(g["fraction"]) for g in goals))
        del self.history[:-(self.window + 1)]

    @property
    def settled(self) -> bool:
        if len(self.history) <= self.window:
            return False
        return all(max(column) - min(column) < SETTLE_BAND for column in zip(*self.history))


def expected_outcome(sim) -> dict:
    return {
        "state_hash": sim.state_hash(),
        "won": bool(sim.won),
        "goals": {g["id"]: g["fraction"] for g in sim.goal_report()},
        "platform": platform_tag(),
    }


def next_replay_path(level_path: str) -> str:
    """``levels/replays/<level>-<n>.json`` beside the level, with the first unused n from 1."""
    folder = os.path.join(os.path.dirname(os.path.abspath(level_path)), "replays")
    stem = os.path.splitext(os.path.basename(level_path))[0]
    n = 1
    while os.path.exists(os.path.join(folder, f"{stem}-{n}.json")):
        n += 1
    return os.path.join(folder, f"{stem}-{n}.json")


# -- replaying --------------------------------------------------------------------------------


@dataclass
class Outcome:
    """What replaying gave, and how it compares with what the replay expects."""

    summary: dict
    level_changed: bool
    differences: list[str]
    hash_compared: bool


def open_level(replay: Replay):
    """The replay's level, checked against the recorded digest: (level, changed)."""
    path = resolve_level(replay)
    if not os.path.exists(path):
        raise ReplayError(replay.path or "<replay>", "level", f"the level {replay.level!r} does not exist")
    level = load_level(path)
    changed = replay.level_sha256 is not None and level_sha256(path) != replay.level_sha256
    return level, changed


class Player:
    """Feeds a replay's inputs into a Simulation at their step numbers (headless runs, the window).

    Call ``before_step(sim)`` before each ``sim.step()`` and ``after_step(sim)`` after it; a grab
    at a point where there is no body is a bad replay (ReplayError naming the event).
    """

    def __init__(self, replay: Replay):
        self.replay = replay
        self.events = replay.events_by_step()
        self.grab_index = {}
        for k, e in enumerate(replay.events):
            if e.type == "grab":
                self.grab_index.setdefault((e.step, e.point), k)
        self._missed = 0

    def before_step(self, sim) -> None:
        for event in self.events.get(sim.step_count, ()):
            sim.push_input(event)
        self._missed = len(sim.missed_grabs)

    def after_step(self, sim) -> None:
        if len(sim.missed_grabs) > self._missed:
            step, point = sim.missed_grabs[self._missed]
            k = self.grab_index.get((step, point), 0)
            raise ReplayError(self.replay.path or "<replay>", f"events[{k}].point",
                              f"grab at ({point[0]:g}, {point[1]:g}) on step {step} finds no dynamic body")

    def finished(self, sim) -> bool:
        return sim.step_count >= self.replay.steps


def simulate(replay: Replay, level, on_step=None):
    """Run ``level`` with the replay's inputs for the replay's steps; returns the Simulation."""
    from game.sim import Simulation

    sim = Simulation(level, dt=replay.dt)
    player = Player(replay)
    while not player.finished(sim):
        player.before_step(sim)
        sim.step()
        player.after_step(sim)
        if on_step is not None:
            on_step(sim)
    return sim


def compare(replay: Replay, summary: dict) -> tuple[list[str], bool]:
    """What differs between the outcome and the replay's ``expect``; and whether the hash was compared."""
    expect = replay.expect
    out = []
    if "won" in expect and bool(expect["won"]) != bool(summary["won"]):
        out.append(f"won: expected {bool(expect['won'])}, got {bool(summary['won'])}")
    fractions = {g["id"]: g["fraction"] for g in summary["goals"]}
    for gid, want in (expect.get("goals") or {}).items():
        got = fractions.get(gid)
        if got is None:
            out.append(f"goals.{gid}: the level has no such goal")
        elif abs(got - float(want)) > GOAL_TOLERANCE:
            out.append(f"goals.{gid}: expected {float(want):.3f}, got {got:.3f} (tolerance {GOAL_TOLERANCE})")
    same_platform = expect.get("platform") == platform_tag()
    compared = same_platform and "state_hash" in expect
    if compared and expect["state_hash"] != summary["state_hash"]:
        out.append(f"state_hash: expected {expect['state_hash'][:16]}..., got {summary['state_hash'][:16]}...")
    return out, compared


def outcome_summary(replay: Replay, level) -> dict:
    """The summary after the replay's steps. A replay recorded as won that has not won yet runs on,
    without inputs, for up to WIN_GRACE_SECONDS: a last-bit difference on another machine may move
    the winning step by a few steps, which is not a different outcome."""
    sim = simulate(replay, level)
    summary = sim.summary()
    if replay.expect.get("won") and not sim.won:
        for _ in range(int(round(WIN_GRACE_SECONDS / sim.dt))):
            sim.step()
            if sim.won:
                summary["won"] = True
                summary["won_step"] = sim.won_step
                break
    return summary


def replay_outcome(replay: Replay) -> Outcome:
    level, changed = open_level(replay)
    summary = outcome_summary(replay, level)
    differences, compared = compare(replay, summary)
    return Outcome(summary, changed, differences, compared)


def run_replay_command(args) -> int:
    """``splashbox replay REPLAY [--check] [--json]``: 0 as expected, 3 when the outcome differs."""
    import time

    replay = load_replay(args.replay)
    level, changed = open_level(replay)
    source = replay.path
    if changed:
        message = (f"{source}: level_sha256: the level {replay.level} changed since this replay was recorded; "
                   "its outcome cannot be compared (record it again)")
        if args.check:
            raise ReplayError(source, "level_sha256", f"level changed: {resolve_level(replay)} is not the file "
                              "this replay was recorded on; its outcome cannot be compared (record it again)")
        print(f"warning: {message}", file=sys.stderr)
    start = time.perf_counter()
    summary = outcome_summary(replay, level)
    wall = time.perf_counter() - start
    summary["replay"] = source
    level_path = resolve_level(replay)
    inside = os.path.abspath(level_path).startswith(os.getcwd() + os.sep)
    summary["level"] = os.path.relpath(level_path) if inside else level_path
    summary["wall_seconds"] = wall
    summary["ms_per_step"] = wall * 1000.0 / max(summary["steps"], 1)
    differences, compared = compare(replay, summary)
    summary["check"] = {"ok": not differences, "differences": differences, "state_hash_compared": compared,
                        "level_changed": changed}
    if args.json:
        from game.cli import json_line

        print(json_line(summary))
    else:
        print(f"{source}: {summary['steps']} steps of {summary['level']}, won: {summary['won']}")
        for g in summary["goals"]:
            print(f"  goal {g['id']}: {g['fraction']:.3f} of {g['target']:.3f}")
        print(f"  state {summary['state_hash']}" + ("" if compared else " (recorded on another platform: "
                                                      "not compared)"))
        if differences:
            for d in differences:
                print(f"  differs: {d}")
        elif args.check:
            print("  as recorded")
    if args.check and differences:
        print(f"error: {source}: the outcome differs from the recording: " + "; ".join(differences),
              file=sys.stderr)
        return 3
    return 0
