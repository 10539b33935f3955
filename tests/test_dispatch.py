"""flat_jit: the array leaves are traced, every other leaf is static and part of the key."""

import jax.numpy as jnp
import numpy as np


def test_flat_jit_traces_arrays_and_keeps_the_rest_static():
    from ttpjax._dispatch import flat_jit, flatten, unflatten

    def tree(a, b):
        return {"a": a, "b": b}, (None, "x"), np.arange(2.0)

    key, arrays = flatten(tree(jnp.ones(3), 2.0))
    assert len(arrays) == 2
    back = unflatten(key, arrays)
    assert back[0]["b"] == 2.0 and isinstance(back[0]["b"], float) and back[1] == (None, "x")
    traces = []

    @flat_jit
    def f(t):
        traces.append(t[0]["b"])
        assert isinstance(t[0]["b"], float)  # static: known while tracing
        return t[0]["a"] * t[0]["b"] + t[2].sum()

    np.testing.assert_array_equal(np.asarray(f(tree(jnp.ones(3), 2.0))), [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(np.asarray(f(tree(jnp.zeros(3), 2.0))), [1.0, 1.0, 1.0])
    assert traces == [2.0]  # new array values: no new trace
    f(tree(jnp.zeros(3), 3.0))
    assert traces == [2.0, 3.0]  # a new static value: a new trace
    k, a = flatten((tree(jnp.full(3, 2.0), 3.0),))
    np.testing.assert_array_equal(np.asarray(f.flat(k, a)), [7.0, 7.0, 7.0])
