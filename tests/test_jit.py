"""game.jit's replacement in numba's compiler gives what numba's own gave."""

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
