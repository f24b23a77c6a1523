"""numba's compiler, made faster in one place with an equivalent of its own code.

Typing a call (and every array index is one) looks up the call's implementation in a cache whose
key holds the compile's options, and numba compares two sets of options by building a dict of all
of them, one property call per option: tens of thousands of times for the game's kernels. The
replacement builds the same dict from the defaults and the options set, with no property calls.
It changes no compiled code, only how long the first start compiles (docs/performance.md).
"""

from __future__ import annotations

try:
    from numba.core import targetconfig as _targetconfig
except ImportError:  # pragma: no cover - a numba without this module compiles as it does
    _targetconfig = None

_defaults: dict[type, dict] = {}


def _values(self) -> dict:
    """Every option's value: its own where set, else the option's default (numba's ``values``)."""
    cls = type(self)
    out = _defaults.get(cls)
    if out is None:
        out = _defaults[cls] = {name: option.default for name, option in cls.options.items()}
    out = dict(out)
    out.update(self._values)
    return out


def _install() -> bool:
    config = getattr(_targetconfig, "TargetConfig", None)
    if config is None or not hasattr(config, "values") or "_values" not in getattr(config, "__slots__", ()):
        return False
    global numba_values
    numba_values = config.values
    config.values = _values
    return True


numba_values = None  # numba's own, once replaced (for the tests)


INSTALLED = _install()
