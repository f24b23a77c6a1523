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
from dataclasses import dataclass, field

from game.level import LevelError
from game.sim import Input

FORMAT = "splashbox.replay/1"
MAX_FILE_BYTES = 64 * 1024 * 1024
EVENT_TYPES = ("grab", "move", "release")
TOP_KEYS = ("format", "level", "level_sha256", "dt", "steps", "events", "expect")
EXPECT_KEYS = ("state_hash", "won", "goals", "platform")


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
        raise ReplayError(source, path, f"must be a number, got {json.dumps(value)[:40]}")
    if not math.isfinite(value):
        raise ReplayError(source, path, f"must be finite, got {value}")
    if integer and value != int(value):
        raise ReplayError(source, path, f"must be a whole number, got {value}")
    return int(value) if integer else float(value)


def parse_replay(data, source: str = "<replay>") -> Replay:
    """Validate a decoded replay object."""
    if not isinstance(data, dict):
        raise ReplayError(source, "", "a replay must be a JSON object")
    for key in data:
        if key not in TOP_KEYS:
            raise ReplayError(source, key, f"unknown key (expected one of {', '.join(TOP_KEYS)})")
    if data.get("format") != FORMAT:
        raise ReplayError(source, "format", f"must be {FORMAT!r}, got {json.dumps(data.get('format'))}")
    for key in ("level", "dt", "steps", "events"):
        if key not in data:
            raise ReplayError(source, key, "missing")
    level = data["level"]
    if not isinstance(level, str) or not level:
        raise ReplayError(source, "level", "must be the path of a level file")
    dt = _number(data["dt"], source, "dt")
    if not 0.0 < dt <= 0.1:
        raise ReplayError(source, "dt", f"must be in (0, 0.1] s, got {dt}")
    steps = _number(data["steps"], source, "steps", integer=True)
    if not 0 <= steps <= 10_000_000:
        raise ReplayError(source, "steps", f"must be in [0, 10000000], got {steps}")
    sha = data.get("level_sha256")
    if sha is not None and not (isinstance(sha, str) and len(sha) == 64):
        raise ReplayError(source, "level_sha256", "must be a 64-character hex digest")
    events = data["events"]
    if not isinstance(events, list):
        raise ReplayError(source, "events", "must be a list")
    parsed = []
    last = -1
    for k, e in enumerate(events):
        path = f"events[{k}]"
        if not isinstance(e, dict):
            raise ReplayError(source, path, "must be an object")
        for key in e:
            if key not in ("step", "type", "point"):
                raise ReplayError(source, f"{path}.{key}", "unknown key")
        if "step" not in e or "type" not in e:
            raise ReplayError(source, path, "needs step and type")
        step = _number(e["step"], source, f"{path}.step", integer=True)
        if step < 0 or step >= max(steps, 1):
            raise ReplayError(source, f"{path}.step", f"must be in [0, {steps}), got {step}")
        if step < last:
            raise ReplayError(source, f"{path}.step", f"events out of order: {step} after {last}")
        last = step
        kind = e["type"]
        if kind not in EVENT_TYPES:
            raise ReplayError(source, f"{path}.type", f"must be one of {', '.join(EVENT_TYPES)}, got {kind!r}")
        point = None
        if kind in ("grab", "move"):
            p = e.get("point")
            if not isinstance(p, list) or len(p) != 2:
                raise ReplayError(source, f"{path}.point", "must be [x, y]")
            point = (_number(p[0], source, f"{path}.point[0]"), _number(p[1], source, f"{path}.point[1]"))
        elif "point" in e:
            raise ReplayError(source, f"{path}.point", "a release takes no point")
        parsed.append(Event(step, kind, point))
    expect = data.get("expect", {})
    if not isinstance(expect, dict):
        raise ReplayError(source, "expect", "must be an object")
    for key in expect:
        if key not in EXPECT_KEYS:
            raise ReplayError(source, f"expect.{key}", "unknown key")
    return Replay(level, dt, steps, tuple(parsed), sha, dict(expect), source)


def load_replay(path: str) -> Replay:
    """Read and validate a replay file; every problem is a ReplayError naming the field."""
    source = str(path)
    try:
        size = os.path.getsize(path)
    except OSError:
        raise ReplayError(source, "", "no such file") from None
    if size > MAX_FILE_BYTES:
        raise ReplayError(source, "", f"file too large ({size} bytes, at most {MAX_FILE_BYTES})")
    try:
        with open(path, "rb") as fh:
            text = fh.read().decode("utf-8")
        data = json.loads(text)
    except UnicodeDecodeError:
        raise ReplayError(source, "", "not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise ReplayError(source, "", f"not valid JSON: {err.msg} at line {err.lineno} column {err.colno}") from None
    except RecursionError:
        raise ReplayError(source, "", "JSON nested too deeply") from None
    except OSError as err:
        raise ReplayError(source, "", f"cannot read: {err.strerror}") from None
    return parse_replay(data, source)
