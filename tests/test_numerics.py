"""Numerics helpers: constants stay concrete under jit, materialisation keeps every row,
and the vectorisable first argmax is numpy's."""

import jax
import jax.numpy as jnp
import numpy as np

from ttpjax._numerics import as_float, first_argmax, materialise, materialise_rows


def test_as_float_keeps_constants_concrete_under_jit():
    seen = {}

    @jax.jit
    def f(x):
        seen["constant"] = isinstance(as_float(2.0), jax.core.Tracer)
        seen["traced"] = isinstance(as_float(x), jax.core.Tracer)
        return x

    f(1.0)
    assert seen == {"constant": False, "traced": True}


def test_materialise_keeps_every_row():
    rng = np.random.default_rng(3)
    rows = [jnp.asarray(rng.normal(size=n)) for n in (7, 5, 9, 3, 8)]  # 5 rows: 3 + 2
    for out in (materialise_rows(*rows), jax.jit(materialise_rows)(*rows)):
        assert len(out) == 5
        for a, b in zip(out, rows):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    one = jnp.asarray(rng.normal(size=(1, 11)))
    np.testing.assert_array_equal(np.asarray(jax.jit(materialise)(one)), np.asarray(one))
    np.testing.assert_array_equal(np.asarray(materialise_rows(one[0])[0]), np.asarray(one[0]))


def test_first_argmax_is_numpys_argmax_ties_included():
    """The vectorisable form returns numpy's index: the first of tied maxima."""
    rng = np.random.default_rng(1)
    rows = [rng.normal(size=192), np.round(rng.normal(size=192), 1),  # ties
            np.ones(192), np.r_[np.zeros(100), np.ones(92)], -np.abs(rng.normal(size=7))]
    for x in rows:
        assert int(first_argmax(jnp.asarray(x))) == int(np.argmax(x))
        assert int(first_argmax(jnp.asarray(-x))) == int(np.argmin(x))
    batch = jnp.asarray(np.round(rng.normal(size=(64, 50)), 1))
    assert np.array_equal(jax.vmap(first_argmax)(batch), np.argmax(np.asarray(batch), axis=1))
