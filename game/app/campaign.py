"""The campaign (the level files of ``levels/``, in name order) and the player's best results.

Best results live in one small JSON file in the user's data folder,
``$XDG_DATA_HOME/splashbox/progress.json`` (``~/.local/share/splashbox/progress.json`` by default),
written atomically so a crash never leaves half a file. A missing or unreadable file is an empty
record, never an error: progress is a convenience, not an input.

>>> better({"won": True, "seconds": 6.0}, {"won": True, "seconds": 7.5, "score": 1.0})
True
>>> better({"won": False, "score": 0.4}, {"won": True, "seconds": 9.0, "score": 1.0})
False
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from game.level import LevelError, load_level, write_atomic

FORMAT = "splashbox.progress/1"


def default_levels_folder() -> Path:
    """``levels/`` in the working folder, else the one beside the ``game`` package."""
    here = Path("levels")
    if here.is_dir():
        return here
    return Path(__file__).resolve().parent.parent.parent / "levels"


def campaign_paths(folder: str | os.PathLike | None = None) -> list[Path]:
    """The level files of the campaign, sorted by name."""
    folder = Path(folder) if folder is not None else default_levels_folder()
    return sorted(p for p in folder.glob("*.json") if p.is_file())


@dataclass
class CampaignEntry:
    """A level of the campaign: its file, its name, description and solver, or why it cannot be played."""

    path: Path
    name: str
    description: str = ""
    error: str | None = None
    solver: str | None = None


def load_campaign(paths) -> list[CampaignEntry]:
    """Every level's name and description; a broken level is listed with its error, not raised."""
    out = []
    for path in paths:
        try:
            level = load_level(path)
        except LevelError as err:
            out.append(CampaignEntry(Path(path), Path(path).stem, error=str(err)))
            continue
        out.append(CampaignEntry(Path(path), level.name or Path(path).stem, level.description,
                                 solver=level.fluid.solver))
    return out


def level_key(path) -> str:
    """The name a level's results are kept under: its file name without the folder."""
    return Path(path).stem


def goal_score(goals: list[dict]) -> float:
    """How close the goals came, 0..1: the worst goal's fraction of its target.

    >>> goal_score([{"fraction": 0.2, "target": 0.4}, {"fraction": 0.5, "target": 0.25}])
    0.5
    """
    if not goals:
        return 0.0
    return min(min(g["fraction"] / g["target"], 1.0) if g["target"] > 0 else 1.0 for g in goals)


def better(new: dict, old: dict | None) -> bool:
    """Whether a result beats the best so far: a win beats no win, a faster win a slower one,
    and without a win the closer score wins."""
    if old is None:
        return True
    if new.get("won") != old.get("won"):
        return bool(new.get("won"))
    if new.get("won"):
        return float(new.get("seconds") or 0.0) < float(old.get("seconds") or 0.0)
    return float(new.get("score") or 0.0) > float(old.get("score") or 0.0)


def data_folder() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "splashbox"


class Progress:
    """The best result of each level, read from and written to ``path``."""

    def __init__(self, path: str | os.PathLike | None = None):
        self.path = Path(path) if path is not None else data_folder() / "progress.json"
        self.levels: dict[str, dict] = {}
        self.problem: str | None = None  # why the file could not be read or written, if it could not
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            if isinstance(data, dict) and isinstance(data.get("levels"), dict):
                self.levels = {k: v for k, v in data["levels"].items() if isinstance(v, dict)}
        except FileNotFoundError:
            pass
        except (OSError, ValueError) as err:
            self.problem = f"{self.path}: cannot read the progress file ({err}); starting afresh"

    def best(self, path) -> dict | None:
        return self.levels.get(level_key(path))

    def record(self, path, *, won: bool, goals: list[dict], seconds: float) -> bool:
        """Keep this result if it is the level's best; returns whether it was."""
        result = {
            "won": bool(won),
            "score": goal_score(goals),
            "seconds": float(seconds),
            "goals": {g["id"]: float(g["fraction"]) for g in goals},
        }
        key = level_key(path)
        if not better(result, self.levels.get(key)):
            return False
        self.levels[key] = result
        self.save()
        return True

    def save(self) -> None:
        text = json.dumps({"format": FORMAT, "levels": self.levels}, indent=2, sort_keys=True) + "\n"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(self.path, text.encode("utf-8"))
            self.problem = None
        except (OSError, LevelError) as err:
            self.problem = f"cannot save progress: {err}"


def describe_best(best: dict | None) -> str:
    """One line for the level list.

    >>> describe_best(None), describe_best({"won": True, "seconds": 6.25}), describe_best({"won": False, "score": 0.5})
    ('not played', 'won in 6.2 s', 'best 50% of the goal')
    """
    if best is None:
        return "not played"
    if best.get("won"):
        return f"won in {float(best.get('seconds') or 0.0):.1f} s"
    return f"best {100.0 * float(best.get('score') or 0.0):.0f}% of the goal"
