"""game.jit's replacement in numba's compiler gives what numba's own gave."""

import math
import re

import pytest

import game.jit as jit


@pytest.mark.skipif(not jit.INSTALLED, reason="this numba's compiler is left as it is")
def test_the_options_values_are_numbas_own():
    from numba.core.compiler import Flags

    plain = Flags()
    set_some = Flags()
    set_some.nrt = True
    set_some.boundscheck = False
    set_some.error_model = "numpy"
    copied = Flags(set_some)
    for flags in (plain, set_some, copied):
        assert jit._values(flags) == jit.numba_values(flags)
        assert list(jit._values(flags)) == list(jit.numba_values(flags))  # the same order of options
    assert set_some == copied and hash(set_some) == hash(copied)
    assert plain != set_some


@pytest.mark.skipif(not jit.CALLS_INSTALLED, reason="this numba's compiler is left as it is")
def test_a_call_typed_again_gets_numbas_own_answer():
    import operator

    from numba.core import types
    from numba.core.registry import cpu_target

    context = cpu_target.typing_context
    context.refresh()
    array = types.Array(types.float64, 1, "C")
    calls = [
        (operator.add, (types.int64, types.float64)),
        (operator.getitem, (array, types.intp)),
        (operator.lt, (types.float32, types.float64)),
    ]
    for fn, args in calls:
        fnty = context.resolve_value_type(fn)
        first = fnty.get_call_type(context, args, {})  # typed by numba, remembered
        again = fnty.get_call_type(context, args, {})  # from the memo
        own = jit.numba_get_call_type(fnty, context, args, {})  # numba's own, afresh
        assert first == again == own
        assert again.return_type == own.return_type and again.args == own.args
        assert fnty.get_impl_key(again) == fnty.get_impl_key(own)


@pytest.mark.skipif(not jit.CALLS_INSTALLED, reason="this numba's compiler is left as it is")
def test_a_call_that_cannot_be_typed_still_fails_every_time():
    import operator

    from numba.core import errors, types
    from numba.core.registry import cpu_target

    context = cpu_target.typing_context
    context.refresh()
    fnty = context.resolve_value_type(operator.add)
    for _ in range(2):
        with pytest.raises(errors.TypingError):
            fnty.get_call_type(context, (types.unicode_type, types.float64), {})


@pytest.mark.skipif(not jit.WRAPPERS_INSTALLED, reason="this numba's compiler is left as it is")
def test_the_python_wrapper_alone_is_left_unoptimised_and_the_kernel_still_computes():
    import numba as nb
    import numpy as np

    @nb.njit(no_cfunc_wrapper=True)
    def weighted(a, b, w):
        total = 0.0
        for i in range(a.size):
            total += w * a[i] * b[i]
        return total

    a, b = np.arange(5.0), np.arange(5.0) + 1.0
    assert weighted(a, b, 0.5) == 0.5 * float(np.dot(a, b))
    (signature,) = weighted.signatures
    library = weighted.overloads[signature].library
    fndesc = weighted.overloads[signature].fndesc
    text = library.get_llvm_str()
    defines = [line for line in text.splitlines() if line.startswith("define")]
    wrapper = [d for d in defines if fndesc.llvm_cpython_wrapper_name in d]
    kernel = [d for d in defines if fndesc.llvm_func_name in d and d not in wrapper]
    assert wrapper and kernel
    attributes = {}  # attribute group number -> its text
    for line in text.splitlines():
        if line.startswith("attributes #"):
            number, _, body = line.partition(" = ")
            attributes[number.split()[1]] = body

    def marks(define):
        groups = [word for word in define.split() if word.startswith("#")]
        return " ".join(attributes.get(g, "") for g in groups) + " " + define

    assert "optnone" in marks(wrapper[0])
    assert "optnone" not in marks(kernel[0])


def _llvm_code(kernel) -> str:
    """The LLVM code of ``kernel``'s one signature, each symbol named by its order of appearance:
    the names carry each compile's own ids (and numba's counters, which depend on what the process
    compiled before)."""
    (signature,) = kernel.signatures
    names: dict[str, str] = {}
    return re.sub(r"_ZN[\w$]+", lambda m: names.setdefault(m.group(0), f"symbol{len(names)}"),
                  kernel.inspect_llvm(signature))


def _weighted_gap(a, b, w):  # (module level: the compiles below differ only in numba's ids)
    total = 0.0
    for i in range(a.size):
        d = a[i] - b[i]
        total += w * math.sqrt(d * d + 1.0) + min(a[i], b[i])
    return total


@pytest.mark.skipif(not jit.CALLS_INSTALLED, reason="this numba's compiler is left as it is")
def test_a_kernel_typed_from_the_memo_compiles_to_the_same_code_as_with_numbas_typing(monkeypatch):

    import numba as nb
    import numpy as np
    from numba.core.types import functions

    def llvm_code():
        kernel = nb.njit(no_cfunc_wrapper=True)(_weighted_gap)
        assert kernel(np.arange(4.0), np.ones(4), 0.5) == _weighted_gap(np.arange(4.0), np.ones(4), 0.5)
        return _llvm_code(kernel)

    llvm_code()  # every typing of it remembered
    from_memo = llvm_code()
    assert "llvm.sqrt.f64" in from_memo  # (the kernel's own code, not only its wrapper)
    monkeypatch.setattr(functions.BaseFunction, "get_call_type", jit.numba_get_call_type)
    assert llvm_code() == from_memo


def _inlined_gap(x, y):  # (module level, inlined into the kernel below)
    return math.sqrt(x * x + y * y) - min(x, y)


@pytest.mark.skipif(not jit.LOCATIONS_INSTALLED, reason="this numba's compiler is left as it is")
def test_a_copied_source_location_shares_its_lines_and_an_inlined_kernel_compiles_the_same(monkeypatch):
    import copy

    import numba as nb
    import numpy as np
    from numba.core import ir

    location = ir.Loc(__file__, 3, 4)
    lines = location.get_lines()
    assert lines and "import math" in lines[2]
    held = {"at": location, "also": location}
    copied = copy.deepcopy(held)
    assert copied["at"] is copied["also"] and copied["at"] is not location  # one copy, kept in the memo
    assert copied["at"] == location and copied["at"].lines is lines
    copied["at"].line = 9
    assert location.line == 3

    inline = nb.njit(inline="always")(_inlined_gap)

    def llvm_code():
        def gaps(a, b):
            total = 0.0
            for i in range(a.size):
                total += inline(a[i], b[i])
            return total

        kernel = nb.njit(no_cfunc_wrapper=True)(gaps)
        expected = sum(math.sqrt(x * x + 1.0) - min(x, 1.0) for x in range(4))
        assert kernel(np.arange(4.0), np.ones(4)) == pytest.approx(expected)
        return _llvm_code(kernel)

    replaced = llvm_code()
    assert "llvm.sqrt.f64" in replaced  # (the inlined function's code is in the kernel's)
    monkeypatch.delattr(ir.Loc, "__deepcopy__")  # numba's own deep copy, every attribute copied
    assert llvm_code() == replaced

