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
