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
