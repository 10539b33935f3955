"""Chunk and pad (ttpjax._batching): padding with the last row, equal chunk widths, host
chunk loops and traced passes give the unchunked result exactly, one trace per width."""

import jax
import jax.numpy as jnp
import numpy as np

from ttpjax._batching import equal_width, map_chunks, map_in_passes, pad_rows


def test_pad_rows_numpy_and_jax():
    x = np.arange(10.0).reshape(5, 2)
    p = pad_rows(x, 4)
    assert isinstance(p, np.ndarray) and p.shape == (8, 2)
    np.testing.assert_array_equal(p[:5], x)
    np.testing.assert_array_equal(p[5:], np.repeat(x[-1:], 3, axis=0))
    assert pad_rows(x, 5) is x
    j = pad_rows(jnp.asarray(x), 3)
    assert isinstance(j, jax.Array) and j.shape == (6, 2)
    np.testing.assert_array_equal(np.asarray(j[5]), x[-1])


def test_equal_width():
    assert [equal_width(n, 64) for n in (1, 64, 65, 128, 200)] == [1, 64, 33, 64, 50]
    assert [equal_width(n, 4) for n in (1, 4, 5, 9, 10, 12)] == [1, 4, 3, 3, 4, 4]


def test_map_chunks_one_shape_padding_dropped():
    shapes = []

    @jax.jit
    def call(a, b):
        shapes.append(a.shape)  # runs while tracing only
        return {"sum": a + b, "rows": jnp.stack([a, b], axis=1)}

    a, b = np.arange(10.0), np.arange(10.0) ** 2
    out = map_chunks(call, [a, b], 4)  # 4 + 4 + 2 (+2 padding)
    np.testing.assert_array_equal(out["sum"], a + b)
    np.testing.assert_array_equal(out["rows"], np.stack([a, b], axis=1))
    assert out["sum"].shape == (10,) and shapes == [(4,)]
    np.testing.assert_array_equal(map_chunks(call, [a[:3], b[:3]], 4)["sum"], [0.0, 2.0, 6.0])


def test_map_in_passes_equals_vmap():
    seen = []

    def fn(x):
        seen.append(x.shape)
        return jnp.sum(x**2)

    xs = jnp.arange(30.0).reshape(10, 3)
    out = jax.jit(lambda v: map_in_passes(fn, v, 4))(xs)
    np.testing.assert_array_equal(np.asarray(out), np.sum(np.asarray(xs) ** 2, axis=1))
    assert seen == [(3,)]
