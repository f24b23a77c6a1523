"""Splashbox: a 2-D water game engine.

The fluid is a particle system (SPH, Clavet double density relaxation) advanced by numba
kernels and coupled both ways with pymunk rigid bodies. The headless core (``level``,
``fluid``, ``physics``, ``sim``, ``replay``, ``bench``) never imports arcade.
"""

import os as _os
import sys as _sys

__version__ = "0.1.0"

STALE_DAYS = 14  # other versions' kernel caches unused this long are removed when a new one starts
# Folders whose sources the kernels' cache does not depend on: the window's code never holds a kernel
# and the core never imports it; the benchmarks' one kernel (the speed probe) is the only one in its
# file, which numba checks itself. A change there compiles nothing again.
NOT_KERNELS = ("app", "render", "bench")


def _source_digest() -> str:
    """A digest of the core's Python sources (names and contents; not :data:`NOT_KERNELS`)."""
    import hashlib

    root = _os.path.dirname(_os.path.abspath(__file__))
    digest = hashlib.sha1()
    for folder, dirs, files in _os.walk(root):
        top = folder == root
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not (top and d in NOT_KERNELS))
        for name in sorted(files):
            if name.endswith(".py"):
                path = _os.path.join(folder, name)
                digest.update(_os.path.relpath(path, root).replace(_os.sep, "/").encode() + b"\0")
                with open(path, "rb") as f:
                    digest.update(f.read())
    return digest.hexdigest()[:16]


def _cache_dir() -> str:
    """numba's cache for this version of the sources: ``sources-<digest>`` inside ``NUMBA_CACHE_DIR``
    (default ``~/.cache/splashbox/numba``).

    numba writes its compiled kernels next to the sources by default, which fails where the package
    is installed read-only, so they go to the user's cache (once per machine). numba keys a kernel's
    cache entry on its own file's time stamp only: a kernel whose file did not change keeps its
    entry when a helper it inlines from another file did (the neighbour loops inline
    ``kernels.row_range``), and would run the old helper. A directory per version of the sources
    compiles everything again after any change instead."""
    base = _os.environ.get("NUMBA_CACHE_DIR") or _os.path.join(
        _os.environ.get("XDG_CACHE_HOME") or _os.path.expanduser("~/.cache"), "splashbox", "numba")
    leaf = "sources-" + _source_digest()
    if _os.path.basename(_os.path.normpath(base)) == leaf:
        return base  # a helper process started by this one inherits the directory already chosen
    path = _os.path.join(base, leaf)
    if _os.path.isdir(path):
        try:
            _os.utime(path)  # in use: the time _prune goes by
        except OSError:
            pass
    else:
        _prune(base)
    return path


def _prune(base: str) -> None:
    """Remove the caches of other versions of the sources unused for :data:`STALE_DAYS`."""
    import shutil
    import time

    try:
        names = _os.listdir(base)
    except OSError:
        return
    for name in names:
        old = _os.path.join(base, name)
        try:
            if name.startswith("sources-") and time.time() - _os.path.getmtime(old) > STALE_DAYS * 86400:
                shutil.rmtree(old, ignore_errors=True)
        except OSError:
            pass


_os.environ["NUMBA_CACHE_DIR"] = _cache_dir()
if "numba" in _sys.modules:  # imported before this package: let it read the directory
    _sys.modules["numba"].core.config.reload_config()

# numba's OpenMP threads (they run the swept clamp; the other kernels run on game.threads) spin
# while they wait for work. When every core is busy (the renderer's own threads, a second program)
# a spinning thread holds up each parallel loop for a whole scheduler slice: a 1,100-particle step
# measured 326 ms instead of 46 ms on 2 busy cores. Threads that sleep while they wait lose a
# little wake-up latency instead (docs/performance.md).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
