"""numba's cache directory follows the sources: a change to any file of the core (numba would not
notice one to a helper inlined from another file) starts a cache of its own; the window's and
the benchmarks' files do not count."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from conftest import ROOT


def cache_dir(package_parent: Path, env_dir: Path) -> Path:
    """NUMBA_CACHE_DIR as the package under ``package_parent`` sets it, in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(package_parent), NUMBA_CACHE_DIR=str(env_dir))
    out = subprocess.run([sys.executable, "-c", "import game, os; print(os.environ['NUMBA_CACHE_DIR'])"],
                         env=env, capture_output=True, text=True, check=True, cwd=package_parent)
    return Path(out.stdout.strip())


def copy_package(target: Path) -> Path:
    shutil.copytree(ROOT / "game", target / "game", ignore=shutil.ignore_patterns("__pycache__"))
    return target


def test_a_change_to_any_source_file_gives_another_cache_directory(tmp_path):
    base = tmp_path / "cache"
    one = copy_package(tmp_path / "one")
    two = copy_package(tmp_path / "two")
    first = cache_dir(one, base)
    assert first.parent == base and first.name.startswith("sources-")
    assert cache_dir(two, base) == first  # same sources, same cache
    kernels = two / "game" / "fluid" / "kernels.py"
    kernels.write_text(kernels.read_text() + "\n# a changed helper file\n")
    changed = cache_dir(two, base)
    assert changed != first and changed.parent == base


def test_a_change_to_the_window_or_the_benchmarks_keeps_the_cache(tmp_path):
    base = tmp_path / "cache"
    one = copy_package(tmp_path / "one")
    first = cache_dir(one, base)
    for name in ("app/play_view.py", "render/scene.py", "bench/report.py"):
        path = one / "game" / name
        path.write_text(path.read_text() + "\n# a changed line\n")
    assert cache_dir(one, base) == first
    sim = one / "game" / "sim.py"
    sim.write_text(sim.read_text() + "\n# a changed line\n")
    assert cache_dir(one, base) != first


def test_a_helper_process_keeps_the_directory_it_inherits(tmp_path):
    one = copy_package(tmp_path / "one")
    chosen = cache_dir(one, tmp_path / "cache")
    assert cache_dir(one, chosen) == chosen


def test_other_versions_unused_for_long_are_removed_when_a_new_one_starts(tmp_path):
    base = tmp_path / "cache"
    stale = base / "sources-0000000000000000"
    recent = base / "sources-1111111111111111"
    keep = base / "something-else"
    for folder in (stale, recent, keep):
        (folder / "game_x").mkdir(parents=True)
    month_ago = time.time() - 30 * 86400
    os.utime(stale, (month_ago, month_ago))
    os.utime(keep, (month_ago, month_ago))
    chosen = cache_dir(copy_package(tmp_path / "one"), base)
    assert not stale.exists()
    assert recent.exists() and keep.exists()
    assert chosen.parent == base


def test_numba_imported_before_the_package_uses_the_versions_directory(tmp_path):
    one = copy_package(tmp_path / "one")
    env = dict(os.environ, PYTHONPATH=str(one), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    code = "import numba, game, os; print(os.environ['NUMBA_CACHE_DIR']); print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                         cwd=one).stdout.split()
    assert out[0] == out[1] and Path(out[1]).name.startswith("sources-")
