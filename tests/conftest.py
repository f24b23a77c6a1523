"""Shared helpers: run the real CLI in a subprocess, write small levels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def run_cli(*args, env=None, timeout=600):
    """Run ``python -m game ARGS`` and return the CompletedProcess (text)."""
    full_env = dict(os.environ)
    full_env.setdefault("PYTHONPATH", str(ROOT))
    if env:
        full_env.update(env)
    return subprocess.run([sys.executable, "-m", "game", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, env=full_env, timeout=timeout)


def run_json(*args, env=None):
    """Run ``splashbox run ... --json`` and return the summary."""
    proc = run_cli("run", *args, "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(autouse=True)
def no_pending_preparation():
    """Each test starts with no kernel preparation pending (``game.app.preparation.pending()`` is
    process-wide: one a test left behind would make another's level wait for it)."""
    yield
    preparation = sys.modules.get("game.app.preparation")
    if preparation is not None:
        preparation._running.clear()


@pytest.fixture
def write_level(tmp_path):
    """Write a level dict to a file and return its path."""

    def write(data: dict, name: str = "level.json") -> Path:
        path = tmp_path / name
        data = {"format": "splashbox.level/1", **data}
        path.write_text(json.dumps(data))
        return path

    return write
