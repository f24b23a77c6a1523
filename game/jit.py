"""numba's compiler, made faster in two places with equivalents of its own code.

- Typing a call (and every array index is one) looks up the call's implementation in a cache whose
  key holds the compile's options, and numba compares two sets of options by building a dict of
  all of them, one property call per option: tens of thousands of times for the game's kernels.
  The replacement builds the same dict from the defaults and the options set, with no property
  calls.
- numba types a call of one of its own functions or operators (``a[i]``, ``x + y``, ``math.sqrt``)
  by trying that function's templates in turn, every time it meets the call, though the answer
  depends only on the function and the argument types: of flip's 11,400 such typings on a first
  start, 11,150 repeat one made before. The replacement remembers each answer (the signature and
  the implementation it names) and gives it again.

Neither changes the compiled code, only how long the first start compiles (docs/performance.md).
"""

from __future__ import annotations

try:
    from numba.core import targetconfig as _targetconfig
except ImportError:  # pragma: no cover - a numba without this module compiles as it does
    _targetconfig = None
try:
    from numba.core.types import functions as _functions
except ImportError:  # pragma: no cover
    _functions = None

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

# (function type, typing context, argument types, keyword types) -> (signature, implementation key)
_typed_calls: dict = {}


def _get_call_type(self, context, args, kws):
    """numba's ``BaseFunction.get_call_type``, remembered: a call typed before gives the same
    signature, and its implementation key is set again as numba's own sets it (a failure to type
    is not remembered: it raises each time, as numba's does)."""
    try:
        key = (self, context, tuple(args), tuple(sorted(kws.items())) if kws else ())
        known = _typed_calls.get(key)
    except TypeError:  # an argument type that cannot be hashed: type it as numba does
        return numba_get_call_type(self, context, args, kws)
    if known is not None:
        sig, impl = known
        self._impl_keys[sig.args] = impl
        return sig
    sig = numba_get_call_type(self, context, args, kws)
    _typed_calls[key] = (sig, self._impl_keys[sig.args])
    return sig


def _install_calls() -> bool:
    base = getattr(_functions, "BaseFunction", None)
    if base is None or not callable(getattr(base, "get_call_type", None)):
        return False
    global numba_get_call_type
    numba_get_call_type = base.get_call_type
    base.get_call_type = _get_call_type
    return True


numba_get_call_type = None  # numba's own, once replaced (for the tests)


INSTALLED = _install()
CALLS_INSTALLED = _functions is not None and _install_calls()
