"""numba's compiler, made faster in four places.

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
- A kernel called from Python gets a wrapper that unboxes each of its arguments (an array takes
  a dozen lines of LLVM code), and LLVM optimises that wrapper as hard as the kernel: 0.3 s of a
  70-array kernel's 0.75 s compile. The wrapper is marked to be compiled without optimisation;
  the kernel it calls is optimised as before. A call from Python then costs 0.5 µs more at 70
  arrays (5.1 µs against 4.6).
- A function inlined into a kernel (``inline="always"``) has its IR deep-copied twice for every
  call site, and a statement's source location can hold its file's lines (the list numba reads
  once from Python's line cache, shared by every location until they are copied): each copy of a
  location copied that list. A location is now copied with the same list (it is only read): the
  inlining's copies in flip's first compile took 0.39-0.43 s instead of 0.75-0.83, of about 18 s.

None of them changes what a kernel computes, only how long the first start compiles
(docs/performance.md).
"""

from __future__ import annotations

import copy

try:
    from numba.core import targetconfig as _targetconfig
except ImportError:  # pragma: no cover - a numba without this module compiles as it does
    _targetconfig = None
try:
    from numba.core.types import functions as _functions
except ImportError:  # pragma: no cover
    _functions = None
try:
    from numba.core import cpu as _cpu
except ImportError:  # pragma: no cover
    _cpu = None
try:
    from numba.core import ir as _ir
except ImportError:  # pragma: no cover
    _ir = None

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
    impl = getattr(self, "_impl_keys", {}).get(sig.args)
    if impl is not None:  # (a numba that keeps its implementations elsewhere: nothing remembered)
        _typed_calls[key] = (sig, impl)
    return sig


def _create_cpython_wrapper(self, library, fndesc, env, call_helper, release_gil=False):
    """numba's ``create_cpython_wrapper``, its wrapper function marked ``optnone`` (and so
    ``noinline``, which LLVM requires with it) as the wrapper's module joins the library."""
    add = library.add_ir_module
    name = fndesc.llvm_cpython_wrapper_name

    def add_unoptimised(module):
        for function in module.functions:
            if function.name == name:
                function.attributes.add("noinline")
                function.attributes.add("optnone")
        add(module)

    library.add_ir_module = add_unoptimised
    try:
        numba_create_cpython_wrapper(self, library, fndesc, env, call_helper, release_gil)
    finally:
        del library.add_ir_module


def _copy_location(self, memo):
    """A deep copy of numba's source location ``self`` (``ir.Loc``): its own attributes, the same
    list of its file's lines (numba's, from Python's line cache, never changed in place)."""
    out = copy.copy(self)
    memo[id(self)] = out
    return out


def _replace(owner, name: str, replacement):
    """``replacement`` in place of the method ``name`` of numba's class ``owner``; returns numba's
    own (None, and nothing replaced, where this numba has no such class or method)."""
    own = getattr(owner, name, None) if owner is not None else None
    if not callable(own):
        return None
    setattr(owner, name, replacement)
    return own


# numba's own methods, once replaced (for the tests and the replacements); the options' values only
# where they are kept as _values reads them
_config = getattr(_targetconfig, "TargetConfig", None)
numba_values = _replace(_config, "values", _values) if "_values" in getattr(_config, "__slots__", ()) else None
numba_get_call_type = _replace(getattr(_functions, "BaseFunction", None), "get_call_type", _get_call_type)
numba_create_cpython_wrapper = _replace(getattr(_cpu, "CPUContext", None), "create_cpython_wrapper",
                                        _create_cpython_wrapper)
# a location's deep copy only where numba's has none of its own (it then copies every attribute)
_location = getattr(_ir, "Loc", None)
LOCATIONS_INSTALLED = isinstance(_location, type) and "__deepcopy__" not in vars(_location)
if LOCATIONS_INSTALLED:
    _location.__deepcopy__ = _copy_location
INSTALLED = numba_values is not None
CALLS_INSTALLED = numba_get_call_type is not None
WRAPPERS_INSTALLED = numba_create_cpython_wrapper is not None
