"""Splashbox: a 2-D water game engine.

The fluid is a particle system (SPH, Clavet double density relaxation) advanced by numba
kernels and coupled both ways with pymunk rigid bodies. The headless core (``level``,
``fluid``, ``physics``, ``sim``, ``replay``, ``bench``) never imports arcade.
"""

import os as _os

__version__ = "0.1.0"

# numba writes its compiled kernels next to the sources by default, which fails where the
# package is installed read-only; keep them in the user's cache instead (once per machine).
_os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    _os.path.join(_os.environ.get("XDG_CACHE_HOME") or _os.path.expanduser("~/.cache"), "splashbox", "numba"),
)
# numba's OpenMP threads (they run the swept clamp; the other kernels run on game.threads) spin
# while they wait for work. When every core is busy (the renderer's own threads, a second program)
# a spinning thread holds up each parallel loop for a whole scheduler slice: a 1,100-particle step
# measured 326 ms instead of 46 ms on 2 busy cores. Threads that sleep while they wait lose a
# little wake-up latency instead (docs/performance.md).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
